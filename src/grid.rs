//! The periodic Eulerian grid and cell-centred vector fields (docs/method.md §1).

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

/// A vector field on the grid, stored as three component arrays (SoA).
#[derive(Clone, Debug, PartialEq)]
pub struct VectorField {
    /// Components x, y, z, each of length `N³` in [`Grid::index`] order.
    pub comps: [Vec<f64>; 3],
}

impl VectorField {
    /// A zero field on `grid`.
    pub fn zeros(grid: &Grid) -> Self {
        let c = grid.cell_count();
        VectorField {
            comps: [vec![0.0; c], vec![0.0; c], vec![0.0; c]],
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
}
