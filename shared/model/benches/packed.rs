//! The rollouts' network on one core: `gemm` 0.19 (`Mlp::forward`) against the packed kernels
//! this CPU has (`PackedMlp::forward`, `src/kernel.rs`: AVX-512, AVX2), on the batch sizes the
//! rollouts' shares have (100: a 200-sample iteration of the converged MPPI in two shares; 125:
//! the paper's 1000 samples in eight), through 49 → 200 → 200 → 25 (5 zones, the time of day
//! among the inputs). Rounds rotate the paths' order (A B C, B C A, …) so that the host's load
//! falls on all alike, and each round also times a register-resident FMA loop on the same core,
//! as wide as the widest kernel: the figures are given as a fraction of that peak, measured in the
//! same run.
//!
//! `cargo bench -p mb2c-model --bench packed [-- --rounds N] [-- --batches 100,125]`
//!
//! Prints per batch size and path: the median and min–max over the rounds of GFLOP/s and of the
//! fraction of the round's FMA peak, then the ratio of each packed path's median to `gemm`'s.
//! GFLOP/s count the network's nominal 2 × 54 800 FLOP per row for every path, although the
//! packed ones fold the 14 inputs every row of a rollout shares (the environment) into the bias
//! once per batch and so multiply 35 of the 49 per row.

use mb2c_model::kernel::Kernel;
use mb2c_model::{Mlp, MlpShape, Workspace};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Instant;

/// Forward passes per timing (about 10 ms at 100 rows on a Zen 3 core).
const REPEAT: usize = 400;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// FP32 GFLOP/s of a loop of independent fused multiply-adds held in registers (the same
/// measurement as the project's `fma-peak`, one thread), 16 lanes wide where the CPU has
/// AVX-512, else 8; 0 where it has no AVX2 + FMA.
fn fma_peak() -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if Kernel::Avx512.available() {
            // SAFETY: the CPU has AVX-512F.
            return unsafe { fma_loop_512() };
        }
        if Kernel::Avx2.available() {
            // SAFETY: the CPU has AVX2 and FMA.
            return unsafe { fma_loop() };
        }
    }
    0.0
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_loop() -> f64 {
    use std::arch::x86_64::*;
    const ITERS: usize = 20_000_000;
    let mut acc = [_mm256_set1_ps(0.0); 12];
    let a = _mm256_set1_ps(black_box(0.999_999));
    let b = _mm256_set1_ps(black_box(1e-7));
    let start = Instant::now();
    for _ in 0..ITERS {
        for r in &mut acc {
            *r = _mm256_fmadd_ps(*r, a, b);
        }
    }
    let secs = start.elapsed().as_secs_f64();
    black_box(&acc);
    (ITERS * 12 * 8 * 2) as f64 / secs / 1e9
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fma_loop_512() -> f64 {
    use std::arch::x86_64::*;
    const ITERS: usize = 10_000_000;
    let mut acc = [_mm512_set1_ps(0.0); 12];
    let a = _mm512_set1_ps(black_box(0.999_999));
    let b = _mm512_set1_ps(black_box(1e-7));
    let start = Instant::now();
    for _ in 0..ITERS {
        for r in &mut acc {
            *r = _mm512_fmadd_ps(*r, a, b);
        }
    }
    let secs = start.elapsed().as_secs_f64();
    black_box(&acc);
    (ITERS * 12 * 16 * 2) as f64 / secs / 1e9
}

fn time(f: &mut dyn FnMut()) -> f64 {
    let start = Instant::now();
    for _ in 0..REPEAT {
        f();
    }
    start.elapsed().as_secs_f64()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    let rounds: usize = value("--rounds").map_or(9, |v| v.parse().expect("--rounds N"));
    let batches: Vec<usize> = value("--batches")
        .unwrap_or_else(|| "100,125".into())
        .split(',')
        .map(|b| b.parse().expect("--batches N,N"))
        .collect();
    let shape = MlpShape::new(49, vec![200, 200], 25);
    let mlp = Mlp::xavier(shape.clone(), &mut ChaCha8Rng::seed_from_u64(7));
    // The last 14 inputs (the environment of 5 zones) are the same in every row, as in a rollout.
    let shared = 14;
    let kernels: Vec<Kernel> = Kernel::all_available().into_iter().filter(|&k| k != Kernel::Portable).collect();
    let packed: Vec<_> = kernels.iter().map(|&k| mlp.packed(shared).on(k)).collect();
    println!(
        "packed kernel preferred on this CPU: {} (rollouts use it then: {})",
        mb2c_model::kernel::packed_layers_preferred(),
        Kernel::best().name()
    );
    if args.iter().any(|a| a == "--layers") {
        for &batch in &batches {
            per_layer(batch);
        }
    }
    let names: Vec<&str> = std::iter::once("gemm 0.19").chain(kernels.iter().map(|k| k.name())).collect();
    for &batch in &batches {
        let mut input: Vec<f32> = (0..batch * shape.input).map(|i| ((i * 7 % 23) as f32 - 11.0) / 6.0).collect();
        for row in input.chunks_exact_mut(shape.input) {
            row[shape.input - shared..].copy_from_slice(&[0.3; 14]);
        }
        let mut ws = Workspace::for_inference(&shape, batch);
        let gflop = (2 * shape.multiply_adds() * batch * REPEAT) as f64 / 1e9;
        let mut rates = vec![Vec::new(); names.len()];
        let mut peak = Vec::new();
        for round in 0..rounds {
            for step in 0..names.len() {
                let path = (round + step) % names.len();
                let t = if path == 0 {
                    time(&mut || {
                        black_box(mlp.forward(black_box(&input), batch, &mut ws));
                    })
                } else {
                    let net = &packed[path - 1];
                    time(&mut || {
                        black_box(net.forward(black_box(&input), batch, &mut ws));
                    })
                };
                rates[path].push(gflop / t);
            }
            peak.push(fma_peak());
        }
        for (name, v) in names.iter().zip(&rates) {
            let mut f: Vec<f64> = v.iter().zip(&peak).map(|(g, p)| g / p).collect();
            let (lo, hi) = (v.iter().copied().fold(f64::MAX, f64::min), v.iter().copied().fold(0.0, f64::max));
            let (flo, fhi) = (f.iter().copied().fold(f64::MAX, f64::min), f.iter().copied().fold(0.0, f64::max));
            println!(
                "batch {batch:4} {name:15} GFLOP/s median {:6.1} ({lo:.1}–{hi:.1}), of the round's FMA peak {:.3} ({flo:.3}–{fhi:.3})",
                median(&mut v.clone()),
                median(&mut f),
            );
        }
        let gemm = median(&mut rates[0].clone());
        for (name, v) in names.iter().zip(&rates).skip(1) {
            println!("batch {batch:4} {name} / gemm: {:.3}× at the median", median(&mut v.clone()) / gemm);
        }
        println!("batch {batch:4} FMA peak median {:.1} GFLOP/s (one thread)", median(&mut peak.clone()));
    }
}

/// `--layers`: each of the three layers alone through the best packed kernel, GFLOP/s against the
/// FMA peak of the same moment (where the kernel loses, if it does).
fn per_layer(batch: usize) {
    for (k, n, relu) in [(35, 200, true), (200, 200, true), (200, 25, false)] {
        let w: Vec<f32> = (0..k * n).map(|i| ((i * 5 % 19) as f32 - 9.0) / 30.0).collect();
        let b = vec![0.1f32; n];
        let layer = mb2c_model::kernel::PackedLayer::pack(&w, &b, k, n);
        let x: Vec<f32> = (0..batch * k).map(|i| ((i * 7 % 23) as f32 - 11.0) / 6.0).collect();
        let mut y = vec![0.0f32; batch * n];
        let mut rates = Vec::new();
        for _ in 0..5 {
            let t = time(&mut || layer.forward(black_box(&x), batch, &mut y, relu));
            rates.push((2 * k * n * batch * REPEAT) as f64 / t / 1e9);
        }
        let peak = fma_peak();
        println!(
            "batch {batch:4} layer {k:3}→{n:3}: {:.1} GFLOP/s, {:.3} of the FMA peak",
            median(&mut rates),
            median(&mut rates) / peak
        );
    }
}
