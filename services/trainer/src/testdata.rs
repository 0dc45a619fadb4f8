//! Test data: observations of a small two-zone building with first-order thermal dynamics, a
//! proportional heater and exploration-like setpoint changes. Deterministic (no RNG: the
//! "random" parts are a hash of the step), so tests are reproducible.

use mb2c_msgs::{
    BuildingInfo, Environment, EnvironmentStep, Observation, SetpointBounds, Setpoints, Stamp, ZoneInfo, ZoneState,
};

pub const ZONES: usize = 2;

pub fn building(name: &str) -> BuildingInfo {
    BuildingInfo {
        stamp: Stamp { run_id: "test".into(), step: 0, sim_time_s: 0 },
        backend: "test".into(),
        building: name.into(),
        weather: "nowhere".into(),
        zones: (0..ZONES)
            .map(|i| ZoneInfo { name: format!("Z{i}"), floor_area_m2: 100.0, volume_m3: 300.0, design_occupants: 10.0 })
            .collect(),
        bounds: SetpointBounds::default(),
        step_seconds: 900,
        // A month: longer than any test drives, so no retraining applies after the end.
        episode_steps: 30 * 96,
        start_year: 1991,
        start_month: 1,
        start_day: 1,
    }
}

/// A uniform number in [0, 1) for (step, salt).
fn hash(step: u64, salt: u64) -> f64 {
    let z = mb2c_hash::splitmix64(step ^ mb2c_hash::splitmix64(salt));
    (z >> 11) as f64 / (1u64 << 53) as f64
}

fn occupied(step: u64) -> bool {
    let hour = (step % 96) / 4;
    (8..18).contains(&hour)
}

fn weather(step: u64) -> Environment {
    let day = (step % 96) as f64 / 96.0;
    Environment {
        outdoor_temperature_c: -2.0 + 6.0 * (std::f64::consts::TAU * (day - 0.375)).sin() + 2.0 * hash(step / 16, 9),
        outdoor_relative_humidity_pct: 70.0,
        diffuse_solar_w_m2: (200.0 * (std::f64::consts::PI * (day - 0.25) * 2.0).sin()).max(0.0),
        direct_solar_w_m2: 0.0,
        solar_altitude_deg: 60.0 * (std::f64::consts::TAU * (day - 0.25)).sin(),
        wind_speed_m_s: 3.0,
        wind_direction_deg: 180.0,
    }
}

/// Heating setpoint of a zone in step `step`: a schedule plus held perturbations.
fn heating_setpoint(step: u64, zone: usize) -> f64 {
    let base = if occupied(step) { 21.0 } else { 18.5 };
    let window = step / 8;
    if hash(window, zone as u64 + 1) < 0.4 {
        (base + 3.0 * (hash(window, zone as u64 + 7) - 0.5)).clamp(18.3, 22.2)
    } else {
        base
    }
}

/// `steps + 1` observations (steps 0 … steps) of run `run_id` starting at `first_step`.
pub fn observations(run_id: &str, first_step: u64, steps: u64) -> Vec<Observation> {
    let mut t = [19.0f64, 20.0];
    let mut out = Vec::with_capacity(steps as usize + 1);
    let mut last_env =
        EnvironmentStep { environment: weather(first_step), occupied: vec![occupied(first_step); ZONES] };
    let mut applied = Setpoints::uniform(ZONES, 0.0, 0.0);
    let mut energy = [0.0f64; ZONES];
    for k in 0..=steps {
        let step = first_step + k;
        let zones = (0..ZONES)
            .map(|z| ZoneState {
                air_temperature_c: t[z],
                relative_humidity_pct: 40.0 - 0.8 * (t[z] - 20.0),
                pmv: if last_env.occupied[z] { 0.35 * (t[z] - 22.0) } else { 0.0 },
                heating_kwh: energy[z],
                cooling_kwh: 0.0,
            })
            .collect();
        out.push(Observation {
            stamp: Stamp { run_id: run_id.into(), step, sim_time_s: step * 900 },
            zones,
            environment: last_env.clone(),
            occupants: vec![0.0; ZONES],
            hvac_electricity_kwh: energy.iter().sum::<f64>() / 3.0,
            applied: applied.clone(),
            fallback: false,
        });
        // Step `step`: apply setpoints, move the temperatures.
        let env = EnvironmentStep { environment: weather(step), occupied: vec![occupied(step); ZONES] };
        for z in 0..ZONES {
            let h = heating_setpoint(step, z);
            applied.heating_c[z] = h;
            applied.cooling_c[z] = 24.0;
            let power_kw = (3.0 * (h - t[z])).clamp(0.0, 6.0);
            energy[z] = power_kw * 0.25;
            let gains = if env.occupied[z] { 0.15 } else { 0.0 } + 0.0008 * env.environment.diffuse_solar_w_m2;
            t[z] += 0.06 * (env.environment.outdoor_temperature_c - t[z])
                + 0.12 * power_kw
                + gains
                + 0.05 * (t[1 - z] - t[z]);
        }
        last_env = env;
    }
    out
}
