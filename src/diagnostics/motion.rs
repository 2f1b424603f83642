//! The rod's motion split into a rigid part and the rest: what a run still
//! does when it has not come to rest (docs/method.md §7, "At rest").

use glam::{DMat3, DVec3};

/// The least-squares rigid motion of a set of points with velocities, and
/// what is left of the velocities without it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RigidMotion {
    /// Velocity of the centroid, cm/s (the drift).
    pub velocity: DVec3,
    /// Angular velocity about the centroid, rad/s (a turn of the whole rod;
    /// its component along the axis of a straight rod is not seen by the
    /// points and comes out 0).
    pub spin: DVec3,
    /// Largest point speed once the rigid motion is taken away, cm/s: how
    /// fast the shape changes.
    pub deformation_speed: f64,
    /// Largest point speed, cm/s.
    pub peak_speed: f64,
}

/// The rigid motion `U_k ≈ V + Ω × (X_k − X̄)` that fits the velocities `u`
/// of the points `x` best in least squares: `V` their mean, and
/// `I Ω = Σ r_k × (u_k − V)` with `I = Σ (|r_k|² 1 − r_k r_kᵀ)`, solved on
/// the directions the points resolve (a straight rod's own axis is not
/// resolved; that component of `Ω` is set to 0).
pub fn rigid_motion(x: &[DVec3], u: &[DVec3]) -> RigidMotion {
    let n = x.len().min(u.len());
    if n == 0 {
        return RigidMotion::default();
    }
    let inv_n = 1.0 / n as f64;
    let centre = x[..n].iter().copied().sum::<DVec3>() * inv_n;
    let velocity = u[..n].iter().copied().sum::<DVec3>() * inv_n;
    let mut inertia = DMat3::ZERO;
    let mut moment = DVec3::ZERO;
    for (xk, uk) in x[..n].iter().zip(&u[..n]) {
        let r = *xk - centre;
        inertia += DMat3::from_diagonal(DVec3::splat(r.length_squared()))
            - DMat3::from_cols(r * r.x, r * r.y, r * r.z);
        moment += r.cross(*uk - velocity);
    }
    let spin = solve_symmetric(inertia, moment);
    let mut deformation_speed: f64 = 0.0;
    let mut peak_speed: f64 = 0.0;
    for (xk, uk) in x[..n].iter().zip(&u[..n]) {
        let rigid = velocity + spin.cross(*xk - centre);
        deformation_speed = deformation_speed.max((*uk - rigid).length());
        peak_speed = peak_speed.max(uk.length());
    }
    RigidMotion {
        velocity,
        spin,
        deformation_speed,
        peak_speed,
    }
}

/// `A⁻¹ b` for a symmetric positive semi-definite `A`, on the eigen
/// directions whose eigenvalue is above 1e-9 of the largest (Jacobi
/// rotations; the others contribute nothing).
fn solve_symmetric(a: DMat3, b: DVec3) -> DVec3 {
    let mut m = [
        [a.x_axis.x, a.y_axis.x, a.z_axis.x],
        [a.x_axis.y, a.y_axis.y, a.z_axis.y],
        [a.x_axis.z, a.y_axis.z, a.z_axis.z],
    ];
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = m[0][1].abs() + m[0][2].abs() + m[1][2].abs();
        if off <= 1e-15 * (m[0][0].abs() + m[1][1].abs() + m[2][2].abs()) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[p][q] == 0.0 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in m.iter_mut() {
                let (mkp, mkq) = (row[p], row[q]);
                row[p] = c * mkp - s * mkq;
                row[q] = s * mkp + c * mkq;
            }
            let (row_p, row_q) = (m[p], m[q]);
            for k in 0..3 {
                let (mpk, mqk) = (row_p[k], row_q[k]);
                m[p][k] = c * mpk - s * mqk;
                m[q][k] = s * mpk + c * mqk;
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let largest = (0..3).map(|i| m[i][i].abs()).fold(0.0, f64::max);
    let mut out = DVec3::ZERO;
    for i in 0..3 {
        let lambda = m[i][i];
        if lambda > 1e-9 * largest && lambda > 0.0 {
            let e = DVec3::new(v[0][i], v[1][i], v[2][i]);
            out += e * (e.dot(b) / lambda);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::lcg;

    #[test]
    fn a_rigid_motion_is_found_exactly_and_leaves_no_deformation() {
        let mut seed = 7;
        let x: Vec<DVec3> = (0..40)
            .map(|_| DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)) * 3.0)
            .collect();
        let (v, w) = (DVec3::new(0.1, -0.2, 0.05), DVec3::new(0.3, 0.01, -0.7));
        let centre = x.iter().copied().sum::<DVec3>() / 40.0;
        let u: Vec<DVec3> = x.iter().map(|p| v + w.cross(*p - centre)).collect();
        let m = rigid_motion(&x, &u);
        assert!((m.velocity - v).length() < 1e-13, "{:?}", m.velocity);
        assert!((m.spin - w).length() < 1e-12, "{:?}", m.spin);
        assert!(m.deformation_speed < 1e-12);
        // Plus a bend: the deformation is what was added.
        let mut bent = u.clone();
        bent[3] += DVec3::new(0.0, 0.0, 0.5);
        let m = rigid_motion(&x, &bent);
        assert!(m.deformation_speed > 0.4 && m.deformation_speed < 0.5);
    }

    #[test]
    fn a_straight_rod_spinning_about_its_axis_shows_no_motion() {
        let x: Vec<DVec3> = (0..20)
            .map(|k| DVec3::new(0.0, 0.0, k as f64 * 0.1))
            .collect();
        // A drift and a tumble about x; the axis (z) is not resolved.
        let (v, w) = (DVec3::new(0.0, 0.3, 0.0), DVec3::new(0.2, 0.0, 0.0));
        let centre = x.iter().copied().sum::<DVec3>() / 20.0;
        let u: Vec<DVec3> = x.iter().map(|p| v + w.cross(*p - centre)).collect();
        let m = rigid_motion(&x, &u);
        assert!((m.velocity - v).length() < 1e-14);
        assert!((m.spin - w).length() < 1e-12, "{:?}", m.spin);
        assert!(m.deformation_speed < 1e-12);
    }
}
