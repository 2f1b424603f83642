//! Three-dimensional real-to-complex transforms on the periodic grid.
//!
//! Real data is in [`crate::grid::Grid::index`] order (z fastest). The
//! spectrum of one component is stored as `spec[(m * n + j) * n + i]`, with
//! `m ∈ 0..n/2+1` the z wavenumber index of the half spectrum, `j` the y and
//! `i` the x index. The spectral solve is pointwise, so this transposed layout
//! saves the passes that would put it back into z-fastest order.
//!
//! Forward, per x plane `i`: real-to-complex along z for each line, scattered
//! into a `(m, j)` plane of the work buffer, then complex transforms along y.
//! Then per z-wavenumber plane `m`: the rows `work[i][m][..]` are transposed
//! into `spec[m]` as `(j, i)` and transformed along x. Inverse, per `m`:
//! transforms along x, transposed into `work` as `(m, i, j)`; then per `i`:
//! the rows `work[m][i][..]` gathered into a `(m, j)` plane, transforms along
//! y, and complex-to-real along z. Every strided access stays inside one
//! plane (L1/L2-resident); the passes between planes move whole rows. Every plane is an independent task for rayon whose
//! arithmetic does not depend on the thread count, so results are
//! bit-identical for any number of threads. Every buffer, including each
//! plane's FFT scratch, is allocated by [`RealFft3::new`]: a transform
//! allocates nothing.

use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Complex number type used by the spectra.
pub type C64 = Complex<f64>;

/// Planned forward and inverse 3D transforms of size `n³` with their buffers.
pub struct RealFft3 {
    n: usize,
    nh: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// y-transformed planes, `(i, m, j)` order forward, `(m, i, j)` inverse.
    work: Vec<C64>,
    /// Per-plane scratch: an `(m, j)` plane, one z line of the half
    /// spectrum, then FFT scratch.
    scratch: Vec<C64>,
    scratch_len: usize,
}

impl RealFft3 {
    /// Plans the transforms for an `n³` grid and allocates every buffer.
    pub fn new(n: usize) -> Self {
        let nh = n / 2 + 1;
        let mut rp = RealFftPlanner::<f64>::new();
        let r2c = rp.plan_fft_forward(n);
        let c2r = rp.plan_fft_inverse(n);
        let mut cp = FftPlanner::<f64>::new();
        let fwd = cp.plan_fft_forward(n);
        let inv = cp.plan_fft_inverse(n);
        let fft_scratch = r2c
            .get_scratch_len()
            .max(c2r.get_scratch_len())
            .max(fwd.get_inplace_scratch_len())
            .max(inv.get_inplace_scratch_len())
            .max(1);
        let scratch_len = nh * n + nh + fft_scratch;
        let zero = C64::new(0.0, 0.0);
        RealFft3 {
            n,
            nh,
            r2c,
            c2r,
            fwd,
            inv,
            work: vec![zero; n * n * nh],
            scratch: vec![zero; n * scratch_len],
            scratch_len,
        }
    }

    /// Cells per side.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Length of one component's spectrum, `n · n · (n/2+1)`.
    pub fn spectrum_len(&self) -> usize {
        self.n * self.n * self.nh
    }

    /// Unnormalized forward transform of `real` (used as scratch: its
    /// contents are destroyed) into `spec`.
    pub fn forward(&mut self, real: &mut [f64], spec: &mut [C64]) {
        let (n, nh) = (self.n, self.nh);
        debug_assert_eq!(real.len(), n * n * n);
        debug_assert_eq!(spec.len(), n * n * nh);
        let (r2c, fwd) = (&self.r2c, &self.fwd);
        self.work
            .par_chunks_mut(nh * n)
            .zip(real.par_chunks_mut(n * n))
            .zip(self.scratch.par_chunks_mut(self.scratch_len))
            .for_each(|((plane, input), scratch)| {
                let (line, fft_scratch) = scratch[nh * n..].split_at_mut(nh);
                for (j, inp) in input.chunks_mut(n).enumerate() {
                    r2c.process_with_scratch(inp, line, fft_scratch)
                        .expect("sizes fixed at planning");
                    for (m, v) in line.iter().enumerate() {
                        plane[m * n + j] = *v;
                    }
                }
                fwd.process_with_scratch(plane, fft_scratch);
            });
        let work = &self.work;
        spec.par_chunks_mut(n * n)
            .zip(self.scratch.par_chunks_mut(self.scratch_len))
            .enumerate()
            .for_each(|(m, (out, scratch))| {
                for i in 0..n {
                    let row = &work[(i * nh + m) * n..(i * nh + m + 1) * n];
                    for (j, v) in row.iter().enumerate() {
                        out[j * n + i] = *v;
                    }
                }
                fwd.process_with_scratch(out, &mut scratch[nh * n + nh..]);
            });
    }

    /// Unnormalized inverse transform of `spec` (destroyed) into `real`.
    pub fn inverse(&mut self, spec: &mut [C64], real: &mut [f64]) {
        let (n, nh) = (self.n, self.nh);
        debug_assert_eq!(real.len(), n * n * n);
        let (c2r, inv) = (&self.c2r, &self.inv);
        let off = nh * n + nh;
        spec.par_chunks_mut(n * n)
            .zip(self.work.par_chunks_mut(n * n))
            .zip(self.scratch.par_chunks_mut(self.scratch_len))
            .for_each(|((sp, out), scratch)| {
                inv.process_with_scratch(sp, &mut scratch[off..]);
                // (j, i) -> (i, j)
                for j in 0..n {
                    for (i, v) in sp[j * n..(j + 1) * n].iter().enumerate() {
                        out[i * n + j] = *v;
                    }
                }
            });
        let work = &self.work;
        real.par_chunks_mut(n * n)
            .zip(self.scratch.par_chunks_mut(self.scratch_len))
            .enumerate()
            .for_each(|(i, (out, scratch))| {
                let (plane, rest) = scratch.split_at_mut(nh * n);
                let (line, fft_scratch) = rest.split_at_mut(nh);
                for m in 0..nh {
                    plane[m * n..(m + 1) * n]
                        .copy_from_slice(&work[(m * n + i) * n..(m * n + i + 1) * n]);
                }
                inv.process_with_scratch(plane, fft_scratch);
                for (j, o) in out.chunks_mut(n).enumerate() {
                    for (m, v) in line.iter_mut().enumerate() {
                        *v = plane[m * n + j];
                    }
                    // A real signal has real DC and Nyquist bins; round-off is removed.
                    line[0].im = 0.0;
                    line[nh - 1].im = 0.0;
                    c2r.process_with_scratch(line, o, fft_scratch)
                        .expect("sizes fixed at planning");
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn round_trip_and_single_mode() {
        let n = 8;
        let mut fft = RealFft3::new(n);
        let mut real = vec![0.0; n * n * n];
        let (kx, ky, kz) = (1usize, 2usize, 3usize);
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let ph = 2.0 * PI * (kx * i + ky * j + kz * l) as f64 / n as f64;
                    real[(i * n + j) * n + l] = ph.cos() + 0.25 * ((i * 7 + j * 3 + l) % 5) as f64;
                }
            }
        }
        let mut spec = vec![C64::new(0.0, 0.0); fft.spectrum_len()];
        let mut input = real.clone();
        fft.forward(&mut input, &mut spec);
        // cos mode: amplitude n³/2 at (m=kz, i=kx, j=ky)
        let v = spec[(kz * n + ky) * n + kx];
        let direct: C64 = (0..n * n * n)
            .map(|idx| {
                let (i, j, l) = (idx / (n * n), (idx / n) % n, idx % n);
                let ph = -2.0 * PI * (kx * i + ky * j + kz * l) as f64 / n as f64;
                C64::new(ph.cos(), ph.sin()) * real[idx]
            })
            .sum();
        assert!((v - direct).norm() < 1e-9, "{v} vs {direct}");
        let mut back = vec![0.0; n * n * n];
        fft.inverse(&mut spec, &mut back);
        let scale = (n * n * n) as f64;
        for (a, b) in real.iter().zip(&back) {
            assert!((a - b / scale).abs() < 1e-12);
        }
    }
}
