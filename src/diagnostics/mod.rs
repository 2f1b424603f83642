//! Derived quantities of a rod state (method.md §7); pure functions.

pub mod helix;
pub mod shape;

use crate::rod::{Rod, RodLoads};
use glam::DVec3;
pub use helix::{fit_helix, HelixFit};
pub use shape::{classify, contact_sites, ContactSite, Shape};
use std::f64::consts::PI;

/// Twist `Tw = (1/2π) Σ Ω3 ds`, in turns.
pub fn twist(loads: &RodLoads, spacing: f64) -> f64 {
    loads.strains.iter().map(|o| o.z).sum::<f64>() * spacing / (2.0 * PI)
}

/// Writhe of the open centerline by the discrete Gauss double integral over
/// segment midpoints: `Wr = (1/4π) Σ_{i≠j} (t_i × t_j)·(r_i - r_j) / |r_i - r_j|³`
/// with `t` the segment vectors. O(M²).
pub fn writhe(positions: &[DVec3]) -> f64 {
    let s = positions.len().saturating_sub(1);
    let mut total = 0.0;
    for i in 0..s {
        let ti = positions[i + 1] - positions[i];
        let ri = 0.5 * (positions[i + 1] + positions[i]);
        for j in (i + 1)..s {
            let tj = positions[j + 1] - positions[j];
            let rj = 0.5 * (positions[j + 1] + positions[j]);
            let d = ri - rj;
            let r = d.length();
            if r > 0.0 {
                total += ti.cross(tj).dot(d) / (r * r * r);
            }
        }
    }
    // Each unordered pair counted once; the integrand is symmetric.
    2.0 * total / (4.0 * PI)
}

/// Largest bending curvature `sqrt(Ω1² + Ω2²)` over the segments, 1/cm.
pub fn max_curvature(loads: &RodLoads) -> f64 {
    loads
        .strains
        .iter()
        .map(|o| (o.x * o.x + o.y * o.y).sqrt())
        .fold(0.0, f64::max)
}

/// `max | |X'| - 1 |` over the segments.
pub fn stretch_error(loads: &RodLoads) -> f64 {
    loads
        .tangents
        .iter()
        .map(|t| (t.length() - 1.0).abs())
        .fold(0.0, f64::max)
}

/// `max (1 - D3·X'/|X'|)` over the segments, with the midpoint `D3`.
pub fn tangent_misalignment(loads: &RodLoads) -> f64 {
    loads
        .tangents
        .iter()
        .zip(&loads.mid_triads)
        .map(|(t, d)| 1.0 - d.z_axis.dot(*t) / t.length().max(f64::MIN_POSITIVE))
        .fold(0.0, f64::max)
}

/// Scalar diagnostics of one state; `None` where a stream did not ask for it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// Twist in turns.
    pub twist: f64,
    /// Excess twist `Tw - τL/2π`, turns.
    pub excess_twist: f64,
    /// Writhe (computed only when asked for).
    pub writhe: Option<f64>,
    /// Number of self-contact sites (computed only when asked for).
    pub contact_sites: Option<usize>,
    /// `max |DᵀD - I|`.
    pub orthonormality_error: f64,
    /// `max | |X'| - 1 |`.
    pub stretch_error: f64,
    /// `max (1 - D3·X'/|X'|)`.
    pub tangent_misalignment: f64,
    /// Largest curvature, 1/cm.
    pub max_curvature: f64,
}

/// Evaluates the diagnostics; the O(M²) ones only when `expensive` is set.
pub fn diagnostics(
    rod: &Rod,
    loads: &RodLoads,
    intrinsic_twist: f64,
    kernel_width: f64,
    expensive: bool,
) -> Diagnostics {
    let tw = twist(loads, rod.spacing);
    Diagnostics {
        twist: tw,
        excess_twist: tw - intrinsic_twist * rod.length() / (2.0 * PI),
        writhe: expensive.then(|| writhe(&rod.positions)),
        contact_sites: expensive
            .then(|| contact_sites(&rod.positions, rod.spacing, kernel_width).len()),
        orthonormality_error: rod.orthonormality_error(),
        stretch_error: stretch_error(loads),
        tangent_misalignment: tangent_misalignment(loads),
        max_curvature: max_curvature(loads),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writhe_of_a_planar_curve_is_zero_and_of_a_helix_matches_the_closed_form_sign() {
        let planar: Vec<DVec3> = (0..50)
            .map(|k| DVec3::new((k as f64 * 0.1).cos(), (k as f64 * 0.1).sin(), 0.0))
            .collect();
        assert!(writhe(&planar).abs() < 1e-12);
        let helix = |hand: f64| -> Vec<DVec3> {
            (0..400)
                .map(|k| {
                    let t = k as f64 * 0.05;
                    DVec3::new(t.cos(), hand * t.sin(), 0.3 * t)
                })
                .collect()
        };
        let right = writhe(&helix(1.0));
        let left = writhe(&helix(-1.0));
        assert!(right > 0.5, "{right}");
        assert!((right + left).abs() < 1e-9);
    }
}
