//! The rollouts' dense layers on AVX-512 or AVX2 + FMA: each layer's weights packed once per model
//! into 16-column panels (the last one 8 wide when no more are left), multiplied by a
//! register-blocked kernel that broadcasts the activations straight from their rows and fuses the
//! bias and the ReLU into its store: on AVX-512, up to 14 rows × two panels (28 of the 32
//! registers accumulate); on AVX2, 6 rows × one panel (12 × 8 columns on a half panel, which AVX-512 CPUs
//! run through the AVX2 code too).
//!
//! Why not `gemm` here: it packs both operands on every call; the rollouts multiply batches of
//! 100–250 rows by weights that do not change between decisions, so packing the weights once
//! leaves the FMA units as the limit (`benches/packed.rs` measures the kernels and `gemm` against
//! an FMA loop timed in the same round). [`Kernel::best`] picks the widest kernel the CPU has, at
//! run time; [`packed_layers_preferred`] whether the rollouts use the packed layers at all.
//!
//! Per row the sums run in input order, starting from the bias, one fused multiply-add per term,
//! in every SIMD kernel (the portable path rounds the same terms with a separate multiply and
//! add): the result of a row depends on the weights and that row alone, not on the batch it sits
//! in, and the AVX-512 and AVX2 kernels give the same bits.

/// Columns per panel: two 8-lane registers.
const NR: usize = 16;
/// Columns of the last panel when at most 8 are left (200 = 12 × 16 + 8): one register wide, so
/// that a 200-wide layer does not multiply 8 columns of zeros.
const HALF: usize = 8;
/// Panels start on a cache line, so that a panel row (16 × 4 bytes) is exactly one line.
const ALIGN_FLOATS: usize = 16;

/// The code that multiplies a [`PackedLayer`]: the fastest one the CPU has by default
/// ([`Kernel::best`]); the others for tests and benches ([`PackedLayer::forward_on`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// AVX-512F (with AVX2 + FMA for the half panels).
    Avx512,
    /// AVX2 + FMA.
    Avx2,
    /// Plain Rust loops: any CPU.
    Portable,
}

impl Kernel {
    /// The widest kernel this CPU runs (std caches the CPUID answers: a few atomic loads).
    pub fn best() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if avx2_fma() && std::arch::is_x86_feature_detected!("avx512f") {
                return Self::Avx512;
            }
            if avx2_fma() {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Self::Portable => true,
            Self::Avx2 => matches!(Self::best(), Self::Avx2 | Self::Avx512),
            Self::Avx512 => Self::best() == Self::Avx512,
        }
    }

    /// Every kernel this CPU runs, the best first.
    pub fn all_available() -> Vec<Self> {
        [Self::Avx512, Self::Avx2, Self::Portable].into_iter().filter(|k| k.available()).collect()
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Avx512 => "packed AVX-512",
            Self::Avx2 => "packed AVX2",
            Self::Portable => "packed portable",
        }
    }
}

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
    /// `rows × outputs`. Through [`Kernel::best`]: AVX-512 or AVX2 where the CPU has it, the
    /// portable loop elsewhere.
    pub fn forward(&self, x: &[f32], rows: usize, y: &mut [f32], relu: bool) {
        self.forward_with(Kernel::best(), x, self.inputs, &self.bias, rows, y, relu);
    }

    /// [`Self::forward`] through `kernel` (which the CPU must have: [`Kernel::available`]), for
    /// the tests and benches that compare the kernels.
    pub fn forward_on(&self, kernel: Kernel, x: &[f32], rows: usize, y: &mut [f32], relu: bool) {
        self.forward_with(kernel, x, self.inputs, &self.bias, rows, y, relu);
    }

    /// [`Self::forward_on`] with the rows of `x` `row_stride` ≥ inputs apart (the first `inputs`
    /// values of each are read) and `bias` (padded like [`Self::padded_bias`]) in place of the
    /// layer's: what a rollout uses to fold the inputs every row shares into the bias.
    #[allow(clippy::too_many_arguments)]
    pub fn forward_with(
        &self,
        kernel: Kernel,
        x: &[f32],
        row_stride: usize,
        bias: &[f32],
        rows: usize,
        y: &mut [f32],
        relu: bool,
    ) {
        self.check(x, row_stride, bias, rows, y);
        // A few cached atomic loads; what makes the unsafe calls below sound for any caller.
        assert!(kernel.available(), "packed layer: this CPU has no {}", kernel.name());
        match kernel {
            // SAFETY: the CPU has the kernel's features (asserted above); `check` bounded `x`,
            // `bias` and `y`.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { avx512::layer(self, x, row_stride, bias, rows, y, relu) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { avx2::layer(self, x, row_stride, bias, rows, y, relu) },
            _ => self.portable(x, row_stride, bias, rows, y, relu),
        }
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

/// Whether the rollouts should use [`PackedLayer`] rather than `gemm`: wherever the CPU has a SIMD
/// kernel (AVX2 + FMA, or AVX-512). Measured: AVX2 0.81–0.90× `gemm`'s decision time on a Zen 3;
/// AVX-512 1.28–1.31× `gemm`'s rate on one Zen 5 core (`benches/packed.rs`, where the AVX2 kernel
/// alone is 0.68×) and 0.79× its decision time (`docs/measurements/avx512-kernel-2026-12-24.md`).
/// Not measured on Sapphire Rapids, where the choice was `gemm` before this kernel existed.
pub fn packed_layers_preferred() -> bool {
    Kernel::best() != Kernel::Portable
}

/// The SIMD kernels: one generic block of R rows × V registers ([`simd::block`]) and one driver
/// ([`simd::rows`]), instantiated for AVX2's 8-lane and AVX-512's 16-lane registers ([`simd::Lanes`]).
/// Everything generic is `#[inline(always)]`, so that it is compiled inside the `#[target_feature]`
/// functions of each instruction set (`avx2::layer`, `avx512::layer`) with their registers.
#[cfg(target_arch = "x86_64")]
mod simd {
    use super::{NR, PackedLayer, panel_start};
    use std::arch::x86_64::*;

    /// The operations of one f32 register type that a block needs.
    pub(super) trait Lanes {
        type V: Copy;
        const WIDTH: usize;
        unsafe fn zero() -> Self::V;
        unsafe fn load(p: *const f32) -> Self::V;
        unsafe fn splat(p: *const f32) -> Self::V;
        unsafe fn fma(a: Self::V, b: Self::V, c: Self::V) -> Self::V;
        unsafe fn relu(a: Self::V) -> Self::V;
        /// The first `cols` ≤ WIDTH lanes of `a` to `p`; nothing past them is written.
        unsafe fn store(p: *mut f32, a: Self::V, cols: usize);
    }

    /// AVX2's 8-lane register (callers are compiled with `avx2,fma`).
    pub(super) struct Ymm;
    /// AVX-512's 16-lane register (callers are compiled with `avx512f`).
    pub(super) struct Zmm;

    /// The operations both register types spell alike, each with its own intrinsics.
    macro_rules! common {
        ($v:ty, $width:literal, $zero:ident, $load:ident, $set1:ident, $fma:ident, $max:ident) => {
            type V = $v;
            const WIDTH: usize = $width;
            #[inline(always)]
            unsafe fn zero() -> $v {
                unsafe { $zero() }
            }
            #[inline(always)]
            unsafe fn load(p: *const f32) -> $v {
                unsafe { $load(p) }
            }
            #[inline(always)]
            unsafe fn splat(p: *const f32) -> $v {
                unsafe { $set1(*p) }
            }
            #[inline(always)]
            unsafe fn fma(a: $v, b: $v, c: $v) -> $v {
                unsafe { $fma(a, b, c) }
            }
            #[inline(always)]
            unsafe fn relu(a: $v) -> $v {
                unsafe { $max(a, $zero()) }
            }
        };
    }

    // SAFETY (every method of both impls): the callers run on CPUs with the register's features
    // and pass pointers to at least WIDTH readable (`load`) or `cols` writable (`store`) floats.
    impl Lanes for Ymm {
        common!(__m256, 8, _mm256_setzero_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_fmadd_ps, _mm256_max_ps);
        #[inline(always)]
        unsafe fn store(p: *mut f32, a: __m256, cols: usize) {
            unsafe {
                if cols == 8 {
                    _mm256_storeu_ps(p, a);
                } else {
                    // Through a buffer that keeps the padding out of the next panel's columns.
                    let mut out = [0.0f32; 8];
                    _mm256_storeu_ps(out.as_mut_ptr(), a);
                    std::ptr::copy_nonoverlapping(out.as_ptr(), p, cols);
                }
            }
        }
    }

    impl Lanes for Zmm {
        common!(__m512, 16, _mm512_setzero_ps, _mm512_loadu_ps, _mm512_set1_ps, _mm512_fmadd_ps, _mm512_max_ps);
        #[inline(always)]
        unsafe fn store(p: *mut f32, a: __m512, cols: usize) {
            unsafe { _mm512_mask_storeu_ps(p, ((1u32 << cols) - 1) as __mmask16, a) }
        }
    }

    /// One block's operands: rows of `x` (`k` inputs each, `ldx` apart) times the weights of V
    /// registers, register v of input p at `w + v · per_register + p · per_input`, plus the bias
    /// (register v at `bias + v · WIDTH`), into `cols` columns of rows of `y` (`ldy` apart).
    #[derive(Clone, Copy)]
    pub(super) struct Operands {
        pub k: usize,
        pub x: *const f32,
        pub ldx: usize,
        pub w: *const f32,
        pub per_register: usize,
        pub per_input: usize,
        pub bias: *const f32,
        pub y: *mut f32,
        pub ldy: usize,
        pub cols: usize,
        pub relu: bool,
    }

    impl Operands {
        /// Every row of `x` and `y` from panel j of `l` on: the weights from the panel's start,
        /// `per_register` and `per_input` apart, the bias and the output columns from j × 16,
        /// `cols` of them written.
        ///
        /// # Safety
        /// j is a panel of `l`; `x`, `bias` and `y` passed `PackedLayer::check`.
        #[allow(clippy::too_many_arguments)]
        #[inline(always)]
        pub unsafe fn of_panel(
            l: &PackedLayer,
            j: usize,
            (x, ldx): (&[f32], usize),
            bias: &[f32],
            y: &mut [f32],
            relu: bool,
            (per_register, per_input): (usize, usize),
            cols: usize,
        ) -> Self {
            // SAFETY: the offsets of panel j's start and of column j × NR (the caller's bounds).
            unsafe {
                Self {
                    k: l.inputs,
                    x: x.as_ptr(),
                    ldx,
                    w: l.panels().as_ptr().add(panel_start(l.inputs, l.outputs, j)),
                    per_register,
                    per_input,
                    bias: bias.as_ptr().add(j * NR),
                    y: y.as_mut_ptr().add(j * NR),
                    ldy: l.outputs,
                    cols,
                    relu,
                }
            }
        }
    }

    /// R rows × V registers: the accumulators start at the bias and take one FMA per input, in
    /// input order; ReLU and the store of the `cols` ≤ V · WIDTH output columns at the end.
    #[inline(always)]
    pub(super) unsafe fn block<L: Lanes, const R: usize, const V: usize>(o: Operands) {
        // SAFETY: the caller's bounds (see `Operands`).
        unsafe {
            let mut start = [L::zero(); V];
            for (v, s) in start.iter_mut().enumerate() {
                *s = L::load(o.bias.add(L::WIDTH * v));
            }
            let mut acc = [start; R];
            for p in 0..o.k {
                let mut w = [L::zero(); V];
                for (v, w) in w.iter_mut().enumerate() {
                    *w = L::load(o.w.add(v * o.per_register + p * o.per_input));
                }
                for (r, acc) in acc.iter_mut().enumerate() {
                    let a = L::splat(o.x.add(r * o.ldx + p));
                    for (acc, &w) in acc.iter_mut().zip(&w) {
                        *acc = L::fma(a, w, *acc);
                    }
                }
            }
            for (r, acc) in acc.iter().enumerate() {
                for (v, &a) in acc.iter().enumerate() {
                    let c = o.cols.saturating_sub(L::WIDTH * v).min(L::WIDTH);
                    if c > 0 {
                        L::store(o.y.add(r * o.ldy + L::WIDTH * v), if o.relu { L::relu(a) } else { a }, c);
                    }
                }
            }
        }
    }

    /// Every one of `rows` rows through `block(r, operands)`, in the fewest blocks of at most
    /// `max` rows, as even as they go.
    #[inline(always)]
    pub(super) unsafe fn rows(rows: usize, max: usize, o: Operands, block: impl Fn(usize, Operands)) {
        let mut i = 0;
        for r in balanced_blocks(rows, max) {
            // SAFETY: rows i … i + r − 1 lie inside the caller's bounds.
            let (x, y) = unsafe { (o.x.add(i * o.ldx), o.y.add(i * o.ldy)) };
            block(r, Operands { x, y, ..o });
            i += r;
        }
    }

    /// The sizes of the fewest blocks of at most `max` rows that cover `rows`, as even as they
    /// go (100 rows in blocks of 14: 13, 13, 13, 13, 12, 12, 12, 12, not 7 × 14 and a block of 2,
    /// whose two rows would load every weight for 4 FMAs).
    pub(super) fn balanced_blocks(rows: usize, max: usize) -> impl Iterator<Item = usize> {
        let blocks = rows.div_ceil(max);
        (0..blocks).map(move |b| rows / blocks + usize::from(b < rows % blocks))
    }

    /// `simd::block::<$lanes, R, $v>($o)` for the block's row count `$r` (one arm per count).
    macro_rules! block_of {
        ($lanes:ty, $v:literal, $r:expr, $o:expr, [$($n:literal),*]) => {
            match $r {
                $($n => $crate::kernel::simd::block::<$lanes, $n, $v>($o),)*
                r => unreachable!("a block of {r} rows"),
            }
        };
    }
    pub(super) use block_of;
}

/// AVX2 + FMA: one 16-column panel at a time (a panel of 200 inputs is 12.8 KB and stays in L1
/// while every block of rows passes it), as two 8-lane registers in blocks of up to 6 rows (12
/// accumulators + 2 weight registers + 1 broadcast of the 16), a half panel as one register in
/// blocks of up to 12.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::simd::{self, Operands, Ymm, block_of};
    use super::{HALF, NR, PackedLayer, panel_width};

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
        for j in 0..l.outputs.div_ceil(NR) {
            // SAFETY: the caller's bounds; j is a panel of the layer.
            unsafe { panel(l, j, x, ldx, bias, rows, y, relu) };
        }
    }

    /// Every row through panel j.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn panel(
        l: &PackedLayer,
        j: usize,
        x: &[f32],
        ldx: usize,
        bias: &[f32],
        rows: usize,
        y: &mut [f32],
        relu: bool,
    ) {
        let n = l.outputs;
        let width = panel_width(n, j);
        // SAFETY (the offsets and every block): panel j holds k × width values and the bias NR
        // from j × NR; rows of x (k values each, ldx apart) and of y (n values from column j × NR,
        // `cols` of them written) lie inside the slices `check` bounded.
        unsafe {
            let o = Operands::of_panel(l, j, (x, ldx), bias, y, relu, (8, width), (n - j * NR).min(width));
            if width == HALF {
                simd::rows(rows, 12, o, |r, o| block_of!(Ymm, 1, r, o, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]));
            } else {
                simd::rows(rows, 6, o, |r, o| block_of!(Ymm, 2, r, o, [1, 2, 3, 4, 5, 6]));
            }
        }
    }
}

/// AVX-512: the whole panels two at a time (two 12.8 KB panels of 200 inputs stay in L1 while
/// every block of rows passes them) in blocks of up to 14 rows (28 accumulators + 2 weight
/// registers + 1 broadcast of the 32: each input loads 2 weight vectors and broadcasts 14
/// activations for 28 FMAs), a lone whole panel in blocks of up to 28, a half panel through the
/// AVX2 code (the CPU has AVX2 too). Partial panels are stored with a lane mask.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::simd::{self, Operands, Zmm, block_of};
    use super::{HALF, NR, PackedLayer, avx2, panel_width};

    #[target_feature(enable = "avx512f,avx2,fma")]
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
        let panels = n.div_ceil(NR);
        let whole = if panel_width(n, panels - 1) == HALF { panels - 1 } else { panels };
        let mut j = 0;
        while j < whole {
            // SAFETY (the offsets and every block): whole panels j (and j + 1) hold k × NR values
            // each, back to back, and the bias NR each from j × NR; rows of x (k values each, ldx
            // apart) and of y (n values from column j × NR, `cols` of them written) lie inside
            // the slices `check` bounded.
            unsafe {
                let pair = j + 1 < whole;
                let cols = (n - j * NR).min(if pair { 2 * NR } else { NR });
                let o = Operands::of_panel(l, j, (x, ldx), bias, y, relu, (k * NR, NR), cols);
                if pair {
                    simd::rows(rows, 14, o, |r, o| {
                        block_of!(Zmm, 2, r, o, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14])
                    });
                } else {
                    simd::rows(rows, 28, o, |r, o| {
                        block_of!(
                            Zmm,
                            1,
                            r,
                            o,
                            [
                                1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24,
                                25, 26, 27, 28
                            ]
                        )
                    });
                }
                j += if pair { 2 } else { 1 };
            }
        }
        if whole < panels {
            // SAFETY: as above; the CPU has AVX2 and FMA (this function's features).
            unsafe { avx2::panel(l, whole, x, ldx, bias, rows, y, relu) };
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
    fn every_shape_and_remainder_matches_a_naive_product_on_every_kernel() {
        // Rows across the 6-, 12- and 24-row blocks and their remainders; columns across whole,
        // paired, lone, half and partial panels; inputs from 1 to past a cache line; with and
        // without ReLU; every kernel this CPU runs.
        let kernels = Kernel::all_available();
        assert_eq!(kernels[0], Kernel::best());
        for rows in [1, 2, 5, 6, 7, 11, 12, 13, 23, 24, 25, 37, 100] {
            for n in [1, 7, 8, 9, 15, 16, 17, 24, 25, 32, 33, 40, 41, 48, 56, 200] {
                for k in [1, 3, 16, 47, 200] {
                    let x = values(rows * k, 1);
                    let w = values(k * n, 2);
                    let b = values(n, 3);
                    let layer = PackedLayer::pack(&w, &b, k, n);
                    for relu in [false, true] {
                        let want = naive(&x, &w, &b, rows, k, n, relu);
                        let tol = 1e-5 * (k as f64 + 1.0) * 2.0;
                        for &kernel in &kernels {
                            // A sentinel after the output: nothing past rows × n is written.
                            let mut got = vec![7.0f32; rows * n + 3];
                            layer.forward_on(kernel, &x, rows, &mut got, relu);
                            for (i, &v) in want.iter().enumerate() {
                                assert!(
                                    (got[i] as f64 - v).abs() <= tol,
                                    "{} {rows}×{k}×{n} relu {relu} [{i}]: {} vs {v}",
                                    kernel.name(),
                                    got[i]
                                );
                            }
                            assert_eq!(&got[rows * n..], &[7.0; 3], "{} {rows}×{k}×{n}: wrote past", kernel.name());
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_simd_kernels_give_the_same_bits() {
        // Both sum each row from the bias in input order with one FMA per term: a recording
        // made on an AVX-512 CPU replays bit for bit on an AVX2 one. Only checkable where the
        // CPU has AVX-512.
        if !Kernel::Avx512.available() {
            eprintln!("no AVX-512 on this CPU: nothing to compare");
            return;
        }
        for (rows, k, n) in [(100, 35, 200), (125, 200, 200), (37, 200, 25), (13, 47, 41)] {
            let layer = PackedLayer::pack(&values(k * n, 10), &values(n, 11), k, n);
            let x = values(rows * k, 12);
            let (mut wide, mut narrow) = (vec![0.0f32; rows * n], vec![0.0f32; rows * n]);
            layer.forward_on(Kernel::Avx512, &x, rows, &mut wide, true);
            layer.forward_on(Kernel::Avx2, &x, rows, &mut narrow, true);
            assert_eq!(wide, narrow, "{rows}×{k}×{n}");
        }
    }

    #[test]
    fn the_kernels_offered_are_the_cpus_and_the_others_are_refused() {
        #[cfg(target_arch = "x86_64")]
        {
            let fma = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
            assert_eq!(Kernel::Avx2.available(), fma);
            assert_eq!(Kernel::Avx512.available(), fma && is_x86_feature_detected!("avx512f"));
        }
        assert!(Kernel::Portable.available());
        let layer = PackedLayer::pack(&[1.0; 6], &[0.5; 3], 2, 3);
        for kernel in [Kernel::Avx512, Kernel::Avx2].into_iter().filter(|k| !k.available()) {
            let caught = std::panic::catch_unwind(|| layer.forward_on(kernel, &[1.0, 2.0], 1, &mut [0.0; 3], false));
            assert!(caught.is_err(), "{} ran on a CPU without it", kernel.name());
        }
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn balanced_blocks_cover_the_rows_evenly_within_the_registers() {
        for max in [14, 28] {
            for rows in 0..200 {
                let blocks: Vec<usize> = simd::balanced_blocks(rows, max).collect();
                assert_eq!(blocks.iter().sum::<usize>(), rows, "{rows} rows, blocks of {max}");
                assert_eq!(blocks.len(), rows.div_ceil(max), "{rows} rows: not the fewest blocks");
                let (lo, hi) = (blocks.iter().min().copied().unwrap_or(0), blocks.iter().max().copied().unwrap_or(0));
                assert!(hi <= max && hi - lo <= 1, "{rows} rows: {blocks:?}");
            }
        }
        assert_eq!(simd::balanced_blocks(100, 14).collect::<Vec<_>>(), [13, 13, 13, 13, 12, 12, 12, 12]);
    }

    #[test]
    fn a_row_gives_the_same_bits_in_any_batch() {
        // The planner's determinism: a sample's rollout may not depend on how many rows share
        // its batch or where it sits in it (which block, of which size, or a remainder).
        let (k, n, total) = (47, 200, 40);
        let w = values(k * n, 4);
        let b = values(n, 5);
        let layer = PackedLayer::pack(&w, &b, k, n);
        let x = values(total * k, 6);
        let mut all = vec![0.0f32; total * n];
        layer.forward(&x, total, &mut all, true);
        for start in 0..total {
            for rows in 1..=(total - start) {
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
        layer.forward_on(Kernel::Portable, &[], 0, &mut y, true);
    }
}
