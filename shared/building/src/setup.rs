//! Building an [`EmbeddedSimulator`](super::EmbeddedSimulator): the configuration checked, the
//! static [`Model`] (network, air system, solar model and the per-zone tables a step reads), and
//! the initial state, work buffers and observation.

use mb2c_comfort::PmvInputs;
use mb2c_comfort::psychrometrics as psy;
use mb2c_msgs::{BuildingInfo, Environment, EnvironmentStep, Observation, Setpoints, Stamp, ZoneInfo, ZoneState};
use mb2c_weather::Epw;

use super::building::{Building, ZoneKind};
use super::calendar::{self, SimDay};
use super::hvac::{AirSystem, CentralTotals, TerminalResult};
use super::solar_gains::SolarModel;
use super::zone::{self, AirBalance, Network};
use super::{EmbeddedConfig, EmbeddedError, EnergyBalance, Model, State, WarmupMode, Work, hour_of_year, occupancy};

/// The configuration's own consistency (before anything is built).
pub(super) fn check_config(config: &EmbeddedConfig) -> Result<(), EmbeddedError> {
    let cfg_err = EmbeddedError::Config;
    if config.step_seconds == 0 || 86_400 % config.step_seconds != 0 {
        return Err(cfg_err(format!("step_seconds {} must divide a day", config.step_seconds)));
    }
    if config.substeps == 0 {
        return Err(cfg_err("substeps must be at least 1".into()));
    }
    if !config.initial_temperature_c.is_finite() {
        return Err(cfg_err("initial_temperature_c must be finite".into()));
    }
    if let Some(l) = &config.late_stay {
        l.validate().map_err(cfg_err)?;
    }
    config
        .warmup_policy
        .check(&config.bounds)
        .map_err(|e| cfg_err(format!("the warm-up policy violates the bounds: {e}")))
}

/// The days simulated before the episode, in order.
fn warmup_days(config: &EmbeddedConfig, days: &[SimDay]) -> Vec<SimDay> {
    match config.warmup {
        WarmupMode::RepeatFirstDay => vec![days[0]; config.warmup_days as usize],
        WarmupMode::PrecedingDays => {
            let mut v = Vec::with_capacity(config.warmup_days as usize);
            let mut d = days[0];
            for _ in 0..config.warmup_days {
                d = d.previous(config.period.start_year);
                v.push(d);
            }
            v.reverse();
            v
        }
    }
}

/// The sub-step must be within the stability limit of the mass nodes for the windiest hour, and
/// the massless partitions must couple their zones weakly enough for the lagged scheme.
fn check_substep(
    building: &Building,
    net: &Network,
    weather: &Epw,
    step_s: f64,
    substeps: u32,
) -> Result<(), EmbeddedError> {
    let max_wind = weather.hours().iter().map(|h| h.wind_speed_m_s).fold(0.0, f64::max);
    let max_film = net
        .exteriors
        .iter()
        .map(|e| e.roughness.simple_combined(building.terrain.wind_at(max_wind, e.height_m)))
        .fold(0.0, f64::max);
    let dt = step_s / f64::from(substeps);
    let limit = net.max_stable_substep(max_film);
    if dt > limit {
        return Err(EmbeddedError::Config(format!(
            "a sub-step of {dt:.0} s exceeds the stability limit of the construction mass nodes ({limit:.0} s); use at least {} sub-steps",
            (step_s / limit).ceil()
        )));
    }
    let lag = net.partition_lag_gain();
    if lag >= 0.9 {
        return Err(EmbeddedError::Config(format!(
            "a massless partition couples its zones too strongly for the lagged scheme (gain {lag:.2})"
        )));
    }
    Ok(())
}

/// Object indices grouped by the zone (of `nz`) each belongs to.
fn by_zone(nz: usize, zones: impl Iterator<Item = usize>) -> Vec<Vec<usize>> {
    let mut v = vec![Vec::new(); nz];
    for (i, z) in zones.enumerate() {
        v[z].push(i);
    }
    v
}

/// Each face's share of its zone's long-wave radiant gains (A·ε / Σ A·ε).
fn long_wave_shares(net: &Network) -> Vec<f64> {
    let mut share = vec![0.0; net.faces.len()];
    for z in &net.zones {
        let total: f64 = net.faces[z.faces.clone()].iter().map(|f| f.area * f.emissivity).sum();
        for i in z.faces.clone() {
            share[i] = net.faces[i].area * net.faces[i].emissivity / total;
        }
    }
    share
}

/// Local wind factor at each zone's centroid height (for infiltration).
fn zone_wind_factors(building: &Building, nz: usize) -> Vec<f64> {
    (0..nz)
        .map(|z| {
            let (lo, hi) = building
                .surfaces
                .iter()
                .filter(|s| s.zone == z)
                .flat_map(|s| &s.polygon)
                .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p.z), hi.max(p.z)));
            let height = if lo <= hi { 0.5 * (lo + hi) } else { 0.0 };
            building.terrain.wind_at(1.0, height)
        })
        .collect()
}

/// Local wind factor at each exterior element (for its film); 0 where it is not wind-exposed.
fn exterior_wind_factors(building: &Building, net: &Network) -> Vec<f64> {
    net.exteriors.iter().map(|e| if e.wind_exposed { building.terrain.wind_at(1.0, e.height_m) } else { 0.0 }).collect()
}

/// Per conditioned zone: whether a massless partition from another conditioned zone feeds it.
fn refresh_after_primary(net: &Network, conditioned: &[usize]) -> Vec<bool> {
    conditioned
        .iter()
        .map(|&z| {
            net.zones[z].faces.clone().any(|i| match net.faces[i].behind {
                zone::Behind::Secondary { other } => net.zones[net.faces[other].zone].kind == ZoneKind::Conditioned,
                _ => false,
            })
        })
        .collect()
}

/// The late-stay window of each (episode day, conditioned zone), if late stays are configured.
fn late_windows(
    building: &Building,
    days: &[SimDay],
    conditioned: &[usize],
    config: &EmbeddedConfig,
    step_s: f64,
) -> Vec<Option<(f64, f64)>> {
    let mut late = vec![None; days.len() * conditioned.len()];
    if let Some(l) = &config.late_stay {
        for (d, day) in days.iter().enumerate() {
            for (ci, &z) in conditioned.iter().enumerate() {
                late[d * conditioned.len() + ci] =
                    occupancy::late_window(building, z, day, l, config.seed, step_s / 60.0);
            }
        }
    }
    late
}

fn building_info(
    building: &Building,
    config: &EmbeddedConfig,
    conditioned: &[usize],
    episode_steps: usize,
) -> BuildingInfo {
    let stem = building.file.trim_end_matches(".epJSON").trim_end_matches(".epjson").to_string();
    BuildingInfo {
        stamp: Stamp { run_id: config.run_id.clone(), step: 0, sim_time_s: 0 },
        backend: "embedded".into(),
        building: stem,
        weather: config.weather.location().city.clone(),
        zones: conditioned
            .iter()
            .map(|&z| ZoneInfo {
                name: building.zones[z].name.clone(),
                floor_area_m2: building.zones[z].floor_area_m2,
                volume_m3: building.zones[z].volume_m3,
                design_occupants: building.design_occupants(z),
            })
            .collect(),
        bounds: config.bounds,
        step_seconds: config.step_seconds,
        episode_steps: episode_steps as u64,
        start_year: config.period.start_year,
        start_month: config.period.start_month,
        start_day: config.period.start_day,
    }
}

impl Model {
    /// The static model of `building` for the episode `config` describes (checked already by
    /// [`check_config`]).
    pub(super) fn new(building: Building, config: EmbeddedConfig) -> Result<Self, EmbeddedError> {
        let days = calendar::period_days(&config.period)?;
        let step_s = f64::from(config.step_seconds);
        let steps_per_day = (86_400 / config.step_seconds) as usize;
        let warmup_days = warmup_days(&config, &days);

        let net = Network::build(&building)?;
        let elevation_m = config.weather.location().elevation_m;
        let air = AirSystem::new(&building, elevation_m)?;
        let solar = SolarModel::new(&building, &net, elevation_m);
        check_substep(&building, &net, &config.weather, step_s, config.substeps)?;

        // Zone air at a reference humidity: ρ·c_p·V (J/K) and dry-air mass (kg).
        let nz = net.zones.len();
        let reference_w = 0.008;
        let p_site = psy::standard_pressure_pa(elevation_m);
        let rho = psy::density_kg_m3(p_site, 20.0, reference_w);
        let air_capacity =
            net.zones.iter().map(|z| rho * z.volume_m3 * psy::specific_heat_j_kg_k(reference_w)).collect();
        let air_mass = net.zones.iter().map(|z| rho * z.volume_m3 / (1.0 + reference_w)).collect();

        let conditioned = building.conditioned.clone();
        let late = late_windows(&building, &days, &conditioned, &config, step_s);
        let info = building_info(&building, &config, &conditioned, days.len() * steps_per_day);
        Ok(Self {
            zone_people: by_zone(nz, building.people.iter().map(|p| p.zone)),
            zone_lights: by_zone(nz, building.lights.iter().map(|l| l.zone)),
            zone_equipment: by_zone(nz, building.equipment.iter().map(|e| e.zone)),
            zone_infiltration: by_zone(nz, building.infiltration.iter().map(|i| i.zone)),
            long_wave_share: long_wave_shares(&net),
            zone_wind_factor: zone_wind_factors(&building, nz),
            exterior_wind_factor: exterior_wind_factors(&building, &net),
            refresh_after_primary: refresh_after_primary(&net, &conditioned),
            plenum: building.air_loop.return_plenum,
            conditioned,
            net,
            air,
            solar,
            weather: config.weather,
            days,
            warmup_days,
            late,
            late_stay: config.late_stay,
            info,
            bounds: config.bounds,
            hvac: config.hvac,
            step_s,
            steps_per_day,
            substeps: config.substeps as usize,
            air_capacity,
            air_mass,
            building,
        })
    }
}

impl State {
    /// Every node at `t0`, the air at the episode's first outdoor humidity, minimum flows.
    pub(super) fn initial(model: &Model, t0: f64) -> Self {
        let first = model.weather.sample(hour_of_year(&model.days[0], 0.0));
        let w0 = psy::humidity_ratio_from_dew_point(first.dew_point_c, first.pressure_pa).max(0.002);
        let min_flows: f64 = model.air.terminals.iter().map(|t| t.min_flow_kg_s).sum();
        Self {
            th: model.net.new_thermal(t0),
            w: vec![w0; model.net.zones.len()],
            step: 0,
            flows: model.air.terminals.iter().map(|t| t.min_flow_kg_s).collect(),
            total_flow: min_flows,
            outdoor_fraction: 0.1,
            mixed_c: t0,
            mixed_w: w0,
            clothing: 1.0,
            clothing_day: i64::MIN,
        }
    }
}

impl Work {
    /// Every buffer a step uses, at its final size.
    pub(super) fn new(model: &Model, t0: f64) -> Self {
        let nc = model.conditioned.len();
        let nz = model.net.zones.len();
        Self {
            sc: model.net.new_scratch(),
            inp: model.net.new_inputs(),
            solar: model.solar.new_scratch(&model.net),
            flux: Vec::with_capacity(model.net.node_capacity.len()),
            balances: vec![AirBalance::default(); nc],
            loads: vec![0.0; nc],
            temps: vec![0.0; nc],
            occupants: vec![0.0; nc],
            occupied: vec![false; nc],
            latent: vec![0.0; nz],
            results: vec![TerminalResult::default(); nc],
            oa_schedule: vec![1.0; nc],
            reheat_capacity: vec![0.0; nc],
            heating_j: vec![0.0; nc],
            cooling_j: vec![0.0; nc],
            t_sum: vec![0.0; nz],
            w_sum: vec![0.0; nz],
            totals: CentralTotals::default(),
            balance: EnergyBalance::default(),
            face_flux_j: vec![0.0; model.net.faces.len()],
            pmv_inputs: vec![
                PmvInputs {
                    air_temperature_c: t0,
                    mean_radiant_temperature_c: t0,
                    air_speed_m_s: 0.1,
                    relative_humidity_pct: 50.0,
                    metabolic_rate_met: 1.0,
                    clothing_clo: 1.0,
                    external_work_met: 0.0
                };
                nc
            ],
            mean_radiant: vec![t0; nc],
            comfort_rejected: None,
            sample: None,
            setpoints: Setpoints::uniform(nc, 0.0, 0.0),
            env: EnvironmentStep { environment: Environment::default(), occupied: vec![false; nc] },
        }
    }
}

/// The observation before the warm-up, sized for `nc` conditioned zones.
pub(super) fn initial_observation(run_id: String, nc: usize) -> Observation {
    Observation {
        stamp: Stamp { run_id, step: 0, sim_time_s: 0 },
        zones: vec![ZoneState::default(); nc],
        environment: EnvironmentStep { environment: Environment::default(), occupied: vec![false; nc] },
        occupants: vec![0.0; nc],
        hvac_electricity_kwh: 0.0,
        applied: Setpoints::uniform(nc, 0.0, 0.0),
        fallback: false,
    }
}
