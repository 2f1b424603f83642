//! Least-squares helix fit of a centerline (docs/method.md §7, paper eq. 23).

use glam::{DMat3, DVec3};

/// A fitted helix: axis, radius and rise per radian (the paper's pitch,
/// signed: positive for a right-handed helix).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HelixFit {
    /// Unit axis direction.
    pub axis: DVec3,
    /// A point on the axis, cm.
    pub centre: DVec3,
    /// Radius, cm.
    pub radius: f64,
    /// Rise per radian, cm (signed): the paper's pitch `p = τ/(κ²+τ²)`
    /// (eq. 23); one turn rises `2π p`.
    pub rise_per_radian: f64,
    /// Root-mean-square radial misfit divided by the radius.
    pub misfit: f64,
}

/// Fits a helix to the middle 70 % of the points (the free ends are not
/// helical). The axis is the direction about which the tangents make a
/// constant angle (smallest principal direction of the tangents' spread); the
/// projection onto the plane normal to it is fitted by a circle (Kåsa), and the
/// rise per radian is the slope of height against unwrapped angle. `None` for a straight
/// or too short centerline.
pub fn fit_helix(positions: &[DVec3]) -> Option<HelixFit> {
    let m = positions.len();
    let trim = (m as f64 * 0.15) as usize;
    let pts = &positions[trim..m - trim];
    if pts.len() < 8 {
        return None;
    }
    let tangents: Vec<DVec3> = pts
        .windows(3)
        .map(|w| (w[2] - w[0]).normalize_or_zero())
        .collect();
    let mean = tangents.iter().sum::<DVec3>() / tangents.len() as f64;
    let mut cov = DMat3::ZERO;
    for t in &tangents {
        let d = *t - mean;
        cov += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    let spread = cov.x_axis.x + cov.y_axis.y + cov.z_axis.z;
    if spread < 1e-12 * tangents.len() as f64 {
        return None;
    }
    let (values, vectors) = symmetric_eigen(cov);
    let smallest = (0..3)
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .expect("three values");
    let mut axis = vectors.col(smallest).normalize();
    if axis.dot(mean) < 0.0 {
        axis = -axis;
    }
    let e1 = axis.any_orthonormal_vector();
    let e2 = axis.cross(e1);
    let plane: Vec<(f64, f64)> = pts.iter().map(|p| (p.dot(e1), p.dot(e2))).collect();
    // Kåsa circle fit: minimise Σ (x² + y² + D x + E y + F)².
    let mut ata = DMat3::ZERO;
    let mut atb = DVec3::ZERO;
    for &(x, y) in &plane {
        let row = DVec3::new(x, y, 1.0);
        ata += DMat3::from_cols(row * row.x, row * row.y, row * row.z);
        atb += row * -(x * x + y * y);
    }
    if ata.determinant().abs() < 1e-300 {
        return None;
    }
    let sol = ata.inverse() * atb;
    let (cx, cy) = (-sol.x / 2.0, -sol.y / 2.0);
    let r2 = cx * cx + cy * cy - sol.z;
    if r2 <= 0.0 {
        return None;
    }
    let radius = r2.sqrt();
    let misfit = (plane
        .iter()
        .map(|&(x, y)| (((x - cx).powi(2) + (y - cy).powi(2)).sqrt() - radius).powi(2))
        .sum::<f64>()
        / plane.len() as f64)
        .sqrt()
        / radius;
    // Height against unwrapped angle.
    let mut angles = Vec::with_capacity(plane.len());
    let mut prev = 0.0f64;
    let mut offset = 0.0;
    for (k, &(x, y)) in plane.iter().enumerate() {
        let a = (y - cy).atan2(x - cx);
        if k > 0 {
            let d = a - prev;
            if d > std::f64::consts::PI {
                offset -= 2.0 * std::f64::consts::PI;
            } else if d < -std::f64::consts::PI {
                offset += 2.0 * std::f64::consts::PI;
            }
        }
        prev = a;
        angles.push(a + offset);
    }
    let heights: Vec<f64> = pts.iter().map(|p| p.dot(axis)).collect();
    let n = angles.len() as f64;
    let (ma, mh) = (
        angles.iter().sum::<f64>() / n,
        heights.iter().sum::<f64>() / n,
    );
    let sxy: f64 = angles
        .iter()
        .zip(&heights)
        .map(|(a, h)| (a - ma) * (h - mh))
        .sum();
    let sxx: f64 = angles.iter().map(|a| (a - ma).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let pitch = sxy / sxx;
    let centre = e1 * cx + e2 * cy + axis * mh;
    Some(HelixFit {
        axis,
        centre,
        radius,
        rise_per_radian: pitch,
        misfit,
    })
}

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations.
fn symmetric_eigen(m: DMat3) -> ([f64; 3], DMat3) {
    let mut a = m.to_cols_array_2d();
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        if off < 1e-30 {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (row_p, row_q) = (a[p], a[q]);
            for k in 0..3 {
                let (apk, aqk) = (row_p[k], row_q[k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    // v's columns (v[row][col]) are the eigenvectors.
    let cols = DMat3::from_cols(
        DVec3::new(v[0][0], v[1][0], v[2][0]),
        DVec3::new(v[0][1], v[1][1], v[2][1]),
        DVec3::new(v[0][2], v[1][2], v[2][2]),
    );
    ([a[0][0], a[1][1], a[2][2]], cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_radius_pitch_and_axis_of_a_tilted_helix() {
        let (r, p) = (0.4, 0.25);
        let q = glam::DQuat::from_scaled_axis(DVec3::new(0.3, -0.5, 0.2));
        let pts: Vec<DVec3> = (0..200)
            .map(|k| {
                let t = k as f64 * 0.06;
                q * DVec3::new(r * t.cos(), r * t.sin(), p * t) + DVec3::splat(5.0)
            })
            .collect();
        let fit = fit_helix(&pts).expect("fit");
        assert!((fit.radius - r).abs() < 1e-6, "{}", fit.radius);
        assert!(
            (fit.rise_per_radian.abs() - p).abs() < 1e-6,
            "{}",
            fit.rise_per_radian
        );
        assert!((fit.axis.dot(q * DVec3::Z).abs() - 1.0).abs() < 1e-9);
        assert!(fit.misfit < 1e-6);
    }

    #[test]
    fn a_straight_line_has_no_helix() {
        let pts: Vec<DVec3> = (0..50)
            .map(|k| DVec3::new(0.0, 0.0, k as f64 * 0.1))
            .collect();
        assert!(fit_helix(&pts).is_none());
    }
}
