//! The Lagrangian rod: centerline points and orthonormal triads (docs/method.md §1-2, §5).

pub mod contact;
pub mod ends;
pub mod energy;
pub mod initial;
pub mod loads;
pub mod material;
pub mod noise;

pub use ends::{EndTethers, Ends};
pub use energy::ElasticEnergy;
use glam::{DMat3, DQuat, DVec3};
pub use loads::RodLoads;
pub use material::RodMaterial;

/// Centerline `X_k` and triads `[D1 D2 D3]_k` (as matrix columns) of an open
/// or a closed rod.
///
/// An open rod has `M - 1` segments and free ends (docs/method.md §2 step 4); a
/// closed rod has `M` segments, the last one joining point `M - 1` to point
/// `0`, and no ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Rod {
    /// Rest spacing `ds`, cm: `L / (M - 1)` for an open rod, `L / M` for a
    /// closed one (`L` is then the rest circumference).
    pub spacing: f64,
    /// True when segment `M - 1 → 0` closes the rod.
    pub closed: bool,
    /// Centerline points `X_k`, cm.
    pub positions: Vec<DVec3>,
    /// Triads with columns `D1, D2, D3` (right-handed, `D3 = D1 × D2`).
    pub triads: Vec<DMat3>,
}

impl Rod {
    /// Number of points `M`.
    pub fn n_points(&self) -> usize {
        self.positions.len()
    }

    /// Number of segments: `M - 1` (open) or `M` (closed).
    pub fn n_segments(&self) -> usize {
        if self.closed {
            self.positions.len()
        } else {
            self.positions.len().saturating_sub(1)
        }
    }

    /// The point after `k` along the rod: `k + 1`, or `0` after the last
    /// point of a closed rod (segment `k` joins `k` and `next(k)`).
    #[inline]
    pub fn next(&self, k: usize) -> usize {
        if k + 1 == self.positions.len() {
            0
        } else {
            k + 1
        }
    }

    /// Rest length `L = n_segments · ds` (the rest circumference of a closed rod).
    pub fn length(&self) -> f64 {
        self.spacing * self.n_segments() as f64
    }

    /// Moves each point by `dt U_k` and rotates each triad by the angle
    /// `|W_k| dt` about `W_k` (docs/method.md §4 step 5, paper eqs. 14, 16).
    pub fn advance(&mut self, velocity: &[DVec3], spin: &[DVec3], dt: f64) {
        for (x, u) in self.positions.iter_mut().zip(velocity) {
            *x += *u * dt;
        }
        for (d, w) in self.triads.iter_mut().zip(spin) {
            let rate = w.length();
            if rate > f64::EPSILON {
                let q = DQuat::from_axis_angle(*w / rate, rate * dt);
                *d = DMat3::from_cols(q * d.x_axis, q * d.y_axis, q * d.z_axis);
            }
        }
    }

    /// Copies points and triads from a rod of the same size (no allocation).
    pub fn copy_state_from(&mut self, other: &Rod) {
        self.positions.copy_from_slice(&other.positions);
        self.triads.copy_from_slice(&other.triads);
    }

    /// True when every coordinate and director entry is finite.
    pub fn is_finite(&self) -> bool {
        self.positions.iter().all(|x| x.is_finite()) && self.triads.iter().all(|d| d.is_finite())
    }

    /// `max |DᵀD - I|` over the points (docs/method.md §7).
    pub fn orthonormality_error(&self) -> f64 {
        self.triads
            .iter()
            .map(|d| {
                let e = d.transpose() * *d - DMat3::IDENTITY;
                e.to_cols_array().iter().fold(0.0f64, |a, v| a.max(v.abs()))
            })
            .fold(0.0, f64::max)
    }

    /// Applies the rigid motion `x -> q x + shift` to points and triads.
    pub fn transform(&mut self, q: DQuat, shift: DVec3) {
        let r = DMat3::from_quat(q);
        for x in &mut self.positions {
            *x = r * *x + shift;
        }
        for d in &mut self.triads {
            *d = r * *d;
        }
    }
}
