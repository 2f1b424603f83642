//! Shape of a closed rod about its mean plane: the radius and the
//! excursions that tell a circular twisted ring from one that has buckled
//! (Michell's instability).

use glam::DVec3;

/// A closed centerline measured about its centroid and mean plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RingShape {
    /// Centroid `c = (1/M) Σ X_k`, cm.
    pub centre: DVec3,
    /// Unit normal of the mean plane: the direction of the vector area
    /// `½ Σ (X_k - c) × (X_{k+1} - c)` (indices modulo `M`).
    pub normal: DVec3,
    /// Mean in-plane distance from the centroid, cm.
    pub mean_radius: f64,
    /// Largest `| r_k - mean_radius |` over the points, cm.
    pub radial_spread: f64,
    /// Largest distance `| (X_k - c)·n |` from the mean plane, cm.
    pub out_of_plane: f64,
}

/// [`RingShape`] of the closed polygon `positions` (at least 3 points).
pub fn ring_shape(positions: &[DVec3]) -> Option<RingShape> {
    let m = positions.len();
    if m < 3 {
        return None;
    }
    let centre = positions.iter().sum::<DVec3>() / m as f64;
    let area: DVec3 = (0..m)
        .map(|k| (positions[k] - centre).cross(positions[(k + 1) % m] - centre))
        .sum();
    let normal = area.try_normalize()?;
    let mut mean = 0.0;
    let mut out_of_plane: f64 = 0.0;
    for x in positions {
        let d = *x - centre;
        let z = d.dot(normal);
        out_of_plane = out_of_plane.max(z.abs());
        mean += (d - z * normal).length();
    }
    mean /= m as f64;
    let radial_spread = positions
        .iter()
        .map(|x| {
            let d = *x - centre;
            ((d - d.dot(normal) * normal).length() - mean).abs()
        })
        .fold(0.0, f64::max);
    Some(RingShape {
        centre,
        normal,
        mean_radius: mean,
        radial_spread,
        out_of_plane,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tilted_circle_has_its_radius_and_no_excursion() {
        let n = DVec3::new(0.3, -0.2, 0.9).normalize();
        let u = n.any_orthonormal_vector();
        let v = n.cross(u);
        let c = DVec3::new(1.0, 2.0, 3.0);
        let pts: Vec<DVec3> = (0..64)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 64.0;
                c + 2.0 * (t.cos() * u + t.sin() * v)
            })
            .collect();
        let r = ring_shape(&pts).unwrap();
        assert!((r.centre - c).length() < 1e-12);
        assert!((r.normal - n).length() < 1e-12);
        assert!((r.mean_radius - 2.0).abs() < 1e-12);
        assert!(r.radial_spread < 1e-12 && r.out_of_plane < 1e-12);
    }
}
