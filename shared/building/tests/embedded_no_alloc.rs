//! Once built, a step of the embedded model allocates nothing: every buffer (network scratch,
//! solar clipping, observation, forecast) is sized at construction and reused, including the
//! forecast the rule-based policy reads and snapshot restores into an existing simulator.
//!
//! Its own test binary, because it installs a counting global allocator.

use mb2c_building::Period;
use mb2c_building::{EmbeddedConfig, EmbeddedSimulator, LateStay};
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{Forecast, Setpoints, Stamp};
use mb2c_weather::Epw;

#[global_allocator]
static GLOBAL: mb2c_testkit::CountingAllocator = mb2c_testkit::CountingAllocator;

#[test]
fn stepping_allocates_nothing() {
    for (city, month) in [("chicago", 1), ("fresno", 7)] {
        let mut config = EmbeddedConfig::new(
            Epw::builtin(city).unwrap(),
            Period { start_year: 1991, start_month: month, start_day: 1, days: 3 },
        );
        config.late_stay = Some(LateStay::default());
        let mut sim = EmbeddedSimulator::new(config).unwrap();
        let rule = RuleBased::default();
        let mut forecast = Forecast { stamp: Stamp::default(), steps: Vec::new() };
        let mut setpoints = Setpoints::uniform(5, 21.1, 23.3);
        // Size the caller's buffers and take a snapshot (those allocate, once).
        sim.forecast_into(20, &mut forecast);
        let snapshot = sim.snapshot();
        let mut latest = sim.snapshot();
        let before = mb2c_testkit::allocations();
        while !sim.is_done() {
            sim.forecast_into(20, &mut forecast);
            rule.decide_from_forecast(&forecast, &mut setpoints).unwrap();
            sim.step(&setpoints, false).unwrap();
        }
        sim.snapshot_into(&mut latest).unwrap();
        sim.restore(&snapshot).unwrap();
        sim.step(&setpoints, false).unwrap();
        sim.restore(&latest).unwrap();
        let allocated = mb2c_testkit::allocations() - before;
        assert_eq!(allocated, 0, "{city}: {allocated} allocations in {} steps", 3 * 96 + 1);
    }
}
