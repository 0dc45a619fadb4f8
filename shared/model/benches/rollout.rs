//! One MPPI decision's rollouts with the paper's defaults: M = 5 members, K = 1000 samples,
//! H = 20 steps, 47 → 200 → 200 → 25 (5 zones), split across the rayon pool (both cores).
//! 5.44 × 10⁹ multiply-adds; throughput is reported as FLOP/s. Target ≈ 42 ms, floor ≈ 26 ms.
//!
//! `cargo bench -p mb2c-model --bench rollout`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mb2c_model::{Dataset, Ensemble, EnsembleMode, Mlp, MlpShape, Normalisation, TrainConfig, TrainingInfo, VariableNames};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

const ZONES: usize = 5;
const MEMBERS: usize = 5;
const SAMPLES: usize = 1000;
const HORIZON: usize = 20;

fn ensemble() -> Ensemble {
    let names = VariableNames::for_zones(&(1..=ZONES).map(|i| format!("SPACE{i}-1")).collect::<Vec<_>>());
    let (s, a, e) = (names.state_dim(), names.action_dim(), names.environment_dim());
    // Statistics from a few random rows: a rollout's cost does not depend on the values.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut data = Dataset::new(names.clone());
    for i in 0..64u64 {
        let row = |n: usize, rng: &mut ChaCha8Rng| (0..n).map(|_| rng.random_range(0.0..30.0)).collect::<Vec<f32>>();
        let (st, ac, en, nx) = (row(s, &mut rng), row(a, &mut rng), row(e, &mut rng), row(s, &mut rng));
        data.push(i, i * 900, &st, &ac, &en, &nx).unwrap();
    }
    let rows: Vec<usize> = (0..64).collect();
    let norm = Normalisation::from_rows(&data, &rows);
    let shape = MlpShape::new(s + a + e, vec![200, 200], s);
    let members = (0..MEMBERS).map(|_| Mlp::xavier(shape.clone(), &mut rng)).collect();
    let info = TrainingInfo { config: TrainConfig::default(), data_range: None, train_rows: 0, validation_rows: 0, metrics: None };
    Ensemble::new(names, shape, norm, members, EnsembleMode::Weighted, info).unwrap()
}

fn decision(c: &mut Criterion) {
    let mut model = ensemble();
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let state: Vec<f32> = (0..s).map(|_| rng.random_range(0.0..30.0)).collect();
    let env: Vec<f32> = (0..HORIZON * e).map(|_| rng.random_range(0.0..30.0)).collect();
    let actions: Vec<f32> = (0..SAMPLES * HORIZON * a).map(|_| rng.random_range(18.0..27.0)).collect();
    let mut out = vec![0.0f32; SAMPLES * HORIZON * s];
    model.prepare_rollouts(SAMPLES);
    let flops = 2 * MEMBERS * SAMPLES * HORIZON * model.shape().multiply_adds();
    let mut group = c.benchmark_group("rollout");
    group.sample_size(30);
    group.throughput(Throughput::Elements(flops as u64));
    group.bench_function(format!("decision M{MEMBERS} K{SAMPLES} H{HORIZON} threads{}", rayon::current_num_threads()), |b| {
        b.iter(|| {
            model.rollout_into(&state, &env, black_box(&actions), SAMPLES, HORIZON, &mut out).unwrap();
            black_box(&out);
        })
    });
    group.finish();
}

criterion_group!(benches, decision);
criterion_main!(benches);
