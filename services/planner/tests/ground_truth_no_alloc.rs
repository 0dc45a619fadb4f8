//! Steady-state control over ground-truth rollouts allocates nothing: the twin's advance and check,
//! the rollouts (restores, simulator steps, writes) and MPPI's selection, step after step.
//!
//! Its own test binary, because it installs a counting global allocator.

use mb2c_msgs::{Forecast, Layout, Setpoints};
use mb2c_planner::{GroundTruthRollouts, PlanInputBuffers, controllers};
use mb2c_scenario::Scenario;

#[global_allocator]
static GLOBAL: mb2c_testkit::CountingAllocator = mb2c_testkit::CountingAllocator;

#[test]
fn ground_truth_control_steps_do_not_allocate() {
    let s = Scenario::from_toml(
        "seed = 2\n[simulator]\nstart = \"01-14\"\ndays = 1\nlate_occupancy_probability = 0.5\n\
         [controller]\nkind = \"mppi\"\nrollouts = \"ground-truth\"\nsamples = 40\nhorizon = 6\n[controller.cem]\nelites = 4\n",
        "<test>",
    )
    .unwrap();
    // Run inside the pool, so that the parallel loops use the workers' own queues rather than
    // the global injector (whose blocks are allocated as jobs are pushed from outside).
    let pool = mb2c_testkit::started_pool(2);
    pool.install(|| {
        let mut simulator = mb2c_building::from_scenario(&s, "no-alloc").unwrap();
        let mut model = GroundTruthRollouts::for_scenario(&s, "no-alloc").unwrap();
        let info = simulator.info().clone();
        let layout = Layout::new(info.zones.len());
        let mut planner = controllers::build(&s, &info).unwrap();
        let mut buffers = PlanInputBuffers::default();
        let mut forecast = Forecast { stamp: Default::default(), steps: Vec::new() };
        let mut setpoints = Setpoints::uniform(layout.zones, 0.0, 0.0);
        let mut control_step = |step: u64| {
            model.observe(simulator.observation()).unwrap();
            simulator.forecast_into(s.controller.horizon, &mut forecast);
            buffers.fill(layout, info.step_seconds, simulator.observation(), &forecast, s.controller.horizon).unwrap();
            let output = planner.plan(&buffers.input(step, info.bounds, layout.zones), &mut model).unwrap();
            // Field by field: a derived `clone_from` would allocate.
            setpoints.heating_c.copy_from_slice(&output.setpoints.heating_c);
            setpoints.cooling_c.copy_from_slice(&output.setpoints.cooling_c);
            simulator.step(&setpoints, false).unwrap();
        };
        // Warm-up: the model's buffers, the output's vectors, the workers' queues.
        for step in 0..3 {
            control_step(step);
        }
        let before = mb2c_testkit::allocations();
        for step in 3..23 {
            control_step(step);
        }
        let allocations = mb2c_testkit::allocations() - before;
        assert_eq!(allocations, 0, "{allocations} allocations in 20 control steps over ground-truth rollouts");
    });
}
