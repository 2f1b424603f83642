//! The perturbed straight initial state (method.md §5, paper eqs. 1-4).

use super::Rod;
use glam::{DMat3, DVec3};

/// The rod of rest length `length` with `points` points, centred at `centre`
/// along z, stretched by `1 + ε` and with triads tilted by `ε` about x:
/// `X_k = Xc + (0, 0, (1+ε)(s_k - L/2))`, `D1 = e1`,
/// `D2 = (0, cos ε, -sin ε)`, `D3 = (0, sin ε, cos ε)`.
pub fn perturbed_straight(length: f64, points: usize, perturbation: f64, centre: DVec3) -> Rod {
    debug_assert!(points >= 2);
    let ds = length / (points - 1) as f64;
    let eps = perturbation;
    let positions = (0..points)
        .map(|k| centre + DVec3::new(0.0, 0.0, (1.0 + eps) * (k as f64 * ds - length / 2.0)))
        .collect();
    let d = DMat3::from_cols(
        DVec3::X,
        DVec3::new(0.0, eps.cos(), -eps.sin()),
        DVec3::new(0.0, eps.sin(), eps.cos()),
    );
    Rod {
        spacing: ds,
        positions,
        triads: vec![d; points],
    }
}
