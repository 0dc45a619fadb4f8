//! Ground-truth rollouts at the paper's size (K = 1000 samples, H = 20 steps, 5 zones): one
//! rollout batch (20 000 embedded-simulator steps and 1000 restores, over the rayon pool) and one
//! whole MPPI decision over it (one iteration: the batch plus sampling, costing and weighting).
//!
//! The twin is advanced under the rule-based policy to 10:00 on a January weekday (occupied, the
//! HVAC working), then every measurement plans that same step again.
//!
//! `cargo bench -p mb2c-planner --bench ground_truth`

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{Forecast, Layout, Setpoints};
use mb2c_planner::{GroundTruthRollouts, PlanInputBuffers, RolloutModel, RolloutRequest, controllers};
use mb2c_scenario::Scenario;

const SAMPLES: usize = 1000;
const HORIZON: usize = 20;
const STEP: u64 = 40;

fn benches(c: &mut Criterion) {
    let scenario = Scenario::from_toml(
        &format!(
            "seed = 1\n[simulator]\nstart = \"01-08\"\ndays = 1\n\
             [controller]\nkind = \"mppi\"\nrollouts = \"ground-truth\"\nsamples = {SAMPLES}\nhorizon = {HORIZON}\n"
        ),
        "<bench>",
    )
    .expect("a valid scenario");
    let run = "bench";
    // The simulator the twin follows, under the rule-based policy (the occupancy of the coming step).
    let mut simulator = mb2c_building::from_scenario(&scenario, run).expect("builds");
    let mut model = GroundTruthRollouts::for_scenario(&scenario, run).expect("the twin builds");
    let rule = RuleBased::default();
    let mut setpoints = Setpoints::uniform(simulator.info().zones.len(), 0.0, 0.0);
    while simulator.steps_taken() < STEP {
        model.observe(simulator.observation()).expect("in lockstep");
        rule.decide_from_forecast(&simulator.forecast(1), &mut setpoints).expect("a coming step");
        simulator.step(&setpoints, false).expect("valid setpoints");
    }
    model.observe(simulator.observation()).expect("in lockstep");
    let info = simulator.info().clone();
    let layout = Layout::new(info.zones.len());
    let mut buffers = PlanInputBuffers::default();
    let forecast: Forecast = simulator.forecast(HORIZON);
    buffers.fill(layout, info.step_seconds, simulator.observation(), &forecast, HORIZON).expect("a valid observation");

    let mut group = c.benchmark_group("ground truth K1000 H20");
    group.sample_size(10).measurement_time(Duration::from_secs(20)).warm_up_time(Duration::from_secs(2));

    // The rule-based setpoints of the coming steps, jittered per sample and projected into the bounds.
    let mut actions = vec![0.0f32; SAMPLES * HORIZON * layout.action_dim()];
    for (i, pair) in actions.chunks_exact_mut(2).enumerate() {
        let (t, z) = ((i / layout.zones) % HORIZON, i % layout.zones);
        let (h, c) = if forecast.steps[t].occupied[z] { (21.1, 23.3) } else { (18.3, 26.7) };
        let jitter = |salt: usize| 0.5 * (((i * 31 + salt * 7) % 11) as f64 / 10.0 - 0.5);
        let (h, c) = info.bounds.project(h + jitter(1), c + jitter(2));
        (pair[0], pair[1]) = (h as f32, c as f32);
    }
    let mut predicted = vec![0.0f32; SAMPLES * HORIZON * layout.state_dim()];
    let request = RolloutRequest {
        initial_state: &buffers.state,
        environment: &buffers.forecast_env,
        samples: SAMPLES,
        horizon: HORIZON,
        step: STEP,
        iteration: 0,
    };
    group.bench_function("rollout batch", |b| {
        b.iter(|| {
            model.rollout_copy(&request, &actions, &mut predicted).expect("valid samples");
            black_box(predicted[predicted.len() - 1])
        })
    });

    let mut planner = controllers::build(&scenario, &info).expect("the controller builds");
    group.bench_function("mppi decision", |b| {
        b.iter(|| {
            let output = planner.plan(&buffers.input(STEP, info.bounds, layout.zones), &mut model).expect("plans");
            black_box(output.setpoints.heating_c[0])
        })
    });
    group.finish();
}

criterion_group!(ground_truth, benches);
criterion_main!(ground_truth);
