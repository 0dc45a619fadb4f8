//! One control step of [`EmbeddedSimulator`], phase by phase (see the crate docs):
//!
//! 1. **Gains** ([`Model::exterior_inputs`], [`Model::internal_gains`]): exterior films and solar,
//!    then per zone its people, lights, equipment and infiltration, all constant over the step.
//! 2. **Air system** ([`Model::air_system_inputs`]): its schedules and DX capacities for the step.
//! 3. **Thermal network with the HVAC** ([`Model::substep`], `substeps` times): the conditioned
//!    zones under their terminals (or floating), the plenum and the other zones, the mass nodes,
//!    humidity.
//! 4. **Accounting**: the energy balance, the step's electricity and the day's clothing.
//!
//! Everything here reuses the buffers of `Work`: a step allocates nothing.

use std::sync::Arc;

use mb2c_comfort::dynamic_clothing_ashrae55;
use mb2c_comfort::psychrometrics as psy;
use mb2c_weather::WeatherSample;

use super::building::SupplySetpoint;
use super::calendar::SimDay;
use super::hvac::{self, Central, CentralTotals, DxConditions, TerminalResult};
use super::schedules::ScheduleId;
use super::zone::Thermal;
use super::{EmbeddedSimulator, EnergyBalance, HvacMode, Model, State, Work, hour_of_year};
use super::{moisture, occupancy};

/// When in the episode a step is, for the schedules: its day and the minute of its midpoint.
#[derive(Clone, Copy)]
struct At<'a> {
    day: &'a SimDay,
    minute: f64,
}

/// The outdoor air of a step (at its midpoint).
#[derive(Clone, Copy)]
struct Outdoor {
    pressure_pa: f64,
    dry_bulb_c: f64,
    humidity_ratio: f64,
    /// Specific heat (J/kg·K) and density (kg/m³).
    cp: f64,
    density: f64,
    wind_m_s: f64,
}

impl Outdoor {
    fn of(w: &WeatherSample) -> Self {
        let humidity_ratio = psy::humidity_ratio_from_dew_point(w.dew_point_c, w.pressure_pa);
        Self {
            pressure_pa: w.pressure_pa,
            dry_bulb_c: w.dry_bulb_c,
            humidity_ratio,
            cp: psy::specific_heat_j_kg_k(humidity_ratio),
            density: psy::density_kg_m3(w.pressure_pa, w.dry_bulb_c, humidity_ratio),
            wind_m_s: w.wind_speed_m_s,
        }
    }
}

/// Heat of one zone's internal gains this step (W), by where it goes.
#[derive(Default)]
struct ZoneHeat {
    radiant: f64,
    convective: f64,
    /// Visible light, spread over the zone's faces like transmitted diffuse solar.
    short_wave: f64,
    latent: f64,
}

/// Everything constant over a control step that its sub-steps read.
struct StepConditions<'a> {
    out: Outdoor,
    hvac_on: bool,
    /// Sub-step length (s).
    dt: f64,
    heating: &'a [f64],
    cooling: &'a [f64],
    /// Lights' heat carried by the return air into the plenum (W).
    return_air_w: f64,
    min_oa_schedule: f64,
    dx: Option<DxConditions>,
    /// The supply-air setpoint of a scheduled manager (the warmest manager's maximum otherwise).
    scheduled_supply: f64,
}

impl EmbeddedSimulator {
    /// One control step of `day` (step `k` of the day) with these setpoints.
    pub(crate) fn advance(
        &mut self,
        day: &SimDay,
        day_index: Option<usize>,
        k: usize,
        heating: &[f64],
        cooling: &[f64],
    ) {
        let model = Arc::clone(&self.model);
        let m = &*model;
        let at = At { day, minute: (k as f64 + 0.5) * m.step_s / 60.0 };
        let w = m.weather.sample(hour_of_year(day, (k as f64 + 0.5) * m.step_s));
        self.work.sample = Some(w);
        let out = Outdoor::of(&w);
        self.occupancy_into(day, day_index, k);
        let hvac_on = m.hvac_on(at);
        let (st, work) = (&mut self.state, &mut self.work);

        // 1. Gains.
        m.exterior_inputs(&w, at, work);
        let (internal_w, return_air_w) = m.internal_gains(st, work, &out, at, hvac_on);
        let solar_w = work.solar.absorbed_total;

        // 2. The air system's inputs for the step.
        let mut c = StepConditions {
            out,
            hvac_on,
            dt: m.step_s / m.substeps as f64,
            heating,
            cooling,
            return_air_w,
            min_oa_schedule: 1.0,
            dx: None,
            scheduled_supply: 0.0,
        };
        m.air_system_inputs(st, work, at, &mut c);

        // 3. The thermal network with the HVAC, sub-step by sub-step.
        m.clear_step_sums(work);
        let stored_before = m.stored_heat(&st.th);
        let mut bal = EnergyBalance {
            internal_j: internal_w * m.step_s,
            solar_j: solar_w * m.step_s,
            ..EnergyBalance::default()
        };
        for _ in 0..m.substeps {
            m.substep(st, work, &c, &mut bal);
        }

        // 4. Accounting.
        bal.stored_j = m.stored_heat(&st.th) - stored_before;
        work.balance = bal;
        let electric_j =
            work.totals.fan_j + work.totals.heating_coil_j + work.totals.reheat_electric_j + work.totals.dx_j;
        self.obs.hvac_electricity_kwh = electric_j / 3.6e6;
        m.update_clothing(st, day);
    }
}

impl Model {
    #[inline]
    fn schedule(&self, id: ScheduleId, at: At) -> f64 {
        self.building.schedules.value(id, at.day, at.minute)
    }

    /// Whether the air system runs this step (the mode, and the fan's availability schedule).
    fn hvac_on(&self, at: At) -> bool {
        self.hvac == HvacMode::Normal
            && self.building.air_loop.fan.availability.is_none_or(|s| self.schedule(s, at) > 0.0)
    }

    /// Outdoor and ground temperatures, exterior films, and the solar terms of the step's inputs
    /// (clearing the sources the internal gains add to).
    fn exterior_inputs(&self, w: &WeatherSample, at: At, work: &mut Work) {
        let (b, net) = (&self.building, &self.net);
        let inp = &mut work.inp;
        inp.outdoor_c = w.dry_bulb_c;
        inp.ground_c = b.ground_temperature_c[(at.day.month - 1) as usize];
        for (ei, e) in net.exteriors.iter().enumerate() {
            inp.film[ei] = e.area * e.roughness.simple_combined(w.wind_speed_m_s * self.exterior_wind_factor[ei]);
        }
        inp.face_source.iter_mut().for_each(|x| *x = 0.0);
        inp.star_source.iter_mut().for_each(|x| *x = 0.0);
        inp.convective.iter_mut().for_each(|x| *x = 0.0);
        self.solar.apply(b, net, &b.schedules, w, at.day, at.minute, inp, &mut work.solar);
    }

    /// Each zone's internal gains (into its faces, air and moisture) and infiltration conductance.
    /// Returns the sensible internal gains and the part of them the return air carries to the
    /// plenum (W).
    fn internal_gains(&self, st: &State, work: &mut Work, out: &Outdoor, at: At, hvac_on: bool) -> (f64, f64) {
        let net = &self.net;
        let mut internal_w = 0.0;
        let mut return_air_w = 0.0;
        for z in 0..net.zones.len() {
            let t_air = st.th.air[z];
            let ci = self.conditioned.iter().position(|&c| c == z);
            let mut heat = ZoneHeat::default();
            self.people_heat(z, ci, t_air, &work.occupants, at, &mut heat);
            // The lights' return-air share reaches the plenum only while the air system runs.
            let to_plenum = hvac_on && self.plenum.is_some() && ci.is_some();
            self.lights_heat(z, to_plenum, at, &mut heat, &mut return_air_w);
            self.equipment_heat(z, at, &mut heat);
            let inp = &mut work.inp;
            for fi in net.zones[z].faces.clone() {
                inp.face_source[fi] += heat.radiant * self.long_wave_share[fi];
            }
            // Visible light reaching a window partly leaves through it: count what stays.
            let short_wave_absorbed = self.solar.distribute_short_wave(z, heat.short_wave, inp);
            inp.convective[z] += heat.convective;
            internal_w += heat.radiant + heat.convective + short_wave_absorbed;
            work.latent[z] = heat.latent / moisture::vaporisation_enthalpy(t_air);
            inp.infiltration[z] = self.infiltration_flow(z, t_air, out, at) * out.density * out.cp;
        }
        (internal_w + return_air_w, return_air_w)
    }

    /// People: a conditioned zone's occupants of the step (shared by its People objects by design
    /// count), elsewhere the schedules; sensible heat by EnergyPlus's fraction unless given.
    fn people_heat(&self, z: usize, ci: Option<usize>, t_air: f64, occupants: &[f64], at: At, heat: &mut ZoneHeat) {
        let b = &self.building;
        for &i in &self.zone_people[z] {
            let pe = &b.people[i];
            let count = match ci {
                Some(ci) => {
                    occupants[ci] * pe.design_count
                        / self.zone_people[z].iter().map(|&j| b.people[j].design_count).sum::<f64>().max(1e-12)
                }
                None => pe.design_count * self.schedule(pe.schedule, at),
            };
            if count <= 0.0 {
                continue;
            }
            let activity = self.schedule(pe.activity, at);
            let sensible = match pe.sensible_fraction {
                Some(f) => f * activity,
                None => occupancy::sensible_per_person(activity, t_air),
            } * count;
            heat.latent += (activity * count - sensible).max(0.0);
            heat.radiant += sensible * pe.fraction_radiant;
            heat.convective += sensible * (1.0 - pe.fraction_radiant);
        }
    }

    /// Lights: radiant, visible and return-air shares (the last into `return_air_w` when
    /// `to_plenum`, else convective), the rest convective.
    fn lights_heat(&self, z: usize, to_plenum: bool, at: At, heat: &mut ZoneHeat, return_air_w: &mut f64) {
        for &i in &self.zone_lights[z] {
            let l = &self.building.lights[i];
            let power = l.design_w * self.schedule(l.schedule, at);
            heat.radiant += power * l.fraction_radiant;
            heat.short_wave += power * l.fraction_visible;
            let ret = power * l.fraction_return_air;
            if to_plenum {
                *return_air_w += ret;
            } else {
                heat.convective += ret;
            }
            heat.convective += power * (1.0 - l.fraction_radiant - l.fraction_visible - l.fraction_return_air);
        }
    }

    /// Electric equipment: radiant and latent shares, the lost share leaves, the rest convective.
    fn equipment_heat(&self, z: usize, at: At, heat: &mut ZoneHeat) {
        for &i in &self.zone_equipment[z] {
            let e = &self.building.equipment[i];
            let power = e.design_w * self.schedule(e.schedule, at);
            heat.radiant += power * e.fraction_radiant;
            heat.latent += power * e.fraction_latent;
            heat.convective += power * (1.0 - e.fraction_radiant - e.fraction_latent - e.fraction_lost);
        }
    }

    /// Infiltration of zone `z` (m³/s): design flow × schedule × (A + B|ΔT| + C·V + D·V²), with
    /// the local wind at the zone.
    fn infiltration_flow(&self, z: usize, t_air: f64, out: &Outdoor, at: At) -> f64 {
        let mut flow = 0.0;
        for &i in &self.zone_infiltration[z] {
            let inf = &self.building.infiltration[i];
            let v = out.wind_m_s * self.zone_wind_factor[z];
            let c = inf.coefficients;
            flow += inf.design_flow_m3_s
                * self.schedule(inf.schedule, at)
                * (c[0] + c[1] * (t_air - out.dry_bulb_c).abs() + c[2] * v + c[3] * v * v).max(0.0);
        }
        flow
    }

    /// The air system's schedules for the step (outdoor air, reheat availability, supply
    /// setpoint) and the DX capacities at the last sub-step's mixed air, into `c` and `work`.
    fn air_system_inputs(&self, st: &State, work: &mut Work, at: At, c: &mut StepConditions) {
        let b = &self.building;
        let oa = b.air_loop.outdoor_air.as_ref();
        c.min_oa_schedule = oa.and_then(|o| o.min_schedule).map_or(1.0, |s| self.schedule(s, at));
        for (ci, term) in self.air.terminals.iter().enumerate() {
            work.oa_schedule[ci] =
                term.outdoor_air.as_ref().and_then(|s| s.schedule).map_or(1.0, |s| self.schedule(s, at));
            let available = b.air_loop.terminals[ci].availability.is_none_or(|s| self.schedule(s, at) > 0.0);
            work.reheat_capacity[ci] = if available { term.reheat_capacity_w } else { 0.0 };
        }
        let coil = b.air_loop.cooling_coil.as_ref();
        let dx_available = coil.is_some_and(|c| c.availability.is_none_or(|s| self.schedule(s, at) > 0.0));
        let basin_schedule = coil.and_then(|c| c.basin_heater_schedule).map_or(1.0, |s| self.schedule(s, at));
        c.dx = if c.hvac_on && dx_available {
            self.air.dx_conditions(
                st.mixed_c,
                st.mixed_w,
                c.out.dry_bulb_c,
                c.out.humidity_ratio,
                c.out.pressure_pa,
                st.total_flow,
                basin_schedule,
            )
        } else {
            None
        };
        c.scheduled_supply = match b.air_loop.supply_setpoint {
            SupplySetpoint::Scheduled(s) => self.schedule(s, at),
            SupplySetpoint::Warmest { max_c, .. } => max_c,
        };
    }

    /// Zeroes what the sub-steps of a step add up.
    fn clear_step_sums(&self, work: &mut Work) {
        for j in 0..self.conditioned.len() {
            work.heating_j[j] = 0.0;
            work.cooling_j[j] = 0.0;
        }
        work.t_sum.iter_mut().for_each(|x| *x = 0.0);
        work.w_sum.iter_mut().for_each(|x| *x = 0.0);
        work.totals = CentralTotals::default();
        work.face_flux_j.iter_mut().for_each(|x| *x = 0.0);
    }

    /// Sensible heat stored in the mass nodes and the zone air (J, from 0 °C).
    fn stored_heat(&self, th: &Thermal) -> f64 {
        self.net.stored_in_mass(th) + th.air.iter().zip(&self.air_capacity).map(|(t, c)| t * c).sum::<f64>()
    }

    /// One sub-step: the conditioned zones, then the plenum and the other zones, the mass nodes
    /// with the energy balance, humidity, and the sub-step's share of the step's means and
    /// electricity.
    fn substep(&self, st: &mut State, work: &mut Work, c: &StepConditions, bal: &mut EnergyBalance) {
        let (net, dt) = (&self.net, c.dt);
        net.prepare_faces(&st.th, &work.inp, &mut work.sc);
        let (central, total_flow) = if c.hvac_on {
            self.conditioned_zones_served(st, work, c)
        } else {
            self.conditioned_zones_floating(st, work, dt);
            (Central::default(), 0.0)
        };
        self.other_zones(st, work, c);
        let hvac_w = if c.hvac_on { self.supply_heat(st, work) } else { 0.0 };
        let (to_outdoors, to_ground) = net.step_mass(&mut st.th, &work.inp, &work.sc, dt, &mut work.flux);
        for (acc, q) in work.face_flux_j.iter_mut().zip(&work.sc.q_behind) {
            *acc += q * dt;
        }
        // Infiltration heat for the balance (with the end-of-sub-step air temperatures, as solved).
        let mut inf_w = 0.0;
        for z in 0..net.zones.len() {
            inf_w += work.inp.infiltration[z] * (c.out.dry_bulb_c - st.th.air[z]);
        }
        bal.hvac_j += hvac_w * dt;
        bal.infiltration_j += inf_w * dt;
        bal.envelope_loss_j += to_outdoors * dt;
        bal.ground_loss_j += to_ground * dt;

        self.humidity(st, work, c, &central);
        for z in 0..net.zones.len() {
            work.t_sum[z] += st.th.air[z];
            work.w_sum[z] += st.w[z];
        }
        if c.hvac_on {
            self.air.account(&central, total_flow, dt, &mut work.totals);
            st.total_flow = total_flow;
            st.outdoor_fraction = central.outdoor_fraction;
            st.mixed_c = central.mixed_c;
            st.mixed_w = central.mixed_w;
        }
    }

    /// With the air system on: the zones' loads set the supply-air temperature, the central
    /// system conditions the mixed air, and each terminal under its thermostat serves its zone.
    /// Returns the central system's state and the total supply flow (kg/s).
    fn conditioned_zones_served(&self, st: &mut State, work: &mut Work, c: &StepConditions) -> (Central, f64) {
        let net = &self.net;
        for (ci, &z) in self.conditioned.iter().enumerate() {
            let bl = net.aggregate(z, &st.th, &work.inp, &mut work.sc, c.dt, self.air_capacity[z]);
            work.balances[ci] = bl;
            work.loads[ci] = hvac::zone_load(bl, c.heating[ci], c.cooling[ci]);
            work.temps[ci] = st.th.air[z];
        }
        let cp_mean = psy::specific_heat_j_kg_k(st.w[self.conditioned[0]]);
        let setpoint = self.air.supply_setpoint(&work.loads, &work.temps, cp_mean, c.scheduled_supply);
        let (ret_c, ret_w) = self.return_air(st);
        let central = self.air.central(
            setpoint,
            ret_c,
            ret_w,
            c.out.dry_bulb_c,
            c.out.humidity_ratio,
            st.total_flow,
            c.min_oa_schedule,
            c.dx.as_ref(),
        );
        let total_flow = self.terminals(st, work, c, &central);
        (central, total_flow)
    }

    /// Return air (°C, kg/kg): the plenum's, or the flow-weighted mean of the conditioned zones.
    fn return_air(&self, st: &State) -> (f64, f64) {
        match self.plenum {
            Some(pz) => (st.th.air[pz], st.w[pz]),
            None => {
                let (mut tw, mut ww, mut f) = (0.0, 0.0, 0.0);
                for (ci, &z) in self.conditioned.iter().enumerate() {
                    tw += st.flows[ci] * st.th.air[z];
                    ww += st.flows[ci] * st.w[z];
                    f += st.flows[ci];
                }
                if f > 0.0 { (tw / f, ww / f) } else { (st.th.air[self.conditioned[0]], st.w[self.conditioned[0]]) }
            }
        }
    }

    /// Each conditioned zone's terminal under its thermostat at the central supply temperature;
    /// returns the total flow (kg/s).
    fn terminals(&self, st: &mut State, work: &mut Work, c: &StepConditions, central: &Central) -> f64 {
        let (net, dt) = (&self.net, c.dt);
        let mut total_flow = 0.0;
        for (ci, &z) in self.conditioned.iter().enumerate() {
            let term = &self.air.terminals[ci];
            let min_flow = self.air.min_flow(ci, work.occupants[ci], work.oa_schedule[ci], st.outdoor_fraction);
            let bl = if self.refresh_after_primary[ci] {
                net.aggregate(z, &st.th, &work.inp, &mut work.sc, dt, self.air_capacity[z])
            } else {
                work.balances[ci]
            };
            let reheat = work.reheat_capacity[ci];
            let cp = psy::specific_heat_j_kg_k(st.w[z]);
            let r = hvac::thermostat(
                bl,
                cp,
                central.supply_c,
                min_flow,
                term.max_flow_kg_s,
                reheat,
                c.heating[ci],
                c.cooling[ci],
            );
            net.finish_zone(z, r.air_c, &mut st.th, &mut work.sc);
            work.results[ci] = r;
            st.flows[ci] = r.flow_kg_s;
            total_flow += r.flow_kg_s;
            if r.sensible_w > 0.0 {
                work.heating_j[ci] += r.sensible_w * dt;
            } else {
                work.cooling_j[ci] -= r.sensible_w * dt;
            }
            work.totals.reheat_electric_j += r.reheat_w / term.reheat_efficiency * dt;
        }
        total_flow
    }

    /// With the air system off the conditioned zones float.
    fn conditioned_zones_floating(&self, st: &mut State, work: &mut Work, dt: f64) {
        let net = &self.net;
        for (ci, &z) in self.conditioned.iter().enumerate() {
            let bl = net.aggregate(z, &st.th, &work.inp, &mut work.sc, dt, self.air_capacity[z]);
            net.finish_zone(z, bl.r / bl.a, &mut st.th, &mut work.sc);
            work.results[ci] = TerminalResult { air_c: bl.r / bl.a, ..TerminalResult::default() };
            st.flows[ci] = 0.0;
        }
    }

    /// The plenum takes the return air (and the lights' return-air heat), then the rest float.
    fn other_zones(&self, st: &mut State, work: &mut Work, c: &StepConditions) {
        let net = &self.net;
        for &z in &net.solve_order[self.conditioned.len()..] {
            let mut bl = net.aggregate(z, &st.th, &work.inp, &mut work.sc, c.dt, self.air_capacity[z]);
            if Some(z) == self.plenum && c.hvac_on {
                for (ci, &cz) in self.conditioned.iter().enumerate() {
                    let mc = st.flows[ci] * psy::specific_heat_j_kg_k(st.w[cz]);
                    bl.a += mc;
                    bl.r += mc * st.th.air[cz];
                }
                bl.r += c.return_air_w;
            }
            let t = bl.r / bl.a;
            net.finish_zone(z, t, &mut st.th, &mut work.sc);
        }
    }

    /// Heat the air system delivers (W): supply enthalpy in, return out at the plenum (or zone)
    /// temperature.
    fn supply_heat(&self, st: &State, work: &Work) -> f64 {
        let t_ret = self.plenum.map(|pz| st.th.air[pz]);
        let mut hvac_w = 0.0;
        for (ci, &z) in self.conditioned.iter().enumerate() {
            let cp = psy::specific_heat_j_kg_k(st.w[z]);
            let r = &work.results[ci];
            hvac_w += r.sensible_w + r.flow_kg_s * cp * (st.th.air[z] - t_ret.unwrap_or(st.th.air[z]));
        }
        hvac_w
    }

    /// Humidity of every zone: supply air (conditioned zones) or return air (the plenum),
    /// infiltration and latent gains.
    fn humidity(&self, st: &mut State, work: &Work, c: &StepConditions, central: &Central) {
        let inf_kg = |z: usize| work.inp.infiltration[z] / c.out.cp;
        let w_o = c.out.humidity_ratio;
        for (ci, &z) in self.conditioned.iter().enumerate() {
            let supply = if c.hvac_on { (st.flows[ci], central.supply_w) } else { (0.0, 0.0) };
            st.w[z] = moisture::step(st.w[z], self.air_mass[z], c.dt, [supply, (inf_kg(z), w_o)], work.latent[z]);
        }
        for &z in &self.net.solve_order[self.conditioned.len()..] {
            let returns: f64 = if Some(z) == self.plenum && c.hvac_on { st.flows.iter().sum() } else { 0.0 };
            let return_w = if returns > 0.0 {
                self.conditioned.iter().enumerate().map(|(ci, &cz)| st.flows[ci] * st.w[cz]).sum::<f64>() / returns
            } else {
                0.0
            };
            st.w[z] = moisture::step(
                st.w[z],
                self.air_mass[z],
                c.dt,
                [(returns, return_w), (inf_kg(z), w_o)],
                work.latent[z],
            );
        }
    }

    /// Clothing of the day: from the 06:00 outdoor temperature (ASHRAE 55 dynamic model).
    fn update_clothing(&self, st: &mut State, day: &SimDay) {
        if st.clothing_day != day.days_since_year_start {
            st.clothing_day = day.days_since_year_start;
            let six = self.weather.sample(hour_of_year(day, 6.0 * 3600.0));
            st.clothing = dynamic_clothing_ashrae55(six.dry_bulb_c);
        }
    }
}
