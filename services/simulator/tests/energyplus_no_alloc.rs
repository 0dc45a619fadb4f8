//! Once running, a step of the EnergyPlus backend allocates nothing on the Rust side (the
//! observation is swapped between two buffers, the setpoints copied into a fixed slot, the
//! forecast written into the caller's buffers). EnergyPlus's own C++ allocations do not go
//! through Rust's allocator and are not counted.
//!
//! Its own test binary, because it installs a counting global allocator. Needs the engine
//! (`scripts/setup-energyplus.sh`; `MB2C_SKIP_ENERGYPLUS=1` to skip on purpose).

mod energyplus_common;

use energyplus_common::*;
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{Forecast, Setpoints};
use mb2c_simulator::energyplus::EnergyPlusBackend;
use mb2c_simulator::{Backend, Period};

#[global_allocator]
static GLOBAL: mb2c_testkit::CountingAllocator = mb2c_testkit::CountingAllocator;

#[test]
fn steady_state_steps_do_not_allocate() {
    if !energyplus_available() {
        return;
    }
    let period = Period { start_year: 1991, start_month: 1, start_day: 8, days: 1 };
    let mut backend = EnergyPlusBackend::new(config(CHICAGO, period, "no-alloc")).unwrap();
    let policy = RuleBased::default();
    let mut forecast = Forecast { stamp: Default::default(), steps: Vec::new() };
    let mut setpoints = Setpoints::default();
    let mut step = |backend: &mut EnergyPlusBackend| {
        backend.forecast_into(HORIZON, &mut forecast);
        policy.decide_from_forecast(&forecast, &mut setpoints).unwrap();
        backend.step(&setpoints, false).unwrap();
    };
    for _ in 0..4 {
        step(&mut backend);
    }
    let before = mb2c_testkit::allocations();
    // Through the morning: setback, occupancy starting, heating and cooling.
    for _ in 4..80 {
        step(&mut backend);
    }
    let allocations = mb2c_testkit::allocations() - before;
    assert_eq!(backend.steps_taken(), 80);
    assert_eq!(allocations, 0, "76 steps allocated {allocations} times");
    backend.finish().unwrap();
}
