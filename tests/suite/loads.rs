//! The rod's nodal torque against the energy it comes from (docs/method.md §2):
//! rotating triad k by a small angle θ about a fixed axis e changes the
//! elastic energy by −(m_k · e) θ to leading order. The discrete torque of
//! IBAMR's scheme (midpoint triads, ½ ΔX × F) is not the exact derivative of
//! the discrete energy, so the check is that the two agree to a few per cent
//! and converge as the rod is refined; a sign flip in N (relative difference
//! 2) or a missing ½ ΔX × F term (order one) fails it.

use glam::{DMat3, DQuat, DVec3};
use ibrod::rod::energy::elastic_energy;
use ibrod::rod::initial::perturbed_straight;
use ibrod::rod::{Rod, RodLoads, RodMaterial};

/// A bent, twisted, stretched and sheared rod of `m` points sampled from one
/// smooth curve and frame: every term of E is active.
fn rod(m: usize) -> Rod {
    let mut rod = perturbed_straight(3.0, m, 0.0, DVec3::splat(5.0));
    for k in 0..m {
        let s = k as f64 / (m - 1) as f64;
        rod.positions[k] += DVec3::new(0.3 * (3.0 * s).sin(), 0.2 * (5.0 * s).cos(), 0.05 * s * s);
        let q = DQuat::from_scaled_axis(DVec3::new(
            0.4 * (2.0 * s).sin(),
            0.3 * (4.0 * s).cos(),
            2.5 * s + 0.2 * (7.0 * s).sin(),
        ));
        rod.triads[k] = DMat3::from_quat(q);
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

fn energy(r: &Rod, mat: &RodMaterial) -> f64 {
    let mut l = RodLoads::new(r.n_points());
    l.compute(r, mat);
    elastic_energy(&l, mat, r.spacing).total()
}

/// max_k |m_k + ∂E/∂θ_k| / max_k |m_k| over the three axes.
fn torque_mismatch(m: usize) -> f64 {
    let mat = material();
    let rod = rod(m);
    let mut loads = RodLoads::new(m);
    loads.compute(&rod, &mat);
    let eps = 1e-6;
    let mut worst: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for k in 0..m {
        for e in [DVec3::X, DVec3::Y, DVec3::Z] {
            let turn = |angle: f64| {
                let mut r = rod.clone();
                r.triads[k] = DMat3::from_quat(DQuat::from_axis_angle(e, angle)) * r.triads[k];
                energy(&r, &mat)
            };
            let dedtheta = (turn(eps) - turn(-eps)) / (2.0 * eps);
            let mk = loads.torque[k].dot(e);
            worst = worst.max((mk + dedtheta).abs());
            scale = scale.max(mk.abs());
        }
    }
    worst / scale
}

#[test]
fn nodal_torque_is_minus_the_energy_derivative_in_the_triad_angle() {
    let errors: Vec<f64> = [14, 28, 56].iter().map(|&m| torque_mismatch(m)).collect();
    eprintln!("relative mismatch for 14, 28, 56 points: {errors:?}");
    assert!(errors[1] < 0.05, "mismatch {errors:?}");
    for w in errors.windows(2) {
        assert!(w[1] < w[0] / 1.8, "no convergence: {errors:?}");
    }
}
