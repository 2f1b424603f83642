//! Creeping flow in the periodic box: the steady Stokes equations on the
//! paper's grid, `μ L_h u - D0 p = -f`, `D0 · u = 0`, solved exactly in
//! Fourier space with the same difference operators as the grid fluid
//! (docs/method.md §4 step 3 without the `ρ/dt` term): one solve, no
//! velocity kept from step to step, no density.
//!
//! For a wavenumber `k ≠ 0`: `û = P f̂ / (-μ L̂_h)`, with `P` the projection
//! off the central-difference gradient symbol `ĝ` (none where `|ĝ| = 0`,
//! as in the grid fluid). The mean mode `k = 0` is set to zero: the fluid
//! at rest on average over the box, the frame a net force on the rod would
//! otherwise set drifting without bound (a periodic Stokes flow has no
//! steady answer to a net force; zeroing the mean is balancing it by a
//! uniform back-pressure gradient, Hasimoto's convention).

use super::fft3::{RealFft3, C64};
use super::symbols;
use crate::grid::{Aligned, Grid, VectorField};
use rayon::prelude::*;

/// The force density, the transforms and the spectra of one solve; every
/// buffer allocated once.
pub struct StokesBox {
    grid: Grid,
    viscosity: f64,
    /// The force density before a solve, the velocity after it.
    field: VectorField,
    spec: [Aligned<C64>; 3],
    fft: RealFft3,
    gradient_symbol: Vec<f64>,
    laplacian_symbol: Vec<f64>,
}

impl StokesBox {
    /// The solver for viscosity `viscosity` (g/(cm s)) on `grid`.
    pub fn new(grid: Grid, viscosity: f64) -> Self {
        let fft = RealFft3::new(grid.n);
        let len = fft.spectrum_len();
        let zero = C64::new(0.0, 0.0);
        StokesBox {
            field: VectorField::zeros(&grid),
            spec: [(); 3].map(|_| Aligned::filled(zero, len)),
            fft,
            gradient_symbol: symbols::gradient(&grid),
            laplacian_symbol: symbols::laplacian(&grid),
            grid,
            viscosity,
        }
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The viscosity, g/(cm s).
    pub fn viscosity(&self) -> f64 {
        self.viscosity
    }

    /// The force density of the next solve, zeroed, to spread into (g/(cm² s²)).
    pub fn clear_force(&mut self) -> &mut VectorField {
        for c in &mut self.field.comps {
            c.par_iter_mut().for_each(|v| *v = 0.0);
        }
        &mut self.field
    }

    /// The forward transforms of the force density and the pointwise
    /// solve (the force density is consumed).
    pub fn transform_and_solve(&mut self) {
        for c in 0..3 {
            self.fft
                .forward(&mut self.field.comps[c], &mut self.spec[c]);
        }
        let n = self.grid.n;
        let scale = 1.0 / (n * n * n) as f64;
        let mu = self.viscosity;
        let (gs, ls) = (&self.gradient_symbol, &self.laplacian_symbol);
        let ps = self.fft.spectrum_plane();
        let [sx, sy, sz] = &mut self.spec;
        sx.par_chunks_mut(ps)
            .zip(sy.par_chunks_mut(ps))
            .zip(sz.par_chunks_mut(ps))
            .enumerate()
            .for_each(|(m, ((px, py), pz))| {
                let (gz, lz) = (gs[m], ls[m]);
                for j in 0..n {
                    let (gy, ly) = (gs[j], ls[j]);
                    for i in 0..n {
                        let (gx, lx) = (gs[i], ls[i]);
                        let k = j * n + i;
                        let l = lx + ly + lz;
                        if l == 0.0 {
                            // The mean mode (module docs).
                            let zero = C64::new(0.0, 0.0);
                            (px[k], py[k], pz[k]) = (zero, zero, zero);
                            continue;
                        }
                        let d = scale / (-mu * l);
                        let g2 = gx * gx + gy * gy + gz * gz;
                        let (a, b, c) = (px[k], py[k], pz[k]);
                        if g2 > 0.0 {
                            let dot = (a * gx + b * gy + c * gz) / g2;
                            px[k] = (a - dot * gx) * d;
                            py[k] = (b - dot * gy) * d;
                            pz[k] = (c - dot * gz) * d;
                        } else {
                            (px[k], py[k], pz[k]) = (a * d, b * d, c * d);
                        }
                    }
                }
            });
    }

    /// The inverse transforms of the solved spectrum into the velocity.
    pub fn transform_velocity(&mut self) {
        for c in 0..3 {
            self.fft
                .inverse(&mut self.spec[c], &mut self.field.comps[c]);
        }
    }

    /// The velocity of the last solve, cm/s.
    pub fn velocity(&self) -> &VectorField {
        &self.field
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A transverse Fourier mode of force `f = A sin(2π x / L) ŷ` is
    /// divergence-free, so the discrete Stokes solution is `u = f / (μ λ)`
    /// with `λ = (4/h²) sin²(π/N)` the discrete Laplacian's eigenvalue,
    /// exactly; a longitudinal mode `f = A sin(2π x / L) x̂` is a gradient
    /// and drives no flow; a uniform force drives none either (the mean
    /// mode).
    #[test]
    fn a_force_mode_gets_the_discrete_stokes_velocity() {
        let g = Grid::new(16, 10.0);
        let mu = 2.5;
        let mut s = StokesBox::new(g, mu);
        let n = g.n;
        let lambda = 4.0 / (g.h * g.h) * (PI / n as f64).sin().powi(2);
        let wave = |i: usize| (2.0 * PI * i as f64 / n as f64).sin();
        let f = s.clear_force();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let q = g.index(i, j, k);
                    f.comps[1][q] = 3.0 * wave(i);
                    f.comps[0][q] = 5.0 * wave(i) + 7.0;
                }
            }
        }
        s.transform_and_solve();
        s.transform_velocity();
        let u = s.velocity();
        for i in 0..n {
            let q = g.index(i, 3, 5);
            let want = 3.0 * wave(i) / (mu * lambda);
            assert!(
                (u.comps[1][q] - want).abs() < 1e-12,
                "{i}: {} vs {want}",
                u.comps[1][q]
            );
            assert!(u.comps[0][q].abs() < 1e-12, "{i}: {}", u.comps[0][q]);
            assert!(u.comps[2][q].abs() < 1e-12);
        }
    }
}
