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
//!   cools it there, dehumidifying with EnergyPlus's apparatus-dew-point / bypass-factor model (the
//!   bypass factor from the rated conditions, scaled with airflow as exp(−A₀/ṁ)).
//! - Fan: part-load power curve of the flow fraction; all its power heats the air (motor in the
//!   airstream).
//! - Electricity: fan + reheat and central heating (their efficiency) + DX compressor from the
//!   coil's capacity and EIR curves (of inlet wet bulb and condenser inlet temperature; the
//!   evaporative condenser sees the outdoor wet bulb raised by (1 − effectiveness) of the
//!   depression), two-speed interpolation and cycling losses, evaporative pump and basin heater.
//!   The compressor is evaluated once per control step from the step's mean coil load.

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
pub fn thermostat(bal: AirBalance, cp: f64, supply_c: f64, min_flow: f64, max_flow: f64, reheat_capacity: f64, heating_c: f64, cooling_c: f64) -> TerminalResult {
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
}

/// Per-control-step sums of the central system (J and kg·K … see fields), reset each step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CentralTotals {
    pub fan_j: f64,
    pub heating_coil_j: f64,
    /// DX total (sensible + latent) heat removed (J), and flow-weighted inlet conditions.
    pub dx_total_j: f64,
    pub dx_inlet_c_kg: f64,
    pub dx_inlet_w_kg: f64,
    pub dx_flow_kg: f64,
    pub reheat_electric_j: f64,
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
                let high = dx_speed(&c.high, std_density).map_err(|m| BuildingError::Model { file: b.file.clone(), message: format!("{}: {m}", c.name) })?;
                let low = match &c.low {
                    Some(l) => Some(dx_speed(l, std_density).map_err(|m| BuildingError::Model { file: b.file.clone(), message: format!("{}: {m}", c.name) })?),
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
        let Some(spec) = &t.outdoor_air else { return t.min_flow_kg_s };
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

    /// The central system for a sub-step: supply air from return air (`return_c`, `return_w`) and
    /// outdoor air, at total flow `flow_kg_s` and supply setpoint `setpoint_c`.
    #[allow(clippy::too_many_arguments)]
    pub fn central(&self, setpoint_c: f64, return_c: f64, return_w: f64, outdoor_c: f64, outdoor_w: f64, flow_kg_s: f64, min_oa_schedule: f64, dx_available: bool) -> Central {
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
                    Some((high, low)) if outdoor_c < high && outdoor_c > low && return_c - outdoor_c > 1e-3 && return_c > mixed_setpoint => {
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
        if mixed_c < mixed_setpoint {
            if let Some(h) = &self.desc.heating_coil {
                let need = flow_kg_s * cp * (mixed_setpoint - mixed_c);
                let q = need.min(h.capacity_w);
                coil_c = if flow_kg_s > 0.0 { mixed_c + q / (flow_kg_s * cp) } else { mixed_setpoint };
            }
        } else if mixed_c > mixed_setpoint
            && dx_available
            && let Some((_, high, _)) = &self.dx
        {
            coil_c = mixed_setpoint;
            coil_w = dx_outlet_w(high, flow_kg_s, mixed_c, mixed_w, coil_c);
        }
        Central { setpoint_c, supply_c: coil_c + fan_rise_k, supply_w: coil_w, outdoor_fraction, mixed_c, mixed_w, coil_c, coil_w, fan_rise_k }
    }

    /// Adds a sub-step's energy to `totals`, at the actual total flow.
    pub fn account(&self, c: &Central, flow_kg_s: f64, dt: f64, totals: &mut CentralTotals) {
        if flow_kg_s <= 0.0 {
            return;
        }
        totals.fan_j += self.fan_power(flow_kg_s) * dt;
        let cp = psy::specific_heat_j_kg_k(c.mixed_w);
        if c.coil_c > c.mixed_c {
            let eff = self.desc.heating_coil.as_ref().map_or(1.0, |h| h.efficiency);
            totals.heating_coil_j += flow_kg_s * cp * (c.coil_c - c.mixed_c) * dt / eff;
        } else if c.coil_c < c.mixed_c {
            let q = flow_kg_s * (psy::enthalpy_j_kg(c.mixed_c, c.mixed_w) - psy::enthalpy_j_kg(c.coil_c, c.coil_w));
            totals.dx_total_j += q.max(0.0) * dt;
            totals.dx_inlet_c_kg += c.mixed_c * flow_kg_s * dt;
            totals.dx_inlet_w_kg += c.mixed_w * flow_kg_s * dt;
            totals.dx_flow_kg += flow_kg_s * dt;
        }
    }

    /// DX compressor, condenser pump and basin heater electricity (J) over a control step of
    /// `step_s` seconds with the step's totals, outdoor conditions and basin heater schedule value.
    pub fn dx_electricity(&self, totals: &CentralTotals, step_s: f64, outdoor_c: f64, outdoor_w: f64, pressure_pa: f64, basin_schedule: f64) -> f64 {
        let Some((coil, high, low)) = &self.dx else { return 0.0 };
        let basin = |run_fraction: f64| {
            if coil.evaporative_condenser && basin_schedule > 0.0 && outdoor_c < coil.basin_heater_setpoint_c {
                coil.basin_heater_w_per_k * (coil.basin_heater_setpoint_c - outdoor_c) * (1.0 - run_fraction) * step_s
            } else {
                0.0
            }
        };
        if totals.dx_total_j <= 0.0 || totals.dx_flow_kg <= 0.0 {
            return basin(0.0);
        }
        let load = totals.dx_total_j / step_s;
        let flow = totals.dx_flow_kg / step_s;
        let inlet_c = totals.dx_inlet_c_kg / totals.dx_flow_kg;
        let inlet_w = totals.dx_inlet_w_kg / totals.dx_flow_kg;
        let inlet_wb = wet_bulb(inlet_c, inlet_w, pressure_pa);
        let outdoor_wb = wet_bulb(outdoor_c, outdoor_w, pressure_pa);
        let condenser = |s: &DxSpeed| if coil.evaporative_condenser { outdoor_wb + (1.0 - s.evaporative_effectiveness) * (outdoor_c - outdoor_wb) } else { outdoor_c };
        let perf = |s: &DxSpeedModel| {
            let ff = flow / s.rated_flow_kg_s;
            let tc = condenser(&s.rated);
            let cap = s.rated.capacity_w * s.rated.capacity_ft.eval(inlet_wb, tc) * coil.capacity_fff.eval(ff, 0.0);
            let eir = s.rated.eir_ft.eval(inlet_wb, tc) * coil.eir_fff.eval(ff, 0.0) / s.rated.cop;
            (cap.max(1.0), cap.max(1.0) * eir)
        };
        let (cap_high, power_high) = perf(high);
        let (power, run_fraction, pump) = match low {
            Some(low) => {
                let (cap_low, power_low) = perf(low);
                if load <= cap_low {
                    let plr = load / cap_low;
                    let rtf = (plr / coil.part_load.eval(plr, 0.0).max(0.7)).min(1.0);
                    (power_low * rtf, rtf, low.rated.pump_w * rtf)
                } else {
                    let ratio = ((load - cap_low) / (cap_high - cap_low).max(1.0)).min(1.0);
                    (ratio * power_high + (1.0 - ratio) * power_low, 1.0, ratio * high.rated.pump_w + (1.0 - ratio) * low.rated.pump_w)
                }
            }
            None => {
                let plr = (load / cap_high).min(1.0);
                let rtf = (plr / coil.part_load.eval(plr, 0.0).max(0.7)).min(1.0);
                (power_high * rtf, rtf, high.rated.pump_w * rtf)
            }
        };
        (power + pump) * step_s + basin(run_fraction)
    }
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
        return Err("the rated capacity, sensible heat ratio and air flow give no dehumidification at rating conditions".into());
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

/// Outlet humidity ratio of a DX coil cooling `flow` from (`t_in`, `w_in`) to `t_out`: the outlet
/// lies on the line from the inlet to the apparatus dew point, at bypass factor exp(−A₀/ṁ).
fn dx_outlet_w(s: &DxSpeedModel, flow: f64, t_in: f64, w_in: f64, t_out: f64) -> f64 {
    if flow <= 0.0 {
        return w_in;
    }
    let bf = (-s.bypass_a0 / flow).exp().min(0.999);
    let t_adp = (t_out - bf * t_in) / (1.0 - bf);
    let w_adp = psy::humidity_ratio_from_dew_point(t_adp, psy::STANDARD_PRESSURE_PA);
    if w_adp < w_in { bf * w_in + (1.0 - bf) * w_adp } else { w_in }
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
        let w_in = 0.012;
        let w_out = dx_outlet_w(high, 1.0, 26.0, w_in, 13.0);
        assert!(w_out < w_in && w_out > 0.007, "{w_out}");
        // Dry coil: air already dry leaves with its humidity.
        assert_eq!(dx_outlet_w(high, 1.0, 26.0, 0.004, 13.0), 0.004);
        // Full flow: 2.957 m³/s × 600 Pa / 0.7 × part-load curve at 1.
        let full = sys.fan_power(sys.fan_max_flow_kg_s);
        let c = b.air_loop.fan.coefficients;
        assert!((full - c.iter().sum::<f64>() * 2.95742 * 600.0 / 0.7).abs() < 1e-6);
    }
}
