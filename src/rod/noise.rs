//! A seed with every wavelength (docs/method.md §5): a deterministic random
//! perturbation of every point and every triad, on top of the uniform tilt ε.
//!
//! The generator is SplitMix64 (Steele, Lea & Flood 2014), written here so
//! that a seed gives the same bits on every platform and with every version
//! of ibrod (a crate's generator may change its stream between releases).
//! Each point k draws, in order, three position offsets and three rotation
//! angles, each uniform in `[-a, a]`: `X_k += a (u1, u2, u3)` (cm) and the
//! triad is rotated by the rotation vector `a (u4, u5, u6)` (radians), which
//! keeps it orthonormal. Independent draws per point have a flat spectrum
//! along the rod: every wavelength down to the point spacing is seeded.

use super::Rod;
use glam::{DMat3, DQuat, DVec3};

/// SplitMix64: 64 bits of state, one multiply-xorshift output per step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// The generator of `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[-1, 1)` from the top 53 bits.
    pub fn symmetric(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
    }
}

/// Adds the noise of amplitude `amplitude` (cm for positions, radians for
/// the triad rotations) drawn from `seed` to every point and triad of `rod`.
pub fn add_noise(rod: &mut Rod, amplitude: f64, seed: u64) {
    let mut g = SplitMix64::new(seed);
    for (x, d) in rod.positions.iter_mut().zip(rod.triads.iter_mut()) {
        let shift = DVec3::new(g.symmetric(), g.symmetric(), g.symmetric()) * amplitude;
        let turn = DVec3::new(g.symmetric(), g.symmetric(), g.symmetric()) * amplitude;
        *x += shift;
        let q = DQuat::from_scaled_axis(turn);
        *d = DMat3::from_cols(q * d.x_axis, q * d.y_axis, q * d.z_axis);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rod::initial::perturbed_straight;

    fn noisy(amplitude: f64, seed: u64) -> Rod {
        let mut r = perturbed_straight(6.0, 120, 1e-4, DVec3::splat(5.0));
        add_noise(&mut r, amplitude, seed);
        r
    }

    fn bits(r: &Rod) -> Vec<u64> {
        r.positions
            .iter()
            .flat_map(|x| x.to_array())
            .chain(r.triads.iter().flat_map(|d| d.to_cols_array()))
            .map(f64::to_bits)
            .collect()
    }

    #[test]
    fn splitmix_gives_the_reference_stream() {
        // The first outputs of SplitMix64 from seed 0 (Vigna's reference C code).
        let mut g = SplitMix64::new(0);
        assert_eq!(g.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(g.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(g.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn the_same_seed_gives_the_same_bits_and_another_seed_other_bits() {
        assert_eq!(bits(&noisy(1e-4, 7)), bits(&noisy(1e-4, 7)));
        assert_ne!(bits(&noisy(1e-4, 7)), bits(&noisy(1e-4, 8)));
        // Amplitude zero leaves the state exactly as it was.
        let plain = perturbed_straight(6.0, 120, 1e-4, DVec3::splat(5.0));
        assert_eq!(bits(&noisy(0.0, 7)), bits(&plain));
    }

    #[test]
    fn the_noise_is_bounded_keeps_triads_orthonormal_and_seeds_every_wavelength() {
        let a = 1e-3;
        let plain = perturbed_straight(6.0, 120, 1e-4, DVec3::splat(5.0));
        let r = noisy(a, 3);
        let dx: Vec<f64> = r
            .positions
            .iter()
            .zip(&plain.positions)
            .map(|(x, p)| {
                let d = *x - *p;
                assert!(d.abs().max_element() <= a, "{d}");
                d.x
            })
            .collect();
        assert!(r.orthonormality_error() < 1e-14);
        // The discrete spectrum of the x displacements along the rod: the
        // upper half of the wavenumbers holds a fair share (white noise: 1/2;
        // one smooth mode, like the tilt ε: none).
        let m = dx.len();
        let power: Vec<f64> = (1..=m / 2)
            .map(|q| {
                let (mut c, mut s) = (0.0, 0.0);
                for (k, v) in dx.iter().enumerate() {
                    let phase = std::f64::consts::TAU * (q * k) as f64 / m as f64;
                    c += v * phase.cos();
                    s += v * phase.sin();
                }
                c * c + s * s
            })
            .collect();
        let total: f64 = power.iter().sum();
        let upper: f64 = power[power.len() / 2..].iter().sum();
        assert!(upper / total > 0.3, "upper half holds {:.2}", upper / total);
    }
}
