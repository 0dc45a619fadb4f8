//! The sampling planners on a linear system with a known optimum, their feasibility guarantees,
//! their determinism, and their error reporting.

mod common;

use std::cell::Cell;
use std::sync::atomic::Ordering;

use common::{Linear, Problem, max_abs_diff, model};
use mb2c_control::Reward;
use mb2c_msgs::{SetpointBounds, Setpoints, Stamp};
use mb2c_planner::{
    BatchDynamics, Cem, CemConfig, DynamicsRollout, Mppi, MppiConfig, NoModel, NoiseStd, PlanError, PlanOutput,
    Planner, QuadraticCost, RandomShooting, RandomShootingConfig, RewardCost, RolloutDims, RolloutError, RolloutIo,
    RolloutModel, RolloutRequest, RolloutStats, RuleBased, StepView, WarmStart,
};

const Q: f64 = 1.0;
const R: f64 = 0.5;
const X0: [f64; 2] = [1.0, -0.8];

fn mppi_config(samples: usize, horizon: usize, sigma: f64, temperature: f64, iterations: u32) -> MppiConfig {
    MppiConfig {
        samples,
        horizon,
        noise_std: NoiseStd::Uniform(sigma),
        temperature,
        iterations,
        warm_start: WarmStart::AppendLast,
        seed: 42,
        projected_update: false,
        noise_correlation: 0.0,
        target_ess: None,
        adapted_sigma_floor_c: None,
    }
}

fn first(out: &PlanOutput) -> Vec<f64> {
    out.sequence[..2 * out.setpoints.zones()].to_vec()
}

#[test]
fn lqr_reference_is_inside_the_bounds() {
    // The tests below compare with the unconstrained optimum: it must be feasible for that.
    let system = Linear::two_zone();
    let bounds = SetpointBounds::default();
    for row in system.lqr_sequence(Q, R, 8, &X0) {
        let sp = Setpoints { heating_c: vec![row[0], row[2]], cooling_c: vec![row[1], row[3]] };
        bounds.validate(&sp, 2).unwrap();
    }
}

#[test]
fn mppi_converges_to_the_finite_horizon_lqr_optimum() {
    let horizon = 8;
    let system = Linear::two_zone();
    let optimum = system.lqr_sequence(Q, R, horizon, &X0);
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());
    // 40 iterations of K = 1000 from the rule-based start (1.6 °C away), σ = 0.15 °C, λ = 0.1.
    let mut mppi = Mppi::new(mppi_config(1000, horizon, 0.15, 0.1, 40), 2, cost).unwrap();
    let out = mppi.plan(&problem.input(0), &mut rollout).unwrap();
    let error = max_abs_diff(&first(out), &optimum[0]);
    assert!(error < 0.05, "first action {:?} vs LQR {:?}: error {error:.4} °C", first(out), optimum[0]);
    let whole: Vec<f64> = optimum.concat();
    let error = max_abs_diff(&out.sequence, &whole);
    assert!(error < 0.1, "sequence error {error:.4} °C");
    assert_eq!(out.timing.rollout_calls, 40);
    assert!(out.effective_sample_size >= 1.0 && out.effective_sample_size <= 1000.0);
}

#[test]
fn mppi_closed_loop_with_warm_start_tracks_lqr() {
    // Three iterations per step: the warm start carries the refinement from step to step.
    let horizon = 8;
    let system = Linear::two_zone();
    let reference = Linear::two_zone();
    let mut rollout = model(system);
    let mut mppi = Mppi::new(mppi_config(1000, horizon, 0.15, 0.1, 3), 2, reference.cost(Q, R)).unwrap();
    let mut x = X0.to_vec();
    let mut errors = Vec::new();
    for step in 0..25u64 {
        let problem = Problem::new(&x, horizon, 2, SetpointBounds::default());
        let out = mppi.plan(&problem.input(step), &mut rollout).unwrap();
        let action = first(out);
        let optimum = reference.lqr_sequence(Q, R, horizon, &x);
        errors.push(max_abs_diff(&action, &optimum[0]));
        x = reference.step_state(&x, &action);
    }
    let late = errors[10..].iter().copied().fold(0.0, f64::max);
    assert!(late < 0.05, "closed-loop errors {errors:.3?}");
    assert!(errors[0] > late, "warm start should improve on the first step: {errors:.3?}");
}

#[test]
fn mppi_finds_an_optimum_on_the_bounds() {
    // Cost on the actions only, aiming below the heating range: the constrained optimum is
    // heating = heating_min, cooling = its (feasible) target, at every step.
    let horizon = 4;
    let system = Linear::one_zone();
    let mut cost = system.cost(0.0, 1.0);
    cost.action_target = vec![16.0, 24.0];
    let mut rollout = model(system);
    let bounds = SetpointBounds::default();
    let problem = Problem::new(&[0.0], horizon, 1, bounds);
    let mut mppi = Mppi::new(mppi_config(500, horizon, 0.3, 0.05, 20), 1, cost).unwrap();
    let out = mppi.plan(&problem.input(0), &mut rollout).unwrap();
    for row in out.sequence.chunks_exact(2) {
        assert!((row[0] - bounds.heating_min_c).abs() < 0.02, "heating {:?}", out.sequence);
        assert!((row[1] - 24.0).abs() < 0.1, "cooling {:?}", out.sequence);
    }
}

#[test]
fn cem_approaches_the_optimum() {
    let horizon = 8;
    let system = Linear::two_zone();
    let optimum = system.lqr_sequence(Q, R, horizon, &X0);
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());
    let config = CemConfig {
        samples: 1000,
        horizon,
        elites: 50,
        iterations: 15,
        initial_std: NoiseStd::Uniform(1.0),
        min_std_c: 0.01,
        smoothing: 0.0,
        warm_start: WarmStart::AppendLast,
        seed: 7,
    };
    let mut cem = Cem::new(config, 2, cost).unwrap();
    let out = cem.plan(&problem.input(0), &mut rollout).unwrap();
    let error = max_abs_diff(&first(out), &optimum[0]);
    assert!(error < 0.05, "CEM first action {:?} vs LQR {:?}: error {error:.4}", first(out), optimum[0]);
    assert_eq!(out.effective_sample_size, 50.0);
}

#[test]
fn random_shooting_approaches_the_optimum_as_samples_grow() {
    let horizon = 3;
    let system = Linear::one_zone();
    let x0 = [2.0];
    let optimum = system.lqr_sequence(Q, R, horizon, &x0);
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let problem = Problem::new(&x0, horizon, 1, SetpointBounds::default());
    let mut error_at = |samples: usize| {
        // Average over a few seeds: one draw of the best sample is noisy.
        let mut total = 0.0;
        for seed in 0..4 {
            let config = RandomShootingConfig { samples, horizon, seed };
            let mut rs = RandomShooting::new(config, 1, cost.clone()).unwrap();
            let out = rs.plan(&problem.input(0), &mut rollout).unwrap();
            assert_eq!(out.effective_sample_size, 1.0);
            total += max_abs_diff(&first(out), &optimum[0]);
        }
        total / 4.0
    };
    let coarse = error_at(30);
    let fine = error_at(20_000);
    assert!(fine < 0.35, "RS error with 20000 samples: {fine:.3} °C");
    assert!(fine < coarse, "RS error should shrink with samples: {coarse:.3} → {fine:.3}");
}

/// Bounds whose rectangle includes infeasible pairs (heating above cooling − deadband), and a
/// target outside them, so that sampling and the updates push against every constraint.
fn awkward_bounds() -> [SetpointBounds; 3] {
    [
        SetpointBounds::default(),
        SetpointBounds {
            heating_min_c: 19.0,
            heating_max_c: 23.5,
            cooling_min_c: 21.0,
            cooling_max_c: 24.0,
            min_deadband_k: 1.0,
        },
        SetpointBounds {
            heating_min_c: 20.0,
            heating_max_c: 21.0,
            cooling_min_c: 20.5,
            cooling_max_c: 21.5,
            min_deadband_k: 0.5,
        },
    ]
}

fn check_sequence(out: &PlanOutput, bounds: &SetpointBounds) {
    bounds.validate(&out.setpoints, out.setpoints.zones()).unwrap();
    for sp in out.sequence_setpoints() {
        bounds.validate(&sp, sp.zones()).unwrap();
    }
}

#[test]
fn no_sample_and_no_plan_ever_leaves_the_bounds() {
    let horizon = 5;
    for bounds in awkward_bounds() {
        let system = Linear::two_zone().checking(bounds);
        // Pull towards warm, inverted setpoints: infeasible on purpose.
        let mut cost = system.cost(Q, R);
        cost.action_target = vec![25.0, 19.0, 25.0, 19.0];
        let mut rollout = model(system);
        let problem = Problem::new(&X0, horizon, 2, bounds);
        for seed in 0..20u64 {
            let mut config = mppi_config(64, horizon, 3.0, 0.5, 3);
            config.seed = seed;
            config.warm_start = if seed % 2 == 0 { WarmStart::AppendLast } else { WarmStart::AppendRuleBased };
            let mut mppi = Mppi::new(config, 2, cost.clone()).unwrap();
            let cem_config = CemConfig {
                samples: 64,
                horizon,
                elites: 8,
                iterations: 3,
                initial_std: NoiseStd::HeatingCooling { heating_c: 3.0, cooling_c: 2.0 },
                seed,
                ..CemConfig::default()
            };
            let mut cem = Cem::new(cem_config, 2, cost.clone()).unwrap();
            let mut rs =
                RandomShooting::new(RandomShootingConfig { samples: 64, horizon, seed }, 2, cost.clone()).unwrap();
            for step in 0..3 {
                let input = problem.input(step);
                check_sequence(mppi.plan(&input, &mut rollout).unwrap(), &bounds);
                check_sequence(cem.plan(&input, &mut rollout).unwrap(), &bounds);
                check_sequence(rs.plan(&input, &mut rollout).unwrap(), &bounds);
            }
        }
        let system = rollout.into_inner();
        let seen = system.actions_seen.load(Ordering::Relaxed);
        assert!(seen > 100_000, "only {seen} actions were checked");
        assert_eq!(system.violations.load(Ordering::Relaxed), 0, "samples outside {bounds:?}");
    }
}

fn run_all(seed: u64, step: u64) -> Vec<Vec<f64>> {
    let horizon = 6;
    let system = Linear::two_zone();
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());
    let mut config = mppi_config(200, horizon, 0.5, 0.1, 2);
    config.seed = seed;
    let mut mppi = Mppi::new(config, 2, cost.clone()).unwrap();
    let cem_config = CemConfig { samples: 200, horizon, elites: 20, iterations: 3, seed, ..CemConfig::default() };
    let mut cem = Cem::new(cem_config, 2, cost.clone()).unwrap();
    let mut rs = RandomShooting::new(RandomShootingConfig { samples: 200, horizon, seed }, 2, cost).unwrap();
    let input = problem.input(step);
    vec![
        mppi.plan(&input, &mut rollout).unwrap().sequence.clone(),
        cem.plan(&input, &mut rollout).unwrap().sequence.clone(),
        rs.plan(&input, &mut rollout).unwrap().sequence.clone(),
    ]
}

#[test]
fn same_seed_same_actions_other_seed_or_step_other_actions() {
    let a = run_all(1, 10);
    assert_eq!(a, run_all(1, 10), "same seed and step must give bit-identical sequences");
    let other_seed = run_all(2, 10);
    let other_step = run_all(1, 11);
    for i in 0..3 {
        assert_ne!(a[i], other_seed[i], "planner {i}: another seed gave the same sequence");
        assert_ne!(a[i], other_step[i], "planner {i}: another step gave the same sequence");
    }
}

#[test]
fn thread_count_does_not_change_results() {
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    let one = pool(1).install(|| run_all(3, 5));
    let three = pool(3).install(|| run_all(3, 5));
    assert_eq!(one, three);
}

#[test]
fn temperature_controls_the_effective_sample_size() {
    let horizon = 5;
    let system = Linear::two_zone();
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());
    let mut ess = |lambda| {
        let mut mppi = Mppi::new(mppi_config(500, horizon, 0.5, lambda, 1), 2, cost.clone()).unwrap();
        mppi.plan(&problem.input(0), &mut rollout).unwrap().effective_sample_size
    };
    let hot = ess(1e6);
    let cold = ess(1e-6);
    assert!(hot > 499.0, "λ → ∞ weighs all samples equally: ESS {hot}");
    assert!(cold < 1.01, "λ → 0 keeps only the best sample: ESS {cold}");
}

/// MPPI with λ adapted per iteration: the weights have the target effective sample size, and the
/// λ that gives it is reported.
#[test]
fn adapted_lambda_reaches_the_target_effective_sample_size() {
    let horizon = 5;
    let system = Linear::two_zone();
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());
    let mut lambdas = Vec::new();
    for target in [5.0, 50.0, 250.0] {
        let config = MppiConfig { target_ess: Some(target), ..mppi_config(500, horizon, 0.5, 0.1, 1) };
        let mut mppi = Mppi::new(config, 2, cost.clone()).unwrap();
        let out = mppi.plan(&problem.input(0), &mut rollout).unwrap();
        let ess = out.effective_sample_size;
        assert!((ess / target - 1.0).abs() <= mb2c_planner::mppi::ESS_TOLERANCE, "target {target}: ESS {ess}");
        lambdas.push(out.temperature.expect("MPPI reports its λ"));
    }
    assert!(lambdas.windows(2).all(|w| w[0] < w[1]), "more effective samples need a larger λ: {lambdas:?}");
    // The fixed λ is reported as it is.
    let mut fixed = Mppi::new(mppi_config(500, horizon, 0.5, 0.1, 1), 2, cost.clone()).unwrap();
    assert_eq!(fixed.plan(&problem.input(0), &mut rollout).unwrap().temperature, Some(0.1));
    let bad = MppiConfig { target_ess: Some(501.0), ..mppi_config(500, horizon, 0.5, 0.1, 1) };
    assert!(matches!(Mppi::new(bad, 2, cost), Err(PlanError::Config { .. })));
}

/// σ adapted between iterations narrows the search onto the optimum: closed loop on the linear
/// system, warm-started from step to step, at a budget of 5 iterations × 200 samples from σ = 1 °C
/// (the scenario's default), the adapted planner's first actions stay closer to the LQR optimum
/// (mean error over steps 10–24) than the same planner's with σ fixed, at every target effective
/// sample size tried (measured: 0.21 against 0.54 °C at 5, 0.17 / 0.29 at 20, 0.15 / 0.24 at 50).
#[test]
fn adapted_sigma_tracks_the_optimum_closer_at_the_same_budget() {
    let horizon = 8;
    let late_error = |ess: f64, floor: Option<f64>| {
        let reference = Linear::two_zone();
        let mut rollout = model(Linear::two_zone());
        let config = MppiConfig {
            target_ess: Some(ess),
            adapted_sigma_floor_c: floor,
            ..mppi_config(200, horizon, 1.0, 0.1, 5)
        };
        let mut mppi = Mppi::new(config, 2, reference.cost(Q, R)).unwrap();
        let mut x = X0.to_vec();
        let mut late = 0.0;
        for step in 0..25u64 {
            let problem = Problem::new(&x, horizon, 2, SetpointBounds::default());
            let action = first(mppi.plan(&problem.input(step), &mut rollout).unwrap());
            if step >= 10 {
                late += max_abs_diff(&action, &reference.lqr_sequence(Q, R, horizon, &x)[0]) / 15.0;
            }
            x = reference.step_state(&x, &action);
        }
        late
    };
    for ess in [5.0, 20.0, 50.0] {
        let (fixed, adapted) = (late_error(ess, None), late_error(ess, Some(0.01)));
        assert!(adapted < 0.75 * fixed, "ESS {ess}: mean late error adapted {adapted:.4} °C, σ fixed {fixed:.4} °C");
    }
    let bad = MppiConfig { adapted_sigma_floor_c: Some(0.0), ..mppi_config(200, horizon, 1.0, 0.1, 5) };
    assert!(matches!(Mppi::new(bad, 2, Linear::two_zone().cost(Q, R)), Err(PlanError::Config { .. })));
}

/// The adapted (λ, and λ with σ), several-iteration MPPI gives bit-identical plans for the same seed and step,
/// whatever the thread count, and another plan for another seed.
#[test]
fn adapted_multi_iteration_mppi_is_deterministic() {
    let horizon = 6;
    let run = |seed: u64, floor: Option<f64>| {
        let system = Linear::two_zone();
        let cost = system.cost(Q, R);
        let mut rollout = model(system);
        let problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());
        let config = MppiConfig {
            target_ess: Some(20.0),
            seed,
            adapted_sigma_floor_c: floor,
            ..mppi_config(300, horizon, 0.5, 0.1, 3)
        };
        let mut mppi = Mppi::new(config, 2, cost).unwrap();
        let out = mppi.plan(&problem.input(7), &mut rollout).unwrap();
        (out.sequence.clone(), out.temperature, out.effective_sample_size)
    };
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    // σ fixed, and σ adapted between the iterations.
    for floor in [None, Some(0.05)] {
        let one = pool(1).install(|| run(4, floor));
        let three = pool(3).install(|| run(4, floor));
        assert_eq!(one, three);
        assert_eq!(one, run(4, floor));
        assert_ne!(one.0, run(5, floor).0);
    }
    assert_ne!(run(4, None).0, run(4, Some(0.05)).0, "adapting σ changes the plan");
}

/// Dynamics that predict NaN for some samples.
struct Poisoned {
    inner: Linear,
    every: usize,
}

impl BatchDynamics for Poisoned {
    fn dims(&self) -> RolloutDims {
        self.inner.dims()
    }
    fn step(&mut self, view: &mut StepView<'_>) -> Result<(), RolloutError> {
        self.inner.step(view)?;
        for k in (0..view.samples()).step_by(self.every) {
            view.next_mut(k)[0] = f32::NAN;
        }
        Ok(())
    }
}

#[test]
fn non_finite_predictions_get_no_weight_and_all_of_them_are_an_error() {
    let horizon = 4;
    let system = Linear::two_zone();
    let cost = system.cost(Q, R);
    let problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());
    let mut rollout = DynamicsRollout::new(Poisoned { inner: system, every: 3 });
    let mut mppi = Mppi::new(mppi_config(90, horizon, 0.5, 0.1, 1), 2, cost.clone()).unwrap();
    let out = mppi.plan(&problem.input(0), &mut rollout).unwrap();
    assert_eq!(out.invalid_samples, 30);
    assert!(out.cost.unwrap().max.is_finite());
    check_sequence(out, &problem.bounds);

    let mut rollout = DynamicsRollout::new(Poisoned { inner: Linear::two_zone(), every: 1 });
    let mut mppi = Mppi::new(mppi_config(90, horizon, 0.5, 0.1, 1), 2, cost).unwrap();
    assert_eq!(
        mppi.plan(&problem.input(0), &mut rollout).unwrap_err(),
        PlanError::AllSamplesInvalid { iteration: 0, samples: 90 }
    );
}

#[test]
fn bad_inputs_and_configs_are_named() {
    let horizon = 4;
    let system = Linear::two_zone();
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let mut mppi = Mppi::new(mppi_config(16, horizon, 0.5, 0.1, 1), 2, cost.clone()).unwrap();
    let problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());

    let mut input = problem.input(0);
    input.state = &problem.state[..1];
    assert!(matches!(mppi.plan(&input, &mut rollout), Err(PlanError::Input { field: "state", .. })));
    let nan = [f32::NAN, 0.0];
    input.state = &nan;
    let err = mppi.plan(&input, &mut rollout).unwrap_err();
    assert!(err.to_string().contains("state") && err.to_string().contains("NaN"), "{err}");

    let mut input = problem.input(0);
    input.occupied = &problem.occupied[..3];
    assert!(matches!(mppi.plan(&input, &mut rollout), Err(PlanError::Input { field: "occupied", .. })));

    let mut input = problem.input(0);
    input.forecast_env = &problem.env[..5];
    assert!(matches!(mppi.plan(&input, &mut rollout), Err(PlanError::Input { field: "forecast_env", .. })));

    let mut input = problem.input(0);
    input.zones = 3;
    assert!(matches!(mppi.plan(&input, &mut rollout), Err(PlanError::Input { field: "zones", .. })));

    let mut input = problem.input(0);
    input.bounds.min_deadband_k = 10.0;
    assert!(matches!(mppi.plan(&input, &mut rollout), Err(PlanError::Bounds(_))));

    // A cost that does not fit the model's state.
    let mut wrong = cost.clone();
    wrong.state_weights.push(1.0);
    let mut bad = Mppi::new(mppi_config(16, horizon, 0.5, 0.1, 1), 2, wrong).unwrap();
    assert!(matches!(bad.plan(&problem.input(0), &mut rollout), Err(PlanError::Cost(_))));

    // A model for another building.
    let mut other = NoModel { dims: RolloutDims { state: 2, action: 6, environment: 10 } };
    assert!(matches!(mppi.plan(&problem.input(0), &mut other), Err(PlanError::ModelDims { .. })));
    // A model that fails.
    let mut none = NoModel { dims: rollout.dims() };
    let err = mppi.plan(&problem.input(0), &mut none).unwrap_err();
    assert!(matches!(err, PlanError::Rollout { iteration: 0, source: RolloutError::Model(_) }), "{err}");

    // A model that answers without asking for the actions or returning predictions.
    struct Silent(RolloutDims);
    impl RolloutModel for Silent {
        fn dims(&self) -> RolloutDims {
            self.0
        }
        fn rollout(&mut self, _: &RolloutRequest<'_>, _: &mut dyn RolloutIo) -> Result<RolloutStats, RolloutError> {
            Ok(RolloutStats::default())
        }
    }
    let err = mppi.plan(&problem.input(0), &mut Silent(rollout.dims())).unwrap_err();
    assert!(matches!(err, PlanError::Rollout { source: RolloutError::Protocol(_), .. }), "{err}");

    let field = |r: Result<Mppi<QuadraticCost>, PlanError>| match r {
        Err(PlanError::Config { field, .. }) => field,
        other => panic!("expected a config error, got {:?}", other.err()),
    };
    assert_eq!(field(Mppi::new(mppi_config(0, 4, 0.5, 0.1, 1), 2, cost.clone())), "mppi.samples");
    assert_eq!(field(Mppi::new(mppi_config(8, 4, 0.5, 0.0, 1), 2, cost.clone())), "mppi.temperature");
    assert_eq!(field(Mppi::new(mppi_config(8, 4, -1.0, 0.1, 1), 2, cost.clone())), "mppi.noise_std");
    let mut per_dim = mppi_config(8, 4, 0.5, 0.1, 1);
    per_dim.noise_std = NoiseStd::PerDimension(vec![0.5; 3]);
    assert_eq!(field(Mppi::new(per_dim, 2, cost.clone())), "mppi.noise_std");
    let cem = Cem::new(CemConfig { samples: 10, elites: 11, ..CemConfig::default() }, 2, cost);
    assert!(matches!(cem, Err(PlanError::Config { field: "cem.elites", .. })));
}

#[test]
fn a_short_forecast_shortens_the_horizon() {
    let system = Linear::two_zone();
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let mut mppi = Mppi::new(mppi_config(32, 8, 0.5, 0.1, 1), 2, cost).unwrap();
    let problem = Problem::new(&X0, 3, 2, SetpointBounds::default());
    let out = mppi.plan(&problem.input(0), &mut rollout).unwrap();
    assert_eq!(out.horizon, 3);
    assert_eq!(out.sequence.len(), 3 * 4);
    assert_eq!(out.sequence_setpoints().len(), 3);
}

#[test]
fn rule_based_follows_occupancy_and_can_be_costed() {
    let horizon = 3;
    let mut problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());
    problem.occupied = vec![true, false, false, false, true, true];
    let mut none = NoModel { dims: Linear::two_zone().dims() };
    let mut rule = RuleBased::new(2, horizon).unwrap();
    let out = rule.plan(&problem.input(4), &mut none).unwrap();
    assert_eq!(out.setpoints, Setpoints { heating_c: vec![21.1, 18.3], cooling_c: vec![23.3, 26.7] });
    assert_eq!(out.sequence[4..8], [18.3, 26.7, 18.3, 26.7]);
    assert_eq!(out.cost, None);

    let system = Linear::two_zone();
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let mut rule = RuleBased::new(2, horizon).unwrap().evaluated_with(cost.clone());
    let out = rule.plan(&problem.input(4), &mut rollout).unwrap().clone();
    // The same sequence costed by hand.
    let reference = Linear::two_zone();
    let mut x = X0.to_vec();
    let mut expected = 0.0;
    for row in out.sequence.chunks_exact(4) {
        x = reference.step_state(&x, row);
        let x32: Vec<f32> = x.iter().map(|&v| v as f32).collect();
        let a32: Vec<f32> = row.iter().map(|&v| v as f32).collect();
        expected += mb2c_planner::Cost::step_cost(&cost, 0, &x32, &a32, &[true, true]);
    }
    let got = out.cost.unwrap().min;
    assert!((got - expected).abs() < 1e-3 * expected.abs().max(1.0), "{got} vs {expected}");
}

#[test]
fn the_clock_splits_model_and_selection_time() {
    let horizon = 4;
    let system = Linear::two_zone();
    let cost = system.cost(Q, R);
    let mut rollout = model(system);
    let problem = Problem::new(&X0, horizon, 2, SetpointBounds::default());
    let mut mppi = Mppi::new(mppi_config(16, horizon, 0.5, 0.1, 3), 2, cost).unwrap();
    // A fake clock: every reading advances it by 5 ns.
    let ticks = Cell::new(0u64);
    let clock = || {
        ticks.set(ticks.get() + 5);
        ticks.get()
    };
    let mut input = problem.input(9);
    input.clock = Some(&clock);
    let out = mppi.plan(&input, &mut rollout).unwrap();
    let t = out.timing;
    assert_eq!(t.rollout_calls, 3);
    let (model_ns, selection_ns, total) = (t.model_ns.unwrap(), t.selection_ns.unwrap(), t.total_ns.unwrap());
    // Per iteration the model call spans 6 readings (start, 2 in each callback, end): 25 ns, of
    // which 10 are in the callbacks (selection), so 15 ns are the model's.
    assert_eq!(model_ns, 3 * 15);
    assert_eq!(model_ns + selection_ns, total);
    let plan = out.to_plan(Stamp { run_id: "r".into(), step: 9, sim_time_s: 0 });
    assert_eq!(plan.planner, "mppi");
    assert_eq!(plan.samples, 16);
    assert_eq!(plan.iterations, 3);
    assert_eq!(plan.sequence.len(), horizon);
    assert_eq!(plan.noise_seed, out.noise_seed);
    assert!((plan.latency.total_ms - total as f64 / 1e6).abs() < 1e-12);
    assert!(plan.cost_min <= plan.cost_mean && plan.cost_mean <= plan.cost_max);
}

/// Zones with an ideal thermostat: the free-running temperature drifts 20 % of the way to the
/// outdoor temperature per step, the setpoints clamp it, the energy is what the clamping took,
/// and PMV is (T − 22.5)/1.5 in occupied zones (0 in empty ones, as the simulator masks it).
struct Thermostat {
    zones: usize,
}

impl BatchDynamics for Thermostat {
    fn dims(&self) -> RolloutDims {
        RolloutDims::for_layout(mb2c_msgs::Layout::new(self.zones))
    }
    fn step(&mut self, view: &mut StepView<'_>) -> Result<(), RolloutError> {
        view.par_for_each_sample(|_, state, action, env, next| {
            for zone in 0..state.len() / 5 {
                let t = state[zone * 5];
                let free = t + 0.2 * (env[0] - t);
                let (h, c) = (action[2 * zone], action[2 * zone + 1]);
                let t_next = free.clamp(h, c);
                let occupied = env[mb2c_msgs::Layout::OCCUPANCY_OFFSET + zone] > 0.5;
                next[zone * 5..zone * 5 + 5].copy_from_slice(&[
                    t_next,
                    40.0,
                    if occupied { (t_next - 22.5) / 1.5 } else { 0.0 },
                    (t_next - free).max(0.0),
                    (free - t_next).max(0.0),
                ]);
            }
        });
        Ok(())
    }
}

#[test]
fn mppi_on_the_papers_reward_heats_occupied_zones_and_sets_back_empty_ones() {
    let (zones, horizon) = (2, 4);
    let mut rollout = DynamicsRollout::new(Thermostat { zones });
    let cost = RewardCost::new(&Reward::PAPER).unwrap();
    let state = [20.0f32, 40.0, 0.0, 0.0, 0.0, 20.0, 40.0, 0.0, 0.0, 0.0];
    // 10 °C outside; zone 0 occupied, zone 1 empty, at every step.
    let mut env = Vec::new();
    for _ in 0..horizon {
        env.extend_from_slice(&[10.0f32, 50.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0]);
    }
    let occupied: Vec<bool> = (0..horizon).flat_map(|_| [true, false]).collect();
    let input = mb2c_planner::PlanInput {
        step: 0,
        state: &state,
        forecast_env: &env,
        occupied: &occupied,
        bounds: SetpointBounds::default(),
        zones,
        clock: None,
    };
    let mut mppi = Mppi::new(mppi_config(500, horizon, 1.0, 0.05, 10), zones, cost).unwrap();
    let out = mppi.plan(&input, &mut rollout).unwrap();
    // The rule-based start is 21.1 °C for the occupied zone; comfort (ρ = 4) pulls it up to the
    // 22.2 °C limit, closest to PMV 0. The empty zone's heating only costs energy.
    assert!(out.setpoints.heating_c[0] > 21.8, "{:?}", out.setpoints);
    assert!(out.setpoints.heating_c[1] < 18.8, "{:?}", out.setpoints);
    let rule_cost = {
        let mut rule = RuleBased::new(zones, horizon).unwrap().evaluated_with(RewardCost::new(&Reward::PAPER).unwrap());
        rule.plan(&input, &mut rollout).unwrap().cost.unwrap().min
    };
    assert!(out.cost.unwrap().min < rule_cost, "MPPI {:?} vs rule-based {rule_cost}", out.cost);
}

/// An empty zone whose heating only costs energy must stay set back at the heating minimum under
/// flat-ish weights (λ large against the cost differences, one iteration per step, closed loop).
/// The projected-perturbation update drifts off the bound (all projected perturbations point
/// inwards there); the raw-noise update does not.
#[test]
fn mppi_stays_on_a_cheapest_bound_with_flat_weights() {
    let (zones, horizon) = (1, 8);
    let state = [18.0f32, 40.0, 0.0, 0.0, 0.0];
    let mut env = Vec::new();
    for _ in 0..horizon {
        env.extend_from_slice(&[0.0f32, 50.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    }
    let occupied = vec![false; horizon];
    let mean_heating = |projected_update: bool| {
        let cost = RewardCost::new(&Reward::PAPER).unwrap();
        let config = MppiConfig { projected_update, ..mppi_config(1000, horizon, 1.0, 10.0, 1) };
        let mut mppi = Mppi::new(config, zones, cost).unwrap();
        let mut rollout = DynamicsRollout::new(Thermostat { zones });
        let mut total = 0.0;
        for step in 0..40u64 {
            let input = mb2c_planner::PlanInput {
                step,
                state: &state,
                forecast_env: &env,
                occupied: &occupied,
                bounds: SetpointBounds::default(),
                zones,
                clock: None,
            };
            total += mppi.plan(&input, &mut rollout).unwrap().setpoints.heating_c[0];
        }
        total / 40.0
    };
    let (raw, projected) = (mean_heating(false), mean_heating(true));
    let floor = SetpointBounds::default().heating_min_c;
    assert!(raw < floor + 0.1, "raw-noise update: mean heating setpoint {raw}");
    assert!(projected > raw + 0.2, "projected update {projected} should show the bias (raw {raw})");
}
