//! The rule-based policy on the EnergyPlus backend reproduces the reference figures
//! (`mb2c_building::reference`): per-zone energies, HVAC electricity and the comfort statistics.
//!
//! Needs the engine (`scripts/setup-energyplus.sh`; `MB2C_SKIP_ENERGYPLUS=1` to skip on purpose).
//! A month is about 0.6 s of EnergyPlus (1–2 s on a busy machine).

mod energyplus_common;

use energyplus_common::*;
use mb2c_building::reference::{self, Policy, ReferenceRun, tolerance};
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::EpisodeKpis;
use mb2c_simulator::Period;
use mb2c_simulator::energyplus::WarmupPolicy;

fn energy_ok(got: f64, want: f64) -> bool {
    (got - want).abs() <= tolerance::ENERGY_RELATIVE * want.abs() + tolerance::ENERGY_ABSOLUTE_KWH
}

/// Every deviation from `r`, as text (empty when the run reproduces it).
fn deviations(k: &EpisodeKpis, r: &ReferenceRun) -> Vec<String> {
    let mut bad = Vec::new();
    let mut energy = |what: String, got: f64, want: f64| {
        if !energy_ok(got, want) {
            bad.push(format!("{what}: {got:.1} kWh, reference {want:.1} kWh"));
        }
    };
    energy("heating".into(), k.building.heating_kwh, r.heating_kwh);
    energy("cooling".into(), k.building.cooling_kwh, r.cooling_kwh);
    energy("Electricity:HVAC".into(), k.hvac_electricity_kwh, r.hvac_electricity_kwh);
    for (z, zone) in reference::ZONES.iter().enumerate() {
        if let Some(h) = r.heating_kwh_per_zone {
            energy(format!("{zone} heating"), k.zones[z].heating_kwh, h[z]);
        }
        if let Some(c) = r.cooling_kwh_per_zone {
            energy(format!("{zone} cooling"), k.zones[z].cooling_kwh, c[z]);
        }
    }
    let c = &r.comfort;
    let b = &k.building;
    if b.occupied_steps != c.occupied_zone_steps {
        bad.push(format!("occupied zone-steps: {}, reference {}", b.occupied_steps, c.occupied_zone_steps));
    }
    let mut within = |what: &str, got: f64, want: f64, tol: f64| {
        if (got - want).abs() > tol {
            bad.push(format!("{what}: {got:.4}, reference {want:.4} (± {tol})"));
        }
    };
    within("PMV mean", b.pmv_mean, c.pmv_mean, tolerance::PMV_MEAN);
    within("violation rate", b.violation_rate, c.violation_rate, tolerance::VIOLATION_RATE);
    // The reference rounds these to 0.01 K, 0.001 and 0.01 PMV-h; the same control gives the same
    // values up to that rounding.
    within("mean occupied air temperature", b.mean_occupied_temperature_c, c.mean_occupied_temperature_c, 0.05);
    within("PMV standard deviation", b.pmv_std, c.pmv_std, 0.01);
    within("PMV-hours", b.pmv_hours, c.pmv_hours, 0.03 * c.pmv_hours + 0.1);
    bad
}

fn reproduce(name: &str) -> Vec<String> {
    let r = reference::by_name(name).unwrap();
    let mut c = config(r.weather_file, Period::month(reference::YEAR, r.month), name);
    c.building = repo(reference::BUILDING_FILE);
    let policy = match r.policy {
        Policy::RuleBased => RuleBased::default(),
        Policy::ConstantOccupied => {
            let (rule, warmup) = constant_policy();
            c.warmup = warmup;
            rule
        }
    };
    assert!(matches!(c.warmup, WarmupPolicy::RuleBased) || r.policy == Policy::ConstantOccupied);
    let started = std::time::Instant::now();
    let run = run_policy(c, policy);
    let k = kpis(&run);
    eprintln!(
        "{name} ({:.2} s): heating {:.1}, cooling {:.1}, HVAC electricity {:.1} kWh; occupied T {:.2} °C, PMV {:.3} ± {:.3}, \
         violations {:.2} %, {:.2} PMV-h",
        started.elapsed().as_secs_f64(),
        k.building.heating_kwh,
        k.building.cooling_kwh,
        k.hvac_electricity_kwh,
        k.building.mean_occupied_temperature_c,
        k.building.pmv_mean,
        k.building.pmv_std,
        100.0 * k.building.violation_rate,
        k.building.pmv_hours
    );
    deviations(&k, r).into_iter().map(|d| format!("{name}: {d}")).collect()
}

#[test]
fn chicago_january_reproduces_the_reference() {
    if !energyplus_available() {
        return;
    }
    let bad = reproduce("chicago-january");
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// LONG (four simulated months, about 3–8 s): the other reference runs.
#[test]
fn long_the_other_reference_months_reproduce_too() {
    if !energyplus_available() {
        return;
    }
    let mut bad = Vec::new();
    for run in reference::ENERGYPLUS_RULE_BASED.iter().filter(|r| r.name != "chicago-january") {
        bad.extend(reproduce(run.name));
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
