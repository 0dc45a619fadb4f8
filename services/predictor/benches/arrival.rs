//! The comfort map's cost beside the decision it serves (the converged MPPI's is ~35 ms on a Zen 5):
//! `correct` on a served rollout of the main job's size (200 samples × 20 steps × 5 zones, an
//! arrival in every zone), and `observe` (decay, add, re-solve every zone's fit) per observation.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mb2c_msgs::{EnvironmentStep, Layout, Observation, Setpoints, Stamp, ZoneState};
use mb2c_predictor::arrival::{ArrivalConfig, ArrivalPmv};

const ZONES: usize = 5;
const SAMPLES: usize = 200;
const HORIZON: usize = 20;

fn observation(step: u64, occupied: bool) -> Observation {
    let zone = |z: u64| {
        let (t, rh) = (19.0 + ((step + z) % 7) as f64 * 0.5, 30.0 + (step % 5) as f64 * 4.0);
        let pmv = if occupied { -5.0 + 0.2 * t + 0.01 * rh } else { 0.0 };
        ZoneState { air_temperature_c: t, relative_humidity_pct: rh, pmv, heating_kwh: 0.1, cooling_kwh: 0.0 }
    };
    Observation {
        stamp: Stamp { run_id: "bench".into(), step, sim_time_s: step * 900 },
        zones: (0..ZONES as u64).map(zone).collect(),
        environment: EnvironmentStep { occupied: vec![occupied; ZONES], ..Default::default() },
        occupants: vec![0.0; ZONES],
        hvac_electricity_kwh: 0.5,
        applied: Setpoints::uniform(ZONES, 21.0, 24.0),
        fallback: false,
    }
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
