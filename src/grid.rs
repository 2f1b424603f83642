//! The periodic Eulerian grid and cell-centred vector fields (docs/method.md §1).

use std::sync::atomic::{AtomicUsize, Ordering};

/// A periodic cube of side `side` cm with `n` cells per side, collocated at
/// `x_j = j h`, `h = side / n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Cells per side, `N`.
    pub n: usize,
    /// Box side `Lb` in cm.
    pub side: f64,
    /// Mesh width `h = Lb / N` in cm.
    pub h: f64,
}

impl Grid {
    /// A grid of `n` cells per side on a box of side `side`.
    pub fn new(n: usize, side: f64) -> Self {
        debug_assert!(n >= 4 && n.is_multiple_of(2));
        Grid {
            n,
            side,
            h: side / n as f64,
        }
    }

    /// Number of cells, `N³` (not to be confused with [`crate::ib::Kernel::width_cells`],
    /// the kernel width in cells, `c/h`).
    pub fn cell_count(&self) -> usize {
        self.n * self.n * self.n
    }

    /// Linear index of cell `(i, j, l)` (x, y, z); z runs fastest.
    #[inline]
    pub fn index(&self, i: usize, j: usize, l: usize) -> usize {
        (i * self.n + j) * self.n + l
    }

    /// Wraps an unbounded integer cell index into `0..n` (minimum image).
    #[inline]
    pub fn wrap(&self, j: i64) -> usize {
        j.rem_euclid(self.n as i64) as usize
    }

    /// Cell volume `h³`.
    pub fn cell_volume(&self) -> f64 {
        self.h * self.h * self.h
    }
}

/// A fixed-length buffer whose first value starts on a 64-byte cache line,
/// read and written as a slice. The grid's fields and spectra live in
/// these: the vector kernels then read and write whole cache lines (an
/// eight-lane load of a plane that starts 16 bytes into a line touches two
/// lines), and the planes of a field, `n²` values apart, keep that
/// alignment. The buffer holds a line's worth of values to spare and
/// starts at the first aligned one; it is never resized, so the start does
/// not move.
///
/// A buffer of a page or more also starts at its own line within a 4 KiB
/// page, each new one [`Aligned::COLOUR_STEP`] lines on from the last (its
/// colour): the allocator often hands large buffers out at one offset in
/// a page (each a fresh mapping), and the planes of a field are a multiple
/// of 4 KiB apart, so a stencil reading three planes of three components
/// of one field and a plane of another at one index would otherwise ask
/// for twelve lines of one L1 set (twelve ways) at every cell. Where a
/// value lives changes no value.
pub struct Aligned<T> {
    buf: Vec<T>,
    start: usize,
    len: usize,
}

/// The colour of the next large [`Aligned`] buffer, in lines.
static NEXT_COLOUR: AtomicUsize = AtomicUsize::new(0);

impl<T: Copy> Aligned<T> {
    /// Bytes of a cache line.
    const LINE: usize = 64;

    /// Bytes of a page.
    const PAGE: usize = 4096;

    /// Lines between the colours of successive large buffers (prime to the
    /// 64 lines of a page, so the first 64 buffers all differ).
    pub const COLOUR_STEP: usize = 11;

    /// `len` copies of `value`; a buffer of a page or more takes the next
    /// colour.
    pub fn filled(value: T, len: usize) -> Self {
        let large = len * std::mem::size_of::<T>() >= Self::PAGE;
        let colour = large.then(|| NEXT_COLOUR.fetch_add(Self::COLOUR_STEP, Ordering::Relaxed));
        Self::filled_at(value, len, colour)
    }

    /// `len` copies of `value`, starting on a cache line, and with a
    /// `colour` on line `colour mod 64` of its page.
    fn filled_at(value: T, len: usize, colour: Option<usize>) -> Self {
        let size = std::mem::size_of::<T>().max(1);
        let colour = colour.filter(|_| Self::LINE % size == 0);
        let spare = if colour.is_some() {
            Self::PAGE + Self::LINE
        } else {
            Self::LINE
        } / size;
        let buf = vec![value; len + spare];
        // `align_offset` may find no aligned element (a pointer off the
        // value's own alignment); the buffer then starts unaligned.
        let mut start = buf.as_ptr().align_offset(Self::LINE).min(spare);
        if let Some(colour) = colour.filter(|_| start < spare) {
            let lines = Self::PAGE / Self::LINE;
            let at = (buf.as_ptr() as usize + start * size) / Self::LINE % lines;
            start += (colour % lines + lines - at) % lines * (Self::LINE / size);
        }
        Aligned { buf, start, len }
    }

    /// A copy of `values`.
    pub fn from_slice(values: &[T]) -> Self {
        let Some(&first) = values.first() else {
            return Aligned {
                buf: Vec::new(),
                start: 0,
                len: 0,
            };
        };
        let mut out = Self::filled(first, values.len());
        out.copy_from_slice(values);
        out
    }
}

impl<T> std::ops::Deref for Aligned<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.buf[self.start..self.start + self.len]
    }
}

impl<T> std::ops::DerefMut for Aligned<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.buf[self.start..self.start + self.len]
    }
}

impl<'a, T> IntoIterator for &'a Aligned<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<'a, T> IntoIterator for &'a mut Aligned<T> {
    type Item = &'a mut T;
    type IntoIter = std::slice::IterMut<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter_mut()
    }
}

impl<T: Copy> Clone for Aligned<T> {
    /// A new buffer, aligned on its own (a clone of the `Vec` could start
    /// elsewhere in its line).
    fn clone(&self) -> Self {
        Self::from_slice(self)
    }
}

impl<T: std::fmt::Debug> std::fmt::Debug for Aligned<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        (**self).fmt(f)
    }
}

impl<T: PartialEq> PartialEq for Aligned<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

/// A vector field on the grid, stored as three component arrays (SoA),
/// each starting on a cache line ([`Aligned`]).
#[derive(Clone, Debug, PartialEq)]
pub struct VectorField {
    /// Components x, y, z, each of length `N³` in [`Grid::index`] order.
    pub comps: [Aligned<f64>; 3],
}

impl VectorField {
    /// A zero field on `grid`.
    pub fn zeros(grid: &Grid) -> Self {
        let c = grid.cell_count();
        VectorField {
            comps: [(); 3].map(|_| Aligned::filled(0.0, c)),
        }
    }

    /// Sets every component to zero (no allocation).
    pub fn fill_zero(&mut self) {
        for c in &mut self.comps {
            c.iter_mut().for_each(|v| *v = 0.0);
        }
    }

    /// `Σ |u|² ` over the cells (multiply by `½ ρ h³` for kinetic energy).
    ///
    /// Each component is summed in cell order, as `iter().sum()` would, but
    /// the three sums run in one loop: a sum is a chain of dependent adds,
    /// and three independent chains overlap (three times faster, the same
    /// bits).
    pub fn sum_squares(&self) -> f64 {
        let [x, y, z] = &self.comps;
        let (mut sx, mut sy, mut sz) = (0.0f64, 0.0f64, 0.0f64);
        for ((x, y), z) in x.iter().zip(y).zip(z) {
            sx += x * x;
            sy += y * y;
            sz += z * z;
        }
        [sx, sy, sz].iter().sum()
    }

    /// Largest `|u|` over the cells.
    pub fn max_norm(&self) -> f64 {
        let [x, y, z] = &self.comps;
        x.iter()
            .zip(y)
            .zip(z)
            .map(|((a, b), c)| a * a + b * b + c * c)
            .fold(0.0f64, f64::max)
            .sqrt()
    }

    /// Component sums `Σ u` (mean momentum times `N³ / ρ`).
    pub fn sums(&self) -> [f64; 3] {
        [
            self.comps[0].iter().sum(),
            self.comps[1].iter().sum(),
            self.comps[2].iter().sum(),
        ]
    }

    /// True when every value is finite.
    pub fn is_finite(&self) -> bool {
        self.comps.iter().all(|c| c.iter().all(|v| v.is_finite()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::lcg;

    #[test]
    fn sum_squares_is_bit_identical_to_summing_each_component_in_turn() {
        let g = Grid::new(8, 1.0);
        let mut u = VectorField::zeros(&g);
        let mut seed = 9;
        // Components of very different sizes, so that any other order or
        // grouping of the adds shows in the last bits.
        for (c, size) in u.comps.iter_mut().zip([1e3, 1.0, 1e-3]) {
            c.iter_mut()
                .for_each(|v| *v = (lcg(&mut seed) - 0.5) * size);
        }
        let reference: f64 = u
            .comps
            .iter()
            .map(|c| c.iter().map(|v| v * v).sum::<f64>())
            .sum();
        assert_eq!(u.sum_squares().to_bits(), reference.to_bits());
    }

    #[test]
    fn aligned_buffers_start_on_a_cache_line_and_clones_too() {
        for len in [0, 1, 7, 8, 4096, 1 << 18] {
            let a = Aligned::filled(1.5f64, len);
            assert_eq!(a.len(), len);
            assert!(a.iter().all(|&v| v == 1.5));
            let b = a.clone();
            assert_eq!(a, b);
            let c = Aligned::filled(rustfft::num_complex::Complex::new(1.0f64, 2.0), len);
            if len > 0 {
                assert_eq!(a.as_ptr() as usize % 64, 0, "len {len}");
                assert_eq!(b.as_ptr() as usize % 64, 0, "clone, len {len}");
                assert_eq!(c.as_ptr() as usize % 64, 0, "complex, len {len}");
            }
        }
        let v: Vec<f64> = (0..100).map(f64::from).collect();
        assert_eq!(&*Aligned::from_slice(&v), &v[..]);
    }

    #[test]
    fn a_coloured_buffer_starts_on_its_line_of_a_page() {
        for colour in [0, 1, 11, 63, 64 + 5] {
            let a = Aligned::filled_at(0.5f64, 1 << 12, Some(colour));
            assert_eq!(
                a.as_ptr() as usize % 4096,
                colour % 64 * 64,
                "colour {colour}"
            );
            assert_eq!(a.len(), 1 << 12);
            assert!(a.iter().all(|&v| v == 0.5));
            let c = Aligned::filled_at(
                rustfft::num_complex::Complex::new(1.0f64, 0.0),
                300,
                Some(colour),
            );
            assert_eq!(
                c.as_ptr() as usize % 4096,
                colour % 64 * 64,
                "complex, colour {colour}"
            );
        }
        // The components of a field take colours COLOUR_STEP lines apart
        // (other tests' buffers may take some in between, but not 64).
        let f = VectorField::zeros(&Grid::new(16, 1.0));
        let lines: Vec<usize> = f
            .comps
            .iter()
            .map(|c| c.as_ptr() as usize % 4096 / 64)
            .collect();
        assert!(
            lines[0] != lines[1] && lines[1] != lines[2] && lines[0] != lines[2],
            "{lines:?}"
        );
    }
}
