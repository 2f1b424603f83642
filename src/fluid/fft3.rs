//! Three-dimensional real-to-complex transforms on the periodic grid.
//!
//! Real data is in [`Grid::index`] order (z fastest). The spectrum of one
//! component is stored as `spec[(m * n + i) * n + j]`, with `m ∈ 0..n/2+1` the
//! z wavenumber index of the half spectrum, `i` the x and `j` the y index.
//! The spectral solve is pointwise, so this transposed layout saves the
//! passes that would put it back into z-fastest order.
//!
//! Forward: real-to-complex along z for each (x, y) line; then, per z
//! wavenumber plane, a gather into x-contiguous lines, complex transforms
//! along x, a plane transpose, complex transforms along y. The inverse runs
//! the same passes backwards. Planes are processed in parallel with rayon;
//! each plane's arithmetic does not depend on the thread count, so results
//! are bit-identical for any number of threads. Every buffer, including each
//! plane's FFT scratch, is allocated by [`RealFft3::new`].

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
    /// z-transformed lines, `(i, j, m)` order.
    lines: Vec<C64>,
    /// Per-plane work buffer, `(m, j, i)` order.
    planes: Vec<C64>,
    /// Per-x-plane scratch for the real transforms.
    real_scratch: Vec<C64>,
    real_scratch_len: usize,
    /// Per-z-wavenumber-plane scratch for the complex transforms.
    cplx_scratch: Vec<C64>,
    cplx_scratch_len: usize,
    /// Per-x-plane copy of the real input (realfft uses its input as scratch).
    real_copy: Vec<f64>,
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
        let real_scratch_len = r2c.get_scratch_len().max(c2r.get_scratch_len()).max(1);
        let cplx_scratch_len = fwd
            .get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len())
            .max(1);
        let zero = C64::new(0.0, 0.0);
        RealFft3 {
            n,
            nh,
            r2c,
            c2r,
            fwd,
            inv,
            lines: vec![zero; n * n * nh],
            planes: vec![zero; n * n * nh],
            real_scratch: vec![zero; n * real_scratch_len],
            real_scratch_len,
            cplx_scratch: vec![zero; nh * cplx_scratch_len],
            cplx_scratch_len,
            real_copy: vec![0.0; n * n * n],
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

    /// Unnormalized forward transform of `real` into `spec`.
    pub fn forward(&mut self, real: &[f64], spec: &mut [C64]) {
        let (n, nh) = (self.n, self.nh);
        debug_assert_eq!(real.len(), n * n * n);
        debug_assert_eq!(spec.len(), n * n * nh);
        let r2c = &self.r2c;
        let rs = self.real_scratch_len;
        self.real_copy.copy_from_slice(real);
        self.real_copy
            .par_chunks_mut(n * n)
            .zip(self.lines.par_chunks_mut(n * nh))
            .zip(self.real_scratch.par_chunks_mut(rs))
            .for_each(|((input, output), scratch)| {
                for (inp, out) in input.chunks_mut(n).zip(output.chunks_mut(nh)) {
                    r2c.process_with_scratch(inp, out, scratch)
                        .expect("sizes fixed at planning");
                }
            });
        let lines = &self.lines;
        let fwd = &self.fwd;
        let cs = self.cplx_scratch_len;
        self.planes
            .par_chunks_mut(n * n)
            .zip(spec.par_chunks_mut(n * n))
            .zip(self.cplx_scratch.par_chunks_mut(cs))
            .enumerate()
            .for_each(|(m, ((plane, out), scratch))| {
                // gather (i, j) -> plane[j * n + i]
                for i in 0..n {
                    for j in 0..n {
                        plane[j * n + i] = lines[(i * n + j) * nh + m];
                    }
                }
                fwd.process_with_scratch(plane, scratch);
                transpose(plane, out, n);
                fwd.process_with_scratch(out, scratch);
            });
    }

    /// Unnormalized inverse transform of `spec` (destroyed) into `real`.
    pub fn inverse(&mut self, spec: &mut [C64], real: &mut [f64]) {
        let (n, nh) = (self.n, self.nh);
        debug_assert_eq!(real.len(), n * n * n);
        let inv = &self.inv;
        let cs = self.cplx_scratch_len;
        self.planes
            .par_chunks_mut(n * n)
            .zip(spec.par_chunks_mut(n * n))
            .zip(self.cplx_scratch.par_chunks_mut(cs))
            .for_each(|((plane, sp), scratch)| {
                inv.process_with_scratch(sp, scratch);
                transpose(sp, plane, n);
                inv.process_with_scratch(plane, scratch);
            });
        let planes = &self.planes;
        let c2r = &self.c2r;
        let rs = self.real_scratch_len;
        self.lines
            .par_chunks_mut(n * nh)
            .zip(real.par_chunks_mut(n * n))
            .zip(self.real_scratch.par_chunks_mut(rs))
            .enumerate()
            .for_each(|(i, ((lines, out), scratch))| {
                for j in 0..n {
                    let line = &mut lines[j * nh..(j + 1) * nh];
                    for (m, v) in line.iter_mut().enumerate() {
                        *v = planes[(m * n + j) * n + i];
                    }
                    // A real signal has real DC and Nyquist bins; round-off is removed.
                    line[0].im = 0.0;
                    line[nh - 1].im = 0.0;
                    c2r.process_with_scratch(line, &mut out[j * n..(j + 1) * n], scratch)
                        .expect("sizes fixed at planning");
                }
            });
    }
}

/// `dst[c * n + r] = src[r * n + c]` for an `n × n` block, in tiles.
fn transpose(src: &[C64], dst: &mut [C64], n: usize) {
    const T: usize = 16;
    for r0 in (0..n).step_by(T) {
        for c0 in (0..n).step_by(T) {
            for r in r0..(r0 + T).min(n) {
                for c in c0..(c0 + T).min(n) {
                    dst[c * n + r] = src[r * n + c];
                }
            }
        }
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
        fft.forward(&real, &mut spec);
        // cos mode: amplitude n³/2 at (m=kz, i=kx, j=ky)
        let v = spec[(kz * n + kx) * n + ky];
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
