//! The comfort map's cost beside the decision it serves (the converged MPPI's is ~35 ms on a Zen 5):
//! `correct` on a served rollout of the main job's size (200 samples × 20 steps × 5 zones, an
//! arrival in every zone), and `observe` (decay, add, re-solve every zone's fit) per observation.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mb2c_msgs::{Layout, Observation};
use mb2c_predictor::arrival::{ArrivalConfig, ArrivalPmv};

const ZONES: usize = 5;
const SAMPLES: usize = 200;
const HORIZON: usize = 20;

fn observation(step: u64, occupied: bool) -> Observation {
    mb2c_testkit::comfort_law_observation(step, ZONES, occupied)
}

fn bench(c: &mut Criterion) {
    let config = ArrivalConfig { steps: 4, half_life_days: 14.0 };
    let mut map = ArrivalPmv::new(config, ZONES, 900).unwrap();
    // Daily arrivals so that every offset has observations; the last observation empty.
    let observations: Vec<Observation> = (0..400u64).map(|step| observation(step, step % 40 >= 8)).collect();
    observations.iter().for_each(|obs| map.observe(obs));
    map.observe(&observation(400, false));
    assert!((0..ZONES).all(|z| map.coefficients(z).is_some()), "every zone's map in use");
    let layout = Layout::new(ZONES);
    let (s, e) = (layout.state_dim(), layout.environment_dim());
    let mut env = vec![0.0f32; HORIZON * e];
    for (h, row) in env.chunks_exact_mut(e).enumerate() {
        row[Layout::OCCUPANCY_OFFSET..Layout::OCCUPANCY_OFFSET + ZONES].fill(if h >= 4 { 1.0 } else { 0.0 });
    }
    let mut out: Vec<f32> = (0..SAMPLES * HORIZON * s).map(|i| 20.0 + (i % 13) as f32 * 0.1).collect();
    c.bench_function("arrival_correct_200x20x5", |b| b.iter(|| map.correct(black_box(&env), HORIZON, &mut out)));
    let mut k = 0;
    c.bench_function("arrival_observe_5_zones", |b| {
        b.iter(|| {
            k = (k + 1) % observations.len();
            map.observe(black_box(&observations[k]))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
