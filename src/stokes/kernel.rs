//! The regularized Stokeslet, rotlet and potential dipole of Cortez's blob
//! (docs/stokes.md §1; Cortez, Fauci & Medovikov, Phys. Fluids 17, 031504,
//! 2005; Olson, Lim & Cortez, J. Comput. Phys. 238, 2013).
//!
//! The blob is `φ_ε(r) = 15 ε⁴ / (8π (r² + ε²)^{7/2})`. For a source at
//! `x0`, `r = x - x0`, `R² = r² + ε²`:
//!
//! - velocity from a force `f`: `u = [(r² + 2ε²) f + (f·r) r] / (8πμ R³)`;
//! - velocity from a torque `n`: `u = (2r² + 5ε²) (n × r) / (16πμ R⁵)`;
//! - angular velocity from a force, `½ ∇ × u_f`: `w = (2r² + 5ε²) (f × r) / (16πμ R⁵)`;
//! - angular velocity from a torque, `½ ∇ × u_n`:
//!   `w = [(10ε⁴ - 7ε²r² - 2r⁴) n + 3 (2r² + 7ε²)(n·r) r] / (32πμ R⁷)`.
//!
//! All four are finite at `r = 0`. The radial factors below, without the
//! common `1/(8πμ)`, are the one place these formulas are written; the
//! pairwise sums of [`super::StokesSolver`] and the single-pair functions
//! here both use them.

use glam::DVec3;
use std::f64::consts::PI;

/// The radial factors of the four kernels at one separation, each without
/// the common factor `1/(8πμ)`:
/// `8πμ u_f = s_iso f + s_dyad (f·r) r`, `8πμ u_n = rot (n × r)`,
/// `8πμ w_f = rot (f × r)`, `8πμ w_n = d_iso n + d_dyad (n·r) r`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadialFactors {
    /// `(r² + 2ε²) / R³`.
    pub s_iso: f64,
    /// `1 / R³`.
    pub s_dyad: f64,
    /// `(2r² + 5ε²) / (2 R⁵)`.
    pub rot: f64,
    /// `(10ε⁴ - 7ε²r² - 2r⁴) / (4 R⁷)`.
    pub d_iso: f64,
    /// `3 (2r² + 7ε²) / (4 R⁷)`.
    pub d_dyad: f64,
}

/// The radial factors at `r² = r2` for the blob `ε² = blob2`. Products
/// that are summed are fused (`mul_add`, one rounding): a processor
/// without fused multiply-add gets the same bits from the library's
/// correctly rounded `fma`.
#[inline(always)]
pub fn radial_factors(r2: f64, blob2: f64) -> RadialFactors {
    let big2 = r2 + blob2;
    let inv = 1.0 / big2.sqrt();
    let inv2 = inv * inv;
    let inv3 = inv * inv2;
    let inv5 = inv3 * inv2;
    let inv7 = inv5 * inv2;
    // 10ε⁴ - 7ε²r² - 2r⁴ = 4 (2.5 ε⁴ - r² (1.75 ε² + 0.5 r²)).
    let d_iso = (-r2).mul_add(0.5f64.mul_add(r2, 1.75 * blob2), 2.5 * blob2 * blob2);
    RadialFactors {
        s_iso: (r2 + 2.0 * blob2) * inv3,
        s_dyad: inv3,
        rot: (r2 + 2.5 * blob2) * inv5,
        d_iso: d_iso * inv7,
        d_dyad: 1.5f64.mul_add(r2, 5.25 * blob2) * inv7,
    }
}

/// `1 / (8πμ)`, the factor every kernel shares.
#[inline]
pub fn prefactor(viscosity: f64) -> f64 {
    1.0 / (8.0 * PI * viscosity)
}

/// Velocity at `x0 + r` of the regularized Stokeslet of force `f` at `x0`.
pub fn stokeslet(r: DVec3, f: DVec3, blob: f64, viscosity: f64) -> DVec3 {
    let k = radial_factors(r.length_squared(), blob * blob);
    (f * k.s_iso + r * (k.s_dyad * f.dot(r))) * prefactor(viscosity)
}

/// Velocity at `x0 + r` of the regularized rotlet of torque `n` at `x0`.
/// The same kernel, with the force in place of the torque, is the angular
/// velocity `½ ∇ × u` of a Stokeslet: see [`force_spin`].
pub fn rotlet(r: DVec3, n: DVec3, blob: f64, viscosity: f64) -> DVec3 {
    let k = radial_factors(r.length_squared(), blob * blob);
    n.cross(r) * (k.rot * prefactor(viscosity))
}

/// Angular velocity `½ ∇ × u` at `x0 + r` of the Stokeslet of force `f`
/// at `x0`: the rotlet of `f`.
pub fn force_spin(r: DVec3, f: DVec3, blob: f64, viscosity: f64) -> DVec3 {
    rotlet(r, f, blob, viscosity)
}

/// Angular velocity `½ ∇ × u` at `x0 + r` of the rotlet of torque `n` at
/// `x0` (the regularized potential dipole's form).
pub fn torque_spin(r: DVec3, n: DVec3, blob: f64, viscosity: f64) -> DVec3 {
    let k = radial_factors(r.length_squared(), blob * blob);
    (n * k.d_iso + r * (k.d_dyad * n.dot(r))) * prefactor(viscosity)
}

/// Velocity and angular velocity at `x0 + r` of a force `f` and a torque
/// `n` at `x0`: the sum of the four kernels.
pub fn pair(r: DVec3, f: DVec3, n: DVec3, blob: f64, viscosity: f64) -> (DVec3, DVec3) {
    (
        stokeslet(r, f, blob, viscosity) + rotlet(r, n, blob, viscosity),
        force_spin(r, f, blob, viscosity) + torque_spin(r, n, blob, viscosity),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rod::noise::SplitMix64;

    const EPS: f64 = 0.2;
    const MU: f64 = 1.7;

    fn random_vector(rng: &mut SplitMix64, scale: f64) -> DVec3 {
        DVec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * scale
    }

    /// `½ ∇ × v` at `x` by centred differences of step `h`.
    fn half_curl(v: &dyn Fn(DVec3) -> DVec3, x: DVec3, h: f64) -> DVec3 {
        let d = |axis: usize| {
            let mut e = DVec3::ZERO;
            e[axis] = h;
            (v(x + e) - v(x - e)) / (2.0 * h)
        };
        let (dx, dy, dz) = (d(0), d(1), d(2));
        0.5 * DVec3::new(dy.z - dz.y, dz.x - dx.z, dx.y - dy.x)
    }

    #[test]
    fn the_angular_velocities_are_half_the_curl_of_the_velocity_kernels() {
        let mut rng = SplitMix64::new(7);
        let mut worst: f64 = 0.0;
        for k in 0..200 {
            // Separations from inside the blob to twenty blob widths.
            let scale = EPS * [0.05, 0.5, 1.0, 3.0, 20.0][k % 5];
            let r = random_vector(&mut rng, scale);
            let f = random_vector(&mut rng, 1.0);
            let n = random_vector(&mut rng, 1.0);
            let h = 1e-5 * EPS;
            let pairs = [
                (
                    half_curl(&|x| stokeslet(x, f, EPS, MU), r, h),
                    force_spin(r, f, EPS, MU),
                ),
                (
                    half_curl(&|x| rotlet(x, n, EPS, MU), r, h),
                    torque_spin(r, n, EPS, MU),
                ),
            ];
            for (numeric, analytic) in pairs {
                let size = analytic.length().max(numeric.length());
                let e = (numeric - analytic).length() / size;
                worst = worst.max(e);
                assert!(e < 1e-8, "r = {r}: ½ curl {numeric} vs {analytic} ({e:e})");
            }
        }
        eprintln!("largest relative difference {worst:e}");
    }

    #[test]
    fn far_from_the_blob_the_kernels_are_the_singular_stokeslet_rotlet_and_dipole() {
        let mut rng = SplitMix64::new(11);
        for ratio in [1e2, 1e3, 1e4] {
            let mut worst: f64 = 0.0;
            for _ in 0..50 {
                let dir = random_vector(&mut rng, 1.0).normalize();
                let r = dir * (ratio * EPS);
                let f = random_vector(&mut rng, 1.0);
                let n = random_vector(&mut rng, 1.0);
                let d = r.length();
                let c = 1.0 / (8.0 * PI * MU);
                let singular = [
                    (f / d + r * (f.dot(r) / d.powi(3))) * c,
                    n.cross(r) * (c / d.powi(3)),
                    f.cross(r) * (c / d.powi(3)),
                    (-n / d.powi(3) + r * (3.0 * n.dot(r) / d.powi(5))) * (0.5 * c),
                ];
                let regular = [
                    stokeslet(r, f, EPS, MU),
                    rotlet(r, n, EPS, MU),
                    force_spin(r, f, EPS, MU),
                    torque_spin(r, n, EPS, MU),
                ];
                for (s, g) in singular.iter().zip(&regular) {
                    worst = worst.max((*s - *g).length() / s.length());
                }
            }
            // The leading correction is (ε/r)².
            let bound = 10.0 / (ratio * ratio);
            assert!(worst < bound, "r/ε = {ratio}: {worst:e} ≥ {bound:e}");
            assert!(worst > 1e-3 / (ratio * ratio), "r/ε = {ratio}: {worst:e}");
        }
    }

    #[test]
    fn the_kernels_are_finite_at_zero_separation() {
        let (f, n) = (DVec3::new(1.0, -2.0, 0.5), DVec3::new(0.3, 0.1, -1.0));
        let (u, w) = pair(DVec3::ZERO, f, n, EPS, MU);
        assert!((u - f / (4.0 * PI * MU * EPS)).length() < 1e-12 * u.length());
        assert!((w - n * 5.0 / (16.0 * PI * MU * EPS.powi(3))).length() < 1e-12 * w.length());
    }
}
