//! The hot paths allocate nothing of their own: once the buffers are prepared, a rollout through
//! the packed layers allocates nothing, and a rollout through `gemm` or a training step at most
//! what its matrix products do (gemm 0.19 takes one or two packing buffers per product from the
//! heap, depending on the shape; everything else comes from the prepared workspaces).
//! This binary counts every heap allocation of the process with a counting global allocator.

use mb2c_model::{
    Adam, AdamConfig, Dataset, Ensemble, EnsembleMode, Mlp, MlpShape, Normalisation, TrainingInfo, VariableNames,
    Workspace,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[global_allocator]
static GLOBAL: mb2c_testkit::CountingAllocator = mb2c_testkit::CountingAllocator;

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = mb2c_testkit::allocations();
    f();
    mb2c_testkit::allocations() - before
}

fn ensemble(members: usize, hidden: Vec<usize>) -> Ensemble {
    let names = VariableNames::for_zones(&["A".to_string(), "B".to_string()]);
    let (s, a, e) = (names.state_dim(), names.action_dim(), names.environment_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut data = Dataset::new(names.clone());
    for i in 0..16u64 {
        let row = |n: usize, rng: &mut ChaCha8Rng| (0..n).map(|_| rng.random_range(0.0..30.0)).collect::<Vec<f32>>();
        let (st, ac, en, nx) = (row(s, &mut rng), row(a, &mut rng), row(e, &mut rng), row(s, &mut rng));
        data.push(i, i * 900, &st, &ac, &en, &nx).unwrap();
    }
    let norm = Normalisation::from_rows(&data, &(0..16).collect::<Vec<_>>());
    let shape = MlpShape::new(s + a + e, hidden, s);
    let members = (0..members).map(|_| Mlp::xavier(shape.clone(), &mut rng)).collect();
    let info = TrainingInfo::untrained();
    Ensemble::new(names, shape, norm, members, EnsembleMode::Weighted, info).unwrap()
}

/// One test in this binary: the counter is the process's, and tests of one binary run side by
/// side on threads of that process.
#[test]
fn hot_paths_allocate_nothing_of_their_own() {
    // Measured on a pool whose workers have all started (see `mb2c_testkit::started_pool`).
    mb2c_testkit::started_pool(2).install(|| {
        packed_rollouts_and_predictions_allocate_nothing();
        rollouts_and_training_steps_allocate_no_more_than_their_matrix_products();
    });
}

/// Through the packed layers (the default wherever a SIMD kernel exists, and the portable loop
/// elsewhere when asked for) a rollout and a one-step prediction allocate nothing at all.
fn packed_rollouts_and_predictions_allocate_nothing() {
    let members = 3;
    let mut model = ensemble(members, vec![64, 64]);
    model.set_packed_layers(true);
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    let (k, h) = (400, 5);
    let (state, env, actions) = (vec![21.0f32; s], vec![10.0f32; h * e], vec![22.0f32; k * h * a]);
    let mut out = vec![0.0f32; k * h * s];
    let mut one = vec![0.0f32; members * s];
    model.prepare_rollouts(k);
    // Warm-up: the pool's queues (see the rounds below).
    for _ in 0..5 {
        model.rollout_into(&state, &env, &actions, k, h, &mut out).unwrap();
        model.predict_members_into(&state, &actions[..a], &env[..e], &mut one).unwrap();
    }
    let predict =
        allocations_during(|| model.predict_members_into(&state, &actions[..a], &env[..e], &mut one).unwrap());
    assert_eq!(predict, 0, "a one-step prediction through the packed layers allocated");
    let rounds = mb2c_testkit::allocation_rounds(5, || {
        model.rollout_into(&state, &env, &actions, k, h, &mut out).unwrap();
    });
    assert_eq!(rounds.last(), Some(&0), "a rollout through the packed layers allocated in every round: {rounds:?}");
}

/// Through `gemm`, which takes packing buffers from the heap on some CPUs.
fn rollouts_and_training_steps_allocate_no_more_than_their_matrix_products() {
    let (members, hidden) = (3, vec![64, 64]);
    let mut model = ensemble(members, hidden.clone());
    model.set_packed_layers(false);
    let (s, a, e) = (model.state_dim(), model.action_dim(), model.environment_dim());
    let (k, h) = (400, 5);
    let state = vec![21.0f32; s];
    let env = vec![10.0f32; h * e];
    let actions = vec![22.0f32; k * h * a];
    let mut out = vec![0.0f32; k * h * s];
    model.prepare_rollouts(k);
    // Warm-up: gemm's thread-local packing slab is made on a thread's first product, and one
    // warm-up call may leave a pool thread idle (the other ran every share).
    for _ in 0..5 {
        model.rollout_into(&state, &env, &actions, k, h, &mut out).unwrap();
    }
    let rollout = allocations_during(|| model.rollout_into(&state, &env, &actions, k, h, &mut out).unwrap());
    // What the members' forward passes alone allocate (inside gemm) on one share of the samples.
    let parts = model.rollout_parts(k);
    let rows = k.div_ceil(parts);
    let mut ws = Workspace::for_inference(model.shape(), rows);
    let x = vec![0.5f32; rows * model.shape().input];
    model.members()[0].forward(&x, rows, &mut ws);
    let forward = allocations_during(|| {
        model.members()[0].forward(&x, rows, &mut ws);
    });
    // Slack of one per pool thread for that one-time thread-local set-up (gemm's slab, rayon's
    // injector blocks), should a thread still run its first product here.
    let bound = parts * h * members * forward + rayon::current_num_threads();
    assert!(rollout <= bound, "a rollout allocated {rollout} times; its forward passes account for {bound}");

    let mut one = vec![0.0f32; members * s];
    model.predict_members_into(&state, &actions[..a], &env[..e], &mut one).unwrap();
    let predict =
        allocations_during(|| model.predict_members_into(&state, &actions[..a], &env[..e], &mut one).unwrap());
    assert!(predict <= members * (hidden.len() + 1), "one-step prediction allocated {predict} times");

    // A training step: forward, backward (two products per layer but the first) and Adam.
    let shape = model.shape().clone();
    let mut mlp = model.members()[0].clone();
    let batch = 256;
    let x = vec![0.5f32; batch * shape.input];
    let t = vec![0.1f32; batch * shape.output];
    let mut ws = Workspace::for_training(&shape, batch);
    let mut adam = Adam::new(AdamConfig::default(), shape.parameter_count());
    mlp.forward_backward(&x, &t, batch, &mut ws);
    adam.step(mlp.parameters_mut(), ws.gradient());
    let step = allocations_during(|| {
        mlp.forward_backward(&x, &t, batch, &mut ws);
        adam.step(mlp.parameters_mut(), ws.gradient());
    });
    let products = shape.layers() + 2 * shape.layers() - 1;
    assert!(step <= 2 * products, "a training step allocated {step} times for {products} matrix products");
}
