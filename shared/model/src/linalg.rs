//! Strided f32 matrix views and the one general matrix product the dense layers use (training,
//! and inference where the packed kernel of `kernel` is not the CPU's preferred path).
//!
//! The product is `gemm` 0.19 (feature `x86-v4`), single-threaded: the callers split work across
//! cores themselves (members in training, sample halves in rollouts), which the shared performance
//! notes measured as 1.8–1.95× on two cores against 1.05–1.45× for the libraries' own threading.
//! `benches/gemm.rs` keeps the comparison with `matrixmultiply` and `faer` that justifies the choice.
//!
//! Transposes are free: a view is any (rows, cols, row stride, column stride) over a slice.
//! Single-threaded gemm is deterministic for the same shapes and strides on the same machine.

use gemm::Parallelism;

/// A read-only strided view of a row-major (or transposed) f32 matrix.
#[derive(Debug, Clone, Copy)]
pub struct MatRef<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major `rows × cols` matrix stored in the first `rows * cols` values of `data`.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols, 1)
    }

    /// The transpose of the row-major `cols × rows` matrix in `data`, as a `rows × cols` view.
    pub fn transposed(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, 1, rows)
    }

    fn strided(data: &'a [f32], rows: usize, cols: usize, row_stride: usize, col_stride: usize) -> Self {
        // An internal invariant (shapes come from this crate, not from outside input): a wrong view
        // would read out of bounds in the unsafe product below, so it is checked in release too.
        assert!(
            rows == 0 || cols == 0 || (rows - 1) * row_stride + (cols - 1) * col_stride < data.len(),
            "matrix view {rows}×{cols} (strides {row_stride}, {col_stride}) exceeds its {} values",
            data.len()
        );
        Self { data, rows, cols, row_stride, col_stride }
    }

    pub fn rows(&self) -> usize {
        self.rows
    }
    pub fn cols(&self) -> usize {
        self.cols
    }
}

/// `dst = lhs · rhs` (or `dst += lhs · rhs` with `accumulate`), `dst` row-major `m × n`.
pub fn matmul(dst: &mut [f32], lhs: MatRef<'_>, rhs: MatRef<'_>, accumulate: bool) {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    assert_eq!(rhs.rows, k, "matrix product: inner dimensions {k} and {} differ", rhs.rows);
    assert!(dst.len() >= m * n, "matrix product: destination holds {} values, needs {}", dst.len(), m * n);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return;
    }
    // SAFETY: the views were bounds-checked at construction and `dst` holds `m * n` row-major
    // values; no view aliases `dst` (it is borrowed mutably here, the others immutably).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.col_stride as isize,
            lhs.row_stride as isize,
            rhs.data.as_ptr(),
            rhs.col_stride as isize,
            rhs.row_stride as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            Parallelism::None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: &[f32], b: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        let mut c = vec![0.0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0f64;
                for l in 0..k {
                    s += a[i * k + l] as f64 * b[l * n + j] as f64;
                }
                c[i * n + j] = s as f32;
            }
        }
        c
    }

    #[test]
    fn product_and_transposes_match_a_naive_product() {
        let (m, k, n) = (37, 19, 23);
        let a: Vec<f32> = (0..m * k).map(|i| ((i * 7 % 13) as f32 - 6.0) / 5.0).collect();
        let b: Vec<f32> = (0..k * n).map(|i| ((i * 5 % 11) as f32 - 5.0) / 3.0).collect();
        let want = naive(&a, &b, m, k, n);
        let mut c = vec![0.0; m * n];
        matmul(&mut c, MatRef::row_major(&a, m, k), MatRef::row_major(&b, k, n), false);
        for (x, y) in c.iter().zip(&want) {
            assert!((x - y).abs() < 1e-4, "{x} vs {y}");
        }
        // Accumulating adds the product again.
        matmul(&mut c, MatRef::row_major(&a, m, k), MatRef::row_major(&b, k, n), true);
        for (x, y) in c.iter().zip(&want) {
            assert!((x - 2.0 * y).abs() < 2e-4, "{x} vs 2×{y}");
        }
        // (Aᵀ)ᵀ·B with A stored transposed gives the same result.
        let mut at = vec![0.0; k * m];
        for i in 0..m {
            for l in 0..k {
                at[l * m + i] = a[i * k + l];
            }
        }
        matmul(&mut c, MatRef::transposed(&at, m, k), MatRef::row_major(&b, k, n), false);
        for (x, y) in c.iter().zip(&want) {
            assert!((x - y).abs() < 1e-4, "{x} vs {y}");
        }
    }

    #[test]
    #[should_panic(expected = "inner dimensions")]
    fn mismatched_shapes_are_refused() {
        let a = [0.0f32; 6];
        let mut c = [0.0f32; 4];
        matmul(&mut c, MatRef::row_major(&a, 2, 3), MatRef::row_major(&a, 2, 3), false);
    }
}
