//! Internal force and moment of the rod and the nodal loads it applies to
//! the fluid (docs/method.md §2, paper eqs. 7-12).

use super::{Rod, RodMaterial};
use glam::{DMat3, DQuat, DVec3};

/// Per-segment state and per-point loads, sized once for `M` points.
#[derive(Clone, Debug)]
pub struct RodLoads {
    /// Midpoint triads `D_{k+1/2}` (columns), per segment.
    pub mid_triads: Vec<DMat3>,
    /// Strains `Ω_{k+1/2} = (Ω1, Ω2, Ω3)`, per segment.
    pub strains: Vec<DVec3>,
    /// `X' = ΔX / ds`, per segment.
    pub tangents: Vec<DVec3>,
    /// Force `F_{k+1/2}` transmitted across each segment.
    pub segment_force: Vec<DVec3>,
    /// Moment `N_{k+1/2}` transmitted across each segment.
    pub segment_moment: Vec<DVec3>,
    /// Nodal force `g_k` applied to the fluid, per point.
    pub force: Vec<DVec3>,
    /// Nodal torque `m_k` applied to the fluid, per point.
    pub torque: Vec<DVec3>,
}

impl RodLoads {
    /// Storage for an open rod of `points` points (`points - 1` segments).
    pub fn new(points: usize) -> Self {
        Self::with_segments(points, points.saturating_sub(1))
    }

    /// Storage sized for `rod`, open or closed.
    pub fn for_rod(rod: &Rod) -> Self {
        Self::with_segments(rod.n_points(), rod.n_segments())
    }

    fn with_segments(points: usize, s: usize) -> Self {
        RodLoads {
            mid_triads: vec![DMat3::IDENTITY; s],
            strains: vec![DVec3::ZERO; s],
            tangents: vec![DVec3::ZERO; s],
            segment_force: vec![DVec3::ZERO; s],
            segment_moment: vec![DVec3::ZERO; s],
            force: vec![DVec3::ZERO; points],
            torque: vec![DVec3::ZERO; points],
        }
    }

    /// Evaluates strains, `F`, `N` and the nodal loads of `rod` (docs/method.md §2,
    /// paper eqs. 9-12). An open rod has free ends, `F = N = 0` beyond its
    /// end points; a closed rod's segment `M - 1` joins point `M - 1` to
    /// point `0`, so every point has two segments and
    /// `g_k = F_{k+1/2} - F_{k-1/2}`, `m_k = N_{k+1/2} - N_{k-1/2} + ½[...]`
    /// hold with indices modulo `M`. `self` must be sized by
    /// [`RodLoads::for_rod`] for this rod.
    pub fn compute(&mut self, rod: &Rod, material: &RodMaterial) {
        debug_assert_eq!(self.strains.len(), rod.n_segments());
        let ds = rod.spacing;
        let a = material.moment_moduli();
        let b = material.force_moduli();
        let omega0 = material.intrinsic;
        for k in 0..rod.n_segments() {
            let k1 = rod.next(k);
            let (d0, d1) = (rod.triads[k], rod.triads[k1]);
            let mid = midpoint_triad(&d0, &d1);
            let omega = DVec3::new(
                (d1.y_axis - d0.y_axis).dot(mid.z_axis) / ds,
                (d1.z_axis - d0.z_axis).dot(mid.x_axis) / ds,
                (d1.x_axis - d0.x_axis).dot(mid.y_axis) / ds,
            );
            let xp = (rod.positions[k1] - rod.positions[k]) / ds;
            let dn = a * (omega - omega0);
            let df = b
                * (DVec3::new(mid.x_axis.dot(xp), mid.y_axis.dot(xp), mid.z_axis.dot(xp))
                    - DVec3::Z);
            self.mid_triads[k] = mid;
            self.strains[k] = omega;
            self.tangents[k] = xp;
            self.segment_moment[k] = mid * dn;
            self.segment_force[k] = mid * df;
        }
        let m = rod.n_points();
        let closed = rod.closed;
        for k in 0..m {
            let (f_plus, n_plus, arm_plus) = if k + 1 < m {
                (
                    self.segment_force[k],
                    self.segment_moment[k],
                    rod.positions[k + 1] - rod.positions[k],
                )
            } else if closed {
                (
                    self.segment_force[k],
                    self.segment_moment[k],
                    rod.positions[0] - rod.positions[k],
                )
            } else {
                (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO)
            };
            let (f_minus, n_minus, arm_minus) = if k > 0 {
                (
                    self.segment_force[k - 1],
                    self.segment_moment[k - 1],
                    rod.positions[k] - rod.positions[k - 1],
                )
            } else if closed {
                (
                    self.segment_force[m - 1],
                    self.segment_moment[m - 1],
                    rod.positions[0] - rod.positions[m - 1],
                )
            } else {
                (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO)
            };
            self.force[k] = f_plus - f_minus;
            self.torque[k] =
                n_plus - n_minus + 0.5 * (arm_plus.cross(f_plus) + arm_minus.cross(f_minus));
        }
    }
}

/// `sqrt(A) D_k` with `A = D_{k+1} D_kᵀ` and `sqrt` the principal square root
/// (half the rotation angle about the same axis), docs/method.md §2 step 1.
pub fn midpoint_triad(d0: &DMat3, d1: &DMat3) -> DMat3 {
    let a = *d1 * d0.transpose();
    let mut q = DQuat::from_mat3(&a);
    if q.w < 0.0 {
        q = -q;
    }
    let half = DQuat::from_xyzw(q.x, q.y, q.z, q.w + 1.0).normalize();
    DMat3::from_cols(half * d0.x_axis, half * d0.y_axis, half * d0.z_axis)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rod::energy::elastic_energy;

    /// Relative tolerance of the torque-gradient test (see there; measured 4.4e-3).
    const TORQUE_GRADIENT_TOLERANCE: f64 = 0.02;
    use crate::rod::initial::perturbed_straight;

    use crate::testing::lcg;

    fn rand_vec(seed: &mut u64) -> DVec3 {
        DVec3::new(lcg(seed), lcg(seed), lcg(seed)) - 0.5
    }

    fn random_rod(seed: &mut u64, m: usize) -> Rod {
        let mut rod = perturbed_straight(3.0, m, 0.0, DVec3::splat(5.0));
        for k in 0..m {
            rod.positions[k] += rand_vec(seed) * 0.1;
            let q = DQuat::from_scaled_axis(rand_vec(seed) * 0.8 + DVec3::Z * (k as f64 * 0.3));
            rod.triads[k] = DMat3::from_quat(q);
        }
        rod
    }

    /// A random closed rod: the open random rod with segment M-1 → 0 added.
    fn random_closed_rod(seed: &mut u64, m: usize) -> Rod {
        let mut rod = random_rod(seed, m);
        rod.closed = true;
        // Bend the points onto a rough circle so the closing segment is short.
        for k in 0..m {
            let t = std::f64::consts::TAU * k as f64 / m as f64;
            rod.positions[k] += DVec3::new(t.cos(), t.sin(), 0.0)
                - DVec3::new(0.0, 0.0, (k as f64 - 0.5 * m as f64) * rod.spacing);
        }
        rod
    }

    fn material() -> RodMaterial {
        RodMaterial {
            bending_modulus: [0.3, 0.5],
            twist_modulus: 0.2,
            shear_modulus: [54.0, 40.0],
            stretch_modulus: 60.0,
            intrinsic: DVec3::new(1.5, 0.2, 3.0),
        }
    }

    #[test]
    fn midpoint_triad_halves_the_rotation() {
        let d0 = DMat3::from_quat(DQuat::from_scaled_axis(DVec3::new(0.2, -0.4, 0.9)));
        let r = DQuat::from_scaled_axis(DVec3::new(0.3, 0.1, -0.5));
        let d1 = DMat3::from_quat(r) * d0;
        let mid = midpoint_triad(&d0, &d1);
        let expect =
            DMat3::from_quat(DQuat::from_scaled_axis(DVec3::new(0.3, 0.1, -0.5) * 0.5)) * d0;
        assert!((mid - expect)
            .to_cols_array()
            .iter()
            .all(|v| v.abs() < 1e-14));
    }

    #[test]
    fn uniformly_twisted_straight_rod_at_its_discrete_rest_twist_has_zero_loads() {
        let m = 40;
        let tau = 4.0 * std::f64::consts::PI;
        let mut rod = perturbed_straight(6.0, m, 0.0, DVec3::splat(5.0));
        let ds = rod.spacing;
        let link = 2.0 * (tau * ds / 2.0).asin();
        for (k, d) in rod.triads.iter_mut().enumerate() {
            *d = DMat3::from_rotation_z(link * k as f64);
        }
        let mat = RodMaterial {
            intrinsic: DVec3::new(0.0, 0.0, tau),
            ..RodMaterial::default()
        };
        let mut loads = RodLoads::new(m);
        loads.compute(&rod, &mat);
        assert_stress_free(&loads, &mat, ds);
    }

    /// No force or torque on any point, and no elastic energy.
    fn assert_stress_free(loads: &RodLoads, mat: &RodMaterial, ds: f64) {
        for (k, (g, n)) in loads.force.iter().zip(&loads.torque).enumerate() {
            assert!(g.length() < 1e-12, "g[{k}] = {g}");
            assert!(n.length() < 1e-12, "m[{k}] = {n}");
        }
        assert!(elastic_energy(loads, mat, ds).total() < 1e-24);
    }

    #[test]
    fn loads_balance_and_are_frame_indifferent() {
        let mut seed = 17;
        let m = 25;
        let mat = material();
        for _ in 0..5 {
            let rod = random_rod(&mut seed, m);
            let loads = check_balance(&rod, &mat);
            let scale: f64 = loads.force.iter().map(|g| g.length()).sum::<f64>() + 1.0;

            let q = DQuat::from_scaled_axis(rand_vec(&mut seed) * 4.0);
            let shift = rand_vec(&mut seed) * 7.0;
            let mut moved = rod.clone();
            moved.transform(q, shift);
            let mut loads2 = RodLoads::new(m);
            loads2.compute(&moved, &mat);
            for k in 0..m {
                // Loads rotate with the rod: same magnitudes, rotated directions.
                assert!((q * loads.force[k] - loads2.force[k]).length() < 1e-10 * scale);
                assert!((q * loads.torque[k] - loads2.torque[k]).length() < 1e-10 * scale);
            }
            for s in 0..m - 1 {
                assert!((loads.strains[s] - loads2.strains[s]).length() < 1e-10);
            }
        }
    }

    /// The nodal force is `-∂E/∂X` by central differences, at every point
    /// and component.
    fn assert_force_is_minus_the_energy_gradient(rod: &Rod, mat: &RodMaterial) {
        let energy = |r: &Rod| {
            let mut l = RodLoads::for_rod(r);
            l.compute(r, mat);
            elastic_energy(&l, mat, r.spacing).total()
        };
        let mut loads = RodLoads::for_rod(rod);
        loads.compute(rod, mat);
        let eps = 1e-6;
        for k in 0..rod.n_points() {
            for d in 0..3 {
                let mut plus = rod.clone();
                let mut minus = rod.clone();
                plus.positions[k][d] += eps;
                minus.positions[k][d] -= eps;
                let grad = (energy(&plus) - energy(&minus)) / (2.0 * eps);
                let g = loads.force[k][d];
                assert!(
                    (g + grad).abs() < 1e-6 * (1.0 + g.abs()),
                    "k={k} d={d}: g={g}, -dE/dX={}",
                    -grad
                );
            }
        }
    }

    #[test]
    fn nodal_force_is_minus_the_energy_gradient() {
        let mut seed = 23;
        let rod = random_rod(&mut seed, 12);
        assert_force_is_minus_the_energy_gradient(&rod, &material());
    }

    /// The loads of `rod`, after checking that they sum to no force and no
    /// moment about the origin.
    fn check_balance(rod: &Rod, mat: &RodMaterial) -> RodLoads {
        let m = rod.n_points();
        let mut loads = RodLoads::for_rod(rod);
        loads.compute(rod, mat);
        let scale: f64 = loads.force.iter().map(|g| g.length()).sum::<f64>() + 1.0;
        let total: DVec3 = loads.force.iter().sum();
        assert!(total.length() < 1e-12 * scale, "Σ g = {total}");
        let moment: DVec3 = (0..m)
            .map(|k| loads.torque[k] + rod.positions[k].cross(loads.force[k]))
            .sum();
        assert!(moment.length() < 1e-10 * scale, "Σ (m + X×g) = {moment}");
        loads
    }

    #[test]
    fn closed_loads_balance() {
        let mut seed = 31;
        let mat = material();
        for _ in 0..5 {
            let rod = random_closed_rod(&mut seed, 21);
            assert_eq!(rod.n_segments(), 21);
            check_balance(&rod, &mat);
        }
    }

    /// A regular M-gon of side ds with triads `D_k = R_z(θ_k) [e_z, e_x, e_y]`
    /// and the intrinsic curvature of its discrete strains is stress free.
    fn polygon_ring(m: usize, ds: f64) -> (Rod, RodMaterial) {
        let alpha = std::f64::consts::TAU / m as f64;
        let r = ds / (2.0 * (0.5 * alpha).sin());
        let base = DMat3::from_cols(DVec3::Z, DVec3::X, DVec3::Y);
        let rod = Rod {
            spacing: ds,
            closed: true,
            positions: (0..m)
                .map(|k| {
                    let t = alpha * k as f64;
                    DVec3::new(r * t.cos(), r * t.sin(), 0.3)
                })
                .collect(),
            triads: (0..m)
                .map(|k| DMat3::from_rotation_z(alpha * k as f64) * base)
                .collect(),
        };
        // Ω1 = (ΔD2/ds)·D3_mid = 2 sin(α/2)/ds, Ω2 = Ω3 = 0.
        let mat = RodMaterial {
            intrinsic: DVec3::new(2.0 * (0.5 * alpha).sin() / ds, 0.0, 0.0),
            ..RodMaterial::default()
        };
        (rod, mat)
    }

    #[test]
    fn stress_free_closed_ring_has_zero_loads() {
        let (rod, mat) = polygon_ring(30, 0.2);
        let mut loads = RodLoads::for_rod(&rod);
        loads.compute(&rod, &mat);
        assert_eq!(loads.strains.len(), 30);
        for s in 0..30 {
            assert!(
                (loads.strains[s] - mat.intrinsic).length() < 1e-12,
                "Ω[{s}] = {}",
                loads.strains[s]
            );
            assert!((loads.tangents[s] - loads.mid_triads[s].z_axis).length() < 1e-12);
        }
        assert_stress_free(&loads, &mat, rod.spacing);
    }

    fn closed_energy(r: &Rod, mat: &RodMaterial) -> f64 {
        let mut l = RodLoads::for_rod(r);
        l.compute(r, mat);
        elastic_energy(&l, mat, r.spacing).total()
    }

    #[test]
    fn closed_nodal_force_is_minus_the_energy_gradient() {
        let mut seed = 41;
        let rod = random_closed_rod(&mut seed, 12);
        assert_force_is_minus_the_energy_gradient(&rod, &material());
    }

    /// The torque is the rotational energy gradient only to leading order
    /// (the midpoint triad turns by about half a point's rotation, and the
    /// ½ ΔX × F arms stand for that): on a smooth closed rod the two agree
    /// to a small fraction of the largest torque.
    #[test]
    fn closed_nodal_torque_is_minus_the_energy_gradient_in_rotation() {
        use crate::rod::initial::{twisted_ring, TwistedRing};
        let m = 80;
        let mat = material();
        let mut rod = twisted_ring(
            &TwistedRing {
                circumference: 5.0 * std::f64::consts::PI,
                points: m,
                twist_turns: 3.0,
                perturbation: 0.3,
                centre: DVec3::splat(5.0),
                seed: 0.0,
            },
            &RodMaterial::default(),
        );
        // A smooth out-of-plane wave and a radial stretch load every term.
        for k in 0..m {
            let t = std::f64::consts::TAU * k as f64 / m as f64;
            rod.positions[k] += DVec3::new(0.02 * t.cos(), 0.0, 0.1 * (2.0 * t).sin());
        }
        let mut loads = RodLoads::for_rod(&rod);
        loads.compute(&rod, &mat);
        let eps = 1e-6;
        let rotated = |k: usize, v: DVec3| {
            let mut r = rod.clone();
            r.triads[k] = DMat3::from_quat(DQuat::from_scaled_axis(v)) * r.triads[k];
            r
        };
        let biggest = loads.torque.iter().map(|t| t.length()).fold(0.0, f64::max);
        let mut worst: f64 = 0.0;
        for k in 0..m {
            let mut grad = DVec3::ZERO;
            for d in 0..3 {
                let mut e = DVec3::ZERO;
                e[d] = eps;
                grad[d] = (closed_energy(&rotated(k, e), &mat)
                    - closed_energy(&rotated(k, -e), &mat))
                    / (2.0 * eps);
            }
            worst = worst.max((loads.torque[k] + grad).length());
        }
        assert!(biggest > 1e-3, "{biggest}");
        assert!(
            worst < TORQUE_GRADIENT_TOLERANCE * biggest,
            "|m + dE/dθ| = {worst:.3e} vs max |m| = {biggest:.3e}"
        );
    }
}
