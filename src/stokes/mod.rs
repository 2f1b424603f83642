//! The creeping-flow engine: the rod in unbounded Stokes flow, its points'
//! velocities and angular velocities summed over regularized Stokeslets and
//! rotlets of every point's force and torque (docs/stokes.md; Olson, Lim &
//! Cortez, J. Comput. Phys. 238, 2013). No grid, no box, no density.
//!
//! For points `X_k` carrying the nodal force `g_k` and torque `m_k` that the
//! rod applies to the fluid (docs/method.md §2):
//! `U_i = Σ_k S_ε(X_i - X_k) g_k + R_ε(X_i - X_k) m_k` and
//! `W_i = Σ_k R_ε(X_i - X_k) g_k + D_ε(X_i - X_k) m_k`, the kernels of
//! [`kernel`]. The self term (`r = 0`) is finite. Cost: `M²` pairs.

pub mod kernel;

use glam::DVec3;
use kernel::{prefactor, radial_factors};
use rayon::prelude::*;

/// Constants of the creeping-flow engine.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StokesParams {
    /// Dynamic viscosity `μ`, g/(cm s).
    pub viscosity: f64,
    /// Regularization length `ε` of the blob, cm.
    pub blob: f64,
}

/// The default blob `ε` (`stokes.blob = "auto"`) in units of the kernel
/// width `c`, so that a rod is the same rod in both engines: the value at
/// which a straight rod translating sideways has the drag of the immersed
/// boundary rod (docs/stokes.md, "Calibration").
pub const BLOB_PER_KERNEL_WIDTH: f64 = 1.73;

/// The smallest blob the creeping-flow engine takes, as a fraction of the
/// rod's point spacing: below about half the spacing the pair sums couple
/// neighbouring points so stiffly that the automatic step does not hold
/// (docs/stokes.md, "The blob"); the scene refuses such blobs.
pub const MIN_BLOB_PER_SPACING: f64 = 0.75;

/// Sources handled together in the inner loop (the compiler turns the
/// lanes into vector instructions); the sources are padded with zero
/// loads to a multiple of it.
const LANES: usize = 4;

/// `x, y, z, gx, gy, gz, mx, my, mz` of [`LANES`] sources, one array per
/// component.
type Block = [[f64; LANES]; 9];

/// Targets per parallel task: a task sums `M` pairs per target, so a few
/// targets already outweigh the cost of handing a task to a thread.
const TARGETS_PER_TASK: usize = 8;

/// The pairwise sums of the creeping-flow engine, with its own buffers: the
/// sources (points, forces, torques) in blocks of [`LANES`], each component
/// contiguous, padded with zero loads, so a step allocates nothing.
#[derive(Clone, Debug)]
pub struct StokesSolver {
    params: StokesParams,
    points: usize,
    /// The sources, [`LANES`] to a block.
    sources: Vec<Block>,
}

impl StokesSolver {
    /// A solver for `points` points.
    pub fn new(params: StokesParams, points: usize) -> Self {
        StokesSolver {
            params,
            points,
            sources: vec![[[0.0; LANES]; 9]; points.div_ceil(LANES)],
        }
    }

    /// The constants.
    pub fn params(&self) -> &StokesParams {
        &self.params
    }

    /// Number of points the solver was built for.
    pub fn points(&self) -> usize {
        self.points
    }

    /// `U_i` and `W_i` of every point `i` (module docs) from the points
    /// `positions` with nodal forces `force` and torques `torque`, written
    /// into `velocity` and `spin`. Targets are shared among the threads;
    /// each target's sum runs in the same order, so the bits do not depend
    /// on the thread count.
    pub fn velocities(
        &mut self,
        positions: &[DVec3],
        force: &[DVec3],
        torque: &[DVec3],
        velocity: &mut [DVec3],
        spin: &mut [DVec3],
    ) {
        debug_assert_eq!(positions.len(), self.points);
        debug_assert_eq!(force.len(), self.points);
        debug_assert_eq!(torque.len(), self.points);
        for (k, ((p, g), m)) in positions.iter().zip(force).zip(torque).enumerate() {
            let (b, l) = (&mut self.sources[k / LANES], k % LANES);
            for (c, v) in [p.x, p.y, p.z, g.x, g.y, g.z, m.x, m.y, m.z]
                .into_iter()
                .enumerate()
            {
                b[c][l] = v;
            }
        }
        let sources = &self.sources;
        let blob2 = self.params.blob * self.params.blob;
        let c = prefactor(self.params.viscosity);
        velocity
            .par_iter_mut()
            .zip(spin.par_iter_mut())
            .zip(positions.par_iter())
            .with_min_len(TARGETS_PER_TASK)
            .for_each(|((u, w), target)| {
                let (su, sw) = target_sums(*target, sources, blob2);
                *u = su * c;
                *w = sw * c;
            });
    }
}

/// `8πμ U` and `8πμ W` of one target at `t` from every source, with the
/// widest vector instructions the processor has. The lanes are the same
/// arithmetic in the same order either way, and every fused multiply-add
/// is written out (`mul_add`, correctly rounded in hardware and in the
/// library alike), so the bits do not depend on the instruction set.
#[inline]
fn target_sums(t: DVec3, sources: &[Block], blob2: f64) -> (DVec3, DVec3) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the processor has AVX2 and FMA, checked just above.
        return unsafe { target_sums_avx(t, sources, blob2) };
    }
    target_sums_lanes(t, sources, blob2)
}

/// [`target_sums_lanes`] compiled for AVX2 with fused multiply-add.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn target_sums_avx(t: DVec3, sources: &[Block], blob2: f64) -> (DVec3, DVec3) {
    target_sums_lanes(t, sources, blob2)
}

/// The sums of [`target_sums`], `LANES` sources at a time.
#[inline(always)]
fn target_sums_lanes(t: DVec3, sources: &[Block], blob2: f64) -> (DVec3, DVec3) {
    let mut acc = [[0.0f64; LANES]; 6];
    for [x, y, z, gx, gy, gz, mx, my, mz] in sources {
        for l in 0..LANES {
            let r = [t.x - x[l], t.y - y[l], t.z - z[l]];
            let (g, m) = ([gx[l], gy[l], gz[l]], [mx[l], my[l], mz[l]]);
            let r2 = r[0].mul_add(r[0], r[1].mul_add(r[1], r[2] * r[2]));
            let k = radial_factors(r2, blob2);
            let gr = g[0].mul_add(r[0], g[1].mul_add(r[1], g[2] * r[2]));
            let mr = m[0].mul_add(r[0], m[1].mul_add(r[1], m[2] * r[2]));
            let (sg, dm) = (k.s_dyad * gr, k.d_dyad * mr);
            for a in 0..3 {
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                // (m × r)_a and (g × r)_a.
                let mxr = m[b].mul_add(r[c], -(m[c] * r[b]));
                let gxr = g[b].mul_add(r[c], -(g[c] * r[b]));
                // u: Stokeslet of g, rotlet of m; w: rotlet of g, dipole of m.
                let u = &mut acc[a][l];
                *u = k
                    .rot
                    .mul_add(mxr, sg.mul_add(r[a], k.s_iso.mul_add(g[a], *u)));
                let w = &mut acc[3 + a][l];
                *w = dm.mul_add(r[a], k.d_iso.mul_add(m[a], k.rot.mul_add(gxr, *w)));
            }
        }
    }
    let total = |a: &[f64; LANES]| a.iter().sum::<f64>();
    (
        DVec3::new(total(&acc[0]), total(&acc[1]), total(&acc[2])),
        DVec3::new(total(&acc[3]), total(&acc[4]), total(&acc[5])),
    )
}

#[cfg(test)]
mod tests {
    use super::kernel::pair;
    use super::*;
    use crate::rod::noise::SplitMix64;

    fn random_points(rng: &mut SplitMix64, m: usize, scale: f64) -> Vec<DVec3> {
        (0..m)
            .map(|_| DVec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * scale)
            .collect()
    }

    #[test]
    fn the_pairwise_sums_are_the_kernels_summed() {
        let mut rng = SplitMix64::new(3);
        for m in [1, 5, 8, 13] {
            let params = StokesParams {
                viscosity: 2.0,
                blob: 0.3,
            };
            let x = random_points(&mut rng, m, 1.0);
            let g = random_points(&mut rng, m, 1.0);
            let n = random_points(&mut rng, m, 1.0);
            let mut solver = StokesSolver::new(params, m);
            let (mut u, mut w) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
            solver.velocities(&x, &g, &n, &mut u, &mut w);
            for i in 0..m {
                let (mut ue, mut we) = (DVec3::ZERO, DVec3::ZERO);
                for k in 0..m {
                    let (a, b) = pair(x[i] - x[k], g[k], n[k], params.blob, params.viscosity);
                    ue += a;
                    we += b;
                }
                assert!((u[i] - ue).length() < 1e-13 * ue.length(), "{m}: {i}");
                assert!((w[i] - we).length() < 1e-13 * we.length(), "{m}: {i}");
            }
        }
    }

    /// The grand mobility `(g, m) → (U, W)` of `x`, 6M × 6M, row-major:
    /// column `6k + a` holds the velocities of a unit force (`a < 3`) or
    /// torque (`a ≥ 3`) along axis `a mod 3` at point `k`.
    fn grand_mobility(x: &[DVec3], params: StokesParams) -> Vec<f64> {
        let m = x.len();
        let mut solver = StokesSolver::new(params, m);
        let mut out = vec![0.0; 36 * m * m];
        for col in 0..6 * m {
            let (mut g, mut n) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
            let (k, a) = (col / 6, col % 6);
            if a < 3 {
                g[k][a] = 1.0;
            } else {
                n[k][a - 3] = 1.0;
            }
            let (mut u, mut w) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
            solver.velocities(x, &g, &n, &mut u, &mut w);
            for i in 0..m {
                for b in 0..3 {
                    out[(6 * i + b) * 6 * m + col] = u[i][b];
                    out[(6 * i + 3 + b) * 6 * m + col] = w[i][b];
                }
            }
        }
        out
    }

    /// The smallest pivot of the Cholesky factorization of the symmetric
    /// `n × n` matrix `a` (positive for a positive definite one).
    fn smallest_cholesky_pivot(a: &[f64], n: usize) -> f64 {
        let mut l = vec![0.0; n * n];
        let mut smallest = f64::INFINITY;
        for j in 0..n {
            let d = a[j * n + j] - (0..j).map(|k| l[j * n + k] * l[j * n + k]).sum::<f64>();
            smallest = smallest.min(d);
            if d <= 0.0 {
                return d;
            }
            l[j * n + j] = d.sqrt();
            for i in j + 1..n {
                let s = a[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
                l[i * n + j] = s / l[j * n + j];
            }
        }
        smallest
    }

    #[test]
    fn the_grand_mobility_is_symmetric_and_positive_definite() {
        let mut rng = SplitMix64::new(17);
        let params = StokesParams {
            viscosity: 0.7,
            blob: 0.25,
        };
        for (trial, scale) in [0.2, 0.5, 1.0, 2.0, 5.0].into_iter().enumerate() {
            // Random clouds from much denser than the blob to sparse, and
            // a closely spaced line like a rod's.
            let mut x = random_points(&mut rng, 12, scale);
            if trial == 0 {
                x = (0..12)
                    .map(|k| DVec3::new(0.05 * k as f64, 0.01 * rng.symmetric(), 0.0))
                    .collect();
            }
            let n = 6 * x.len();
            let a = grand_mobility(&x, params);
            let size = a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for i in 0..n {
                for j in 0..i {
                    let (p, q) = (a[i * n + j], a[j * n + i]);
                    assert!(
                        (p - q).abs() <= 1e-13 * size,
                        "scale {scale}: ({i}, {j}) {p} vs {q}"
                    );
                }
            }
            let pivot = smallest_cholesky_pivot(&a, n);
            assert!(pivot > 0.0, "scale {scale}: smallest pivot {pivot:e}");
        }
    }

    #[test]
    fn the_bits_do_not_depend_on_the_thread_count() {
        let mut rng = SplitMix64::new(5);
        let m = 101;
        let params = StokesParams {
            viscosity: 1.0,
            blob: 0.2,
        };
        let x = random_points(&mut rng, m, 3.0);
        let g = random_points(&mut rng, m, 1.0);
        let n = random_points(&mut rng, m, 1.0);
        let run = |threads: usize| {
            crate::testing::with_threads(threads, || {
                let mut s = StokesSolver::new(params, m);
                let (mut u, mut w) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
                s.velocities(&x, &g, &n, &mut u, &mut w);
                (u, w)
            })
        };
        assert_eq!(run(1), run(2));
    }
}
