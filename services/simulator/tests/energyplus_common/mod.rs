//! Shared helpers of the EnergyPlus backend tests.
//!
//! These tests need the engine: CI runs `scripts/setup-energyplus.sh` before them. Without the
//! engine they FAIL with the install hint. A developer who deliberately does without EnergyPlus
//! sets `MB2C_SKIP_ENERGYPLUS=1` to skip them.

#![allow(dead_code)] // each test binary uses a different part

use std::path::{Path, PathBuf};

use mb2c_control::kpi::KpiAccumulator;
use mb2c_control::kpi::PMV_LIMIT;
use mb2c_control::reward::Reward;
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{BuildingInfo, EnvironmentStep, EpisodeKpis, Forecast, Observation, Setpoints};
use mb2c_simulator::energyplus::{EnergyPlusBackend, EnergyPlusConfig, RunSummary, WarmupPolicy, locate_engine};
use mb2c_simulator::{Backend, Period};

pub const BUILDING: &str = "data/energyplus/5ZoneAutoDXVAV_25.2.epJSON";
pub const CHICAGO: &str = "data/weather/USA_IL_Chicago-OHare.Intl.AP.725300_TMY3.epw";
pub const FRESNO: &str = "data/weather/USA_CA_Fresno.Air.Terminal.723890_TMY3.epw";

/// The repository root (the data files live under it).
pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

/// False (with a note) only when the developer opted out; panics with the install hint when the
/// engine is missing.
pub fn energyplus_available() -> bool {
    if std::env::var_os("MB2C_SKIP_ENERGYPLUS").is_some_and(|v| v == "1") {
        eprintln!("EnergyPlus test skipped: MB2C_SKIP_ENERGYPLUS=1");
        return false;
    }
    if let Err(e) = locate_engine(None) {
        panic!("{e}\n(set MB2C_SKIP_ENERGYPLUS=1 to skip the EnergyPlus tests on purpose)");
    }
    true
}

/// A fresh output directory for one run. Every run of the tests uses its own name, so the previous
/// test run's directory of that name is simply replaced: the target directory does not fill up
/// with EnergyPlus output.
pub fn output_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("energyplus-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(dir.with_extension("epJSON"));
    dir
}

pub fn config(weather: &str, period: Period, name: &str) -> EnergyPlusConfig {
    let mut c = EnergyPlusConfig::new(repo(BUILDING), repo(weather), period, output_dir(name));
    c.run_id = name.to_string();
    c
}

/// Everything a closed-loop run produced.
pub struct Run {
    pub info: BuildingInfo,
    /// Observations 0..=N.
    pub observations: Vec<Observation>,
    /// `forecasts[k]` = the forecast published with observation k (horizon `HORIZON`).
    pub forecasts: Vec<Vec<EnvironmentStep>>,
    pub summary: RunSummary,
}

pub const HORIZON: usize = 8;

/// Runs a whole episode under `policy`, deciding each step on the forecast's step 0 (the
/// occupancy of the step about to start), as the simulator service's fallback does.
pub fn run_policy(config: EnergyPlusConfig, policy: RuleBased) -> Run {
    let mut backend = EnergyPlusBackend::new(config).unwrap_or_else(|e| panic!("{e}"));
    let info = backend.info().clone();
    let mut observations = vec![backend.observation().clone()];
    let mut forecasts = Vec::new();
    let mut forecast = Forecast { stamp: Default::default(), steps: Vec::new() };
    let mut setpoints = Setpoints::default();
    while !backend.is_done() {
        backend.forecast_into(HORIZON, &mut forecast);
        forecasts.push(forecast.steps.clone());
        policy.decide_from_forecast(&forecast, &mut setpoints).unwrap();
        let obs = backend.step(&setpoints, false).unwrap_or_else(|e| panic!("{e}"));
        observations.push(obs.clone());
    }
    let summary = backend.finish().unwrap_or_else(|e| panic!("{e}"));
    Run { info, observations, forecasts, summary }
}

/// The constant-setpoint reference policy: 21.1 / 23.3 °C at all hours (warm-up included).
pub fn constant_policy() -> (RuleBased, WarmupPolicy) {
    let rule = RuleBased { occupied: (21.1, 23.3), unoccupied: (21.1, 23.3), ..Default::default() };
    (rule, WarmupPolicy::Constant { heating_c: 21.1, cooling_c: 23.3 })
}

pub fn kpis(run: &Run) -> EpisodeKpis {
    let mut acc = KpiAccumulator::new(run.info.zones.len(), run.info.step_seconds, Reward::PAPER, PMV_LIMIT).unwrap();
    for obs in &run.observations {
        acc.push(obs).unwrap();
    }
    acc.finish()
}
