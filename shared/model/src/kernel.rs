//! The rollouts' dense layers on AVX2 + FMA: each layer's weights packed once per model into
//! 16-column panels (the last one 8 wide when no more are left), multiplied by a 6 × 16
//! register-blocked kernel (12 × 8 on a half panel) that broadcasts the activations straight from
//! their rows and fuses the bias and the ReLU into its store.
//!
//! Why not `gemm` here: its AVX2 path packs both operands on every call; the rollouts multiply
//! batches of 100–250 rows by weights that do not change between decisions, so packing the
//! weights once leaves the FMA units as the limit (`benches/packed.rs` measures both against an
//! FMA loop timed in the same round). On CPUs with AVX-512 the rollouts keep `gemm`'s AVX-512 kernels (measured on
//! Sapphire Rapids in the shared notes; this kernel has only been measured on AVX2 machines),
//! and without AVX2 they keep `gemm` as well: [`packed_layers_preferred`] decides, at run time.
//!
//! Per row the sums run in input order, starting from the bias, one fused multiply-add per term
//! (the portable path rounds the same terms with a separate multiply and add): the result of a
//! row depends on the weights and that row alone, not on the batch it sits in.

/// Columns per panel: two 8-lane registers.
const NR: usize = 16;
/// Rows per kernel call: 6 × 2 accumulators + 2 weight registers + 1 broadcast = 15 of AVX2's 16.
const MR: usize = 6;
/// Columns of the last panel when at most 8 are left (200 = 12 × 16 + 8): one register wide, so
/// that a 200-wide layer does not multiply 8 columns of zeros.
const HALF: usize = 8;
/// Rows per kernel call on a half panel: 12 accumulators + 1 weight register + 1 broadcast.
const MR_HALF: usize = 12;
/// Panels start on a cache line, so that a panel row (16 × 4 bytes) is exactly one line.
const ALIGN_FLOATS: usize = 16;

/// One dense layer `y = x · W + b` (ReLU optional), the weights in panels of [`NR`] columns (the
/// last one [`HALF`] wide when no more are left).
#[derive(Debug)]
pub struct PackedLayer {
    inputs: usize,
    outputs: usize,
    /// Storage; the panels start at `offset`, a 64-byte boundary for the address the vector had
    /// when packed (a clone re-aligns its own; the kernel's loads do not need it, only run faster).
    storage: Vec<f32>,
    offset: usize,
    /// The biases, zero-padded to whole panels.
    bias: Vec<f32>,
}

impl PackedLayer {
    /// Packs the row-major `inputs × outputs` weights and the `outputs` biases: panel j holds
    /// `W[p][16 j .. 16 j + w]` for p = 0 … inputs − 1 (w = 16, or 8 for a last panel of at most
    /// 8 columns), zero past the last output.
    pub fn pack(weights: &[f32], bias: &[f32], inputs: usize, outputs: usize) -> Self {
        assert_eq!(weights.len(), inputs * outputs, "packed layer: {inputs}×{outputs} weights expected");
        assert_eq!(bias.len(), outputs, "packed layer: {outputs} biases expected");
        assert!(inputs > 0 && outputs > 0, "packed layer: {inputs}×{outputs} has no weights");
        let panels = outputs.div_ceil(NR);
        let len = panel_start(inputs, outputs, panels);
        let (mut storage, offset) = aligned(len);
        let packed = &mut storage[offset..offset + len];
        for j in 0..panels {
            let (start, width) = (panel_start(inputs, outputs, j), panel_width(outputs, j));
            let cols = (outputs - j * NR).min(width);
            for (p, row) in packed[start..start + inputs * width].chunks_exact_mut(width).enumerate() {
                row[..cols].copy_from_slice(&weights[p * outputs + j * NR..p * outputs + j * NR + cols]);
            }
        }
        let mut padded = vec![0.0f32; padded_width(outputs)];
        padded[..outputs].copy_from_slice(bias);
        Self { inputs, outputs, storage, offset, bias: padded }
    }

    pub fn inputs(&self) -> usize {
        self.inputs
    }
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    fn panels(&self) -> &[f32] {
        let len = panel_start(self.inputs, self.outputs, self.outputs.div_ceil(NR));
        &self.storage[self.offset..self.offset + len]
    }

    /// The biases, zero-padded to whole panels (what [`Self::forward_with`] takes in their place).
    pub fn padded_bias(&self) -> &[f32] {
        &self.bias
    }

    /// `y = x · W + b`, then ReLU when `relu`: `x` row-major `rows × inputs`, `y` row-major
    /// `rows × outputs`. The AVX2 kernel where the CPU has it, the portable loop elsewhere.
    pub fn forward(&self, x: &[f32], rows: usize, y: &mut [f32], relu: bool) {
        self.forward_with(x, self.inputs, &self.bias, rows, y, relu);
    }

    /// [`Self::forward`] with the rows of `x` `row_stride` ≥ inputs apart (the first `inputs`
    /// values of each are read) and `bias` (padded like [`Self::padded_bias`]) in place of the
    /// layer's: what a rollout uses to fold the inputs every row shares into the bias.
    pub fn forward_with(&self, x: &[f32], row_stride: usize, bias: &[f32], rows: usize, y: &mut [f32], relu: bool) {
        self.check(x, row_stride, bias, rows, y);
        #[cfg(target_arch = "x86_64")]
        if avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA (checked above); `check` bounded `x`, `bias`, `y`.
            unsafe { avx2::layer(self, x, row_stride, bias, rows, y, relu) };
            return;
        }
        self.portable(x, row_stride, bias, rows, y, relu);
    }

    /// The same product without SIMD intrinsics (CPUs without AVX2, and the tests' reference).
    pub fn forward_portable(&self, x: &[f32], rows: usize, y: &mut [f32], relu: bool) {
        self.check(x, self.inputs, &self.bias, rows, y);
        self.portable(x, self.inputs, &self.bias, rows, y, relu);
    }

    fn portable(&self, x: &[f32], row_stride: usize, bias: &[f32], rows: usize, y: &mut [f32], relu: bool) {
        let (k, n) = (self.inputs, self.outputs);
        let panels = self.panels();
        for (r, yr) in y.chunks_exact_mut(n).take(rows).enumerate() {
            let xr = &x[r * row_stride..r * row_stride + k];
            for (c, out) in yr.iter_mut().enumerate() {
                let (j, w) = (c / NR, panel_width(n, c / NR));
                let panel = &panels[panel_start(k, n, j)..];
                let mut sum = bias[c];
                for (p, &xv) in xr.iter().enumerate() {
                    sum += xv * panel[p * w + c % NR];
                }
                *out = if relu { sum.max(0.0) } else { sum };
            }
        }
    }

    fn check(&self, x: &[f32], row_stride: usize, bias: &[f32], rows: usize, y: &[f32]) {
        // Internal invariant (shapes come from this crate): the kernel reads raw pointers.
        assert!(
            row_stride >= self.inputs,
            "packed layer: rows {row_stride} apart hold fewer than {} inputs",
            self.inputs
        );
        let needs = if rows == 0 { 0 } else { (rows - 1) * row_stride + self.inputs };
        assert!(x.len() >= needs, "packed layer: input holds {} values, needs {needs}", x.len());
        assert!(
            y.len() >= rows * self.outputs,
            "packed layer: output holds {} values, needs {}",
            y.len(),
            rows * self.outputs
        );
        assert_eq!(bias.len(), self.bias.len(), "packed layer: the bias is padded to {} values", self.bias.len());
    }
}

/// The length of a layer's bias padded to whole panels ([`PackedLayer::padded_bias`]): what a
/// buffer for a folded bias holds.
pub fn padded_width(outputs: usize) -> usize {
    outputs.div_ceil(NR) * NR
}

/// Zeros for `len` values starting on a 64-byte boundary: (storage, offset of the start).
fn aligned(len: usize) -> (Vec<f32>, usize) {
    let storage = vec![0.0f32; len + ALIGN_FLOATS];
    let offset = storage.as_ptr().align_offset(ALIGN_FLOATS * 4).min(ALIGN_FLOATS);
    (storage, offset)
}

impl Clone for PackedLayer {
    fn clone(&self) -> Self {
        let panels = self.panels();
        let (mut storage, offset) = aligned(panels.len());
        storage[offset..offset + panels.len()].copy_from_slice(panels);
        Self { inputs: self.inputs, outputs: self.outputs, storage, offset, bias: self.bias.clone() }
    }
}

impl PartialEq for PackedLayer {
    fn eq(&self, other: &Self) -> bool {
        (self.inputs, self.outputs) == (other.inputs, other.outputs)
            && self.panels() == other.panels()
            && self.bias == other.bias
    }
}

/// Columns stored in panel j of a layer with `outputs` columns.
fn panel_width(outputs: usize, j: usize) -> usize {
    if outputs - j * NR <= HALF { HALF } else { NR }
}

/// Where panel j starts (every panel before it is whole: only the last can be half).
fn panel_start(inputs: usize, outputs: usize, j: usize) -> usize {
    if j == outputs.div_ceil(NR) {
        (0..j).map(|i| panel_width(outputs, i)).sum::<usize>() * inputs
    } else {
        j * inputs * NR
    }
}

#[cfg(target_arch = "x86_64")]
fn avx2_fma() -> bool {
    // std caches the CPUID answer: this is an atomic load.
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// Whether the rollouts should use [`PackedLayer`] rather than `gemm`: on x86-64 CPUs with AVX2
/// and FMA but without AVX-512 (where `gemm`'s AVX-512 kernels are the measured choice).
pub fn packed_layers_preferred() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        avx2_fma() && !std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{HALF, MR, MR_HALF, NR, PackedLayer, panel_start, panel_width};
    use std::arch::x86_64::*;

    /// Calls `block::<R, V>` for the `$rem` rows left after the whole blocks (one arm per count).
    macro_rules! remainder {
        ($rem:expr, $v:literal, [$($r:literal),*], $args:tt) => {
            match $rem {
                $($r => block::<$r, $v> $args,)*
                _ => {}
            }
        };
    }

    /// Panel by panel (a panel of 200 inputs is 12.8 KB and stays in L1 while every block of
    /// rows passes it), blocks of [`MR`] rows (of [`MR_HALF`] on a half panel), then the rows left.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn layer(
        l: &PackedLayer,
        x: &[f32],
        ldx: usize,
        bias: &[f32],
        rows: usize,
        y: &mut [f32],
        relu: bool,
    ) {
        let (k, n) = (l.inputs, l.outputs);
        let panels = l.panels().as_ptr();
        let (xp, yp) = (x.as_ptr(), y.as_mut_ptr());
        for j in 0..n.div_ceil(NR) {
            // SAFETY (all pointer offsets below): panel j holds k × width values and the bias NR
            // from j × NR; rows i … i + R − 1 of x (k values each, ldx apart) and of y (n values
            // from column j × NR, `cols` of them written) lie inside the slices `check` bounded.
            unsafe {
                let panel = panels.add(panel_start(k, n, j));
                let bias = bias.as_ptr().add(j * NR);
                let cols = (n - j * NR).min(NR);
                let at = |i: usize| (xp.add(i * ldx), yp.add(i * n + j * NR));
                let mut i = 0;
                if panel_width(n, j) == HALF {
                    while i + MR_HALF <= rows {
                        let (xi, yi) = at(i);
                        block::<MR_HALF, 1>(k, xi, ldx, panel, bias, yi, n, cols, relu);
                        i += MR_HALF;
                    }
                    let (xi, yi) = at(i);
                    remainder!(
                        rows - i,
                        1,
                        [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11],
                        (k, xi, ldx, panel, bias, yi, n, cols, relu)
                    );
                } else {
                    while i + MR <= rows {
                        let (xi, yi) = at(i);
                        block::<MR, 2>(k, xi, ldx, panel, bias, yi, n, cols, relu);
                        i += MR;
                    }
                    let (xi, yi) = at(i);
                    remainder!(rows - i, 2, [1, 2, 3, 4, 5], (k, xi, ldx, panel, bias, yi, n, cols, relu));
                }
            }
        }
    }

    /// R rows × one panel of V registers (8 columns each): the accumulators start at the bias and
    /// take one FMA per input; ReLU and the store (of `cols` ≤ 8 V columns) at the end.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn block<const R: usize, const V: usize>(
        k: usize,
        x: *const f32,
        ldx: usize,
        panel: *const f32,
        bias: *const f32,
        y: *mut f32,
        ldy: usize,
        cols: usize,
        relu: bool,
    ) {
        // SAFETY: the caller's bounds (see `layer`).
        unsafe {
            let mut start = [_mm256_setzero_ps(); V];
            for (v, s) in start.iter_mut().enumerate() {
                *s = _mm256_loadu_ps(bias.add(8 * v));
            }
            let mut acc = [start; R];
            for p in 0..k {
                let mut w = [_mm256_setzero_ps(); V];
                for (v, w) in w.iter_mut().enumerate() {
                    *w = _mm256_loadu_ps(panel.add(p * 8 * V + 8 * v));
                }
                for (r, acc) in acc.iter_mut().enumerate() {
                    let a = _mm256_broadcast_ss(&*x.add(r * ldx + p));
                    for (acc, &w) in acc.iter_mut().zip(&w) {
                        *acc = _mm256_fmadd_ps(a, w, *acc);
                    }
                }
            }
            for (r, acc) in acc.iter().enumerate() {
                // Straight into the row when the panel's columns are all outputs, else through a
                // buffer that keeps the padding out of the next panel's columns.
                let mut out = [0.0f32; NR];
                let whole = cols == 8 * V;
                let dst = if whole { y.add(r * ldy) } else { out.as_mut_ptr() };
                for (v, &a) in acc.iter().enumerate() {
                    let a = if relu { _mm256_max_ps(a, _mm256_setzero_ps()) } else { a };
                    _mm256_storeu_ps(dst.add(8 * v), a);
                }
                if !whole {
                    std::ptr::copy_nonoverlapping(out.as_ptr(), y.add(r * ldy), cols);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(x: &[f32], w: &[f32], b: &[f32], rows: usize, k: usize, n: usize, relu: bool) -> Vec<f64> {
        let mut y = vec![0.0f64; rows * n];
        for r in 0..rows {
            for c in 0..n {
                let mut s = b[c] as f64;
                for p in 0..k {
                    s += x[r * k + p] as f64 * w[p * n + c] as f64;
                }
                y[r * n + c] = if relu { s.max(0.0) } else { s };
            }
        }
        y
    }

    fn values(len: usize, salt: usize) -> Vec<f32> {
        (0..len).map(|i| (((i * 37 + salt * 11) % 101) as f32 - 50.0) / 40.0).collect()
    }

    #[test]
    fn every_shape_and_remainder_matches_a_naive_product() {
        // Rows across the 6- and 12-row blocks and their remainders, columns across whole, half and partial
        // panels, inputs from 1 to past a cache line; with and without ReLU.
        for rows in [1, 2, 5, 6, 7, 11, 12, 13, 25, 100] {
            for n in [1, 7, 8, 9, 15, 16, 17, 24, 25, 33, 200] {
                for k in [1, 3, 16, 47, 200] {
                    let x = values(rows * k, 1);
                    let w = values(k * n, 2);
                    let b = values(n, 3);
                    let layer = PackedLayer::pack(&w, &b, k, n);
                    for relu in [false, true] {
                        let want = naive(&x, &w, &b, rows, k, n, relu);
                        // A sentinel after the output: nothing past rows × n is written.
                        let mut fast = vec![7.0f32; rows * n + 3];
                        let mut portable = vec![7.0f32; rows * n + 3];
                        layer.forward(&x, rows, &mut fast, relu);
                        layer.forward_portable(&x, rows, &mut portable, relu);
                        let tol = 1e-5 * (k as f64 + 1.0) * 2.0;
                        for (i, &v) in want.iter().enumerate() {
                            assert!(
                                (fast[i] as f64 - v).abs() <= tol,
                                "{rows}×{k}×{n} relu {relu} [{i}]: {} vs {v}",
                                fast[i]
                            );
                            assert!((portable[i] as f64 - v).abs() <= tol, "portable {rows}×{k}×{n} [{i}]");
                        }
                        assert_eq!(&fast[rows * n..], &[7.0; 3], "{rows}×{k}×{n}: wrote past the output");
                        assert_eq!(&portable[rows * n..], &[7.0; 3]);
                    }
                }
            }
        }
    }

    #[test]
    fn a_row_gives_the_same_bits_in_any_batch() {
        // The planner's determinism: a sample's rollout may not depend on how many rows share
        // its batch or where it sits in it (a 6-row block or a remainder).
        let (k, n) = (47, 200);
        let w = values(k * n, 4);
        let b = values(n, 5);
        let layer = PackedLayer::pack(&w, &b, k, n);
        let x = values(13 * k, 6);
        let mut all = vec![0.0f32; 13 * n];
        layer.forward(&x, 13, &mut all, true);
        for start in 0..13 {
            for rows in 1..=(13 - start) {
                let mut part = vec![0.0f32; rows * n];
                layer.forward(&x[start * k..(start + rows) * k], rows, &mut part, true);
                assert_eq!(part, all[start * n..(start + rows) * n], "rows {start}..{}", start + rows);
            }
        }
    }

    #[test]
    fn a_clone_computes_the_same_wherever_it_lands() {
        // A clone's vector lands at another address: it re-aligns its own panels (the original's
        // offset would not be a 64-byte boundary there) and gives the same bits.
        let (k, n, rows) = (35, 200, 13);
        let layer = PackedLayer::pack(&values(k * n, 7), &values(n, 8), k, n);
        let x = values(rows * k, 9);
        let mut want = vec![0.0f32; rows * n];
        layer.forward(&x, rows, &mut want, true);
        let mut keep = Vec::new();
        for i in 0..16 {
            // Allocations of odd sizes in between move the clones around.
            keep.push(vec![0u8; 4 * i + 1]);
            let copy = layer.clone();
            assert_eq!(copy, layer);
            assert_eq!(copy.panels().as_ptr().align_offset(64), 0, "clone {i} is not on a cache line");
            let mut got = vec![0.0f32; rows * n];
            copy.forward(&x, rows, &mut got, true);
            assert_eq!(got, want, "clone {i}");
        }
    }

    #[test]
    fn zero_rows_write_nothing() {
        let layer = PackedLayer::pack(&[1.0; 6], &[0.5; 3], 2, 3);
        let mut y: [f32; 0] = [];
        layer.forward(&[], 0, &mut y, true);
        layer.forward_portable(&[], 0, &mut y, true);
    }
}
