//! The embedded simulator a scenario describes: the simulator service's backend, and the
//! planner's twin of it for ground-truth rollouts (built from the same scenario, so the building,
//! weather, period, seed and late-stay draws are the same).

use std::path::PathBuf;

use mb2c_scenario::Scenario;
use mb2c_weather::{Epw, EpwError};

use crate::{BuildingSource, EmbeddedConfig, EmbeddedError, EmbeddedSimulator, LateStay, Period};

/// The name of the built-in building in scenarios.
pub const BUILTIN_BUILDING: &str = "5ZoneAutoDXVAV";

/// Why the scenario's embedded simulator could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error(transparent)]
    Weather(#[from] EpwError),
    #[error(transparent)]
    Simulator(#[from] EmbeddedError),
}

/// The scenario's simulated period.
pub fn period(scenario: &Scenario) -> Period {
    let (start_month, start_day) = scenario.start_month_day();
    Period { start_year: scenario.simulator.year, start_month, start_day, days: scenario.simulator.days }
}

/// The scenario's embedded simulator, whatever `simulator.backend` says, stamping `run_id` on
/// every message.
pub fn from_scenario(scenario: &Scenario, run_id: &str) -> Result<EmbeddedSimulator, ScenarioError> {
    let sim = &scenario.simulator;
    let weather = Epw::load(&sim.weather)?;
    let mut config = EmbeddedConfig::new(weather, period(scenario));
    config.run_id = run_id.to_string();
    config.seed = scenario.seed;
    if sim.building != BUILTIN_BUILDING {
        config.building = BuildingSource::Files { building: PathBuf::from(&sim.building), sizing: None };
    }
    if sim.late_occupancy_probability > 0.0 {
        config.late_stay = Some(LateStay { probability: sim.late_occupancy_probability, ..LateStay::default() });
    }
    Ok(EmbeddedSimulator::new(config)?)
}
