//! The hot paths allocate nothing of their own: once the buffers are prepared, a rollout or a
//! training step allocates at most what its matrix products do (gemm 0.19 takes one or two
//! packing buffers per product from the heap, depending on the shape; everything else comes from
//! the prepared workspaces).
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

#[test]
fn rollouts_and_training_steps_allocate_no_more_than_their_matrix_products() {
    let (members, hidden) = (3, vec![64, 64]);
    let mut model = ensemble(members, hidden.clone());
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

/// Buffers prepared for K samples fit every smaller batch too (fewer, larger shares included), so
/// the planners' iterations of K / 5 and the last short batches never allocate them again.
#[test]
fn buffers_prepared_for_k_fit_every_smaller_batch() {
    let mut model = ensemble(2, vec![16]);
    for pool_threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(pool_threads).build().unwrap();
        pool.install(|| {
            for max in [1, 63, 200, 1000, 2500] {
                model.prepare_rollouts(max);
                let (shares, each) = model.rollout_buffers();
                for k in 1..=max {
                    let parts = model.rollout_parts(k);
                    assert!(
                        parts <= shares && k.div_ceil(parts) < each,
                        "{pool_threads} threads, prepared for {max}: {k} samples need {parts} shares of {}, have {shares} of {each}",
                        k.div_ceil(parts) + 1
                    );
                }
            }
        });
    }
}
