//! Steady-state plans allocate nothing: every sample, noise and cost buffer is allocated when the
//! planner is built (and the in-process model's buffers on its first call).
//!
//! Its own test binary, because it installs a counting global allocator.

mod common;

use common::{Linear, Problem, model};
use mb2c_msgs::SetpointBounds;
use mb2c_planner::{
    Cem, CemConfig, Mppi, MppiConfig, NoiseStd, Planner, RandomShooting, RandomShootingConfig, RuleBased, WarmStart,
};

#[global_allocator]
static GLOBAL: mb2c_testkit::CountingAllocator = mb2c_testkit::CountingAllocator;

#[test]
fn steady_state_plans_do_not_allocate() {
    let horizon = 10;
    let system = Linear::two_zone();
    let cost = system.cost(1.0, 0.5);
    let mut rollout = model(system);
    let problem = Problem::new(&[1.0, -0.8], horizon, 2, SetpointBounds::default());
    let mppi_config = MppiConfig {
        samples: 300,
        horizon,
        noise_std: NoiseStd::Uniform(0.5),
        temperature: 0.1,
        iterations: 2,
        warm_start: WarmStart::AppendRuleBased,
        seed: 1,
        projected_update: false,
        noise_correlation: 0.0,
        target_ess: None,
        adapted_sigma_floor_c: None,
    };
    // λ adapted to the effective sample size: the bisection reuses the weight buffer.
    let adapted = MppiConfig { target_ess: Some(20.0), ..mppi_config.clone() };
    // …and σ adapted between the iterations: the squares share the partial-sum buffer.
    let converged = MppiConfig { adapted_sigma_floor_c: Some(0.05), ..adapted.clone() };
    let mut planners: Vec<Box<dyn Planner + Send>> = vec![
        Box::new(Mppi::new(mppi_config, 2, cost.clone()).unwrap()),
        Box::new(Mppi::new(adapted, 2, cost.clone()).unwrap()),
        Box::new(Mppi::new(converged, 2, cost.clone()).unwrap()),
        Box::new(
            Cem::new(
                CemConfig { samples: 300, horizon, elites: 30, iterations: 2, ..CemConfig::default() },
                2,
                cost.clone(),
            )
            .unwrap(),
        ),
        Box::new(
            RandomShooting::new(RandomShootingConfig { samples: 300, horizon, seed: 1 }, 2, cost.clone()).unwrap(),
        ),
        Box::new(RuleBased::new(2, horizon).unwrap().evaluated_with(cost)),
    ];
    // Run inside the pool, so that the parallel loops use the workers' own queues rather than
    // the global injector (whose blocks are allocated as jobs are pushed from outside).
    let pool = mb2c_testkit::started_pool(2);
    // The counter sees allocations at all.
    let probe = mb2c_testkit::allocations();
    std::hint::black_box(vec![0u8; 64]);
    assert!(mb2c_testkit::allocations() > probe);
    pool.install(|| {
        for planner in &mut planners {
            // Warm-up: the model's buffers, the output's vectors, the workers' queues.
            for step in 0..3 {
                planner.plan(&problem.input(step), &mut rollout).unwrap();
            }
            // Rounds of 10 plans (code of the planner's that allocates does so in every plan).
            let mut step = 3;
            let rounds = mb2c_testkit::allocation_rounds(5, || {
                for _ in 0..10 {
                    planner.plan(&problem.input(step), &mut rollout).unwrap();
                    step += 1;
                }
            });
            assert_eq!(rounds.last(), Some(&0), "{} allocated in every round of 10 plans: {rounds:?}", planner.name());
        }
    });
}
