//! The flat vector layout the dynamics model, the planners and the exports use.
//!
//! State: per zone, zone-major, the [`ZONE_STATE_VARIABLES`] (5 per zone).
//! Environment: the [`ENVIRONMENT_VARIABLES`] (7), then one occupancy flag per zone.
//! Action: per zone, zone-major, heating then cooling setpoint.
//! For 5 zones: 25 state + 12 environment (= the paper's 37 observation values) + 10 action.

use crate::{Environment, EnvironmentStep, Setpoints, ZoneState};

pub const ZONE_STATE_VARIABLES: [&str; 5] =
    ["air_temperature_c", "relative_humidity_pct", "pmv", "heating_kwh", "cooling_kwh"];
pub const ENVIRONMENT_VARIABLES: [&str; 7] = [
    "outdoor_temperature_c",
    "outdoor_relative_humidity_pct",
    "diffuse_solar_w_m2",
    "direct_solar_w_m2",
    "solar_altitude_deg",
    "wind_speed_m_s",
    "wind_direction_deg",
];
/// Per-zone action variables.
pub const ACTION_VARIABLES: [&str; 2] = ["heating_setpoint_c", "cooling_setpoint_c"];

/// Index of each variable inside a zone's block of the state vector.
pub mod state_index {
    pub const TEMPERATURE: usize = 0;
    pub const HUMIDITY: usize = 1;
    pub const PMV: usize = 2;
    pub const HEATING: usize = 3;
    pub const COOLING: usize = 4;
}

/// Vector layout for a building of `zones` zones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub zones: usize,
}

impl Layout {
    pub const fn new(zones: usize) -> Self {
        Self { zones }
    }
    pub const fn state_dim(&self) -> usize {
        self.zones * ZONE_STATE_VARIABLES.len()
    }
    pub const fn environment_dim(&self) -> usize {
        ENVIRONMENT_VARIABLES.len() + self.zones
    }
    pub const fn action_dim(&self) -> usize {
        self.zones * ACTION_VARIABLES.len()
    }
    /// Observation values per the paper (state + environment + occupancy).
    pub const fn observation_dim(&self) -> usize {
        self.state_dim() + self.environment_dim()
    }

    pub fn state_names(&self, zone_names: &[String]) -> Vec<String> {
        zone_names.iter().flat_map(|z| ZONE_STATE_VARIABLES.iter().map(move |v| format!("{z}/{v}"))).collect()
    }
    pub fn environment_names(&self, zone_names: &[String]) -> Vec<String> {
        ENVIRONMENT_VARIABLES
            .iter()
            .map(|v| v.to_string())
            .chain(zone_names.iter().map(|z| format!("{z}/occupied")))
            .collect()
    }
    pub fn action_names(&self, zone_names: &[String]) -> Vec<String> {
        zone_names.iter().flat_map(|z| ACTION_VARIABLES.iter().map(move |v| format!("{z}/{v}"))).collect()
    }

    /// Writes the zone states into an f64 slice (length `state_dim`).
    pub fn write_state_f64(&self, zones: &[ZoneState], out: &mut [f64]) {
        for (zone, chunk) in zones.iter().zip(out.chunks_exact_mut(ZONE_STATE_VARIABLES.len())) {
            chunk.copy_from_slice(&zone_state_values(zone));
        }
    }

    /// Reads zone states back from a state vector.
    pub fn read_state_f64(&self, state: &[f64]) -> Vec<ZoneState> {
        state
            .chunks_exact(ZONE_STATE_VARIABLES.len())
            .map(|c| ZoneState {
                air_temperature_c: c[0],
                relative_humidity_pct: c[1],
                pmv: c[2],
                heating_kwh: c[3],
                cooling_kwh: c[4],
            })
            .collect()
    }

    /// Writes environment + occupancy into `out` (length `environment_dim`).
    pub fn write_environment_f64(&self, step: &EnvironmentStep, out: &mut [f64]) {
        let (weather, occupancy) = out.split_at_mut(ENVIRONMENT_VARIABLES.len());
        weather.copy_from_slice(&environment_values(&step.environment));
        for (o, &occupied) in occupancy.iter_mut().zip(&step.occupied) {
            *o = if occupied { 1.0 } else { 0.0 };
        }
    }

    /// Writes the setpoints into `out` (length `action_dim`), zone-major (heating, cooling).
    pub fn write_action_f64(&self, setpoints: &Setpoints, out: &mut [f64]) {
        for (zone, chunk) in out.chunks_exact_mut(2).enumerate() {
            chunk[0] = setpoints.heating_c[zone];
            chunk[1] = setpoints.cooling_c[zone];
        }
    }

    /// Reads setpoints back from an action vector.
    pub fn read_action_f64(&self, action: &[f64]) -> Setpoints {
        Setpoints {
            heating_c: action.chunks_exact(2).map(|c| c[0]).collect(),
            cooling_c: action.chunks_exact(2).map(|c| c[1]).collect(),
        }
    }
}

pub fn zone_state_values(zone: &ZoneState) -> [f64; 5] {
    [zone.air_temperature_c, zone.relative_humidity_pct, zone.pmv, zone.heating_kwh, zone.cooling_kwh]
}

pub fn environment_values(e: &Environment) -> [f64; 7] {
    [
        e.outdoor_temperature_c,
        e.outdoor_relative_humidity_pct,
        e.diffuse_solar_w_m2,
        e.direct_solar_w_m2,
        e.solar_altitude_deg,
        e.wind_speed_m_s,
        e.wind_direction_deg,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn five_zones_give_the_papers_37_values() {
        let l = Layout::new(5);
        assert_eq!(l.state_dim(), 25);
        assert_eq!(l.environment_dim(), 12);
        assert_eq!(l.observation_dim(), 37);
        assert_eq!(l.action_dim(), 10);
        let names: Vec<String> = (1..=5).map(|i| format!("SPACE{i}-1")).collect();
        assert_eq!(l.state_names(&names).len(), 25);
        assert_eq!(l.environment_names(&names)[7], "SPACE1-1/occupied");
    }

    #[test]
    fn state_and_action_round_trip() {
        let l = Layout::new(2);
        let zones = vec![
            ZoneState { air_temperature_c: 21.0, relative_humidity_pct: 40.0, pmv: -0.3, heating_kwh: 1.0, cooling_kwh: 0.0 },
            ZoneState { air_temperature_c: 23.0, relative_humidity_pct: 45.0, pmv: 0.2, heating_kwh: 0.0, cooling_kwh: 2.0 },
        ];
        let mut v = vec![0.0; l.state_dim()];
        l.write_state_f64(&zones, &mut v);
        assert_eq!(l.read_state_f64(&v), zones);
        let sp = Setpoints { heating_c: vec![20.0, 21.0], cooling_c: vec![24.0, 25.0] };
        let mut a = vec![0.0; l.action_dim()];
        l.write_action_f64(&sp, &mut a);
        assert_eq!(a, vec![20.0, 24.0, 21.0, 25.0]);
        assert_eq!(l.read_action_f64(&a), sp);
    }
}
