//! Speed of the embedded building model under the rule-based policy.
//!
//! - `embedded/step`: one 15-minute control step (steady state, Chicago, a January episode that is
//!   restored to its start whenever it ends), including the forecast the policy reads.
//! - `embedded/year`: a whole simulated year (35 040 steps), building the model, 6 warm-up days and
//!   every step — the figure the project targets (well under one second on one core).
//!
//! `cargo bench -p mb2c-building --bench embedded`

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use mb2c_building::Period;
use mb2c_building::{EmbeddedConfig, EmbeddedSimulator};
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{Forecast, Setpoints, Stamp};
use mb2c_weather::Epw;

fn rule_step(sim: &mut EmbeddedSimulator, rule: &RuleBased, forecast: &mut Forecast, setpoints: &mut Setpoints) {
    sim.forecast_into(1, forecast);
    rule.decide_from_forecast(forecast, setpoints).expect("a forecast step exists before the end");
    sim.step(setpoints, false).expect("rule-based setpoints are valid");
}

fn benches(c: &mut Criterion) {
    let weather = Epw::builtin("chicago").expect("built-in weather");
    let rule = RuleBased::default();
    let mut group = c.benchmark_group("embedded");

    let mut sim = EmbeddedSimulator::new(EmbeddedConfig::new(weather.clone(), Period::month(1991, 1))).expect("builds");
    let start = sim.snapshot();
    let mut forecast = Forecast { stamp: Stamp::default(), steps: Vec::new() };
    let mut setpoints = Setpoints::uniform(5, 21.1, 23.3);
    group.bench_function("step", |b| {
        b.iter(|| {
            if sim.is_done() {
                sim.restore(&start).expect("same simulator");
            }
            rule_step(&mut sim, &rule, &mut forecast, &mut setpoints);
            black_box(sim.observation().zones[0].air_temperature_c)
        })
    });

    group.sample_size(10).measurement_time(Duration::from_secs(20));
    group.bench_function("year", |b| {
        b.iter(|| {
            let period = Period { start_year: 1991, start_month: 1, start_day: 1, days: 365 };
            let mut sim = EmbeddedSimulator::new(EmbeddedConfig::new(weather.clone(), period)).expect("builds");
            while !sim.is_done() {
                rule_step(&mut sim, &rule, &mut forecast, &mut setpoints);
            }
            black_box(sim.observation().hvac_electricity_kwh)
        })
    });
    group.finish();
}

criterion_group!(embedded, benches);
criterion_main!(embedded);
