//! The air system: VAV terminals with electric reheat under dual-setpoint thermostats, the central
//! supply-air temperature reset, the outdoor-air mixer with economiser, the central heating coil,
//! the two-speed DX cooling coil and the variable-volume fan — as the building file configures them.
//!
//! # Terminal and thermostat (per zone, per sub-step)
//! The zone's air balance is linear in its temperature (`zone`), so the thermostat is solved
//! exactly, as EnergyPlus's predictor does for its time step:
//! - deadband: minimum airflow at the central supply temperature;
//! - cooling (the zone would rise above the cooling setpoint): the airflow that holds the setpoint,
//!   between the minimum and the maximum;
//! - heating (it would fall below the heating setpoint): minimum airflow, reheated as much as needed
//!   up to the coil's capacity (EnergyPlus does not open the damper for electric reheat unless a
//!   maximum reheat temperature is given; none is here).
//!
//! The minimum airflow is the larger of the constant fraction and what delivers the zone's
//! `DesignSpecification:OutdoorAir` requirement at the system's current outdoor-air fraction
//! (EnergyPlus raises VAV minimum flows this way; at night, with the outdoor-air damper nearly shut,
//! it matters).
//!
//! Heating/cooling energy is EnergyPlus's `Zone Air System Sensible Heating/Cooling Energy`:
//! the supply air's sensible heat relative to the zone air, ṁ·c_p·(T_supply − T_zone), split by sign.
//!
//! # Central system
//! - Supply temperature: `SetpointManager:Warmest` — the warmest supply that meets the largest
//!   cooling load at the zone's maximum airflow, within its limits (max when nothing needs cooling),
//!   from the loads at the start of the sub-step.
//! - Mixed air: the outdoor fraction is the minimum (scheduled, proportional to the flow), raised by
//!   the fixed-dry-bulb economiser to reach the mixed-air setpoint (supply setpoint minus the fan's
//!   temperature rise) when the outdoor air is within its limits.
//! - Coils: the electric heating coil heats the mixed air to the mixed-air setpoint; the DX coil
//!   cools it there, its full-load outlet from EnergyPlus's apparatus-dew-point / bypass-factor
//!   model (the bypass factor from the rated conditions, scaled with airflow as exp(−A₀/ṁ)).
//! - Fan: part-load power curve of the flow fraction; all its power heats the air (motor in the
//!   airstream).
//! - Electricity: fan + reheat and central heating (their efficiency) + DX compressor from the
//!   coil's capacity and EIR curves (of inlet wet bulb and condenser inlet temperature; the
//!   evaporative condenser sees the outdoor wet bulb raised by (1 − effectiveness) of the
//!   depression), two-speed interpolation and cycling losses, evaporative pump and basin heater.
//!   Capacities and full-load powers are evaluated once per control step; each sub-step the coil
//!   cycles at low speed or runs between its speeds (EnergyPlus's part-load / speed-ratio control),
//!   which also sets how much it dehumidifies: full-load outlet air mixed with bypassed air.

use super::building::{AirLoop, Building, DxCoil, DxSpeed, OutdoorAirSpec, SupplySetpoint};
use super::epjson::BuildingError;
use super::zone::AirBalance;
use mb2c_comfort::psychrometrics as psy;

/// Standard air density at the site elevation, dry air at 20 °C (EnergyPlus `StdRhoAir`): volume
/// flows of the input are converted to mass flows with it.
pub fn standard_air_density(elevation_m: f64) -> f64 {
    psy::density_kg_m3(psy::standard_pressure_pa(elevation_m), 20.0, 0.0)
}

/// A terminal with its flows converted to mass flows.
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalUnit {
    pub zone: usize,
    pub max_flow_kg_s: f64,
    pub min_flow_kg_s: f64,
    pub reheat_capacity_w: f64,
    pub reheat_efficiency: f64,
    pub outdoor_air: Option<OutdoorAirSpec>,
    pub floor_area_m2: f64,
}

/// What the thermostat and terminal did in one sub-step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TerminalResult {
    pub flow_kg_s: f64,
    pub reheat_w: f64,
    pub air_c: f64,
    /// Sensible heat the supply air adds to the zone (W; negative = cooling).
    pub sensible_w: f64,
}

/// Solves one zone's air balance `a·T = r + ṁ·c_p·(T_s − T) + Q_reheat` under the thermostat.
#[allow(clippy::too_many_arguments)]
pub fn thermostat(
    bal: AirBalance,
    cp: f64,
    supply_c: f64,
    min_flow: f64,
    max_flow: f64,
    reheat_capacity: f64,
    heating_c: f64,
    cooling_c: f64,
) -> TerminalResult {
    let solve = |m: f64, q: f64| (bal.r + m * cp * supply_c + q) / (bal.a + m * cp);
    let mut m = min_flow;
    let mut q = 0.0;
    let mut t = solve(m, 0.0);
    if t > cooling_c && supply_c < cooling_c && max_flow > min_flow {
        m = ((bal.r - bal.a * cooling_c) / (cp * (cooling_c - supply_c))).clamp(min_flow, max_flow);
        t = solve(m, 0.0);
    } else if t < heating_c && reheat_capacity > 0.0 && m > 0.0 {
        q = ((bal.a + m * cp) * heating_c - bal.r - m * cp * supply_c).clamp(0.0, reheat_capacity);
        t = solve(m, q);
    }
    TerminalResult { flow_kg_s: m, reheat_w: q, air_c: t, sensible_w: m * cp * (supply_c - t) + q }
}

/// The load (W, positive = heating) that would hold the zone at the nearer setpoint, 0 in the
/// deadband (EnergyPlus `TotalOutputRequired`).
pub fn zone_load(bal: AirBalance, heating_c: f64, cooling_c: f64) -> f64 {
    let free = bal.r / bal.a;
    if free > cooling_c {
        bal.a * cooling_c - bal.r
    } else if free < heating_c {
        bal.a * heating_c - bal.r
    } else {
        0.0
    }
}

/// A DX speed with its bypass-factor constant A₀ (kg/s).
#[derive(Debug, Clone, PartialEq)]
struct DxSpeedModel {
    rated: DxSpeed,
    rated_flow_kg_s: f64,
    bypass_a0: f64,
}

/// The air loop, with derived constants.
#[derive(Debug, Clone, PartialEq)]
pub struct AirSystem {
    pub desc: AirLoop,
    pub terminals: Vec<TerminalUnit>,
    pub std_density: f64,
    pub design_flow_kg_s: f64,
    pub fan_max_flow_kg_s: f64,
    dx: Option<(DxCoil, DxSpeedModel, Option<DxSpeedModel>)>,
}

/// The central system's conditions for one sub-step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Central {
    pub setpoint_c: f64,
    pub supply_c: f64,
    pub supply_w: f64,
    pub outdoor_fraction: f64,
    pub mixed_c: f64,
    pub mixed_w: f64,
    /// Coil outlet (before the fan).
    pub coil_c: f64,
    pub coil_w: f64,
    pub fan_rise_k: f64,
    /// DX compressor + condenser pump + basin heater power this sub-step (W).
    pub dx_electric_w: f64,
}

/// A DX speed's full-load performance at the step's conditions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpeedPerformance {
    pub capacity_w: f64,
    /// Compressor (and condenser fan) power at full load (W).
    pub power_w: f64,
    pub pump_w: f64,
    bypass_a0: f64,
}

/// The DX coil's performance for one control step (from the step's inlet, outdoor and flow).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DxConditions {
    pub high: SpeedPerformance,
    pub low: Option<SpeedPerformance>,
    /// Basin heater power while the compressor is off (W).
    pub basin_w: f64,
}

/// Per-control-step electricity of the air system (J), reset each step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CentralTotals {
    pub fan_j: f64,
    pub heating_coil_j: f64,
    pub dx_j: f64,
    pub reheat_electric_j: f64,
    /// Heat the DX coil removed (sensible + latent, J): a diagnostic, not electricity.
    pub dx_load_j: f64,
}

impl AirSystem {
    pub fn new(b: &Building, elevation_m: f64) -> Result<Self, BuildingError> {
        let std_density = standard_air_density(elevation_m);
        let desc = b.air_loop.clone();
        let terminals = desc
            .terminals
            .iter()
            .map(|t| TerminalUnit {
                zone: t.zone,
                max_flow_kg_s: t.max_flow_m3_s * std_density,
                min_flow_kg_s: t.min_flow_fraction * t.max_flow_m3_s * std_density,
                reheat_capacity_w: t.reheat.capacity_w,
                reheat_efficiency: t.reheat.efficiency,
                outdoor_air: t.outdoor_air.clone(),
                floor_area_m2: b.zones[t.zone].floor_area_m2,
            })
            .collect();
        let dx = match &desc.cooling_coil {
            None => None,
            Some(c) => {
                let high = dx_speed(&c.high, std_density)
                    .map_err(|m| BuildingError::Model { file: b.file.clone(), message: format!("{}: {m}", c.name) })?;
                let low = match &c.low {
                    Some(l) => Some(dx_speed(l, std_density).map_err(|m| BuildingError::Model {
                        file: b.file.clone(),
                        message: format!("{}: {m}", c.name),
                    })?),
                    None => None,
                };
                Some((c.clone(), high, low))
            }
        };
        Ok(Self {
            design_flow_kg_s: desc.design_supply_flow_m3_s * std_density,
            fan_max_flow_kg_s: desc.fan.max_flow_m3_s * std_density,
            terminals,
            std_density,
            dx,
            desc,
        })
    }

    /// Minimum flow (kg/s) of terminal `i` with `occupants` present, the outdoor-air requirement's
    /// schedule value `oa_schedule` and the system outdoor fraction `oa_fraction` of the last sub-step.
    pub fn min_flow(&self, i: usize, occupants: f64, oa_schedule: f64, oa_fraction: f64) -> f64 {
        let t = &self.terminals[i];
        let Some(spec) = &t.outdoor_air else {
            return t.min_flow_kg_s;
        };
        let (a, b, c) = (spec.per_person_m3_s * occupants, spec.per_area_m3_s_m2 * t.floor_area_m2, spec.per_zone_m3_s);
        let v = if spec.sum { a + b + c } else { a.max(b).max(c) } * oa_schedule;
        if oa_fraction <= 1e-9 || v <= 0.0 {
            return t.min_flow_kg_s;
        }
        (v * self.std_density / oa_fraction).clamp(t.min_flow_kg_s, t.max_flow_kg_s)
    }

    /// `SetpointManager:Warmest`: from each zone's load and current temperature.
    pub fn supply_setpoint(&self, loads: &[f64], zone_temps: &[f64], cp: f64, scheduled_c: f64) -> f64 {
        match self.desc.supply_setpoint {
            SupplySetpoint::Scheduled(_) => scheduled_c,
            SupplySetpoint::Warmest { min_c, max_c } => {
                let mut set = max_c;
                let mut cooling = 0.0;
                for (i, t) in self.terminals.iter().enumerate() {
                    cooling += (-loads[i]).max(0.0);
                    if t.max_flow_kg_s > 0.0 {
                        set = set.min(zone_temps[i] + loads[i] / (cp * t.max_flow_kg_s));
                    }
                }
                if cooling < 1.0 { max_c } else { set.clamp(min_c, max_c) }
            }
        }
    }

    /// Fan electric power (W) at total flow `flow_kg_s`.
    pub fn fan_power(&self, flow_kg_s: f64) -> f64 {
        let f = &self.desc.fan;
        if flow_kg_s <= 0.0 || self.fan_max_flow_kg_s <= 0.0 {
            return 0.0;
        }
        let x = (flow_kg_s / self.fan_max_flow_kg_s).clamp(f.min_flow_fraction_for_power, 1.0);
        let c = f.coefficients;
        let part = c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4])));
        part * f.max_flow_m3_s * f.pressure_rise_pa / f.total_efficiency
    }

    /// DX performance for a control step: full-load capacity and power of each speed at the inlet
    /// (`inlet_c`, `inlet_w`), outdoor conditions and total flow, and the basin heater's power.
    #[allow(clippy::too_many_arguments)]
    pub fn dx_conditions(
        &self,
        inlet_c: f64,
        inlet_w: f64,
        outdoor_c: f64,
        outdoor_w: f64,
        pressure_pa: f64,
        flow_kg_s: f64,
        basin_schedule: f64,
    ) -> Option<DxConditions> {
        let (coil, high, low) = self.dx.as_ref()?;
        let inlet_wb = wet_bulb(inlet_c, inlet_w, pressure_pa);
        let outdoor_wb =
            if coil.evaporative_condenser { wet_bulb(outdoor_c, outdoor_w, pressure_pa) } else { outdoor_c };
        let perf = |s: &DxSpeedModel| {
            let condenser = if coil.evaporative_condenser {
                outdoor_wb + (1.0 - s.rated.evaporative_effectiveness) * (outdoor_c - outdoor_wb)
            } else {
                outdoor_c
            };
            let ff = if flow_kg_s > 0.0 { flow_kg_s / s.rated_flow_kg_s } else { 1.0 };
            let capacity_w =
                (s.rated.capacity_w * s.rated.capacity_ft.eval(inlet_wb, condenser) * coil.capacity_fff.eval(ff, 0.0))
                    .max(1.0);
            let eir = s.rated.eir_ft.eval(inlet_wb, condenser) * coil.eir_fff.eval(ff, 0.0) / s.rated.cop;
            SpeedPerformance {
                capacity_w,
                power_w: capacity_w * eir.max(0.0),
                pump_w: s.rated.pump_w,
                bypass_a0: s.bypass_a0,
            }
        };
        let basin_w = if coil.evaporative_condenser && basin_schedule > 0.0 && outdoor_c < coil.basin_heater_setpoint_c
        {
            coil.basin_heater_w_per_k * (coil.basin_heater_setpoint_c - outdoor_c)
        } else {
            0.0
        };
        Some(DxConditions { high: perf(high), low: low.as_ref().map(perf), basin_w })
    }

    /// The central system for a sub-step: supply air from return air (`return_c`, `return_w`) and
    /// outdoor air, at total flow `flow_kg_s` and supply setpoint `setpoint_c`. `dx` is `None` when
    /// the cooling coil is unavailable.
    #[allow(clippy::too_many_arguments)]
    pub fn central(
        &self,
        setpoint_c: f64,
        return_c: f64,
        return_w: f64,
        outdoor_c: f64,
        outdoor_w: f64,
        flow_kg_s: f64,
        min_oa_schedule: f64,
        dx: Option<&DxConditions>,
    ) -> Central {
        let cp = psy::specific_heat_j_kg_k(return_w);
        let fan = &self.desc.fan;
        // Shaft power always ends up in the air; motor losses only for the share in the airstream.
        let to_air = fan.motor_efficiency + (1.0 - fan.motor_efficiency) * fan.motor_in_airstream_fraction;
        let fan_rise_k = if flow_kg_s > 0.0 { self.fan_power(flow_kg_s) * to_air / (flow_kg_s * cp) } else { 0.0 };
        let mixed_setpoint = setpoint_c - fan_rise_k;
        let outdoor_fraction = match &self.desc.outdoor_air {
            None => 0.0,
            Some(oa) if flow_kg_s > 0.0 => {
                let min_frac = if oa.proportional_minimum {
                    oa.min_flow_m3_s * min_oa_schedule / self.desc.design_supply_flow_m3_s
                } else {
                    oa.min_flow_m3_s * min_oa_schedule * self.std_density / flow_kg_s
                }
                .clamp(0.0, 1.0);
                let max_frac = (oa.max_flow_m3_s * self.std_density / flow_kg_s).clamp(min_frac, 1.0);
                match oa.economizer {
                    Some((high, low))
                        if outdoor_c < high
                            && outdoor_c > low
                            && return_c - outdoor_c > 1e-3
                            && return_c > mixed_setpoint =>
                    {
                        ((return_c - mixed_setpoint) / (return_c - outdoor_c)).clamp(min_frac, max_frac)
                    }
                    _ => min_frac,
                }
            }
            Some(_) => 0.0,
        };
        let mixed_c = return_c + outdoor_fraction * (outdoor_c - return_c);
        let mixed_w = return_w + outdoor_fraction * (outdoor_w - return_w);
        let (mut coil_c, mut coil_w) = (mixed_c, mixed_w);
        let mut dx_electric_w = dx.map_or(0.0, |d| d.basin_w);
        if mixed_c < mixed_setpoint {
            if let Some(h) = &self.desc.heating_coil {
                let need = flow_kg_s * cp * (mixed_setpoint - mixed_c);
                let q = need.min(h.capacity_w);
                coil_c = if flow_kg_s > 0.0 { mixed_c + q / (flow_kg_s * cp) } else { mixed_setpoint };
            }
        } else if mixed_c > mixed_setpoint
            && flow_kg_s > 0.0
            && let Some(d) = dx
        {
            (coil_c, coil_w, dx_electric_w) =
                dx_cycle(self.dx.as_ref().map(|x| &x.0), d, flow_kg_s, mixed_c, mixed_w, mixed_setpoint);
        }
        Central {
            setpoint_c,
            supply_c: coil_c + fan_rise_k,
            supply_w: coil_w,
            outdoor_fraction,
            mixed_c,
            mixed_w,
            coil_c,
            coil_w,
            fan_rise_k,
            dx_electric_w,
        }
    }

    /// Adds a sub-step's electricity to `totals`, at the actual total flow.
    pub fn account(&self, c: &Central, flow_kg_s: f64, dt: f64, totals: &mut CentralTotals) {
        totals.dx_j += c.dx_electric_w * dt;
        if flow_kg_s <= 0.0 {
            return;
        }
        totals.fan_j += self.fan_power(flow_kg_s) * dt;
        if c.coil_c > c.mixed_c {
            let cp = psy::specific_heat_j_kg_k(c.mixed_w);
            let eff = self.desc.heating_coil.as_ref().map_or(1.0, |h| h.efficiency);
            totals.heating_coil_j += flow_kg_s * cp * (c.coil_c - c.mixed_c) * dt / eff;
        } else if c.coil_c < c.mixed_c {
            totals.dx_load_j +=
                flow_kg_s * (psy::enthalpy_j_kg(c.mixed_c, c.mixed_w) - psy::enthalpy_j_kg(c.coil_c, c.coil_w)) * dt;
        }
    }
}

/// Full-load outlet of a DX speed (EnergyPlus's apparatus dew point / bypass factor model): the
/// outlet enthalpy from the capacity, the outlet on the line from the inlet to the apparatus dew
/// point at bypass factor exp(−A₀/ṁ); a dry coil (dew point below the ADP) keeps the inlet humidity.
fn full_load_outlet(s: &SpeedPerformance, flow: f64, t_in: f64, w_in: f64) -> (f64, f64) {
    let h_in = psy::enthalpy_j_kg(t_in, w_in);
    let h_out = h_in - s.capacity_w / flow;
    let bf = (-s.bypass_a0 / flow).exp().min(0.999);
    let h_adp = (h_out - bf * h_in) / (1.0 - bf);
    let t_adp = saturation_temperature(h_adp);
    let w_adp = psy::humidity_ratio_from_dew_point(t_adp, psy::STANDARD_PRESSURE_PA);
    let w_out = if w_adp < w_in { bf * w_in + (1.0 - bf) * w_adp } else { w_in };
    ((h_out - 2.50094e6 * w_out) / (1.00484e3 + 1.85895e3 * w_out), w_out)
}

/// Outlet of a DX coil holding `target_c` (EnergyPlus's cycling and speed-ratio control): the coil
/// runs at full load part of the time (low speed), or between low and high speed, and the outlet is
/// the time average. Returns (outlet T, outlet W, electric power W).
fn dx_cycle(
    coil: Option<&DxCoil>,
    d: &DxConditions,
    flow: f64,
    t_in: f64,
    w_in: f64,
    target_c: f64,
) -> (f64, f64, f64) {
    let plf = |plr: f64| coil.map_or(1.0, |c| c.part_load.eval(plr, 0.0)).max(0.7);
    let cycling = |s: &SpeedPerformance| {
        let (t_full, w_full) = full_load_outlet(s, flow, t_in, w_in);
        if t_full >= target_c {
            return None;
        }
        let plr = ((t_in - target_c) / (t_in - t_full)).clamp(0.0, 1.0);
        let rtf = (plr / plf(plr)).min(1.0);
        Some((target_c, plr * w_full + (1.0 - plr) * w_in, rtf * (s.power_w + s.pump_w) + (1.0 - rtf) * d.basin_w))
    };
    let first = d.low.as_ref().unwrap_or(&d.high);
    if let Some(r) = cycling(first) {
        return r;
    }
    let (t_high, w_high) = full_load_outlet(&d.high, flow, t_in, w_in);
    let high_power = d.high.power_w + d.high.pump_w;
    match &d.low {
        Some(low) if t_high < target_c => {
            let (t_low, w_low) = full_load_outlet(low, flow, t_in, w_in);
            let ratio = ((t_low - target_c) / (t_low - t_high)).clamp(0.0, 1.0);
            (
                target_c,
                ratio * w_high + (1.0 - ratio) * w_low,
                ratio * high_power + (1.0 - ratio) * (low.power_w + low.pump_w),
            )
        }
        // Not enough capacity: full load.
        _ => (t_high, w_high, high_power),
    }
}

/// Temperature (°C) of saturated air with enthalpy `h` (J/kg): secant iterations.
fn saturation_temperature(h: f64) -> f64 {
    let p = psy::STANDARD_PRESSURE_PA;
    let f = |t: f64| psy::enthalpy_j_kg(t, psy::humidity_ratio_from_dew_point(t, p)) - h;
    let (mut x0, mut x1) = (0.0, 20.0);
    let (mut f0, mut f1) = (f(x0), f(x1));
    for _ in 0..20 {
        if (f1 - f0).abs() < 1e-9 {
            break;
        }
        let x2 = (x1 - f1 * (x1 - x0) / (f1 - f0)).clamp(-60.0, 80.0);
        (x0, f0) = (x1, f1);
        x1 = x2;
        f1 = f(x1);
        if f1.abs() < 1e-3 {
            break;
        }
    }
    x1
}

/// Rated bypass factor constant A₀ = −ln(BF)·ṁ of a DX speed (EnergyPlus `CalcBypassFactor`), from
/// its rated capacity and SHR at the AHRI rating point (26.67 °C dry bulb, 19.44 °C wet bulb inlet).
fn dx_speed(s: &DxSpeed, std_density: f64) -> Result<DxSpeedModel, String> {
    let p = psy::STANDARD_PRESSURE_PA;
    let (t_in, wb_in) = (26.6667, 19.4444);
    let w_in = w_from_wet_bulb(t_in, wb_in, p);
    let m = s.air_flow_m3_s * std_density;
    let h_in = psy::enthalpy_j_kg(t_in, w_in);
    let h_out = h_in - s.capacity_w / m;
    let t_out = t_in - s.sensible_heat_ratio * s.capacity_w / (m * psy::specific_heat_j_kg_k(w_in));
    let w_out = (h_out - 1.00484e3 * t_out) / (2.50094e6 + 1.85895e3 * t_out);
    if w_out >= w_in || w_out <= 0.0 {
        return Err(
            "the rated capacity, sensible heat ratio and air flow give no dehumidification at rating conditions".into(),
        );
    }
    // Apparatus dew point: where the inlet–outlet line meets saturation (bisection on temperature).
    let slope = (w_out - w_in) / (t_out - t_in);
    let (mut lo, mut hi) = (-20.0, t_out);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let line = w_in + slope * (mid - t_in);
        if psy::humidity_ratio_from_dew_point(mid, p) > line { hi = mid } else { lo = mid }
    }
    let t_adp = 0.5 * (lo + hi);
    let h_adp = psy::enthalpy_j_kg(t_adp, psy::humidity_ratio_from_dew_point(t_adp, p));
    let bf = ((h_out - h_adp) / (h_in - h_adp)).clamp(1e-3, 0.999);
    Ok(DxSpeedModel { rated: s.clone(), rated_flow_kg_s: m, bypass_a0: -bf.ln() * m })
}

/// Humidity ratio from dry bulb and thermodynamic wet bulb (ASHRAE Fundamentals 2009 ch. 1 eq. 35).
fn w_from_wet_bulb(t: f64, wb: f64, p: f64) -> f64 {
    let ws = psy::humidity_ratio_from_dew_point(wb, p);
    ((2501.0 - 2.326 * wb) * ws - 1.006 * (t - wb)) / (2501.0 + 1.86 * t - 4.186 * wb)
}

/// Thermodynamic wet bulb (°C): secant iterations on the psychrometric equation, started from the
/// one-third rule between the dry bulb and a Magnus-formula dew point (a handful of saturation
/// pressure evaluations instead of a bisection's twenty-odd).
pub fn wet_bulb(t: f64, w: f64, p: f64) -> f64 {
    let w = w.max(1e-6);
    let vapour_hpa = p * w / (psy::MOLAR_MASS_RATIO + w) / 100.0;
    let gamma = (vapour_hpa / 6.112).ln();
    let dew = (243.12 * gamma / (17.62 - gamma)).min(t);
    let f = |wb: f64| w_from_wet_bulb(t, wb, p) - w;
    let (mut x0, mut x1) = (t - (t - dew) / 3.0, t - (t - dew) / 2.0);
    let (mut f0, mut f1) = (f(x0), f(x1));
    for _ in 0..6 {
        if (f1 - f0).abs() < 1e-12 {
            break;
        }
        let x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
        (x0, f0) = (x1, f1);
        x1 = x2.clamp(t - 60.0, t);
        f1 = f(x1);
        if f1.abs() < 1e-7 {
            break;
        }
    }
    x1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn balance(free_c: f64, a: f64) -> AirBalance {
        AirBalance { a, r: a * free_c }
    }

    #[test]
    fn thermostat_holds_the_band() {
        let cp = 1005.0;
        // Free-floating at 30 °C: cooling airflow holds 24 °C.
        let r = thermostat(balance(30.0, 500.0), cp, 13.0, 0.05, 0.7, 5000.0, 21.0, 24.0);
        assert!((r.air_c - 24.0).abs() < 1e-9 && r.flow_kg_s > 0.05 && r.flow_kg_s < 0.7 && r.reheat_w == 0.0);
        assert!(r.sensible_w < 0.0);
        // Free-floating at 10 °C: reheat at minimum flow holds 21 °C.
        let r = thermostat(balance(10.0, 500.0), cp, 13.0, 0.05, 0.7, 50_000.0, 21.0, 24.0);
        assert!((r.air_c - 21.0).abs() < 1e-9 && r.flow_kg_s == 0.05 && r.reheat_w > 0.0 && r.sensible_w > 0.0);
        // Not enough reheat: the zone falls below the setpoint.
        let r = thermostat(balance(10.0, 500.0), cp, 13.0, 0.05, 0.7, 1000.0, 21.0, 24.0);
        assert!(r.air_c < 21.0 && r.reheat_w == 1000.0);
        // In the deadband: minimum flow, no reheat.
        let r = thermostat(balance(22.0, 500.0), cp, 13.0, 0.05, 0.7, 5000.0, 21.0, 24.0);
        assert!(r.flow_kg_s == 0.05 && r.reheat_w == 0.0 && r.air_c > 21.0 && r.air_c < 22.0);
        assert_eq!(zone_load(balance(22.5, 500.0), 21.0, 24.0), 0.0);
        assert!(zone_load(balance(30.0, 500.0), 21.0, 24.0) < 0.0);
    }

    #[test]
    fn wet_bulb_round_trips() {
        let p = 101_325.0;
        let w = w_from_wet_bulb(26.6667, 19.4444, p);
        assert!((w - 0.01107).abs() < 2e-4, "{w}");
        assert!((wet_bulb(26.6667, w, p) - 19.4444).abs() < 1e-3);
        for (t, rh) in [(-10.0, 80.0), (0.0, 30.0), (35.0, 20.0), (30.0, 90.0), (20.0, 100.0)] {
            let w = psy::humidity_ratio_from_relative_humidity(t, rh, p);
            let wb = wet_bulb(t, w, p);
            assert!((w_from_wet_bulb(t, wb, p) - w).abs() < 2e-6 && wb <= t + 1e-9, "{t} {rh}: {wb}");
        }
    }

    #[test]
    fn the_builtin_coil_dehumidifies_and_the_fan_matches_its_curve() {
        let b = Building::builtin().unwrap();
        let sys = AirSystem::new(&b, 201.0).unwrap();
        // EnergyPlus StdRhoAir at 201 m: 1.1759 kg/m³ (eplusout.eio).
        assert!((sys.std_density - 1.1759).abs() < 5e-4, "{}", sys.std_density);
        let (_, high, _) = sys.dx.as_ref().unwrap();
        let bf = (-high.bypass_a0 / high.rated_flow_kg_s).exp();
        assert!(bf > 0.02 && bf < 0.3, "rated bypass factor {bf}");
        // At a summer inlet the coil dehumidifies while holding the supply temperature; electricity
        // follows the load.
        let p = psy::STANDARD_PRESSURE_PA;
        let d = sys.dx_conditions(26.0, 0.012, 32.0, 0.012, p, 1.0, 1.0).unwrap();
        let (t, w, power) = dx_cycle(b.air_loop.cooling_coil.as_ref(), &d, 1.0, 26.0, 0.012, 13.0);
        assert!((t - 13.0).abs() < 1e-9 && w < 0.012 && w > 0.006, "{t} {w}");
        let (_, _, half) = dx_cycle(b.air_loop.cooling_coil.as_ref(), &d, 1.0, 26.0, 0.012, 20.0);
        assert!(half > 0.0 && half < power, "{half} {power}");
        // Dry inlet air leaves with its humidity.
        let d = sys.dx_conditions(26.0, 0.003, 32.0, 0.003, p, 1.0, 1.0).unwrap();
        assert_eq!(dx_cycle(b.air_loop.cooling_coil.as_ref(), &d, 1.0, 26.0, 0.003, 20.0).1, 0.003);
        let _ = high;
        // Full flow: 2.957 m³/s × 600 Pa / 0.7 × part-load curve at 1.
        let full = sys.fan_power(sys.fan_max_flow_kg_s);
        let c = b.air_loop.fan.coefficients;
        assert!((full - c.iter().sum::<f64>() * 2.95742 * 600.0 / 0.7).abs() < 1e-6);
    }
}
