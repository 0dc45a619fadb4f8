//! The planners' own overhead (selection time: sampling, projection, costing, weighting,
//! updating) with a trivially cheap rollout model, so that the model's time is out of the way.
//!
//! Each measurement is the selection time only (the plan's `Timing::selection_ns`, from the
//! caller's clock), summed over the iterations criterion asks for. 5 zones: A = 10, S = 25, E = 12.
//!
//! The `mppi + ensemble` group adds the in-process ensemble of the paper's size (5 members,
//! 47 → 200 → 200 → 25, untrained Xavier weights: the arithmetic is the same as a trained one's)
//! and reports the whole decision and its selection share.
//!
//! `cargo bench -p mb2c-planner --bench planner_overhead`

use std::time::{Duration, Instant};

mod common;

use common::Cheap;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use mb2c_control::Reward;
use mb2c_model::{Ensemble, EnsembleMode, Mlp, MlpShape, Normalisation, TrainingInfo, VariableNames};
use mb2c_msgs::{Layout, SetpointBounds};
use mb2c_planner::{
    Cem, CemConfig, DynamicsRollout, EnsembleRollout, Mppi, PlanInput, Planner, RandomShooting, RandomShootingConfig,
    RewardCost, RolloutDims, RolloutModel,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const ZONES: usize = 5;

/// The paper's cost, as the real planner uses it.
fn cost(_dims: RolloutDims) -> RewardCost {
    RewardCost::new(&Reward::PAPER).expect("the default normaliser is valid")
}

struct Setup {
    dims: RolloutDims,
    state: Vec<f32>,
    env: Vec<f32>,
    occupied: Vec<bool>,
}

impl Setup {
    fn new(horizon: usize) -> Self {
        let dims = RolloutDims::for_layout(Layout::new(ZONES));
        Self {
            dims,
            state: (0..dims.state).map(|i| i as f32 * 0.1).collect(),
            env: vec![0.0; horizon * dims.environment],
            occupied: (0..horizon * ZONES).map(|i| i % 3 != 0).collect(),
        }
    }
}

/// Total selection time of `iters` plans at consecutive steps.
fn selection_time(planner: &mut dyn Planner, setup: &Setup, step: &mut u64, iters: u64) -> Duration {
    let mut model = DynamicsRollout::new(Cheap(setup.dims));
    timed(planner, &mut model, setup, step, iters, Part::Selection)
}

#[derive(Clone, Copy)]
enum Part {
    Selection,
    Total,
}

fn timed(
    planner: &mut dyn Planner,
    model: &mut dyn RolloutModel,
    setup: &Setup,
    step: &mut u64,
    iters: u64,
    part: Part,
) -> Duration {
    let origin = Instant::now();
    let clock = move || origin.elapsed().as_nanos() as u64;
    let mut total = 0u64;
    for _ in 0..iters {
        let input = PlanInput {
            step: *step,
            state: &setup.state,
            forecast_env: &setup.env,
            occupied: &setup.occupied,
            bounds: SetpointBounds::default(),
            zones: ZONES,
            clock: Some(&clock),
        };
        *step += 1;
        let out = planner.plan(&input, model).expect("the benchmark problem is valid");
        total += match part {
            Part::Selection => out.timing.selection_ns,
            Part::Total => out.timing.total_ns,
        }
        .expect("a clock was given");
    }
    Duration::from_nanos(total)
}

fn mppi(samples: usize, horizon: usize, dims: RolloutDims) -> Mppi<RewardCost> {
    let config = common::mppi_config(samples, horizon);
    Mppi::new(config, ZONES, cost(dims)).expect("valid configuration")
}

fn default_size(c: &mut Criterion) {
    let (samples, horizon) = (1000, 20);
    let setup = Setup::new(horizon);
    let mut group = c.benchmark_group("selection K1000 H20 A10 S25");
    group.sample_size(20).measurement_time(Duration::from_secs(5)).warm_up_time(Duration::from_secs(1));
    let mut step = 0;
    let mut planner = mppi(samples, horizon, setup.dims);
    group.bench_function("mppi", |b| b.iter_custom(|iters| selection_time(&mut planner, &setup, &mut step, iters)));
    let config = CemConfig { samples, horizon, elites: 100, iterations: 1, seed: 1, ..CemConfig::default() };
    let mut planner = Cem::new(config, ZONES, cost(setup.dims)).expect("valid configuration");
    group.bench_function("cem (per iteration)", |b| {
        b.iter_custom(|iters| selection_time(&mut planner, &setup, &mut step, iters))
    });
    let config = RandomShootingConfig { samples, horizon, seed: 1 };
    let mut planner = RandomShooting::new(config, ZONES, cost(setup.dims)).expect("valid configuration");
    group.bench_function("random-shooting", |b| {
        b.iter_custom(|iters| selection_time(&mut planner, &setup, &mut step, iters))
    });
    group.finish();
}

fn sweep(c: &mut Criterion) {
    let mut group = c.benchmark_group("mppi selection sweep");
    group.sample_size(10).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(500));
    for samples in [10, 100, 1000, 10_000] {
        for horizon in [5, 10, 20, 40] {
            let setup = Setup::new(horizon);
            let mut planner = mppi(samples, horizon, setup.dims);
            let mut step = 0;
            group.bench_with_input(BenchmarkId::new(format!("K{samples}"), format!("H{horizon}")), &(), |b, _| {
                b.iter_custom(|iters| selection_time(&mut planner, &setup, &mut step, iters))
            });
        }
    }
    group.finish();
}

/// The paper's ensemble size with untrained weights; inputs and deltas scaled so that 20-step
/// rollouts stay in a plausible range.
fn paper_ensemble() -> Ensemble {
    let zone_names: Vec<String> = (1..=ZONES).map(|z| format!("SPACE{z}-1")).collect();
    let names = VariableNames::for_zones(&zone_names);
    let (inputs, states) = (names.input_dim(), names.state_dim());
    let shape = MlpShape::new(inputs, vec![200, 200], states);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let members = (0..5).map(|_| Mlp::xavier(shape.clone(), &mut rng)).collect();
    let normalisation = Normalisation {
        input_mean: vec![10.0; inputs],
        input_std: vec![20.0; inputs],
        delta_mean: vec![0.0; states],
        delta_std: vec![0.05; states],
    };
    let info = TrainingInfo::untrained();
    Ensemble::new(names, shape, normalisation, members, EnsembleMode::Weighted, info).expect("a valid ensemble")
}

fn with_ensemble(c: &mut Criterion) {
    let (samples, horizon) = (1000, 20);
    let setup = Setup::new(horizon);
    let mut model = EnsembleRollout::new(paper_ensemble(), 1, samples, horizon);
    let mut planner = mppi(samples, horizon, setup.dims);
    let mut step = 0;
    let mut group = c.benchmark_group("mppi + ensemble K1000 H20 M5");
    group.sample_size(10).measurement_time(Duration::from_secs(10)).warm_up_time(Duration::from_secs(2));
    group.bench_function("decision", |b| {
        b.iter_custom(|iters| timed(&mut planner, &mut model, &setup, &mut step, iters, Part::Total))
    });
    group.bench_function("selection share", |b| {
        b.iter_custom(|iters| timed(&mut planner, &mut model, &setup, &mut step, iters, Part::Selection))
    });
    group.finish();
}

criterion_group!(benches, default_size, sweep, with_ensemble);
criterion_main!(benches);
