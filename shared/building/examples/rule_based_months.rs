//! The rule-based policy on the embedded building for Chicago and Fresno, January and July, beside
//! the same policy on EnergyPlus 25.2 (`mb2c_building::reference`).
//!
//! `cargo run --release -p mb2c-building --example rule_based_months [-- --substeps N]`

use std::time::Instant;

use mb2c_building::Period;
use mb2c_building::reference::{self, Policy, ReferenceRun};
use mb2c_building::{EmbeddedConfig, EmbeddedSimulator};
use mb2c_control::kpi::KpiAccumulator;
use mb2c_control::kpi::PMV_LIMIT;
use mb2c_control::reward::Reward;
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{EpisodeKpis, Forecast, Setpoints, Stamp};
use mb2c_weather::Epw;

fn run(
    city: &str,
    month: u32,
    policy: Policy,
    substeps: Option<u32>,
) -> Result<(EpisodeKpis, f64), Box<dyn std::error::Error>> {
    let weather = Epw::builtin(city)?;
    let mut config = EmbeddedConfig::new(weather, Period::month(reference::YEAR, month));
    if let Some(n) = substeps {
        config.substeps = n;
    }
    let started = Instant::now();
    let mut sim = EmbeddedSimulator::new(config)?;
    let zones = sim.info().zones.len();
    let mut kpis = KpiAccumulator::new(zones, sim.info().step_seconds, Reward::PAPER, PMV_LIMIT)?;
    kpis.push(sim.observation())?;
    let rule = RuleBased::default();
    let mut forecast = Forecast { stamp: Stamp::default(), steps: Vec::new() };
    let mut setpoints = Setpoints::uniform(zones, 21.1, 23.3);
    while !sim.is_done() {
        match policy {
            Policy::RuleBased => {
                sim.forecast_into(1, &mut forecast);
                rule.decide_from_forecast(&forecast, &mut setpoints)?;
            }
            Policy::ConstantOccupied => {}
        }
        let obs = sim.step(&setpoints, false)?;
        kpis.push(obs)?;
    }
    Ok((kpis.finish(), started.elapsed().as_secs_f64()))
}

fn pct(model: f64, reference: f64) -> String {
    if reference.abs() < 1.0 {
        format!("{:+.1} kWh", model - reference)
    } else {
        format!("{:+.1} %", 100.0 * (model - reference) / reference)
    }
}

fn report(r: &ReferenceRun, k: &EpisodeKpis, wall_s: f64) {
    println!("\n## {} ({:.2} s wall)", r.name, wall_s);
    println!("| zone | heating kWh (E+) | cooling kWh (E+) | mean occ. T °C | PMV mean | PMV std | violations |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for (i, z) in k.zones.iter().enumerate() {
        let h = r.heating_kwh_per_zone.map_or(String::from("–"), |v| format!("{:.1}", v[i]));
        let c = r.cooling_kwh_per_zone.map_or(String::from("–"), |v| format!("{:.1}", v[i]));
        println!(
            "| {} | {:.1} ({h}) | {:.1} ({c}) | {:.2} | {:+.3} | {:.3} | {:.1} % |",
            reference::ZONES[i],
            z.heating_kwh,
            z.cooling_kwh,
            z.mean_occupied_temperature_c,
            z.pmv_mean,
            z.pmv_std,
            100.0 * z.violation_rate
        );
    }
    let b = &k.building;
    println!(
        "| **total** | {:.1} ({:.1}, {}) | {:.1} ({:.1}, {}) | {:.2} ({:.2}) | {:+.3} ({:+.3}) | {:.3} ({:.3}) | {:.1} % ({:.1} %) |",
        b.heating_kwh,
        r.heating_kwh,
        pct(b.heating_kwh, r.heating_kwh),
        b.cooling_kwh,
        r.cooling_kwh,
        pct(b.cooling_kwh, r.cooling_kwh),
        b.mean_occupied_temperature_c,
        r.comfort.mean_occupied_temperature_c,
        b.pmv_mean,
        r.comfort.pmv_mean,
        b.pmv_std,
        r.comfort.pmv_std,
        100.0 * b.violation_rate,
        100.0 * r.comfort.violation_rate
    );
    println!(
        "HVAC electricity {:.1} kWh (E+ {:.1}, {}); occupied zone-steps {} (E+ {})",
        k.hvac_electricity_kwh,
        r.hvac_electricity_kwh,
        pct(k.hvac_electricity_kwh, r.hvac_electricity_kwh),
        b.occupied_steps,
        r.comfort.occupied_zone_steps
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let substeps = match args.iter().position(|a| a == "--substeps") {
        Some(i) => Some(args.get(i + 1).ok_or("--substeps needs a number")?.parse::<u32>()?),
        None => None,
    };
    for r in &reference::ENERGYPLUS_RULE_BASED {
        let city = if r.weather_file == reference::CHICAGO_WEATHER { "chicago" } else { "fresno" };
        let (k, wall) = run(city, r.month, r.policy, substeps)?;
        report(r, &k, wall);
    }
    Ok(())
}
