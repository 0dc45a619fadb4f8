//! The flat vector layout the dynamics model, the planners and the exports use.
//!
//! State: per zone, zone-major, the [`ZONE_STATE_VARIABLES`] (5 per zone).
//! Environment: the [`ENVIRONMENT_VARIABLES`] (7 weather values, then the [`CLOCK_VARIABLES`]:
//! sine and cosine of the step's start in the day), then one occupancy flag per zone.
//! Action: per zone, zone-major, heating then cooling setpoint.
//! For 5 zones: 25 state + 14 environment (the paper's 37 observation values and the time of
//! day, which a 5-hour look-ahead needs: the occupants leave through the afternoon while the
//! occupancy flags stay on) + 10 action.

use crate::{Environment, EnvironmentStep, Setpoints, ZoneState};

pub const ZONE_STATE_VARIABLES: [&str; 5] =
    ["air_temperature_c", "relative_humidity_pct", "pmv", "heating_kwh", "cooling_kwh"];
/// The weather values of [`Environment`], then the [`CLOCK_VARIABLES`].
pub const ENVIRONMENT_VARIABLES: [&str; 9] = [
    "outdoor_temperature_c",
    "outdoor_relative_humidity_pct",
    "diffuse_solar_w_m2",
    "direct_solar_w_m2",
    "solar_altitude_deg",
    "wind_speed_m_s",
    "wind_direction_deg",
    CLOCK_VARIABLES[0],
    CLOCK_VARIABLES[1],
];
/// The time of day of a step's start as a point on the unit circle (midnight = (0, 1)), so that
/// 23:45 and 00:00 are neighbours.
pub const CLOCK_VARIABLES: [&str; 2] = ["time_of_day_sin", "time_of_day_cos"];
const WEATHER_VALUES: usize = ENVIRONMENT_VARIABLES.len() - CLOCK_VARIABLES.len();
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
        Self::OCCUPANCY_OFFSET + self.zones
    }
    /// Index of the first occupancy flag in an environment row.
    pub const OCCUPANCY_OFFSET: usize = ENVIRONMENT_VARIABLES.len();
    pub const fn action_dim(&self) -> usize {
        self.zones * ACTION_VARIABLES.len()
    }
    /// Observation values (state + environment + occupancy).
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

    /// Writes the zone states into `out` (length `state_dim`), zone-major.
    pub fn write_state<T: FlatValue>(&self, zones: &[ZoneState], out: &mut [T]) {
        for (zone, chunk) in zones.iter().zip(out.chunks_exact_mut(ZONE_STATE_VARIABLES.len())) {
            for (o, v) in chunk.iter_mut().zip(zone_state_values(zone)) {
                *o = T::from_f64(v);
            }
        }
    }

    /// Reads zone states back from a state vector.
    pub fn read_state<T: FlatValue>(&self, state: &[T]) -> Vec<ZoneState> {
        state
            .chunks_exact(ZONE_STATE_VARIABLES.len())
            .map(|c| ZoneState {
                air_temperature_c: c[0].to_f64(),
                relative_humidity_pct: c[1].to_f64(),
                pmv: c[2].to_f64(),
                heating_kwh: c[3].to_f64(),
                cooling_kwh: c[4].to_f64(),
            })
            .collect()
    }

    /// Writes environment, time of day and occupancy of the step starting at `start_s` (simulated
    /// seconds, local standard time) into `out` (length `environment_dim`).
    pub fn write_environment<T: FlatValue>(&self, step: &EnvironmentStep, start_s: u64, out: &mut [T]) {
        let (weather, rest) = out.split_at_mut(WEATHER_VALUES);
        let (clock, occupancy) = rest.split_at_mut(CLOCK_VARIABLES.len());
        for (o, v) in weather.iter_mut().zip(environment_values(&step.environment)) {
            *o = T::from_f64(v);
        }
        for (o, v) in clock.iter_mut().zip(clock_values(start_s)) {
            *o = T::from_f64(v);
        }
        for (o, &occupied) in occupancy.iter_mut().zip(&step.occupied) {
            *o = T::from_f64(if occupied { 1.0 } else { 0.0 });
        }
    }

    /// Writes the setpoints into `out` (length `action_dim`), zone-major (heating, cooling).
    pub fn write_action<T: FlatValue>(&self, setpoints: &Setpoints, out: &mut [T]) {
        let pairs = out.chunks_exact_mut(ACTION_VARIABLES.len()).zip(&setpoints.heating_c).zip(&setpoints.cooling_c);
        for ((pair, &heating), &cooling) in pairs {
            pair[0] = T::from_f64(heating);
            pair[1] = T::from_f64(cooling);
        }
    }

    /// Reads setpoints back from an action vector.
    pub fn read_action<T: FlatValue>(&self, action: &[T]) -> Setpoints {
        let zones = action.len() / ACTION_VARIABLES.len();
        let mut setpoints = Setpoints { heating_c: vec![0.0; zones], cooling_c: vec![0.0; zones] };
        self.read_action_into(action, &mut setpoints);
        setpoints
    }

    /// Reads an action vector into existing setpoints (allocation-free; as many zones as both have).
    pub fn read_action_into<T: FlatValue>(&self, action: &[T], setpoints: &mut Setpoints) {
        let pairs =
            action.chunks_exact(ACTION_VARIABLES.len()).zip(&mut setpoints.heating_c).zip(&mut setpoints.cooling_c);
        for ((pair, heating), cooling) in pairs {
            *heating = pair[0].to_f64();
            *cooling = pair[1].to_f64();
        }
    }
}

/// The number types of flat vectors: f64 (training data, the reward, the exports) and f32 (the
/// model's, the planner's and the rollout service's buffers). Values are converted with `as`.
pub trait FlatValue: Copy + private::Sealed {
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl FlatValue for f64 {
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
}

impl FlatValue for f32 {
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

mod private {
    pub trait Sealed {}
    impl Sealed for f64 {}
    impl Sealed for f32 {}
}

pub fn zone_state_values(zone: &ZoneState) -> [f64; 5] {
    [zone.air_temperature_c, zone.relative_humidity_pct, zone.pmv, zone.heating_kwh, zone.cooling_kwh]
}

/// Sine and cosine of the time of day of `start_s` (simulated seconds).
pub fn clock_values(start_s: u64) -> [f64; 2] {
    let phase = (start_s % 86_400) as f64 / 86_400.0 * std::f64::consts::TAU;
    [phase.sin(), phase.cos()]
}

pub fn environment_values(e: &Environment) -> [f64; WEATHER_VALUES] {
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
    fn five_zones_give_the_papers_37_values_and_the_time_of_day() {
        let l = Layout::new(5);
        assert_eq!(l.state_dim(), 25);
        assert_eq!(l.environment_dim(), 14);
        assert_eq!(l.observation_dim(), 39);
        assert_eq!(l.action_dim(), 10);
        let names: Vec<String> = (1..=5).map(|i| format!("SPACE{i}-1")).collect();
        assert_eq!(l.state_names(&names).len(), 25);
        let env = l.environment_names(&names);
        assert_eq!(&env[7..9], &["time_of_day_sin", "time_of_day_cos"]);
        assert_eq!(env[Layout::OCCUPANCY_OFFSET], "SPACE1-1/occupied");
    }

    #[test]
    fn the_clock_is_the_time_of_day_on_the_unit_circle() {
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12;
        assert!(close(clock_values(0), [0.0, 1.0]));
        assert!(close(clock_values(6 * 3600), [1.0, 0.0]));
        assert!(close(clock_values(18 * 3600), [-1.0, 0.0]));
        // Days do not matter, only the time in the day.
        assert!(close(clock_values(40 * 86_400 + 6 * 3600), clock_values(6 * 3600)));
    }

    #[test]
    fn state_and_action_round_trip() {
        let l = Layout::new(2);
        let zones = vec![
            ZoneState {
                air_temperature_c: 21.0,
                relative_humidity_pct: 40.0,
                pmv: -0.3,
                heating_kwh: 1.0,
                cooling_kwh: 0.0,
            },
            ZoneState {
                air_temperature_c: 23.0,
                relative_humidity_pct: 45.0,
                pmv: 0.2,
                heating_kwh: 0.0,
                cooling_kwh: 2.0,
            },
        ];
        let mut v = vec![0.0; l.state_dim()];
        l.write_state(&zones, &mut v);
        assert_eq!(l.read_state(&v), zones);
        let sp = Setpoints { heating_c: vec![20.0, 21.0], cooling_c: vec![24.0, 25.0] };
        let mut a = vec![0.0; l.action_dim()];
        l.write_action(&sp, &mut a);
        assert_eq!(a, vec![20.0, 24.0, 21.0, 25.0]);
        assert_eq!(l.read_action(&a), sp);
    }

    #[test]
    fn f32_vectors_are_the_f64_ones_rounded() {
        let l = Layout::new(2);
        let zones = vec![
            ZoneState {
                air_temperature_c: 21.1,
                relative_humidity_pct: 40.3,
                pmv: -0.3,
                heating_kwh: 1.7,
                cooling_kwh: 0.0,
            },
            ZoneState {
                air_temperature_c: 23.9,
                relative_humidity_pct: 45.1,
                pmv: 0.2,
                heating_kwh: 0.0,
                cooling_kwh: 2.1,
            },
        ];
        let step = EnvironmentStep {
            environment: Environment { outdoor_temperature_c: -3.3, wind_direction_deg: 271.7, ..Default::default() },
            occupied: vec![true, false],
        };
        let sp = Setpoints { heating_c: vec![20.1, 21.3], cooling_c: vec![24.7, 25.9] };
        let rounded = |v: &[f64]| v.iter().map(|&v| v as f32).collect::<Vec<f32>>();
        let (mut s64, mut e64, mut a64) = (vec![0.0f64; 10], vec![0.0f64; 11], vec![0.0f64; 4]);
        let (mut s32, mut e32, mut a32) = (vec![0.0f32; 10], vec![0.0f32; 11], vec![0.0f32; 4]);
        l.write_state(&zones, &mut s64);
        l.write_state(&zones, &mut s32);
        let start_s = 9 * 86_400 + 7 * 3600 + 900;
        l.write_environment(&step, start_s, &mut e64);
        l.write_environment(&step, start_s, &mut e32);
        l.write_action(&sp, &mut a64);
        l.write_action(&sp, &mut a32);
        assert_eq!(s32, rounded(&s64));
        assert_eq!(e32, rounded(&e64));
        assert_eq!(a32, rounded(&a64));
        assert_eq!(&e64[7..9], &clock_values(start_s));
        assert_eq!(&e64[9..], &[1.0, 0.0]);
        let mut back = Setpoints::uniform(2, 0.0, 0.0);
        l.read_action_into(&a32, &mut back);
        assert_eq!(back.heating_c, vec![f64::from(20.1f32), f64::from(21.3f32)]);
    }
}
