//! Training time on the machine's cores with the paper's defaults (M = 5, 2 × 200, batch 512,
//! 40 epochs, 80/20 split) on two months (5,760 rows; target < 10 s) and a year (35,000 rows;
//! target < 60 s) of synthetic 5-zone transitions (training cost does not depend on the values).
//!
//! Criterion times the two-month case (10 samples); then both sizes are trained a few times with
//! wall and CPU time printed, because on a shared machine the wall time mostly measures the wait
//! for a core. `[MB2C_TRAIN_ROUNDS=3] cargo bench -p mb2c-model --bench training`

use criterion::{BenchmarkId, Criterion, criterion_group};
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
        let next: Vec<f32> =
            state.iter().enumerate().map(|(j, &x)| x + 0.1 * (env[j % e] - x) + (action[j % a] - x).tanh()).collect();
        data.push(i, i * 900, &state, &action, &env, &next).unwrap();
    }
    data
}

const SIZES: [(usize, &str); 2] = [(5_760, "two months"), (35_000, "a year")];

fn training(c: &mut Criterion) {
    let mut group = c.benchmark_group("training");
    group.sample_size(10);
    let (rows, label) = SIZES[0];
    let data = dataset(rows);
    let config = TrainConfig::default();
    group.measurement_time(Duration::from_secs(30));
    group.bench_function(BenchmarkId::new(format!("M5 2x200 40 epochs, {label}"), rows), |b| {
        b.iter(|| train(&data, &config, &|_| {}).unwrap())
    });
    group.finish();
}

/// CPU time (user + system) of this process in seconds, from `/proc/self/stat` (Linux, 10 ms ticks).
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let (utime, stime): (f64, f64) = (fields.get(11)?.parse().ok()?, fields.get(12)?.parse().ok()?);
    Some((utime + stime) / 100.0)
}

fn rounds(rounds: usize) {
    let threads = rayon::current_num_threads();
    for (rows, label) in SIZES {
        let data = dataset(rows);
        let config = TrainConfig::default();
        let mut wall = Vec::new();
        let mut cpu = 0.0;
        for _ in 0..rounds {
            let cpu_start = process_cpu_seconds();
            let start = std::time::Instant::now();
            std::hint::black_box(train(&data, &config, &|_| {}).unwrap());
            wall.push(start.elapsed().as_secs_f64());
            if let (Some(a), Some(b)) = (cpu_start, process_cpu_seconds()) {
                cpu += b - a;
            }
        }
        wall.sort_by(f64::total_cmp);
        let cpu = cpu / rounds as f64;
        println!(
            "training {label} ({rows} rows, M5 2x200 40 epochs, {threads} threads, {rounds} runs): wall best {:.2} s, \
             median {:.2} s, worst {:.2} s; CPU {cpu:.2} s per run → {:.2} s on {threads} idle cores",
            wall[0],
            wall[wall.len() / 2],
            wall[wall.len() - 1],
            cpu / threads as f64
        );
    }
}

criterion_group!(benches, training);

fn main() {
    benches();
    rounds(std::env::var("MB2C_TRAIN_ROUNDS").ok().and_then(|v| v.parse().ok()).unwrap_or(3));
    Criterion::default().configure_from_args().final_summary();
}
