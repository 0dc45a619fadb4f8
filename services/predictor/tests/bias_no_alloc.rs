//! The bias correction's steady state allocates nothing of its own: correcting a served rollout
//! allocates nothing at all, and taking in an observation no more than the one-sample replay's
//! matrix products do (`gemm` takes packing buffers from the heap on some CPUs; the packed
//! kernel none).
//!
//! Its own test binary, because it installs a counting global allocator.

use mb2c_msgs::Layout;
use mb2c_predictor::bias::{BiasConfig, HorizonBias};

#[global_allocator]
static GLOBAL: mb2c_testkit::CountingAllocator = mb2c_testkit::CountingAllocator;

#[test]
fn observing_and_correcting_do_not_allocate() {
    let (zones, horizon, samples) = (5, 20, 200);
    let mut model = mb2c_testkit::random_ensemble(zones, &[32, 32], 3, 7);
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    assert_eq!(e, Layout::new(zones).environment_dim());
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
    assert!(observing <= replays, "ten observations allocated {observing} times, their replays alone {replays}");
    let mut out = vec![0.0f32; samples * horizon * s];
    bias.correct(0, &env, &mut out);
    let before = mb2c_testkit::allocations();
    bias.correct(3600, &env, &mut out);
    assert_eq!(mb2c_testkit::allocations() - before, 0, "correcting a rollout allocated");
    assert!(
        out.iter().all(|v| v.is_finite()) && out.iter().any(|&v| v != 0.0),
        "the replays gave residuals to correct"
    );
}
