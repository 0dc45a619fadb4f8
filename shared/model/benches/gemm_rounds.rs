//! The GEMM candidates timed in interleaved rounds, for a shared, noisy machine: every round
//! runs each candidate once on each shape (in rotating order), so that load changes hit all of
//! them alike; reports the best and the median round per candidate (GFLOP/s). The best round is
//! the one closest to an idle core.
//!
//! `cargo bench -p mb2c-model --features gemm-candidates --bench gemm_rounds [-- ROUNDS]`

use mb2c_model::linalg::{MatRef, matmul};
use std::hint::black_box;
use std::time::Instant;

const SHAPES: [(usize, usize, usize); 3] = [(1000, 47, 200), (1000, 200, 200), (1000, 200, 25)];
const CANDIDATES: [&str; 3] = ["gemm-0.19-x86v4", "matrixmultiply-0.3", "faer-0.24"];
/// Products per timed sample (a sample of ~1–10 ms).
const REPEAT: usize = 5;

fn run(candidate: usize, a: &[f32], b: &[f32], out: &mut [f32], (m, k, n): (usize, usize, usize)) {
    match candidate {
        0 => matmul(out, MatRef::row_major(a, m, k), MatRef::row_major(b, k, n), false),
        // SAFETY: the slices hold m×k, k×n and m×n row-major values.
        1 => unsafe {
            matrixmultiply::sgemm(
                m,
                k,
                n,
                1.0,
                a.as_ptr(),
                k as isize,
                1,
                b.as_ptr(),
                n as isize,
                1,
                0.0,
                out.as_mut_ptr(),
                n as isize,
                1,
            )
        },
        _ => faer::linalg::matmul::matmul(
            faer::MatMut::from_row_major_slice_mut(out, m, n),
            faer::Accum::Replace,
            faer::MatRef::from_row_major_slice(a, m, k),
            faer::MatRef::from_row_major_slice(b, k, n),
            1.0f32,
            faer::Par::Seq,
        ),
    }
}

fn main() {
    let rounds: usize = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(200);
    let mut inputs: Vec<(Vec<f32>, Vec<f32>, Vec<f32>)> = SHAPES
        .iter()
        .map(|&(m, k, n)| {
            let a = (0..m * k).map(|i| ((i * 31 % 97) as f32 - 48.0) / 50.0).collect();
            let b = (0..k * n).map(|i| ((i * 17 % 89) as f32 - 44.0) / 50.0).collect();
            (a, b, vec![0.0; m * n])
        })
        .collect();
    // seconds per product: [shape][candidate][round]
    let mut times = vec![vec![Vec::with_capacity(rounds); CANDIDATES.len()]; SHAPES.len()];
    for round in 0..rounds {
        for (s, &shape) in SHAPES.iter().enumerate() {
            for c in 0..CANDIDATES.len() {
                let c = (c + round) % CANDIDATES.len();
                let (a, b, out) = &mut inputs[s];
                run(c, a, b, out, shape); // warm caches and packing buffers
                let start = Instant::now();
                for _ in 0..REPEAT {
                    run(c, black_box(a), b, out, shape);
                }
                times[s][c].push(start.elapsed().as_secs_f64() / REPEAT as f64);
                black_box(&*out);
            }
        }
    }
    println!("{rounds} interleaved rounds, {REPEAT} products each; GFLOP/s of the best round / median round");
    for (s, &(m, k, n)) in SHAPES.iter().enumerate() {
        let flops = 2.0 * (m * k * n) as f64;
        for (c, name) in CANDIDATES.iter().enumerate() {
            let t = &mut times[s][c];
            t.sort_by(f64::total_cmp);
            let (best, median) = (t[0], t[t.len() / 2]);
            println!(
                "{m}x{k}·{k}x{n}  {name:<20} best {:7.1} µs {:6.1} GFLOP/s   median {:7.1} µs {:6.1} GFLOP/s",
                best * 1e6,
                flops / best / 1e9,
                median * 1e6,
                flops / median / 1e9
            );
        }
    }
}
