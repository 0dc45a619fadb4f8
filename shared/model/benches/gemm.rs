//! The GEMM candidates on the ensemble's exact shapes (f32, row-major, single-threaded, since the
//! ensemble splits work across cores itself): the benchmark behind the choice of `gemm` in
//! `src/linalg.rs`. Throughput is reported as FLOP/s (2 per multiply-add).
//!
//! `cargo bench -p mb2c-model --features gemm-candidates --bench gemm`

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use mb2c_model::linalg::{MatRef, matmul};
use std::hint::black_box;

/// (rows of the batch, inputs, outputs): the three layers of 47 → 200 → 200 → 25 for K = 1000.
const SHAPES: [(usize, usize, usize); 3] = [(1000, 47, 200), (1000, 200, 200), (1000, 200, 25)];

fn data(len: usize, salt: usize) -> Vec<f32> {
    (0..len).map(|i| (((i * 31 + salt * 17) % 97) as f32 - 48.0) / 50.0).collect()
}

fn gemm_candidates(c: &mut Criterion) {
    let mut group = c.benchmark_group("gemm");
    for (m, k, n) in SHAPES {
        let a = data(m * k, 1);
        let b = data(k * n, 2);
        let mut out = vec![0.0f32; m * n];
        let label = format!("{m}x{k}x{n}");
        group.throughput(Throughput::Elements(2 * (m * k * n) as u64));
        group.bench_function(BenchmarkId::new("gemm-0.19-x86v4", &label), |bench| {
            bench.iter(|| {
                matmul(&mut out, MatRef::row_major(black_box(&a), m, k), MatRef::row_major(&b, k, n), false);
                black_box(&out);
            })
        });
        group.bench_function(BenchmarkId::new("matrixmultiply-0.3", &label), |bench| {
            bench.iter(|| {
                // SAFETY: the slices hold m×k, k×n and m×n row-major values.
                unsafe {
                    matrixmultiply::sgemm(
                        m,
                        k,
                        n,
                        1.0,
                        black_box(&a).as_ptr(),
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
                };
                black_box(&out);
            })
        });
        group.bench_function(BenchmarkId::new("faer-0.24", &label), |bench| {
            let lhs = faer::MatRef::from_row_major_slice(&a, m, k);
            let rhs = faer::MatRef::from_row_major_slice(&b, k, n);
            bench.iter(|| {
                let dst = faer::MatMut::from_row_major_slice_mut(&mut out, m, n);
                faer::linalg::matmul::matmul(dst, faer::Accum::Replace, black_box(lhs), rhs, 1.0f32, faer::Par::Seq);
                black_box(&out);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, gemm_candidates);
criterion_main!(benches);
