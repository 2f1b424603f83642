//! The eigen-decomposition of a small symmetric matrix by cyclic Jacobi
//! rotations: the helix fit's 3×3 covariance, the rigid motion's 3×3
//! inertia and the rest rule's 4×4 superposition matrix. Each caller says
//! when a sweep has converged and which pivots are too small to rotate.

/// The eigenvalues of the symmetric `a` and its eigenvectors (the columns
/// of the second, `v[row][col]`): sweeps over the pivots `(p, q)`,
/// `p < q`, in order, at most 50, until `converged(a)` holds before a
/// sweep; a pivot with `|a_pq| < negligible` is skipped (`f64::from_bits(1)`,
/// the smallest positive number, skips exact zeros only).
pub fn symmetric_eigen<const N: usize>(
    mut a: [[f64; N]; N],
    converged: impl Fn(&[[f64; N]; N]) -> bool,
    negligible: f64,
) -> ([f64; N], [[f64; N]; N]) {
    let mut v = [[0.0; N]; N];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _ in 0..50 {
        if converged(&a) {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                if a[p][q].abs() < negligible {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = if theta == 0.0 {
                    1.0
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (kp, kq) = (row[p], row[q]);
                    row[p] = c * kp - s * kq;
                    row[q] = s * kp + c * kq;
                }
                let (row_p, row_q) = (a[p], a[q]);
                for k in 0..N {
                    let (pk, qk) = (row_p[k], row_q[k]);
                    a[p][k] = c * pk - s * qk;
                    a[q][k] = s * pk + c * qk;
                }
                for row in v.iter_mut() {
                    let (kp, kq) = (row[p], row[q]);
                    row[p] = c * kp - s * kq;
                    row[q] = s * kp + c * kq;
                }
            }
        }
    }
    (std::array::from_fn(|i| a[i][i]), v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonalizes_a_symmetric_matrix_with_orthonormal_vectors() {
        let a = [
            [4.0, 1.0, -2.0, 0.5],
            [1.0, 3.0, 0.25, 1.0],
            [-2.0, 0.25, 5.0, -1.5],
            [0.5, 1.0, -1.5, 2.0],
        ];
        let converged = |m: &[[f64; 4]; 4]| {
            (0..4)
                .flat_map(|p| (p + 1..4).map(move |q| (p, q)))
                .all(|(p, q)| m[p][q].abs() < 1e-15)
        };
        let (values, v) = symmetric_eigen(a, converged, f64::from_bits(1));
        for i in 0..4 {
            for j in 0..4 {
                // A v_j = λ_j v_j, and the v_j orthonormal.
                let av: f64 = (0..4).map(|k| a[i][k] * v[k][j]).sum();
                assert!((av - values[j] * v[i][j]).abs() < 1e-12, "{i} {j}");
                let dot: f64 = (0..4).map(|k| v[k][i] * v[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-12, "{i} {j}");
            }
        }
        let trace: f64 = (0..4).map(|i| a[i][i]).sum();
        assert!((values.iter().sum::<f64>() - trace).abs() < 1e-12);
    }
}
