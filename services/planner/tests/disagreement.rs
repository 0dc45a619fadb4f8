//! The ensemble-disagreement penalty over `mb2c_testkit::disagreeing_pair`, two members that
//! agree while the heating setpoint is at most 20 °C and spread by 2 · (heating − 20) Δ-stds
//! above it (so with uniform weights the per-step spread √v is heating − 20 there): a penalised
//! planner keeps to where they agree, an unpenalised one plans as it always did, and both are
//! deterministic.

use mb2c_msgs::{Layout, PlanDisagreement, SetpointBounds};
use mb2c_planner::{
    BatchDynamics, Cost, DynamicsRollout, EnsembleRollout, Mppi, MppiConfig, NoiseStd, PlanInput, PlanOutput, Planner,
    RandomShooting, RandomShootingConfig, RolloutDims, RolloutError, StepView, WarmStart,
};
use mb2c_scenario::Scenario;

const SPREAD: f32 = 2.0;
const THRESHOLD: f64 = mb2c_testkit::DISAGREEMENT_THRESHOLD_C as f64;

/// (heating − 22.2 °C)² per step, and the penalty: without it the best heating is the bound,
/// with a penalty of 10 per unit of spread it is 20 °C, where the members start to disagree
/// ((22.2 − h)² + 10 (h − 20) grows for h > 20).
struct WarmIsBetter {
    penalty: f64,
}

impl Cost for WarmIsBetter {
    fn step_cost(&self, _step: usize, _next_state: &[f32], action: &[f32], _occupied: &[bool]) -> f64 {
        (f64::from(action[0]) - 22.2).powi(2)
    }
    fn check(&self, _dims: RolloutDims, _zones: usize) -> Result<(), String> {
        Ok(())
    }
    fn disagreement_penalty(&self) -> f64 {
        self.penalty
    }
}

/// One zone at 20 °C, no weather, occupied throughout.
struct Problem {
    state: Vec<f32>,
    env: Vec<f32>,
    occupied: Vec<bool>,
}

impl Problem {
    fn new(horizon: usize) -> Self {
        Self {
            state: vec![20.0, 40.0, 0.0, 0.0, 0.0],
            env: vec![0.0; horizon * Layout::new(1).environment_dim()],
            occupied: vec![true; horizon],
        }
    }
    fn input(&self, step: u64) -> PlanInput<'_> {
        PlanInput {
            step,
            state: &self.state,
            forecast_env: &self.env,
            occupied: &self.occupied,
            bounds: SetpointBounds::default(),
            zones: 1,
            clock: None,
        }
    }
}

fn toy(samples: usize, horizon: usize) -> EnsembleRollout {
    EnsembleRollout::new(mb2c_testkit::disagreeing_pair(SPREAD), 1, samples, horizon)
}

fn mppi(penalty: f64, samples: usize, horizon: usize) -> Mppi<WarmIsBetter> {
    let config = MppiConfig {
        samples,
        horizon,
        noise_std: NoiseStd::Uniform(0.5),
        temperature: 0.05,
        iterations: 10,
        warm_start: WarmStart::AppendLast,
        seed: 3,
        projected_update: false,
        noise_correlation: 0.0,
        target_ess: None,
        adapted_sigma_floor_c: None,
    };
    Mppi::new(config, 1, WarmIsBetter { penalty }).unwrap()
}

fn shooting(penalty: f64, samples: usize, horizon: usize) -> RandomShooting<WarmIsBetter> {
    RandomShooting::new(RandomShootingConfig { samples, horizon, seed: 3 }, 1, WarmIsBetter { penalty }).unwrap()
}

/// The recorded spread of a random-shooting plan is the chosen sample's: Σ_t max(0, h_t − 20)
/// (√v = heating − 20 with uniform weights), the first step's alone, and none when unpenalised.
fn check_recorded_spread(out: &PlanOutput) {
    let above = |h: f64| (h - THRESHOLD).max(0.0);
    let expected: f64 = out.sequence.chunks_exact(2).map(|pair| above(pair[0])).sum();
    let d = out.disagreement.expect("a penalised plan records its disagreement");
    assert!((d.horizon_sum - expected).abs() < 1e-4, "{d:?} vs {expected}");
    assert!((d.first_step - above(out.setpoints.heating_c[0])).abs() < 1e-4, "{d:?} vs {:?}", out.setpoints);
}

#[test]
fn penalised_planners_keep_to_where_the_members_agree() {
    let (samples, horizon) = (2000, 2);
    let problem = Problem::new(horizon);
    let mut model = toy(samples, horizon);
    let free = shooting(0.0, samples, horizon).plan(&problem.input(1), &mut model).unwrap().clone();
    let penalised = shooting(10.0, samples, horizon).plan(&problem.input(1), &mut model).unwrap().clone();
    assert!(free.setpoints.heating_c[0] > 21.7, "random shooting without a penalty: {:?}", free.setpoints);
    assert_eq!(free.disagreement, None);
    let h = penalised.setpoints.heating_c[0];
    assert!((h - THRESHOLD).abs() < 0.4, "random shooting with a penalty: heating {h}");
    check_recorded_spread(&penalised);

    let (samples, horizon) = (500, 4);
    let problem = Problem::new(horizon);
    let mut model = toy(samples, horizon);
    let free = mppi(0.0, samples, horizon).plan(&problem.input(1), &mut model).unwrap().clone();
    let penalised = mppi(10.0, samples, horizon).plan(&problem.input(1), &mut model).unwrap().clone();
    assert!(free.setpoints.heating_c[0] > 21.8, "MPPI without a penalty: {:?}", free.setpoints);
    assert_eq!(free.disagreement, None);
    let h = penalised.setpoints.heating_c[0];
    assert!((h - THRESHOLD).abs() < 0.3, "MPPI with a penalty: heating {h}");
    let d = penalised.disagreement.expect("recorded");
    // The importance-weighted mean of the samples' spreads: far below the ~2 per step of the
    // heating the unpenalised plan chose.
    assert!((0.0..0.5).contains(&d.first_step) && d.horizon_sum < 4.0 * 0.5, "{d:?}");
}

#[test]
fn penalised_plans_are_deterministic_on_one_and_two_threads() {
    let (samples, horizon) = (200, 4);
    let problem = Problem::new(horizon);
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    for threads in [1, 2] {
        let run = || {
            let mut model = toy(samples, horizon);
            let a = mppi(2.0, samples, horizon).plan(&problem.input(7), &mut model).unwrap().clone();
            let b = shooting(2.0, samples, horizon).plan(&problem.input(7), &mut model).unwrap().clone();
            (a, b)
        };
        let (first, second) = pool(threads).install(|| (run(), run()));
        assert_eq!(first, second, "{threads} thread(s)");
        assert!(first.0.disagreement.is_some() && first.1.disagreement.is_some());
    }
}

/// The scenario's controller with `controller.disagreement_penalty = 0` plans exactly as before the
/// penalty (the model is asked for no disagreement, the plan records none); without the key it
/// takes the default penalty, records the disagreement and plans differently.
#[test]
fn without_a_penalty_the_scenarios_plans_are_unchanged() {
    let info = mb2c_testkit::building("embedded", 1);
    let plan = |toml: &str| {
        let text = format!("[controller]\nsamples = 200\nhorizon = 4\n{toml}");
        let scenario = Scenario::from_toml(&text, "<test>").unwrap();
        let mut planner = mb2c_planner::controllers::build(&scenario, &info).unwrap();
        let problem = Problem::new(4);
        let mut model = toy(200, 4);
        planner.plan(&problem.input(2), &mut model).unwrap().clone()
    };
    let off = plan("disagreement_penalty = 0.0\n");
    assert_eq!(off.disagreement, None);
    let default = plan("");
    let explicit = format!("disagreement_penalty = {:?}\n", mb2c_scenario::DEFAULT_DISAGREEMENT_PENALTY);
    assert_eq!(plan(&explicit), default);
    assert!(default.disagreement.is_some());
    let penalised = plan("disagreement_penalty = 5.0\n");
    assert!(penalised.disagreement.is_some_and(|d| d.horizon_sum >= d.first_step && d.first_step >= 0.0));
    assert_ne!(penalised.sequence, off.sequence);
}

/// A model without members (any `BatchDynamics`, like the ground truth) has no disagreement: the
/// penalised plan is the unpenalised one, recording zero.
#[test]
fn a_model_without_members_has_no_disagreement() {
    struct Still;
    impl BatchDynamics for Still {
        fn dims(&self) -> RolloutDims {
            RolloutDims { state: 5, action: 2, environment: Layout::new(1).environment_dim() }
        }
        fn step(&mut self, view: &mut StepView<'_>) -> Result<(), RolloutError> {
            view.for_each_sample(|_, state, _, _, next| next.copy_from_slice(state));
            Ok(())
        }
    }
    let (samples, horizon) = (100, 3);
    let problem = Problem::new(horizon);
    let mut model = DynamicsRollout::new(Still);
    let free = mppi(0.0, samples, horizon).plan(&problem.input(4), &mut model).unwrap().clone();
    let penalised = mppi(10.0, samples, horizon).plan(&problem.input(4), &mut model).unwrap().clone();
    assert_eq!(penalised.disagreement, Some(PlanDisagreement::default()));
    assert_eq!(PlanOutput { disagreement: None, ..penalised }, free);
}
