//! A controller cannot tell the backends apart by their shape: the EnergyPlus backend describes the
//! building exactly as the embedded one does (zones, areas, volumes, design occupants, bounds, step,
//! episode), and both forecast the same occupancy.
//!
//! Needs the engine (`scripts/setup-energyplus.sh`; `MB2C_SKIP_ENERGYPLUS=1` to skip on purpose).

mod energyplus_common;

use energyplus_common::*;
use mb2c_building::building::BuildingSource;
use mb2c_building::{EmbeddedConfig, EmbeddedSimulator};
use mb2c_simulator::energyplus::EnergyPlusBackend;
use mb2c_simulator::{Backend, Period};
use mb2c_weather::Epw;

#[test]
fn both_backends_describe_the_same_building() {
    if !energyplus_available() {
        return;
    }
    let period = Period { start_year: 1991, start_month: 3, start_day: 4, days: 2 };
    let eplus = EnergyPlusBackend::new(config(CHICAGO, period, "vs-embedded")).unwrap();
    let mut embedded_config = EmbeddedConfig::new(Epw::from_path(&repo(CHICAGO)).unwrap(), period);
    embedded_config.building = BuildingSource::Files {
        building: repo(BUILDING),
        sizing: Some(repo("data/energyplus/5ZoneAutoDXVAV_25.2_hardsized_nosizing.epJSON")),
    };
    let embedded = EmbeddedSimulator::new(embedded_config).unwrap();
    let (e, m) = (eplus.info(), embedded.info());
    assert_eq!((e.backend.as_str(), m.backend.as_str()), ("energyplus", "embedded"));
    assert_eq!(e.building, m.building);
    assert_eq!(e.weather, m.weather);
    assert_eq!(e.zones.len(), m.zones.len());
    for (a, b) in e.zones.iter().zip(&m.zones) {
        assert_eq!(a.name, b.name);
        assert!(
            (a.floor_area_m2 - b.floor_area_m2).abs() < 1e-9 * b.floor_area_m2,
            "{}: area {} vs {}",
            a.name,
            a.floor_area_m2,
            b.floor_area_m2
        );
        assert!(
            (a.volume_m3 - b.volume_m3).abs() < 1e-9 * b.volume_m3,
            "{}: volume {} vs {}",
            a.name,
            a.volume_m3,
            b.volume_m3
        );
        assert_eq!(a.design_occupants, b.design_occupants, "{}", a.name);
    }
    assert_eq!(e.bounds, m.bounds);
    assert_eq!(e.step_seconds, m.step_seconds);
    assert_eq!(e.episode_steps, m.episode_steps);
    assert_eq!((e.start_year, e.start_month, e.start_day), (m.start_year, m.start_month, m.start_day));
    // Same observation shape.
    let (oe, om) = (eplus.observation(), embedded.observation());
    assert_eq!(
        (oe.zones.len(), oe.environment.occupied.len(), oe.occupants.len()),
        (om.zones.len(), om.environment.occupied.len(), om.occupants.len())
    );
    // Same occupancy ahead (the embedded model without its optional late stays follows the schedule).
    let (fe, fm) = (eplus.forecast(e.episode_steps as usize), embedded.forecast(m.episode_steps as usize));
    assert_eq!(fe.steps.len(), fm.steps.len());
    for (k, (a, b)) in fe.steps.iter().zip(&fm.steps).enumerate() {
        assert_eq!(a.occupied, b.occupied, "step {k}");
    }
}
