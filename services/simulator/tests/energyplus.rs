//! The EnergyPlus backend against EnergyPlus's own output, and its behaviour at the edges
//! (invalid input and setpoints, early stop, determinism).
//!
//! Needs the engine (`scripts/setup-energyplus.sh`; `MB2C_SKIP_ENERGYPLUS=1` to skip on purpose).

mod energyplus_common;

use energyplus_common::*;
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::Setpoints;
use mb2c_simulator::energyplus::output::Eso;
use mb2c_simulator::energyplus::{EnergyPlusBackend, EnergyPlusError, RUN_INPUT_FILE};
use mb2c_simulator::{Backend, Period, SimError};

const JOULES_PER_KWH: f64 = 3.6e6;

/// |a - b| within 0.1 % of |b| (plus a floor far below any physical resolution, for zeros).
fn close(a: f64, b: f64, floor: f64) -> bool {
    (a - b).abs() <= 1e-3 * b.abs() + floor
}

#[test]
fn two_january_days_match_energyplus_own_output() {
    if !energyplus_available() {
        return;
    }
    let mut config = config(CHICAGO, Period { start_year: 1991, start_month: 1, start_day: 1, days: 2 }, "two-days");
    config.check_outputs = true;
    let run = run_policy(config, RuleBased::default());
    assert!(run.summary.completed);
    assert_eq!(run.summary.steps, 192);
    assert_eq!(run.observations.len(), 193);
    let eso = Eso::read(&run.summary.output_dir.join("eplusout.eso")).unwrap();
    assert_eq!(eso.stamps.len(), 192, "EnergyPlus reported {} time steps", eso.stamps.len());
    let series = |key: &str, name: &str| -> &[f64] {
        eso.values(key, name).unwrap_or_else(|| panic!("eplusout.eso has no {key} / {name}"))
    };
    let zones: Vec<String> = run.info.zones.iter().map(|z| z.name.clone()).collect();
    let (mut heating, mut cooling, mut occupied_steps) = (0.0, 0.0, 0);
    for k in 0..192 {
        let obs = &run.observations[k + 1];
        let stamp = eso.stamps[k];
        assert_eq!(obs.stamp.step, k as u64 + 1);
        assert_eq!(obs.stamp.sim_time_s, (k as u64 + 1) * 900);
        assert_eq!(
            (stamp.day, stamp.hour, stamp.end_minute),
            (1 + k as u32 / 96, 1 + (k as u32 % 96) / 4, 15 * (1 + k as u32 % 4))
        );
        for (z, zone) in zones.iter().enumerate() {
            let state = &obs.zones[z];
            let at = |what: &str| format!("step {k}, {zone}, {what}");
            let heat = series(zone, "Zone Air System Sensible Heating Energy")[k] / JOULES_PER_KWH;
            let cool = series(zone, "Zone Air System Sensible Cooling Energy")[k] / JOULES_PER_KWH;
            assert!(close(state.heating_kwh, heat, 1e-9), "{}: {} vs {heat}", at("heating"), state.heating_kwh);
            assert!(close(state.cooling_kwh, cool, 1e-9), "{}: {} vs {cool}", at("cooling"), state.cooling_kwh);
            let t = series(zone, "Zone Air Temperature")[k];
            assert!(
                close(state.air_temperature_c, t, 1e-9),
                "{}: {} vs {t}",
                at("air temperature"),
                state.air_temperature_c
            );
            let rh = series(zone, "Zone Air Relative Humidity")[k];
            assert!(
                close(state.relative_humidity_pct, rh, 1e-9),
                "{}: {} vs {rh}",
                at("humidity"),
                state.relative_humidity_pct
            );
            let count = series(zone, "Zone People Occupant Count")[k];
            assert_eq!(obs.occupants[z], count, "{}", at("occupants"));
            assert_eq!(obs.environment.occupied[z], count > 0.0, "{}", at("occupied"));
            let pmv = series(&format!("{zone} People 1"), "Zone Thermal Comfort Fanger Model PMV")[k];
            let want = if count > 0.0 { pmv } else { 0.0 };
            assert!(close(state.pmv, want, 1e-12), "{}: {} vs {want}", at("PMV"), state.pmv);
            // The setpoints EnergyPlus used are those commanded for this step.
            let used_h = series(zone, "Zone Thermostat Heating Setpoint Temperature")[k];
            let used_c = series(zone, "Zone Thermostat Cooling Setpoint Temperature")[k];
            assert!(
                (used_h - obs.applied.heating_c[z]).abs() < 1e-9,
                "{}: {used_h} vs {}",
                at("heating setpoint"),
                obs.applied.heating_c[z]
            );
            assert!(
                (used_c - obs.applied.cooling_c[z]).abs() < 1e-9,
                "{}: {used_c} vs {}",
                at("cooling setpoint"),
                obs.applied.cooling_c[z]
            );
            // … and the rule-based decision on the forecast occupancy of that step.
            let decided = RuleBased::default().setpoints(run.forecasts[k][0].occupied[z]);
            assert_eq!((obs.applied.heating_c[z], obs.applied.cooling_c[z]), decided, "{}", at("decision"));
            heating += state.heating_kwh;
            cooling += state.cooling_kwh;
            occupied_steps += usize::from(obs.environment.occupied[z]);
        }
        // The forecast's occupancy of the step about to start is what EnergyPlus then reports for it.
        assert_eq!(run.forecasts[k][0].occupied, obs.environment.occupied, "step {k}: forecast occupancy");
        let env = &obs.environment.environment;
        for (name, value) in [
            ("Site Outdoor Air Drybulb Temperature", env.outdoor_temperature_c),
            ("Site Outdoor Air Relative Humidity", env.outdoor_relative_humidity_pct),
            ("Site Diffuse Solar Radiation Rate per Area", env.diffuse_solar_w_m2),
            ("Site Direct Solar Radiation Rate per Area", env.direct_solar_w_m2),
            ("Site Solar Altitude Angle", env.solar_altitude_deg),
            ("Site Wind Speed", env.wind_speed_m_s),
            ("Site Wind Direction", env.wind_direction_deg),
        ] {
            let want = series("Environment", name)[k];
            assert!(close(value, want, 1e-9), "step {k}, {name}: {value} vs {want}");
        }
        let meter = series("", "Electricity:HVAC")[k] / JOULES_PER_KWH;
        assert!(
            close(obs.hvac_electricity_kwh, meter, 1e-9),
            "step {k}, HVAC electricity: {} vs {meter}",
            obs.hvac_electricity_kwh
        );
    }
    // Two winter days under the rule: real heating, occupied working hours on the weekdays.
    assert!(heating > 50.0 && cooling > 0.0, "heating {heating} kWh, cooling {cooling} kWh");
    assert_eq!(occupied_steps, 2 * 52 * 5);
}

#[test]
fn the_forecast_weather_is_what_energyplus_then_reports() {
    if !energyplus_available() {
        return;
    }
    let run = run_policy(
        config(FRESNO, Period { start_year: 1991, start_month: 7, start_day: 1, days: 3 }, "forecast"),
        RuleBased::default(),
    );
    let mut worst = [0.0f64; 7];
    for (k, forecast) in run.forecasts.iter().enumerate() {
        for (h, step) in forecast.iter().enumerate() {
            let Some(obs) = run.observations.get(k + h + 1) else { continue };
            let (f, o) = (step.environment, obs.environment.environment);
            assert_eq!(step.occupied, obs.environment.occupied, "forecast {k}, step +{h}: occupancy");
            let d = [
                f.outdoor_temperature_c - o.outdoor_temperature_c,
                f.outdoor_relative_humidity_pct - o.outdoor_relative_humidity_pct,
                f.diffuse_solar_w_m2 - o.diffuse_solar_w_m2,
                f.direct_solar_w_m2 - o.direct_solar_w_m2,
                f.solar_altitude_deg - o.solar_altitude_deg,
                f.wind_speed_m_s - o.wind_speed_m_s,
                f.wind_direction_deg - o.wind_direction_deg,
            ];
            for (w, d) in worst.iter_mut().zip(d) {
                *w = w.max(d.abs());
            }
        }
    }
    eprintln!(
        "largest forecast − EnergyPlus differences (T, RH, diffuse, direct, altitude, wind speed, direction): {worst:?}"
    );
    // Interpolated dry bulb, humidity and wind exactly as EnergyPlus; the sun within 0.25° (EnergyPlus
    // uses a daily declination and equation of time), so radiation may differ at a sunrise step.
    let limits = [1e-9, 1e-9, 2.0, 5.0, 0.25, 1e-9, 1e-9];
    for ((name, w), limit) in
        ["T", "RH", "diffuse", "direct", "altitude", "wind speed", "wind direction"].iter().zip(worst).zip(limits)
    {
        assert!(w <= limit, "forecast {name} differs from EnergyPlus by up to {w} (allowed {limit})");
    }
}

/// Two threads start runs at once; the backend runs them one after the other (EnergyPlus is not
/// reproducible when several states run at once in one process) and both give the same bits.
#[test]
fn runs_are_deterministic_and_concurrent_runs_do_not_interfere() {
    if !energyplus_available() {
        return;
    }
    let period = Period { start_year: 1991, start_month: 1, start_day: 7, days: 1 };
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(|| run_policy(config(CHICAGO, period, "determinism-a"), RuleBased::default()));
        let b = s.spawn(|| run_policy(config(CHICAGO, period, "determinism-b"), RuleBased::default()));
        (a.join().unwrap(), b.join().unwrap())
    });
    assert_eq!(a.observations.len(), 97);
    for (x, y) in a.observations.iter().zip(&b.observations) {
        assert_eq!(x.zones, y.zones, "step {}", x.stamp.step);
        assert_eq!(x.hvac_electricity_kwh.to_bits(), y.hvac_electricity_kwh.to_bits());
    }
}

#[test]
fn invalid_setpoints_are_rejected_without_advancing_and_an_early_stop_is_clean() {
    if !energyplus_available() {
        return;
    }
    let mut backend = EnergyPlusBackend::new(config(
        CHICAGO,
        Period { start_year: 1991, start_month: 1, start_day: 1, days: 1 },
        "edges",
    ))
    .unwrap();
    assert_eq!(backend.info().backend, "energyplus");
    assert_eq!(backend.info().episode_steps, 96);
    assert!(backend.output_dir().join(RUN_INPUT_FILE).is_file());
    // EnergyPlus runs one at a time per process: a second backend on this thread would wait for
    // the first forever, so it is refused.
    let second = EnergyPlusBackend::new(config(CHICAGO, Period::month(1991, 2), "second")).err().unwrap().to_string();
    assert!(second.contains("already holds a live EnergyPlus backend"), "{second}");
    let before = backend.observation().clone();
    let too_hot = Setpoints::uniform(5, 25.0, 26.0);
    assert!(matches!(backend.step(&too_hot, false), Err(SimError::Setpoints { step: 0, .. })));
    assert!(matches!(backend.step(&Setpoints::uniform(4, 20.0, 24.0), false), Err(SimError::Setpoints { .. })));
    assert_eq!(backend.steps_taken(), 0);
    assert_eq!(backend.observation(), &before);
    for _ in 0..10 {
        backend.step(&Setpoints::uniform(5, 20.0, 24.0), true).unwrap();
    }
    let obs = backend.observation();
    assert_eq!(obs.stamp.step, 10);
    assert!(obs.fallback);
    assert_eq!(obs.applied, Setpoints::uniform(5, 20.0, 24.0));
    let summary = backend.finish().unwrap();
    assert!(!summary.completed);
    assert_eq!(summary.steps, 10);
    // Dropping a backend mid-run stops EnergyPlus and joins its thread as well.
    let mut dropped = EnergyPlusBackend::new(config(
        CHICAGO,
        Period { start_year: 1991, start_month: 1, start_day: 1, days: 1 },
        "drop",
    ))
    .unwrap();
    dropped.step(&Setpoints::uniform(5, 20.0, 24.0), false).unwrap();
    drop(dropped);
}

#[test]
fn the_episode_ends_and_refuses_further_steps() {
    if !energyplus_available() {
        return;
    }
    let mut backend = EnergyPlusBackend::new(config(
        FRESNO,
        Period { start_year: 1991, start_month: 12, start_day: 31, days: 1 },
        "end",
    ))
    .unwrap();
    let sp = Setpoints::uniform(5, 20.0, 24.0);
    while !backend.is_done() {
        backend.step(&sp, false).unwrap();
    }
    assert_eq!(backend.observation().stamp.sim_time_s, 365 * 86_400);
    assert!(backend.forecast(4).steps.is_empty());
    assert!(matches!(backend.step(&sp, false), Err(SimError::EpisodeOver { steps: 96 })));
    // Its EnergyPlus needs nothing more from this thread: the next episode may start here
    // while this backend is still held (it waits for the first run to write its files).
    let next = EnergyPlusBackend::new(config(
        FRESNO,
        Period { start_year: 1991, start_month: 1, start_day: 1, days: 1 },
        "next",
    ))
    .unwrap();
    assert_eq!(next.steps_taken(), 0);
    assert!(backend.finish().unwrap().completed);
    assert!(!next.finish().unwrap().completed);
}

#[test]
fn a_building_energyplus_rejects_is_reported_with_its_severe_errors() {
    if !energyplus_available() {
        return;
    }
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(repo(BUILDING)).unwrap()).unwrap();
    // A construction made of a material that does not exist: only EnergyPlus notices.
    doc["Construction"]["WALL-1"]["outside_layer"] = serde_json::json!("NO-SUCH-MATERIAL");
    let dir = output_dir("invalid-input-building");
    std::fs::create_dir_all(&dir).unwrap();
    let building = dir.with_extension("epJSON");
    std::fs::write(&building, serde_json::to_string(&doc).unwrap()).unwrap();
    let mut c = config(CHICAGO, Period { start_year: 1991, start_month: 1, start_day: 1, days: 1 }, "invalid-input");
    c.building = building;
    let err = EnergyPlusBackend::new(c).err().expect("EnergyPlus must refuse the building").to_string();
    assert!(err.contains("eplusout.err"), "{err}");
    assert!(err.contains("Severe") && err.contains("NO-SUCH-MATERIAL"), "{err}");
}

#[test]
fn an_output_directory_in_use_is_refused() {
    if !energyplus_available() {
        return;
    }
    let c = config(CHICAGO, Period::month(1991, 1), "busy");
    std::fs::create_dir_all(&c.output_dir).unwrap();
    std::fs::write(c.output_dir.join("eplusout.err"), "old").unwrap();
    let err = EnergyPlusBackend::new(c).err().unwrap();
    assert!(matches!(err, EnergyPlusError::OutputDirectory { .. }), "{err}");
    assert!(err.to_string().contains("not empty"), "{err}");
}
