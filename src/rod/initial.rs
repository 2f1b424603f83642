//! Initial states: the perturbed straight rod (docs/method.md §5, paper eqs. 1-4)
//! and the twisted ring of Lim, Ferent, Wang & Peskin (2008).

use super::{Rod, RodMaterial};
use glam::{DMat3, DVec3};
use std::f64::consts::PI;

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
        closed: false,
        positions,
        triads: vec![d; points],
    }
}

/// The twisted ring of Lim, Ferent, Wang & Peskin (SIAM J. Sci. Comput. 31,
/// 2008, §6; IBAMR `examples/IB/explicit/ex4/generate_mesh3d.m`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwistedRing {
    /// Rest circumference `L = 2π r0`, cm.
    pub circumference: f64,
    /// Number of points `M` (= segments, the rod is closed).
    pub points: usize,
    /// Turns of twist `p` in the triads; a whole number, or the triads of
    /// points `M - 1` and `0` would not join (a closed rod's frame closes).
    pub twist_turns: f64,
    /// Amplitude `ε` of the perturbation `ε sin θ` of the twist angle.
    pub perturbation: f64,
    /// Centre of the ring, cm; the ring lies in the plane normal to z.
    pub centre: DVec3,
    /// Amplitude `δ` of an out-of-plane displacement `δ cos 2θ` of the
    /// points, cm: a seed of Michell's mode (n = 2); 0 in IBAMR's example.
    pub seed: f64,
}

/// `sin β = -a3 p / (b r0² + a3 - a)`: the tilt of `D3` out of the ring's
/// plane at which a uniformly twisted ring of rest radius `r0` is in
/// equilibrium in the shear-and-stretch model (`a = a1`, `b = b1 = b3`;
/// Lim et al. 2008, IBAMR ex4). With an intrinsic twist `τ` the twist
/// moment is `a3 (Ω3 - τ)`, so `p` is replaced by the excess twist
/// `p - τ r0` (for `τ = 0`, IBAMR's formula).
pub fn ring_tilt_sine(material: &RodMaterial, rest_radius: f64, twist_turns: f64) -> f64 {
    let a = material.bending_modulus[0];
    let a3 = material.twist_modulus;
    let b = material.force_moduli().z;
    let excess = twist_turns - material.intrinsic.z * rest_radius;
    -a3 * excess / (b * rest_radius * rest_radius + a3 - a)
}

/// Equilibrium radius `r1 = r0 cos β` of the twisted ring, with `sin β` of
/// [`ring_tilt_sine`]; for `r0 = 2.5`, `p = 5`, `a = 0.3`, `a3 = 0.2`,
/// `b = 54` it is `2.4999890195330208` cm.
pub fn ring_equilibrium_radius(material: &RodMaterial, rest_radius: f64, twist_turns: f64) -> f64 {
    let sb = ring_tilt_sine(material, rest_radius, twist_turns);
    rest_radius * (1.0 - sb * sb).sqrt()
}

/// The twisted ring: `M` points `X_k = Xc + r1 R(θ_k)`, `θ_k = 2πk/M`, on
/// the circle of the equilibrium radius `r1` ([`ring_equilibrium_radius`]),
/// rest spacing `ds = 2π r0 / M`, with
/// `D3 = cos β Θ + sin β Z`, `E = -sin β Θ + cos β Z`,
/// `D1 = cos φ E + sin φ R`, `D2 = -sin φ E + cos φ R`,
/// `φ = p θ + ε sin θ` (`R`, `Θ`, `Z` the cylindrical unit vectors); the
/// points are lifted by `δ cos 2θ` along `Z` when [`TwistedRing::seed`] is set.
pub fn twisted_ring(ring: &TwistedRing, material: &RodMaterial) -> Rod {
    let m = ring.points;
    debug_assert!(m >= 3);
    let r0 = ring.circumference / (2.0 * PI);
    let sb = ring_tilt_sine(material, r0, ring.twist_turns);
    let cb = (1.0 - sb * sb).sqrt();
    let r1 = r0 * cb;
    let mut positions = Vec::with_capacity(m);
    let mut triads = Vec::with_capacity(m);
    for k in 0..m {
        let theta = 2.0 * PI * k as f64 / m as f64;
        let (s, c) = theta.sin_cos();
        let radial = DVec3::new(c, s, 0.0);
        let azimuthal = DVec3::new(-s, c, 0.0);
        let lift = ring.seed * (2.0 * theta).cos();
        positions.push(ring.centre + r1 * radial + lift * DVec3::Z);
        let d3 = cb * azimuthal + sb * DVec3::Z;
        let e = -sb * azimuthal + cb * DVec3::Z;
        let phi = ring.twist_turns * theta + ring.perturbation * s;
        let (sp, cp) = phi.sin_cos();
        triads.push(DMat3::from_cols(
            cp * e + sp * radial,
            -sp * e + cp * radial,
            d3,
        ));
    }
    Rod {
        spacing: ring.circumference / m as f64,
        closed: true,
        positions,
        triads,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equilibrium_radius_of_the_ibamr_ring() {
        let mat = RodMaterial::default();
        let r1 = ring_equilibrium_radius(&mat, 2.5, 5.0);
        assert!((r1 - 2.4999890195330208).abs() < 1e-15, "{r1:.17}");
    }

    #[test]
    fn twisted_ring_triads_are_right_handed_and_orthonormal() {
        let ring = TwistedRing {
            circumference: 5.0 * PI,
            points: 200,
            twist_turns: 5.0,
            perturbation: 1e-3,
            centre: DVec3::splat(5.0),
            seed: 0.0,
        };
        let rod = twisted_ring(&ring, &RodMaterial::default());
        assert!(rod.closed);
        assert_eq!(rod.n_segments(), 200);
        assert!((rod.length() - 5.0 * PI).abs() < 1e-12);
        assert!(rod.orthonormality_error() < 1e-15);
        for d in &rod.triads {
            assert!((d.x_axis.cross(d.y_axis) - d.z_axis).length() < 1e-15);
        }
        let r = (rod.positions[17] - ring.centre).length();
        assert!((r - 2.4999890195330208).abs() < 1e-14);
    }
}
