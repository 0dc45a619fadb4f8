//! The predictor's steady state allocates nothing of its own. Serving a rollout request (with the
//! members' disagreement, the bias correction and the first occupied steps' comfort map)
//! allocates nothing through the packed layers.
//! The bias correction: correcting a served rollout
//! allocates nothing at all, and taking in an observation nothing through the packed layers (the
//! default wherever a SIMD kernel exists) and no more than the one-sample replay's matrix
//! products through `gemm` (which takes packing buffers from the heap on some CPUs).
//!
//! Its own test binary, because it installs a counting global allocator.

use mb2c_msgs::rollout_flags;
use mb2c_msgs::{Layout, Observation, RolloutHeader, RolloutLayout};
use mb2c_predictor::arrival::{ArrivalConfig, ArrivalPmv};
use mb2c_predictor::bias::{BiasConfig, HorizonBias};
use mb2c_predictor::{PredictorCore, PredictorSettings};

#[global_allocator]
static GLOBAL: mb2c_testkit::CountingAllocator = mb2c_testkit::CountingAllocator;

/// One test in this binary: the counter is the process's, and tests of one binary run side by
/// side on threads of that process.
#[test]
fn the_steady_state_allocates_nothing_of_its_own() {
    let pool = mb2c_testkit::started_pool(2);
    pool.install(|| {
        serving_a_rollout();
        observe_and_correct(true);
        observe_and_correct(false);
    });
}

/// 200 samples × 20 steps with the disagreement, through the packed layers, the bias and the
/// comfort map on (the map fitted, and an arrival in the request).
fn serving_a_rollout() {
    let (zones, horizon, samples) = (5, 20, 200);
    let mut model = mb2c_testkit::random_ensemble(zones, &[32, 32], 3, 7);
    model.set_packed_layers(true);
    let bias = BiasConfig { half_life_days: 4.0, prior_samples: 4.0 };
    let arrival = ArrivalConfig { steps: 4, half_life_days: 14.0 };
    let settings =
        PredictorSettings { bias: Some((bias, horizon)), arrival: Some(arrival), ..PredictorSettings::default() };
    let building = mb2c_testkit::building("embedded", zones);
    let mut core = PredictorCore::new(&building, settings, model, 1, samples).unwrap();
    // Occupied observations that fit the map, the last one empty.
    let observations: Vec<Observation> =
        (0..=60u64).map(|step| mb2c_testkit::comfort_law_observation(step, zones, step < 60)).collect();
    for obs in &observations {
        core.observe(obs).unwrap();
    }
    // The map's own update (its fit re-solved every step, the arrival offsets included).
    let mut map = ArrivalPmv::new(arrival, zones, 900).unwrap();
    let rounds = mb2c_testkit::allocation_rounds(5, || observations.iter().for_each(|obs| map.observe(obs)));
    assert_eq!(rounds.last(), Some(&0), "the comfort map's update allocated in every round: {rounds:?}");
    assert!(map.coefficients(0).is_some(), "the map is fitted");
    let layout = RolloutLayout::for_zones(Layout::new(zones), samples, horizon, true);
    let header = RolloutHeader {
        request_id: 1,
        step: 3,
        samples: samples as u32,
        horizon: horizon as u32,
        state_dim: layout.state_dim as u32,
        action_dim: layout.action_dim as u32,
        env_dim: layout.env_dim as u32,
        flags: rollout_flags::DISAGREEMENT,
        ..Default::default()
    };
    let mut request: Vec<f32> = (0..layout.request_len()).map(|i| 18.0 + (i * 7 % 19) as f32 * 0.5).collect();
    let (_, env, _) = layout.split_request_mut(&mut request).unwrap();
    for (h, row) in env.chunks_exact_mut(layout.env_dim).enumerate() {
        row[Layout::OCCUPANCY_OFFSET..].fill(if h >= 2 { 1.0 } else { 0.0 });
    }
    let mut response = vec![0.0f32; layout.response_len()];
    // Warm-up: the pool's queues.
    for _ in 0..3 {
        core.serve(&header, &request, &mut response).unwrap();
    }
    let rounds = mb2c_testkit::allocation_rounds(5, || core.serve(&header, &request, &mut response).unwrap());
    assert_eq!(rounds.last(), Some(&0), "serving a rollout allocated in every round: {rounds:?}");
    assert!(response.iter().all(|v| v.is_finite()), "the served rollout is finite");
}

/// The steady state through the packed layers (`packed`) or through `gemm`.
fn observe_and_correct(packed: bool) {
    let (zones, horizon, samples) = (5, 20, 200);
    let mut model = mb2c_testkit::random_ensemble(zones, &[32, 32], 3, 7);
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    assert_eq!(e, Layout::new(zones).environment_dim());
    model.set_packed_layers(packed);
    model.prepare_rollouts(samples);
    let config = BiasConfig { half_life_days: 4.0, prior_samples: 4.0 };
    let mut bias = HorizonBias::new(config, horizon, zones, 900, a).unwrap();
    let (state, action, environment) = (vec![21.0f32; s], vec![22.0f32; a], vec![1.0f32; e]);
    let observe = |bias: &mut HorizonBias, model: &mut mb2c_model::Ensemble, step: u64| {
        bias.observe(model, step, step * 900, &state, &action, &environment).unwrap()
    };
    for step in 0..=horizon as u64 + 2 {
        observe(&mut bias, &mut model, step);
    }
    // What ten one-sample replays allocate by themselves; the first ten also warm the buffers a
    // matrix product keeps per thread, whichever of the pool's threads it lands on.
    let (env, actions) = (vec![1.0f32; horizon * e], vec![22.0f32; horizon * a]);
    let mut replayed = vec![0.0f32; horizon * s];
    let mut replay_ten = |model: &mut mb2c_model::Ensemble| {
        let before = mb2c_testkit::allocations();
        for _ in 0..10 {
            model.rollout_into(&state, &env, &actions, 1, horizon, &mut replayed).unwrap();
        }
        mb2c_testkit::allocations() - before
    };
    replay_ten(&mut model);
    let before = mb2c_testkit::allocations();
    for step in horizon as u64 + 3..horizon as u64 + 13 {
        observe(&mut bias, &mut model, step);
    }
    let observing = mb2c_testkit::allocations() - before;
    let replays = replay_ten(&mut model);
    let path = if packed { "packed layers" } else { "gemm" };
    assert!(
        observing <= replays,
        "{path}: ten observations allocated {observing} times, their replays alone {replays}"
    );
    if packed {
        assert_eq!(replays, 0, "ten one-sample replays through the packed layers allocated");
    }
    let mut out = vec![0.0f32; samples * horizon * s];
    bias.correct(0, &env, &mut out);
    let before = mb2c_testkit::allocations();
    bias.correct(3600, &env, &mut out);
    assert_eq!(mb2c_testkit::allocations() - before, 0, "{path}: correcting a rollout allocated");
    assert!(
        out.iter().all(|v| v.is_finite()) && out.iter().any(|&v| v != 0.0),
        "the replays gave residuals to correct"
    );
}
