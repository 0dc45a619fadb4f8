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
    };
    let mut planners: Vec<Box<dyn Planner + Send>> = vec![
        Box::new(Mppi::new(mppi_config, 2, cost.clone()).unwrap()),
        Box::new(Cem::new(CemConfig { samples: 300, horizon, elites: 30, iterations: 2, ..CemConfig::default() }, 2, cost.clone()).unwrap()),
        Box::new(RandomShooting::new(RandomShootingConfig { samples: 300, horizon, seed: 1 }, 2, cost.clone()).unwrap()),
        Box::new(RuleBased::new(2, horizon).unwrap().evaluated_with(cost)),
    ];
    // Run inside the pool, so that the parallel loops use the workers' own queues rather than
    // the global injector (whose blocks are allocated as jobs are pushed from outside).
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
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
            let before = mb2c_testkit::allocations();
            for step in 3..13 {
                planner.plan(&problem.input(step), &mut rollout).unwrap();
            }
            let allocations = mb2c_testkit::allocations() - before;
            assert_eq!(allocations, 0, "{} allocated {allocations} times in 10 plans", planner.name());
        }
    });
}
