//! The Fourier symbols of the grid's difference operators, per axis index
//! `m` (docs/method.md §4 step 3), shared by the fluid solvers.

use crate::grid::Grid;
use std::f64::consts::PI;

/// The central difference `D0`: `sin(2π m / N) / h`, exactly 0 at
/// `m = 0, N/2`.
pub fn gradient(grid: &Grid) -> Vec<f64> {
    let n = grid.n;
    (0..n)
        .map(|m| {
            if m == 0 || 2 * m == n {
                0.0
            } else {
                (2.0 * PI * m as f64 / n as f64).sin() / grid.h
            }
        })
        .collect()
}

/// The 7-point Laplacian `L_h` along one axis: `-(4/h²) sin²(π m / N)`.
pub fn laplacian(grid: &Grid) -> Vec<f64> {
    let n = grid.n;
    (0..n)
        .map(|m| -4.0 / (grid.h * grid.h) * (PI * m as f64 / n as f64).sin().powi(2))
        .collect()
}
