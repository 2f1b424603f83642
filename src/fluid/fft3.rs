//! Three-dimensional real-to-complex transforms on the periodic grid.
//!
//! Real data is in [`crate::grid::Grid::index`] order (z fastest). The
//! spectrum of one component is stored as `spec[m * p + j * n + i]`, with
//! `m ∈ 0..n/2+1` the z wavenumber index of the half spectrum, `j` the y and
//! `i` the x index, and `p = n² + n` the plane stride
//! ([`RealFft3::spectrum_plane`]: each plane's `n²` values are followed by
//! `n` that no pass touches). The spectral solve is pointwise, so this
//! transposed layout saves the passes that would put it back into
//! z-fastest order.
//!
//! Every 1D transform is one of four rustfft plans (complex, lengths `n` and
//! `n/2`, forward and inverse), each called on a buffer of many lines at
//! once. The real transforms along z are realfft's even-length algorithm
//! (a complex transform of length `n/2` plus a twiddle pass), written out
//! here so that a whole plane of lines goes through one rustfft call and the
//! twiddle pass writes straight into the transposed plane; the arithmetic is
//! realfft's, operation for operation, so results are bit-identical to
//! calling realfft line by line (checked by a test).
//!
//! The work buffer holds one `(m, j)` plane per x index `i`, in both
//! directions. Forward, per x plane `i` (pass A): the `n` z lines are
//! transformed together, the twiddle pass scatters them into an `(m, j)`
//! tile (a scratch plane that stays in cache), and the `n/2+1` y lines are
//! transformed from the tile into the work plane. Then per z-wavenumber
//! plane `m` (pass B): the rows `work[i][m][..]` are transposed four at a
//! time into the tile as `(j, i)` and transformed along x into `spec[m]`.
//! Inverse: pass B backwards per `m` (x transforms in place in `spec`, the
//! transposed rows written into `work[i][m]`), then pass A backwards per `i`
//! (y transforms in place in `work[i]`, the twiddle pass gathering each z
//! line into a batch that one rustfft call transforms into the real output).
//!
//! From `n = 128` (`LARGE_MIN_N`) the forward skips the work buffer: pass
//! A's y transforms write each line `m` of x plane `i` straight into the row
//! `spec[m][i][..]` (one rustfft call per row), so `spec[m]` holds `(i, j)`
//! rows, and pass B transposes each `spec[m]` into the tile and transforms
//! it along x back into `spec[m]`, which its own reads have just brought
//! into cache. That saves one pass over a 17 MB array and pass B's writes to
//! memory. There the twiddle pass also goes four z lines at a time, each
//! write of four bins filling one (aligned) cache line of the tile; at 128³
//! the tile is 133 KB, its rows 2 KB apart fall into two L1 sets, and one
//! line at a time each tile line was fetched four times. (At 64³ the tile
//! stays in L1 and the four-line pass was a little slower.) Together these
//! took about a fifth off the 128³ forward. The inverse's twiddle pass
//! likewise gathers four z lines at a time there, each read of four bins one
//! cache line of the work plane (about 8 % off the 128³ inverse).
//!
//! [`RealFft3::forward3_then`] does the forward passes of three components
//! together (the work buffer has room for three): pass A takes each x plane
//! of the three from a caller's `fill` (a right-hand side built a plane at
//! a time, never stored whole), pass B hands each finished z-wavenumber
//! plane of the three to a pointwise solve. It skips the work buffer as the
//! large grids do from `n = 64` (`FUSED_ROWS_MIN_N`): there its three
//! components' work planes (6.5 MB) no longer stay in cache between the
//! passes, and straight into `spec` the 64³ midpoint step was 2–6 % and
//! the euler step 10 % faster (paired bench rounds).
//!
//! Memory, not arithmetic, is what the cross-plane passes wait for once a
//! field outgrows L2 (128³: 16–17 MB per array). So strided writes go only
//! to the cached tile, never to a buffer in memory, and each strided loop
//! also prefetches, a cache line per iteration, the plane the next rustfft
//! call writes or the next plane it reads (`_mm_prefetch`, a hint that
//! changes no value). At 128³ this took about a quarter off both transforms.
//!
//! Planes are split into contiguous groups, one rayon task and one scratch
//! slot each; a plane's arithmetic does not depend on its group, so results
//! are bit-identical for any number of threads. Every buffer is allocated by
//! [`RealFft3::new`]: a transform allocates nothing.

use crate::grid::Aligned;
use rayon::prelude::*;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Complex number type used by the spectra.
pub type C64 = Complex<f64>;

/// Planned forward and inverse 3D transforms of size `n³` with their buffers.
pub struct RealFft3 {
    n: usize,
    nh: usize,
    /// Values from one z-wavenumber plane of a spectrum to the next
    /// ([`RealFft3::spectrum_plane`]).
    plane: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// Length `n/2` transforms inside the real transforms along z.
    half_fwd: Arc<dyn Fft<f64>>,
    half_inv: Arc<dyn Fft<f64>>,
    /// realfft's twiddles `e^{-2πik/n}/2` (forward) and `e^{2πik/n}`
    /// (inverse), `k = 1..`.
    r2c_twiddles: Vec<C64>,
    c2r_twiddles: Vec<C64>,
    /// y-transformed planes, `(i, m, j)` order, of three components (one
    /// transform uses the first third), starting on a cache line.
    work: Aligned<C64>,
    /// One slot per group ([`RealSlot`]): an x plane of three real
    /// components, which [`RealFft3::forward3_then`] fills; the slots start
    /// on a cache line when `n` is a multiple of 4.
    real_planes: Aligned<f64>,
    /// Values per slot of `real_planes`.
    real_slot_len: usize,
    /// One slot per group: `n` z lines of `n/2` values, an `n × n` tile,
    /// then FFT scratch.
    scratch: Vec<C64>,
    scratch_len: usize,
    slots: usize,
    /// The paths for grids whose arrays outgrow L2 (`n ≥ LARGE_MIN_N`): the
    /// forward's y transforms write straight into `spec` (rows
    /// `spec[m][i]`) and pass B transforms each `spec[m]` plane through the
    /// tile back into itself, so the forward never touches `work`; and both
    /// twiddle passes go four z lines at a time.
    large: bool,
    /// The same straight-into-`spec` path for [`RealFft3::forward3_then`]
    /// from `n = FUSED_ROWS_MIN_N`, below `LARGE_MIN_N`: its work buffer
    /// holds three components, whose pass there and back costs more than
    /// the rows' one call each.
    fused_rows: bool,
}

/// The smallest `n` that takes the large-grid paths (see the module doc).
const LARGE_MIN_N: usize = 128;

/// The smallest `n` whose three-component forward writes its y transforms
/// straight into `spec` (see the module doc).
const FUSED_ROWS_MIN_N: usize = 64;

/// A mutable buffer that tasks write at disjoint, non-contiguous places.
#[derive(Clone, Copy)]
struct Disjoint(*mut C64, usize);

// SAFETY: the pointer is only used through `Disjoint::row`, whose callers
// write disjoint rows from different tasks (see there).
unsafe impl Send for Disjoint {}
unsafe impl Sync for Disjoint {}

impl Disjoint {
    /// The row `start..start + len`.
    ///
    /// # Safety
    /// No two live rows may overlap, and the buffer must outlive them.
    #[allow(clippy::mut_from_ref)]
    unsafe fn row(&self, start: usize, len: usize) -> &mut [C64] {
        assert!(start + len <= self.1);
        unsafe { std::slice::from_raw_parts_mut(self.0.add(start), len) }
    }
}

/// The real lines of a plane viewed as complex pairs `(x[2l], x[2l+1])`, as
/// realfft feeds its inner transform.
fn as_complex(real: &mut [f64]) -> &mut [C64] {
    debug_assert!(real.len().is_multiple_of(2));
    // SAFETY: `Complex<f64>` is `repr(C)` of two f64, with f64's alignment;
    // the length is halved and the borrow is carried over.
    unsafe { std::slice::from_raw_parts_mut(real.as_mut_ptr().cast::<C64>(), real.len() / 2) }
}

impl RealFft3 {
    /// Plans the transforms for an `n³` grid (`n` even, at least 4) and
    /// allocates every buffer, with scratch for as many parallel groups as
    /// twice the current rayon pool's threads.
    pub fn new(n: usize) -> Self {
        assert!(
            n >= 4 && n.is_multiple_of(2),
            "RealFft3 needs an even n ≥ 4, got {n}"
        );
        let nh = n / 2 + 1;
        let half = n / 2;
        let mut cp = FftPlanner::<f64>::new();
        let fwd = cp.plan_fft_forward(n);
        let inv = cp.plan_fft_inverse(n);
        let half_fwd = cp.plan_fft_forward(half);
        let half_inv = cp.plan_fft_inverse(half);
        // realfft 3's RealToComplexEven / ComplexToRealEven twiddles.
        let twiddle = |k: usize| {
            let angle = -2.0 * std::f64::consts::PI / n as f64 * k as f64;
            C64::new(angle.cos(), angle.sin())
        };
        let count = if n.is_multiple_of(4) {
            n / 4
        } else {
            n / 4 + 1
        };
        let r2c_twiddles = (1..count).map(|k| twiddle(k) * 0.5).collect();
        let c2r_twiddles = (1..count).map(|k| twiddle(k).conj()).collect();
        let fft_scratch = fwd
            .get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len())
            .max(half_fwd.get_outofplace_scratch_len())
            .max(half_inv.get_outofplace_scratch_len())
            .max(fwd.get_outofplace_scratch_len())
            .max(1);
        let scratch_len = n * half + n * n + fft_scratch + 3;
        let slots = (2 * rayon::current_num_threads()).clamp(1, nh);
        let zero = C64::new(0.0, 0.0);
        let work = Aligned::filled(zero, 3 * n * n * nh);
        let real_slot_len = RealSlot::len(n);
        RealFft3 {
            n,
            nh,
            plane: n * n + n,
            fwd,
            inv,
            half_fwd,
            half_inv,
            r2c_twiddles,
            c2r_twiddles,
            work,
            real_planes: Aligned::filled(0.0, slots * real_slot_len),
            real_slot_len,
            scratch: vec![zero; slots * scratch_len],
            scratch_len,
            slots,
            large: n >= LARGE_MIN_N,
            fused_rows: n >= FUSED_ROWS_MIN_N,
        }
    }

    /// Cells per side.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Length of one component's spectrum: `n/2+1` z-wavenumber planes of
    /// `n²` values, [`RealFft3::spectrum_plane`] apart.
    pub fn spectrum_len(&self) -> usize {
        self.plane * self.nh
    }

    /// Values from the start of one z-wavenumber plane of a spectrum to the
    /// next: the plane's `n²` values, then `n` that no pass reads or writes.
    /// Without them the rows `spec[m][i]` of one x plane `i` would lie `n²`
    /// values apart, a multiple of the caches' set period (64 KB at 64³,
    /// the L2's), and all fall into the same few sets.
    pub fn spectrum_plane(&self) -> usize {
        self.plane
    }

    /// Planes per group when `planes` planes are split for the current pool.
    fn group_size(&self, planes: usize) -> usize {
        let groups = (2 * rayon::current_num_threads()).clamp(1, self.slots);
        planes.div_ceil(groups)
    }

    /// Unnormalized forward transform of `real` (used as scratch: its
    /// contents are destroyed) into `spec`.
    pub fn forward(&mut self, real: &mut [f64], spec: &mut [C64]) {
        let (n, nh, ps) = (self.n, self.nh, self.plane);
        assert_eq!(real.len(), n * n * n);
        assert_eq!(spec.len(), self.spectrum_len());
        let passes = ForwardPasses::of(n, ps, &self.fwd, &self.half_fwd, &self.r2c_twiddles);
        let (ga, gb) = (self.group_size(n), self.group_size(nh));
        if self.large {
            // Pass A: z then y, per x plane, into the rows spec[m][i].
            let sp = Disjoint(spec.as_mut_ptr(), spec.len());
            let g = ga;
            real.par_chunks_mut(g * n * n)
                .zip(self.scratch.par_chunks_mut(self.scratch_len))
                .enumerate()
                .for_each(|(group, (inputs, scratch))| {
                    let mut bufs = SlotBuffers::of(scratch, n);
                    for (k, input) in inputs.chunks_exact_mut(n * n).enumerate() {
                        let next = input.as_ptr().wrapping_add(n * n).cast::<C64>();
                        passes.z_and_y_rows(input, sp, group * g + k, [next; 2], &mut bufs);
                    }
                });
            // Pass B: transpose and x, per z-wavenumber plane, in place.
            let x = |_: usize, plane: &mut [C64], bufs: &mut SlotBuffers| {
                passes.x_in_place(plane, bufs)
            };
            x_pass(
                spec,
                (&mut self.scratch[..], self.scratch_len),
                n,
                ps,
                gb,
                x,
            );
            return;
        }
        let work = &mut self.work[..n * nh * n];
        // Pass A: z then y, per x plane.
        let g = ga;
        work.par_chunks_mut(g * nh * n)
            .zip(real.par_chunks_mut(g * n * n))
            .zip(self.scratch.par_chunks_mut(self.scratch_len))
            .for_each(|((planes, inputs), scratch)| {
                let mut bufs = SlotBuffers::of(scratch, n);
                for (plane, input) in planes
                    .chunks_exact_mut(nh * n)
                    .zip(inputs.chunks_exact_mut(n * n))
                {
                    let next = input.as_ptr().wrapping_add(n * n).cast::<C64>();
                    passes.z_and_y(input, plane, [next; 2], &mut bufs);
                }
            });
        // Pass B: transpose and x, per z-wavenumber plane.
        let work = &self.work[..n * nh * n];
        let x = |m: usize, out: &mut [C64], bufs: &mut SlotBuffers| passes.x(work, m, out, bufs);
        x_pass(
            spec,
            (&mut self.scratch[..], self.scratch_len),
            n,
            ps,
            gb,
            x,
        );
    }

    /// The forward transforms of three real fields whose x planes `fill(i,
    /// [x, y, z])` writes (each plane of each component, `n²` values, into a
    /// cached scratch plane just before its z and y transforms: a
    /// right-hand side computed plane by plane is transformed while it is
    /// in cache and never stored whole), into `specs`; then `then(m, planes)`
    /// on the three components' z-wavenumber plane `m` as soon as all three
    /// are done (a pointwise solve fused into the last pass). Each component
    /// goes through the same operations as [`RealFft3::forward`], so the
    /// spectra are the same bit for bit. `reads` are the three fields that
    /// `fill` reads around plane `i` (a stencil reaching planes `i ± 1`):
    /// while plane `i` is transformed, their plane `i + 2` is prefetched;
    /// and `also` three fields `fill` reads at plane `i` alone (a field
    /// added cell by cell), whose plane `i + 1` is prefetched then.
    pub fn forward3_then<P, F>(
        &mut self,
        fill: P,
        reads: [&[f64]; 3],
        also: Option<[&[f64]; 3]>,
        specs: [&mut [C64]; 3],
        then: F,
    ) where
        P: Fn(usize, [&mut [f64]; 3]) + Sync,
        F: Fn(usize, [&mut [C64]; 3]) + Sync,
    {
        let (n, nh, ps) = (self.n, self.nh, self.plane);
        let part = n * nh * n;
        let spec_len = self.spectrum_len();
        let slot_len = self.real_slot_len;
        let passes = ForwardPasses::of(n, ps, &self.fwd, &self.half_fwd, &self.r2c_twiddles);
        let (ga, gb) = (self.group_size(n), self.group_size(nh));
        // The planes to prefetch while component q of plane i is transformed.
        let ahead = |i: usize, q: usize| {
            let at = |f: &[f64], i: usize| f[(i % n) * n * n..].as_ptr().cast::<C64>();
            let read = at(reads[q], i + 2);
            [read, also.map_or(read, |f| at(f[q], i + 1))]
        };
        if self.fused_rows {
            let [sx, sy, sz] = specs;
            assert!(sx.len() == spec_len && sy.len() == spec_len && sz.len() == spec_len);
            // Pass A: fill, then z and y of each component, per x plane,
            // into the rows spec[m][i].
            let outs = [
                Disjoint(sx.as_mut_ptr(), spec_len),
                Disjoint(sy.as_mut_ptr(), spec_len),
                Disjoint(sz.as_mut_ptr(), spec_len),
            ];
            let g = ga;
            self.scratch
                .par_chunks_mut(self.scratch_len)
                .zip(self.real_planes.par_chunks_mut(slot_len))
                .take(n.div_ceil(g))
                .enumerate()
                .for_each(|(group, (scratch, real))| {
                    let mut bufs = SlotBuffers::of(scratch, n);
                    let [rx, ry, rz] = RealSlot::split(real, n);
                    for i in group * g..((group + 1) * g).min(n) {
                        fill(i, [&mut *rx, &mut *ry, &mut *rz]);
                        let inputs = [&mut *rx, &mut *ry, &mut *rz];
                        for (q, (input, out)) in inputs.into_iter().zip(outs).enumerate() {
                            let next = ahead(i, q);
                            passes.z_and_y_rows(input, out, i, next, &mut bufs);
                        }
                    }
                });
            // Pass B: transpose and x of each component in place, then
            // `then`, per z-wavenumber plane.
            let x = |_: usize, _: usize, plane: &mut [C64], bufs: &mut SlotBuffers| {
                passes.x_in_place(plane, bufs)
            };
            let slots = (&mut self.scratch[..], self.scratch_len);
            x_pass3([sx, sy, sz], slots, n, ps, gb, x, then);
            return;
        }
        // Pass A: fill, then z and y of each component, per x plane.
        let g = ga;
        let (wx, rest) = self.work[..3 * part].split_at_mut(part);
        let (wy, wz) = rest.split_at_mut(part);
        wx.par_chunks_mut(g * part / n)
            .zip(wy.par_chunks_mut(g * part / n))
            .zip(wz.par_chunks_mut(g * part / n))
            .zip(self.scratch.par_chunks_mut(self.scratch_len))
            .zip(self.real_planes.par_chunks_mut(slot_len))
            .enumerate()
            .for_each(|(group, ((((px, py), pz), scratch), real))| {
                let mut bufs = SlotBuffers::of(scratch, n);
                let [rx, ry, rz] = RealSlot::split(real, n);
                for (k, [px, py, pz]) in chunks3([px, py, pz], nh * n).enumerate() {
                    let i = group * g + k;
                    fill(i, [&mut *rx, &mut *ry, &mut *rz]);
                    let inputs = [(&mut *rx, px), (&mut *ry, py), (&mut *rz, pz)];
                    for (q, (input, plane)) in inputs.into_iter().enumerate() {
                        passes.z_and_y(input, plane, ahead(i, q), &mut bufs);
                    }
                }
            });
        // Pass B: transpose and x of each component, then `then`, per
        // z-wavenumber plane.
        let [sx, sy, sz] = specs;
        assert!(sx.len() == spec_len && sy.len() == spec_len && sz.len() == spec_len);
        let work = &self.work[..3 * part];
        let x = |m: usize, c: usize, out: &mut [C64], bufs: &mut SlotBuffers| {
            passes.x(&work[c * part..(c + 1) * part], m, out, bufs)
        };
        let slots = (&mut self.scratch[..], self.scratch_len);
        x_pass3([sx, sy, sz], slots, n, ps, gb, x, then);
    }

    /// Unnormalized inverse transform of `spec` (destroyed) into `real`.
    pub fn inverse(&mut self, spec: &mut [C64], real: &mut [f64]) {
        self.inverse_then(spec, real, |_, _| {});
    }

    /// [`RealFft3::inverse`], then `then(i, real[i])` on each finished x
    /// plane `i` of `real` while it is in cache (a pointwise update fused
    /// into the transform).
    pub fn inverse_then<F>(&mut self, spec: &mut [C64], real: &mut [f64], then: F)
    where
        F: Fn(usize, &mut [f64]) + Sync,
    {
        self.inverse_passes(spec, real, false, |i, out, _| then(i, out));
    }

    /// [`RealFft3::inverse`] with each finished x plane `i` written into a
    /// cached scratch plane and handed to `onto(transformed, real[i])`,
    /// which combines it into `real`'s plane (read there anyway), so the
    /// lines of `real` are not first fetched only to be overwritten.
    pub fn inverse_onto<F>(&mut self, spec: &mut [C64], real: &mut [f64], onto: F)
    where
        F: Fn(&[f64], &mut [f64]) + Sync,
    {
        self.inverse_passes(spec, real, true, |_, out, slot| onto(slot, out));
    }

    /// The two passes of the inverse; each finished x plane `i` is written
    /// into `real[i]`, or with `into_slot` into the task's scratch plane,
    /// and then `emit(i, real[i], scratch plane)` runs.
    fn inverse_passes<E>(&mut self, spec: &mut [C64], real: &mut [f64], into_slot: bool, emit: E)
    where
        E: Fn(usize, &mut [f64], &mut [f64]) + Sync,
    {
        let (n, nh, ps) = (self.n, self.nh, self.plane);
        let half = n / 2;
        assert_eq!(real.len(), n * n * n);
        assert_eq!(spec.len(), self.spectrum_len());
        let (inv, half_inv, tw) = (&self.inv, &self.half_inv, &self.c2r_twiddles[..]);
        // Pass B backwards: x in place, then transposed into work[i][m].
        let work = &mut self.work[..3 * n * n * nh];
        let work = Disjoint(work.as_mut_ptr(), work.len());
        let g = self.group_size(nh);
        spec.par_chunks_mut(g * ps)
            .zip(self.scratch.par_chunks_mut(self.scratch_len))
            .enumerate()
            .for_each(|(group, (sps, scratch))| {
                for (k, sp) in sps.chunks_exact_mut(ps).enumerate() {
                    let m = group * g + k;
                    let sp = &mut sp[..n * n];
                    inv.process_with_scratch(sp, &mut scratch[n * half + n * n..]);
                    // SAFETY: rows (i, m) of work for this task's own m
                    // only (different tasks have different m), each row
                    // dropped before it is taken again.
                    let w = |i: usize| unsafe { work.row((i * nh + m) * n, n) };
                    let next = sp.as_ptr().wrapping_add(ps);
                    let blocked = n - n % 4;
                    for i0 in (0..blocked).step_by(4) {
                        let (w0, w1, w2, w3) = (w(i0), w(i0 + 1), w(i0 + 2), w(i0 + 3));
                        let ahead = work.0.wrapping_add(((i0 + 4) * nh + m) * n).cast_const();
                        for (j, s) in sp.chunks_exact(n).enumerate() {
                            // The next plane, which the next x transforms
                            // read from memory.
                            prefetch(next.wrapping_add(i0 * n + 4 * j));
                            prefetch(ahead.wrapping_add((j % 4) * nh * n + 4 * (j / 4)));
                            let s = &s[i0..i0 + 4];
                            w0[j] = s[0];
                            w1[j] = s[1];
                            w2[j] = s[2];
                            w3[j] = s[3];
                        }
                    }
                    for i in blocked..n {
                        for (o, s) in w(i).iter_mut().zip(sp.chunks_exact(n)) {
                            *o = s[i];
                        }
                    }
                }
            });
        let four = self.large;
        // Pass A backwards: y in place, then z into the real lines.
        let g = self.group_size(n);
        let slot_len = self.real_slot_len;
        real.par_chunks_mut(g * n * n)
            .zip(self.work[..3 * n * n * nh].par_chunks_mut(g * nh * n))
            .zip(self.scratch.par_chunks_mut(self.scratch_len))
            .zip(self.real_planes.par_chunks_mut(slot_len))
            .enumerate()
            .for_each(|(group, (((outs, planes), scratch), slot))| {
                let [slot, _, _] = RealSlot::split(slot, n);
                let (lines, rest) = scratch.split_at_mut(n * half);
                let fft_scratch = &mut rest[n * n..];
                for (k, (out, plane)) in outs
                    .chunks_exact_mut(n * n)
                    .zip(planes.chunks_exact_mut(nh * n))
                    .enumerate()
                {
                    inv.process_with_scratch(plane, fft_scratch);
                    // The real plane the z transforms write.
                    let dest = out.as_ptr().cast::<C64>();
                    let per_j = (n * half).div_ceil(4 * n);
                    let next = plane.as_ptr().wrapping_add(nh * n);
                    let next_per_j = (nh * n).div_ceil(4 * n);
                    let ahead = |j: usize| {
                        for l in j * per_j..(j + 1) * per_j {
                            prefetch(dest.wrapping_add(4 * l));
                        }
                        for l in j * next_per_j..(j + 1) * next_per_j {
                            prefetch(next.wrapping_add(4 * l));
                        }
                    };
                    let blocked = if four { n - n % 4 } else { 0 };
                    for j0 in (0..blocked).step_by(4) {
                        (j0..j0 + 4).for_each(ahead);
                        let z = &mut lines[j0 * half..(j0 + 4) * half];
                        c2r_twiddle_pass4(&plane[j0..], tw, z, n);
                    }
                    for j in blocked..n {
                        ahead(j);
                        let z = &mut lines[j * half..(j + 1) * half];
                        c2r_twiddle_pass(&plane[j..], tw, z, n);
                    }
                    let dest = if into_slot { &mut *slot } else { &mut *out };
                    half_inv.process_outofplace_with_scratch(lines, as_complex(dest), fft_scratch);
                    emit(group * g + k, out, slot);
                }
            });
    }
}

/// Pass B of [`RealFft3::forward`]: `x(m, plane, buffers)` transforms
/// z-wavenumber plane `m` of `spec` along x, in groups of `g` planes over
/// the pool (one scratch slot of `slots` each).
fn x_pass<X>(
    spec: &mut [C64],
    (scratch, slot_len): (&mut [C64], usize),
    n: usize,
    ps: usize,
    g: usize,
    x: X,
) where
    X: Fn(usize, &mut [C64], &mut SlotBuffers) + Sync,
{
    spec.par_chunks_mut(g * ps)
        .zip(scratch.par_chunks_mut(slot_len))
        .enumerate()
        .for_each(|(group, (planes, scratch))| {
            let mut bufs = SlotBuffers::of(scratch, n);
            for (k, plane) in planes.chunks_exact_mut(ps).enumerate() {
                x(group * g + k, &mut plane[..n * n], &mut bufs);
            }
        });
}

/// Pass B of [`RealFft3::forward3_then`]: per z-wavenumber plane `m`, in
/// groups of `g` planes over the pool (one scratch slot of `slots` each),
/// `x(m, c, plane, buffers)` transforms component `c`'s plane along x, and
/// `then(m, planes)` follows once the three are done.
fn x_pass3<X, T>(
    [sx, sy, sz]: [&mut [C64]; 3],
    (scratch, slot_len): (&mut [C64], usize),
    n: usize,
    ps: usize,
    g: usize,
    x: X,
    then: T,
) where
    X: Fn(usize, usize, &mut [C64], &mut SlotBuffers) + Sync,
    T: Fn(usize, [&mut [C64]; 3]) + Sync,
{
    sx.par_chunks_mut(g * ps)
        .zip(sy.par_chunks_mut(g * ps))
        .zip(sz.par_chunks_mut(g * ps))
        .zip(scratch.par_chunks_mut(slot_len))
        .enumerate()
        .for_each(|(group, (((ox, oy), oz), scratch))| {
            let mut bufs = SlotBuffers::of(scratch, n);
            for (k, planes) in chunks3([ox, oy, oz], ps).enumerate() {
                let [ox, oy, oz] = planes.map(|p| &mut p[..n * n]);
                let m = group * g + k;
                for (c, out) in [&mut *ox, &mut *oy, &mut *oz].into_iter().enumerate() {
                    x(m, c, out, &mut bufs);
                }
                then(m, [ox, oy, oz]);
            }
        });
}

/// The `len`-value chunks of three buffers side by side (a plane of each
/// of three components).
fn chunks3([a, b, c]: [&mut [C64]; 3], len: usize) -> impl Iterator<Item = [&mut [C64]; 3]> {
    a.chunks_exact_mut(len)
        .zip(b.chunks_exact_mut(len))
        .zip(c.chunks_exact_mut(len))
        .map(|((a, b), c)| [a, b, c])
}

/// One slot of [`RealFft3::forward3_then`]'s real planes: the three
/// components' x planes, each one cache line further from a 4 KiB boundary
/// than the last (a plane is a multiple of 4 KiB, so the rows a fill writes
/// at once would otherwise share one set of the L1 cache).
struct RealSlot;

impl RealSlot {
    /// Values between the planes.
    const GAP: usize = 8;

    /// Values of a slot.
    fn len(n: usize) -> usize {
        3 * (n * n + Self::GAP)
    }

    /// The three planes of `slot`.
    fn split(slot: &mut [f64], n: usize) -> [&mut [f64]; 3] {
        let (x, rest) = slot.split_at_mut(n * n + Self::GAP);
        let (y, z) = rest.split_at_mut(n * n + Self::GAP);
        [&mut x[..n * n], &mut y[..n * n], &mut z[..n * n]]
    }
}

/// One scratch slot cut into its parts: `n` z lines of `n/2` values, an
/// `n × n` tile, then FFT scratch.
struct SlotBuffers<'a> {
    lines: &'a mut [C64],
    tile: &'a mut [C64],
    fft: &'a mut [C64],
}

impl<'a> SlotBuffers<'a> {
    fn of(slot: &'a mut [C64], n: usize) -> Self {
        // Lines and tile start on a cache line (the slot has 3 values to
        // spare), so that four values of a tile row fill one.
        let skip = slot.as_ptr().align_offset(64).min(3);
        let (lines, rest) = slot[skip..].split_at_mut(n * (n / 2));
        let (tile, fft) = rest.split_at_mut(n * n);
        SlotBuffers { lines, tile, fft }
    }
}

/// The plans and twiddles of the forward transform's two passes, shared by
/// the tasks.
struct ForwardPasses<'a> {
    n: usize,
    nh: usize,
    /// The spectrum's plane stride ([`RealFft3::spectrum_plane`]).
    ps: usize,
    fwd: &'a dyn Fft<f64>,
    half_fwd: &'a dyn Fft<f64>,
    tw: &'a [C64],
}

impl<'a> ForwardPasses<'a> {
    fn of(
        n: usize,
        ps: usize,
        fwd: &'a Arc<dyn Fft<f64>>,
        half_fwd: &'a Arc<dyn Fft<f64>>,
        tw: &'a [C64],
    ) -> Self {
        ForwardPasses {
            n,
            nh: n / 2 + 1,
            ps,
            fwd: &**fwd,
            half_fwd: &**half_fwd,
            tw,
        }
    }

    /// Pass A of one x plane: the `n` z lines of `input` (destroyed) are
    /// transformed together, the twiddle pass scatters them into the cached
    /// tile in `(m, j)` order, and the y transforms write `plane`. `next`,
    /// the planes the next calls read (two, or one twice), are prefetched
    /// on the way.
    fn z_and_y(
        &self,
        input: &mut [f64],
        plane: &mut [C64],
        next: [*const C64; 2],
        b: &mut SlotBuffers,
    ) {
        let (n, nh) = (self.n, self.nh);
        let half = n / 2;
        let tile = &mut b.tile[..nh * n];
        self.half_fwd
            .process_outofplace_with_scratch(as_complex(input), b.lines, b.fft);
        // The strided scatter goes to the cached tile; the y transforms
        // then write the plane in order.
        let dest = plane.as_ptr();
        let per_j = (nh * n).div_ceil(4 * n);
        let next_per_j = (n * half).div_ceil(4 * n);
        for (j, z) in b.lines.chunks_exact(half).enumerate() {
            for l in j * per_j..(j + 1) * per_j {
                prefetch(dest.wrapping_add(4 * l));
            }
            ahead_of(next, j * next_per_j..(j + 1) * next_per_j);
            r2c_twiddle_pass(z, self.tw, &mut tile[j..], n);
        }
        self.fwd.process_outofplace_with_scratch(tile, plane, b.fft);
    }

    /// [`ForwardPasses::z_and_y`] with the y transforms written into the
    /// rows `spec[m][i]` (`m * ps + i * n`, `m ∈ 0..n/2+1`) of x plane `i`,
    /// one rustfft call per row, instead of into a work plane.
    fn z_and_y_rows(
        &self,
        input: &mut [f64],
        spec: Disjoint,
        i: usize,
        next: [*const C64; 2],
        b: &mut SlotBuffers,
    ) {
        let (n, nh, ps) = (self.n, self.nh, self.ps);
        let half = n / 2;
        let tile = &mut b.tile[..nh * n];
        self.half_fwd
            .process_outofplace_with_scratch(as_complex(input), b.lines, b.fft);
        // The rows the y transforms write: the first two, a cache line at a
        // time (line q of row m), spread evenly over the z lines; each next
        // one two rows ahead of its transform, below. The rows of plane i
        // are `ps` values apart; were it `n²` (64 KB at 64³, the period of
        // the L2's sets) all of them would share a few sets, and asked for
        // at once they evicted one another before they were written.
        let row_lines = n.div_ceil(4);
        let per_j = (2 * row_lines).div_ceil(n);
        let (mut m, mut q) = (0, 0);
        let mut ahead = |_: usize| {
            for _ in 0..per_j {
                if m < nh.min(2) {
                    prefetch(spec.0.wrapping_add(m * ps + i * n + 4 * q).cast_const());
                    q += 1;
                    if q == row_lines {
                        (m, q) = (m + 1, 0);
                    }
                }
            }
        };
        // Four z lines at a time: each write fills a cache line of the tile.
        let blocked = n - n % 4;
        for j0 in (0..blocked).step_by(4) {
            (j0..j0 + 4).for_each(&mut ahead);
            let z = &b.lines[j0 * half..(j0 + 4) * half];
            r2c_twiddle_pass4(z, self.tw, &mut tile[j0..], n);
        }
        for j in blocked..n {
            ahead(j);
            r2c_twiddle_pass(
                &b.lines[j * half..(j + 1) * half],
                self.tw,
                &mut tile[j..],
                n,
            );
        }
        // The next planes, spread evenly over the y transforms (with the
        // twiddle pass's, they came in bursts that filled the queue of
        // misses and stalled it), and row m + 2.
        let next_per_m = (n * half).div_ceil(4 * nh);
        for (m, t) in tile.chunks_exact_mut(n).enumerate() {
            ahead_of(next, m * next_per_m..(m + 1) * next_per_m);
            if m + 2 < nh {
                let ahead = spec.0.wrapping_add((m + 2) * ps + i * n).cast_const();
                (0..row_lines).for_each(|q| prefetch(ahead.wrapping_add(4 * q)));
            }
            // SAFETY: row (m, i) of spec; x plane i is this task's alone
            // and the row is dropped before the next is taken.
            let row = unsafe { spec.row(m * ps + i * n, n) };
            self.fwd.process_outofplace_with_scratch(t, row, b.fft);
        }
    }

    /// Pass B of one plane `spec[m]` that holds rows `[i][j]`: `tile[j][i] =
    /// plane[i][j]`, four rows at a time, then the x transforms from the tile
    /// back into the plane (which the transpose brought into cache).
    fn x_in_place(&self, plane: &mut [C64], b: &mut SlotBuffers) {
        let n = self.n;
        let tile = &mut *b.tile;
        {
            let rows: &[C64] = plane;
            transpose_into_tile(
                tile,
                n,
                |i| &rows[i * n..(i + 1) * n],
                |i0, j| {
                    // Rows i0 + 4.. (past the last, the values after the
                    // plane and the first rows of the next).
                    prefetch(rows.as_ptr().wrapping_add((i0 + 4) * n + 4 * j));
                },
            );
        }
        self.fwd.process_outofplace_with_scratch(tile, plane, b.fft);
    }

    /// Pass B of z-wavenumber plane `m`: `tile[j][i] = work[i][m][j]`, four
    /// rows `i` at a time, in the cached tile (strided writes to `out`,
    /// which is not in cache, would each wait for memory); the x transforms
    /// then write `out` in order.
    fn x(&self, work: &[C64], m: usize, out: &mut [C64], b: &mut SlotBuffers) {
        let (n, nh) = (self.n, self.nh);
        let tile = &mut *b.tile;
        let dest = out.as_ptr();
        transpose_into_tile(
            tile,
            n,
            |i| {
                let s = (i * nh + m) * n;
                &work[s..s + n]
            },
            |i0, j| {
                prefetch(dest.wrapping_add(i0 * n + 4 * j));
                // Row i0 + 4 + j % 4, one line of it per j.
                let ahead = ((i0 + 4 + j % 4) * nh + m) * n + 4 * (j / 4);
                prefetch(work.as_ptr().wrapping_add(ahead));
            },
        );
        self.fwd.process_outofplace_with_scratch(tile, out, b.fft);
    }
}

/// `tile[j][i] = row(i)[j]` for the `n` rows, four rows at a time (each
/// write of four values one cache line of the tile), calling
/// `ahead(i0, j)` before each write of rows `i0..i0 + 4` (the caller's
/// prefetches); the rows left over past a multiple of four go one at a
/// time.
#[inline(always)]
fn transpose_into_tile<'a>(
    tile: &mut [C64],
    n: usize,
    row: impl Fn(usize) -> &'a [C64],
    ahead: impl Fn(usize, usize),
) {
    let blocked = n - n % 4;
    for i0 in (0..blocked).step_by(4) {
        let (r0, r1, r2, r3) = (row(i0), row(i0 + 1), row(i0 + 2), row(i0 + 3));
        for (j, o) in tile.chunks_exact_mut(n).enumerate() {
            ahead(i0, j);
            let o = &mut o[i0..i0 + 4];
            o[0] = r0[j];
            o[1] = r1[j];
            o[2] = r2[j];
            o[3] = r3[j];
        }
    }
    for i in blocked..n {
        for (o, v) in tile.chunks_exact_mut(n).zip(row(i)) {
            o[i] = *v;
        }
    }
}

/// realfft's forward post-processing of one z line: `z` is the length-`n/2`
/// transform of the line's even/odd pairs; the `n/2+1` bins of the real
/// transform are written to `out[m * stride]`.
#[inline(always)]
fn r2c_twiddle_pass(z: &[C64], tw: &[C64], out: &mut [C64], stride: usize) {
    let half = z.len();
    let nh = half + 1;
    (out[0], out[half * stride]) = r2c_ends(z[0]);
    for k in 1..nh / 2 {
        (out[k * stride], out[(half - k) * stride]) = r2c_pair(z[k], z[half - k], tw[k - 1]);
    }
    if nh % 2 == 1 {
        out[(nh / 2) * stride] = z[nh / 2].conj();
    }
}

/// Bins `0` and `n/2` of a real line from bin 0 `first` of its half-length
/// transform (realfft's even-length post-processing).
#[inline(always)]
fn r2c_ends(first: C64) -> (C64, C64) {
    (
        C64::new(first.re + first.im, 0.0),
        C64::new(first.re - first.im, 0.0),
    )
}

/// Bins `k` and `n/2 - k` of a real line from bins `a = z[k]`, `b = z[n/2
/// - k]` of its half-length transform, with twiddle `t`.
#[inline(always)]
fn r2c_pair(a: C64, b: C64, t: C64) -> (C64, C64) {
    let sum = a + b;
    let diff = a - b;
    let half_sum_re = 0.5 * sum.re;
    let half_diff_im = 0.5 * diff.im;
    let re = sum.im * t.re + diff.re * t.im;
    let im = sum.im * t.im - diff.re * t.re;
    (
        C64::new(half_sum_re + re, half_diff_im + im),
        C64::new(half_sum_re - re, im - half_diff_im),
    )
}

/// [`r2c_twiddle_pass`] of four z lines at once (`z` holds them one after
/// another): line `c`'s bin `m` goes to `out[m * stride + c]`, so that each
/// write of four values fills a cache line. Each value gets the same
/// operations as there.
#[inline(always)]
fn r2c_twiddle_pass4(z: &[C64], tw: &[C64], out: &mut [C64], stride: usize) {
    let half = z.len() / 4;
    let nh = half + 1;
    let zs: [&[C64]; 4] = std::array::from_fn(|c| &z[c * half..(c + 1) * half]);
    let zero = C64::new(0.0, 0.0);
    let (mut lo, mut hi) = ([zero; 4], [zero; 4]);
    for c in 0..4 {
        (lo[c], hi[c]) = r2c_ends(zs[c][0]);
    }
    out[..4].copy_from_slice(&lo);
    out[half * stride..half * stride + 4].copy_from_slice(&hi);
    for k in 1..nh / 2 {
        let t = tw[k - 1];
        for c in 0..4 {
            (lo[c], hi[c]) = r2c_pair(zs[c][k], zs[c][half - k], t);
        }
        out[k * stride..k * stride + 4].copy_from_slice(&lo);
        out[(half - k) * stride..(half - k) * stride + 4].copy_from_slice(&hi);
    }
    if nh % 2 == 1 {
        for c in 0..4 {
            lo[c] = zs[c][nh / 2].conj();
        }
        out[(nh / 2) * stride..(nh / 2) * stride + 4].copy_from_slice(&lo);
    }
}

/// realfft's inverse pre-processing of one z line: the `n/2+1` bins
/// `x[m * stride]` (imaginary parts of the first and last taken as 0, as a
/// real signal has) become the `n/2` values whose inverse transform holds the
/// line's even/odd pairs.
#[inline(always)]
fn c2r_twiddle_pass(x: &[C64], tw: &[C64], z: &mut [C64], stride: usize) {
    let half = z.len();
    let nh = half + 1;
    z[0] = c2r_first(x[0], x[half * stride]);
    for k in 1..nh / 2 {
        (z[k], z[half - k]) = c2r_pair(x[k * stride], x[(half - k) * stride], tw[k - 1]);
    }
    if nh % 2 == 1 {
        let c = x[(nh / 2) * stride];
        z[nh / 2] = (c + c).conj();
    }
}

/// Value 0 of the half-length line from bins `0` and `n/2` (realfft's
/// even-length pre-processing).
#[inline(always)]
fn c2r_first(x0: C64, xh: C64) -> C64 {
    let first = C64::new(x0.re, 0.0);
    let last = C64::new(xh.re, 0.0);
    let first_sum = first + last;
    let first_diff = first - last;
    C64::new(first_sum.re - first_sum.im, first_diff.re - first_diff.im)
}

/// Values `k` and `n/2 - k` of the half-length line from bins `a = x[k]`,
/// `b = x[n/2 - k]`, with twiddle `t`.
#[inline(always)]
fn c2r_pair(a: C64, b: C64, t: C64) -> (C64, C64) {
    let sum = a + b;
    let diff = a - b;
    let re = sum.im * t.re + diff.re * t.im;
    let im = sum.im * t.im - diff.re * t.re;
    (
        C64::new(sum.re - re, diff.im - im),
        C64::new(sum.re + re, -im - diff.im),
    )
}

/// [`c2r_twiddle_pass`] of four z lines at once: line `c`'s bin `m` is
/// `x[m * stride + c]` (so that each read of four bins is one cache line),
/// and its `n/2` values go to `z[c * n/2..]`. Each value gets the same
/// operations as there.
#[inline(always)]
fn c2r_twiddle_pass4(x: &[C64], tw: &[C64], z: &mut [C64], stride: usize) {
    let half = z.len() / 4;
    let nh = half + 1;
    let (z01, z23) = z.split_at_mut(2 * half);
    let (z0, z1) = z01.split_at_mut(half);
    let (z2, z3) = z23.split_at_mut(half);
    let zs: [&mut [C64]; 4] = [z0, z1, z2, z3];
    let xl = &x[..4];
    let xh = &x[half * stride..half * stride + 4];
    for c in 0..4 {
        zs[c][0] = c2r_first(xl[c], xh[c]);
    }
    for k in 1..nh / 2 {
        let t = tw[k - 1];
        let xa = &x[k * stride..k * stride + 4];
        let xb = &x[(half - k) * stride..(half - k) * stride + 4];
        for c in 0..4 {
            (zs[c][k], zs[c][half - k]) = c2r_pair(xa[c], xb[c], t);
        }
    }
    if nh % 2 == 1 {
        let xc = &x[(nh / 2) * stride..(nh / 2) * stride + 4];
        for c in 0..4 {
            zs[c][nh / 2] = (xc[c] + xc[c]).conj();
        }
    }
}

/// Prefetches the cache lines `lines` (of four values) of `next[0]`, and
/// of `next[1]` where it is another plane.
#[inline(always)]
fn ahead_of(next: [*const C64; 2], lines: std::ops::Range<usize>) {
    for l in lines {
        prefetch(next[0].wrapping_add(4 * l));
        if next[1] != next[0] {
            prefetch(next[1].wrapping_add(4 * l));
        }
    }
}

/// Asks for the cache line at `p` in L2 ahead of a write (a hint only; no
/// value changes; past the end of a buffer it is harmless).
#[inline(always)]
fn prefetch(p: *const C64) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and reads nothing into the program.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T1};
        _mm_prefetch::<_MM_HINT_T1>(p.cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::lcg;
    use realfft::RealFftPlanner;
    use std::f64::consts::PI;

    fn random_real(n: usize, seed: &mut u64) -> Vec<f64> {
        (0..n * n * n).map(|_| lcg(seed) - 0.5).collect()
    }

    /// The planes of `spec` one after the other, without the values between
    /// them: the `(m, j, i)` layout of the references.
    fn planes_of(fft: &RealFft3, spec: &[C64]) -> Vec<C64> {
        let n = fft.n();
        spec.chunks_exact(fft.spectrum_plane())
            .flat_map(|p| &p[..n * n])
            .copied()
            .collect()
    }

    /// A spectrum whose every value, the ones between planes included, is
    /// NaN: a pass that read one of those would leave a NaN behind.
    fn nan_spectrum(fft: &RealFft3) -> Vec<C64> {
        vec![C64::new(f64::NAN, f64::NAN); fft.spectrum_len()]
    }

    /// The 3D transform by the definition, `Σ x e^{-2πi k·r/n}`, at every
    /// bin of the half spectrum, in the spectrum's `(m, j, i)` layout.
    fn naive_dft(n: usize, real: &[f64]) -> Vec<C64> {
        let nh = n / 2 + 1;
        let w: Vec<C64> = (0..n)
            .map(|k| {
                let a = -2.0 * PI * k as f64 / n as f64;
                C64::new(a.cos(), a.sin())
            })
            .collect();
        let mut spec = vec![C64::new(0.0, 0.0); n * n * nh];
        for m in 0..nh {
            for j in 0..n {
                for i in 0..n {
                    let mut s = C64::new(0.0, 0.0);
                    for x in 0..n {
                        for y in 0..n {
                            for z in 0..n {
                                s += w[(i * x + j * y + m * z) % n] * real[(x * n + y) * n + z];
                            }
                        }
                    }
                    spec[(m * n + j) * n + i] = s;
                }
            }
        }
        spec
    }

    #[test]
    fn the_transform_equals_the_naive_dft_and_inverts_to_the_identity() {
        // n/2 even and odd (center bin or not), in one and two threads.
        for (n, threads) in [(8, 1), (10, 2), (12, 1), (6, 2)] {
            crate::testing::with_threads(threads, || {
                let mut seed = 11 + n as u64;
                let real = random_real(n, &mut seed);
                let mut fft = RealFft3::new(n);
                let mut spec = nan_spectrum(&fft);
                fft.forward(&mut real.clone(), &mut spec);
                let expect = naive_dft(n, &real);
                let scale: f64 = real.iter().map(|v| v.abs()).sum();
                let planes = planes_of(&fft, &spec);
                assert_eq!(planes.len(), expect.len());
                for (k, (a, b)) in planes.iter().zip(&expect).enumerate() {
                    assert!(
                        (a - b).norm() < 1e-13 * scale,
                        "n = {n}, bin {k}: {a} vs {b}"
                    );
                }
                let mut back = vec![0.0; n * n * n];
                fft.inverse(&mut spec, &mut back);
                let volume = (n * n * n) as f64;
                for (a, b) in real.iter().zip(&back) {
                    assert!(
                        (a - b / volume).abs() < 1e-14,
                        "n = {n}: {a} vs {}",
                        b / volume
                    );
                }
            });
        }
    }

    /// The transforms as they were before they were batched: realfft line by
    /// line, each line scattered into the plane (the reference the batched
    /// passes must match bit for bit).
    fn line_by_line(n: usize, real: &[f64]) -> (Vec<C64>, Vec<f64>) {
        let nh = n / 2 + 1;
        let r2c = RealFftPlanner::<f64>::new().plan_fft_forward(n);
        let c2r = RealFftPlanner::<f64>::new().plan_fft_inverse(n);
        let mut cp = FftPlanner::<f64>::new();
        let (fwd, inv) = (cp.plan_fft_forward(n), cp.plan_fft_inverse(n));
        let mut scratch = vec![C64::new(0.0, 0.0); 4 * n];
        let mut input = real.to_vec();
        // (i, m, j) after z and y.
        let mut work = vec![C64::new(0.0, 0.0); n * nh * n];
        let mut line = vec![C64::new(0.0, 0.0); nh];
        for i in 0..n {
            let plane = &mut work[i * nh * n..(i + 1) * nh * n];
            for j in 0..n {
                let row = &mut input[(i * n + j) * n..(i * n + j + 1) * n];
                r2c.process_with_scratch(row, &mut line, &mut scratch)
                    .unwrap();
                for m in 0..nh {
                    plane[m * n + j] = line[m];
                }
            }
            fwd.process_with_scratch(plane, &mut scratch);
        }
        let mut spec = vec![C64::new(0.0, 0.0); n * n * nh];
        for m in 0..nh {
            let out = &mut spec[m * n * n..(m + 1) * n * n];
            for i in 0..n {
                for j in 0..n {
                    out[j * n + i] = work[(i * nh + m) * n + j];
                }
            }
            fwd.process_with_scratch(out, &mut scratch);
        }
        let forward = spec.clone();
        for m in 0..nh {
            let sp = &mut spec[m * n * n..(m + 1) * n * n];
            inv.process_with_scratch(sp, &mut scratch);
            for i in 0..n {
                for j in 0..n {
                    work[(i * nh + m) * n + j] = sp[j * n + i];
                }
            }
        }
        let mut back = vec![0.0; n * n * n];
        for i in 0..n {
            let plane = &mut work[i * nh * n..(i + 1) * nh * n];
            inv.process_with_scratch(plane, &mut scratch);
            for j in 0..n {
                for m in 0..nh {
                    line[m] = plane[m * n + j];
                }
                line[0].im = 0.0;
                line[nh - 1].im = 0.0;
                let out = &mut back[(i * n + j) * n..(i * n + j + 1) * n];
                c2r.process_with_scratch(&mut line, out, &mut scratch)
                    .unwrap();
            }
        }
        (forward, back)
    }

    #[test]
    fn batched_transforms_are_bit_identical_to_realfft_line_by_line() {
        for (n, threads) in [
            (8, 1),
            (10, 2),
            (16, 1),
            (18, 2),
            (32, 2),
            (64, 1),
            (128, 2),
        ] {
            crate::testing::with_threads(threads, || {
                let mut seed = 5 + n as u64;
                let real = random_real(n, &mut seed);
                let (spec_ref, back_ref) = line_by_line(n, &real);
                let mut fft = RealFft3::new(n);
                // Both sets of paths (small and large grids); the values
                // between the spectrum's planes stay NaN throughout.
                for large in [false, true] {
                    fft.large = large;
                    let mut spec = nan_spectrum(&fft);
                    fft.forward(&mut real.clone(), &mut spec);
                    assert!(
                        planes_of(&fft, &spec) == spec_ref,
                        "n = {n}, large {large}: forward differs from realfft line by line"
                    );
                    let mut back = vec![0.0; n * n * n];
                    fft.inverse(&mut spec, &mut back);
                    assert!(
                        back == back_ref,
                        "n = {n}, large {large}: inverse differs from realfft line by line"
                    );
                }
            });
        }
    }

    #[test]
    fn the_three_component_forward_is_bit_identical_to_three_forwards() {
        // Both forward paths (through work, straight into spec).
        for (n, threads) in [(16, 2), (18, 1), (128, 2)] {
            crate::testing::with_threads(threads, || {
                let mut seed = 3 + n as u64;
                let reals: Vec<Vec<f64>> = (0..3).map(|_| random_real(n, &mut seed)).collect();
                let mut fft = RealFft3::new(n);
                let (len, ps) = (fft.spectrum_len(), fft.spectrum_plane());
                let mut expect = vec![vec![C64::new(0.0, 0.0); len]; 3];
                for (real, spec) in reals.iter().zip(&mut expect) {
                    fft.forward(&mut real.clone(), spec);
                }
                for large in [false, true] {
                    fft.fused_rows = large;
                    let mut specs = vec![vec![C64::new(0.0, 0.0); len]; 3];
                    let done: Vec<_> = (0..n / 2 + 1)
                        .map(|_| std::sync::atomic::AtomicBool::new(false))
                        .collect();
                    let [sx, sy, sz] = &mut specs[..] else {
                        unreachable!()
                    };
                    fft.forward3_then(
                        |i, planes| {
                            for (p, r) in planes.into_iter().zip(&reals) {
                                p.copy_from_slice(&r[i * n * n..(i + 1) * n * n]);
                            }
                        },
                        [&reals[0], &reals[1], &reals[2]],
                        None,
                        [sx, sy, sz],
                        |m, planes| {
                            for (p, e) in planes.into_iter().zip(&expect) {
                                assert!(*p == e[m * ps..m * ps + n * n]);
                            }
                            done[m].store(true, std::sync::atomic::Ordering::Relaxed);
                        },
                    );
                    assert!(specs == expect, "n = {n}, large {large}");
                    assert!(done
                        .iter()
                        .all(|d| d.load(std::sync::atomic::Ordering::Relaxed)));
                }
            });
        }
    }

    #[test]
    fn the_inverse_onto_a_field_hands_over_the_inverse_plane_by_plane() {
        // `onto` sees each plane of the plain inverse, bit for bit, and
        // writes where it is told; here `r = 2 v - r`.
        for (n, threads) in [(16, 2), (18, 1)] {
            crate::testing::with_threads(threads, || {
                let mut seed = 11 + n as u64;
                let mut fft = RealFft3::new(n);
                let mut spec = vec![C64::new(0.0, 0.0); fft.spectrum_len()];
                fft.forward(&mut random_real(n, &mut seed), &mut spec);
                let mut plain = vec![0.0; n * n * n];
                fft.inverse(&mut spec.clone(), &mut plain);
                let start = random_real(n, &mut seed);
                let mut onto = start.clone();
                fft.inverse_onto(&mut spec, &mut onto, |v, r| {
                    for (r, v) in r.iter_mut().zip(v) {
                        *r = 2.0 * v - *r;
                    }
                });
                let expect: Vec<f64> = plain.iter().zip(&start).map(|(v, s)| 2.0 * v - s).collect();
                assert!(onto == expect, "n = {n}");
            });
        }
    }
}
