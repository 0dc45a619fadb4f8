//! The episode's ground-truth environment, laid out once per episode: weather from the same EPW
//! file EnergyPlus reads (`mb2c-weather` interpolates it the way EnergyPlus does) and occupancy
//! from the building's People schedules. `Forecast` step `k` is the environment *over* step `k`,
//! which EnergyPlus reports at the end of that step.

use std::path::Path;

use mb2c_msgs::{Environment, EnvironmentStep, Forecast};
use mb2c_weather::Epw;

use super::EnergyPlusError;
use super::calendar::Calendar;
use super::input::Building;

/// `cos(zenith)` below which EnergyPlus treats the sun as down (its `SunIsUpValue`) and reports no
/// solar radiation.
const SUN_IS_UP_COS_ZENITH: f64 = 0.00001;

pub(crate) struct ForecastTable {
    location: String,
    zones: usize,
    /// Per step.
    weather: Vec<Environment>,
    /// Per step, per zone (step-major).
    occupied: Vec<bool>,
}

impl ForecastTable {
    pub(crate) fn build(
        building: &Building,
        calendar: &Calendar,
        weather_file: &Path,
    ) -> Result<Self, EnergyPlusError> {
        let epw = Epw::from_path(weather_file)
            .map_err(|e| EnergyPlusError::Weather { path: weather_file.to_path_buf(), message: e.to_string() })?;
        let steps = calendar.episode_steps() as usize;
        let step_hours = 1.0 / f64::from(calendar.steps_per_hour());
        let mut weather = Vec::with_capacity(steps);
        for step in 0..steps as u64 {
            // EnergyPlus's weather for a time step is the hourly data interpolated to the step's
            // end, and so is its sun position.
            let start = calendar.tmy_hour(step);
            let at_end = epw.sample(start + step_hours);
            let sun_up = at_end.sun.cos_zenith > SUN_IS_UP_COS_ZENITH;
            let mut environment = Environment {
                outdoor_temperature_c: at_end.dry_bulb_c,
                outdoor_relative_humidity_pct: at_end.relative_humidity_pct,
                diffuse_solar_w_m2: if sun_up { at_end.diffuse_horizontal_w_m2 } else { 0.0 },
                direct_solar_w_m2: if sun_up { at_end.direct_normal_w_m2 } else { 0.0 },
                solar_altitude_deg: at_end.sun.altitude_deg,
                wind_speed_m_s: at_end.wind_speed_m_s,
                wind_direction_deg: at_end.wind_direction_deg,
            };
            if step < u64::from(calendar.steps_per_hour()) {
                first_hour_as_energyplus(&epw, calendar.tmy_hour(0), (step + 1) as f64 * step_hours, &mut environment);
            }
            weather.push(environment);
        }
        let zones = building.zones.len();
        let occupied = occupancy(building, calendar);
        Ok(Self { location: epw.location().city.clone(), zones, weather, occupied })
    }

    /// The weather file's location (its header's city).
    pub(crate) fn location(&self) -> &str {
        &self.location
    }

    /// Steps `from .. from + horizon` (fewer near the end) into `out.steps`, reusing its buffers.
    pub(crate) fn write(&self, from: u64, horizon: usize, out: &mut Forecast) {
        let from = (from as usize).min(self.weather.len());
        let len = horizon.min(self.weather.len() - from);
        out.steps.truncate(len);
        while out.steps.len() < len {
            out.steps.push(EnvironmentStep {
                environment: Environment::default(),
                occupied: Vec::with_capacity(self.zones),
            });
        }
        for (k, step) in out.steps.iter_mut().enumerate() {
            let i = from + k;
            step.environment = self.weather[i];
            step.occupied.clear();
            step.occupied.extend_from_slice(&self.occupied[i * self.zones..(i + 1) * self.zones]);
        }
    }
}

/// In the first hour of a run EnergyPlus interpolates from the first day's own hour-24 record
/// (it has no previous day yet), not from the previous day's: the same here, for the
/// instantaneous quantities (radiation is zero at midnight anyway).
fn first_hour_as_energyplus(epw: &Epw, day_start: f64, weight: f64, out: &mut Environment) {
    // At a whole hour, `sample` returns the record of the hour ending there.
    let before = epw.sample(day_start + 24.0);
    let after = epw.sample(day_start + 1.0);
    let lerp = |a: f64, b: f64| a + (b - a) * weight;
    out.outdoor_temperature_c = lerp(before.dry_bulb_c, after.dry_bulb_c);
    out.outdoor_relative_humidity_pct = lerp(before.relative_humidity_pct, after.relative_humidity_pct);
    out.wind_speed_m_s = lerp(before.wind_speed_m_s, after.wind_speed_m_s);
    // The shorter way round the compass, as `Epw::sample` does.
    let (from, mut to) = (before.wind_direction_deg, after.wind_direction_deg);
    if to - from > 180.0 {
        to -= 360.0;
    } else if from - to > 180.0 {
        to += 360.0;
    }
    out.wind_direction_deg = lerp(from, to).rem_euclid(360.0);
}

/// Per step and zone: is anyone there? A zone is occupied in a step when one of its People
/// objects has people scheduled at the step's start, which is what EnergyPlus's occupant count
/// reports for that step (schedule values are constant over a step).
fn occupancy(building: &Building, calendar: &Calendar) -> Vec<bool> {
    let zones = building.zones.len();
    let steps = calendar.episode_steps() as usize;
    let step_minutes = calendar.step_seconds() as f64 / 60.0;
    let mut occupied = vec![false; steps * zones];
    for (step, flags) in occupied.chunks_exact_mut(zones).enumerate() {
        let t = calendar.step_time(step as u64);
        let minute = f64::from(t.hour) * 60.0 + f64::from(t.timestep - 1) * step_minutes;
        for p in &building.people {
            if p.design_count * building.schedules.value(p.schedule, &t.day, minute) > 0.0 {
                flags[p.zone] = true;
            }
        }
    }
    occupied
}
