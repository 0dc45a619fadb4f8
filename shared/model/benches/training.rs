//! Training time on the machine's cores with the paper's defaults (M = 5, 2 × 200, batch 512,
//! 40 epochs, 80/20 split) on two months (5,760 rows; target < 10 s) and a year (35,000 rows;
//! target < 60 s) of synthetic 5-zone transitions (training cost does not depend on the values).
//!
//! `cargo bench -p mb2c-model --bench training`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use mb2c_model::{Dataset, TrainConfig, VariableNames, train};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

fn dataset(rows: usize) -> Dataset {
    let names = VariableNames::for_zones(&(1..=5).map(|i| format!("SPACE{i}-1")).collect::<Vec<_>>());
    let (s, a, e) = (names.state_dim(), names.action_dim(), names.environment_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(rows as u64);
    let mut data = Dataset::new(names);
    for i in 0..rows as u64 {
        let state: Vec<f32> = (0..s).map(|_| rng.random_range(15.0..30.0)).collect();
        let action: Vec<f32> = (0..a).map(|_| rng.random_range(18.0..27.0)).collect();
        let env: Vec<f32> = (0..e).map(|_| rng.random_range(0.0..40.0)).collect();
        // A smooth nonlinear response so that the losses are those of real learning.
        let next: Vec<f32> = state
            .iter()
            .enumerate()
            .map(|(j, &x)| x + 0.1 * (env[j % e] - x) + (action[j % a] - x).tanh())
            .collect();
        data.push(i, i * 900, &state, &action, &env, &next).unwrap();
    }
    data
}

fn training(c: &mut Criterion) {
    let mut group = c.benchmark_group("training");
    group.sample_size(10);
    for (rows, label) in [(5_760usize, "two months"), (35_000, "a year")] {
        let data = dataset(rows);
        let config = TrainConfig::default();
        group.measurement_time(Duration::from_secs(if rows < 10_000 { 30 } else { 120 }));
        group.bench_function(BenchmarkId::new(format!("M5 2x200 40 epochs, {label}"), rows), |b| {
            b.iter(|| train(&data, &config, &|_| {}).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, training);
criterion_main!(benches);
