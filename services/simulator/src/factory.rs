//! Builds the backend a scenario asks for. Built-in building and weather names resolve to the
//! files compiled into the binary, so the default scenario needs nothing on disk.

use crate::Backend;
use crate::energyplus::{EnergyPlusBackend, EnergyPlusConfig};
use anyhow::Context;
use mb2c_building::scenario::{BUILTIN_BUILDING, period};
use mb2c_scenario::{BackendKind, Scenario};
use mb2c_weather::Epw;
use std::path::PathBuf;

/// The scenario's simulator backend, stamping `run_id` on every message.
pub fn backend(scenario: &Scenario, run_id: &str) -> anyhow::Result<Box<dyn Backend>> {
    let sim = &scenario.simulator;
    let builtin_building = sim.building == BUILTIN_BUILDING;
    match sim.backend {
        BackendKind::Embedded => Ok(Box::new(mb2c_building::from_scenario(scenario, run_id)?)),
        BackendKind::Energyplus => {
            // EnergyPlus reads files: write the built-in ones into the run's own directory.
            let dir = std::env::temp_dir().join("mb2c-energyplus").join(format!(
                "{run_id}-{}-{}",
                std::process::id(),
                unique_suffix()
            ));
            let inputs = dir.join("inputs");
            std::fs::create_dir_all(&inputs).with_context(|| format!("cannot create {}", inputs.display()))?;
            let building = if builtin_building {
                let path = inputs.join(mb2c_building::building::BUILTIN_BUILDING_NAME);
                std::fs::write(&path, mb2c_building::building::BUILTIN_BUILDING)
                    .with_context(|| format!("cannot write {}", path.display()))?;
                path
            } else {
                PathBuf::from(&sim.building)
            };
            let weather = match Epw::builtin_file(&sim.weather) {
                Some((name, text)) => {
                    let path = inputs.join(name);
                    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
                    path
                }
                None => PathBuf::from(&sim.weather),
            };
            let mut config = EnergyPlusConfig::new(building, weather, period(scenario), dir.join("run"));
            config.run_id = run_id.to_string();
            Ok(Box::new(EnergyPlusBackend::new(config)?))
        }
    }
}

fn unique_suffix() -> u128 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0)
        % 1_000_000_000
}
