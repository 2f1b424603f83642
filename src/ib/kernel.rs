//! Peskin's four-point kernel scaled by the rod radius `c` (docs/method.md §3, paper eq. 18).

/// Peskin's four-point function `φ(r)`, support `|r| < 2` (paper eq. 18).
#[inline]
pub fn phi4(r: f64) -> f64 {
    let r = r.abs();
    if r <= 1.0 {
        (3.0 - 2.0 * r + (1.0 + 4.0 * r - 4.0 * r * r).sqrt()) / 8.0
    } else if r < 2.0 {
        (5.0 - 2.0 * r - (-7.0 + 12.0 * r - 4.0 * r * r).max(0.0).sqrt()) / 8.0
    } else {
        0.0
    }
}

/// The smoothed delta `δ_c(x) = φ(x1/c) φ(x2/c) φ(x3/c) / c³` with `c` an integer
/// multiple of the mesh width.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kernel {
    /// `c / h`, the width in mesh cells, a positive integer.
    pub width_cells: usize,
    /// `c` in cm.
    pub width: f64,
}

impl Kernel {
    /// A kernel of width `width_cells · h`.
    pub fn new(width_cells: usize, h: f64) -> Self {
        debug_assert!(width_cells >= 1);
        Kernel {
            width_cells,
            width: width_cells as f64 * h,
        }
    }

    /// Grid points per axis with a non-zero weight, `4c/h`.
    pub fn support(&self) -> usize {
        4 * self.width_cells
    }

    /// Points per axis of the stencil used for the kernel and its centred
    /// difference: the support plus one on each side.
    pub fn stencil(&self) -> usize {
        self.support() + 2
    }

    /// The 1D factor `φ(x/c)/c`.
    #[inline]
    pub fn weight_1d(&self, x: f64) -> f64 {
        phi4(x / self.width) / self.width
    }
}
