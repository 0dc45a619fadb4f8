//! The rollouts' systematic error, estimated online and taken off what the planner sees.
//!
//! A planner exploits the errors of its model that flatter it: over the learned ensemble the
//! 20-step prediction of the zones' PMV on the planner's own trajectories is biased warm
//! (+0.13 on occupied steps of Chicago January, +0.31 at the start of occupancy), so MPPI heats
//! too little. Industrial MPC has met this since DMC with an *output disturbance*: the
//! difference between what was measured and what had been predicted, added to every
//! prediction. This is that correction, made to depend on what the error depends on here: the
//! lead (steps ahead: errors grow along a rollout), the hour of the day the step starts in and
//! whether the zone is occupied during it (occupancy starts, setbacks), for every state variable.
//!
//! After each observation s_t the estimator rolls the ensemble out once from s_{t−H} through
//! the H transitions that really happened (applied setpoints, real environment) and adds each
//! residual s_τ − ŝ_τ (lead k = τ − t + H) to its bin; every bin decays by the same factor per
//! step (a half-life in days), and its estimate is the decayed sum over the decayed count plus
//! `prior_samples` (shrinkage towards no correction while a bin has few samples). Rollouts for
//! the planner get the estimate of their step's bin added to each predicted state, as an output:
//! the corrected states are not fed back into the model, whose own chain of states stays as
//! trained. Deterministic: it depends only on the observations, in step order.

use mb2c_model::{Ensemble, ShapeError};
use mb2c_msgs::{Layout, ZONE_STATE_VARIABLES};

const HOURS: usize = 24;
const SECONDS_PER_DAY: u64 = 86_400;

/// `model.bias_half_life_days` and `model.bias_prior_samples`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BiasConfig {
    /// Days after which a residual counts half (> 0).
    pub half_life_days: f64,
    /// Pseudo-samples of "no error" in every bin (≥ 0).
    pub prior_samples: f64,
}

/// One observed step: the state, and the setpoints and environment of the step that led to it.
#[derive(Debug, Clone)]
struct Observed {
    step: u64,
    sim_time_s: u64,
    state: Vec<f32>,
    action: Vec<f32>,
    environment: Vec<f32>,
}

/// The online estimate (see the module docs).
#[derive(Debug, Clone)]
pub struct HorizonBias {
    config: BiasConfig,
    horizon: usize,
    zones: usize,
    state_dim: usize,
    action_dim: usize,
    env_dim: usize,
    step_seconds: u64,
    /// Per-step decay of every bin.
    decay: f32,
    /// Decayed residual sums and counts, [lead][hour][occupied][state variable].
    sums: Vec<f32>,
    counts: Vec<f32>,
    /// The last H + 1 observed steps, oldest first (a ring rotated in place).
    history: Vec<Observed>,
    filled: usize,
    /// The replay's request and response.
    environment: Vec<f32>,
    actions: Vec<f32>,
    predicted: Vec<f32>,
    /// The correction of one request, [step][state variable].
    correction: Vec<f32>,
}

impl HorizonBias {
    /// Errors unless the half-life is finite and > 0 and the prior finite and ≥ 0.
    pub fn new(
        config: BiasConfig,
        horizon: usize,
        zones: usize,
        step_seconds: u32,
        action_dim: usize,
    ) -> Result<Self, String> {
        if !(config.half_life_days.is_finite() && config.half_life_days > 0.0) {
            return Err(format!("model.bias_half_life_days {} must be a number > 0", config.half_life_days));
        }
        if !(config.prior_samples.is_finite() && config.prior_samples >= 0.0) {
            return Err(format!("model.bias_prior_samples {} must be a number ≥ 0", config.prior_samples));
        }
        if horizon == 0 || step_seconds == 0 {
            return Err(format!("a bias estimate needs a horizon ({horizon}) and a step length ({step_seconds} s)"));
        }
        let state_dim = zones * ZONE_STATE_VARIABLES.len();
        let env_dim = Layout::new(zones).environment_dim();
        let steps_per_half_life = config.half_life_days * SECONDS_PER_DAY as f64 / f64::from(step_seconds);
        let bins = horizon * HOURS * 2 * state_dim;
        let observed = || Observed {
            step: 0,
            sim_time_s: 0,
            state: vec![0.0; state_dim],
            action: vec![0.0; action_dim],
            environment: vec![0.0; env_dim],
        };
        Ok(Self {
            config,
            horizon,
            zones,
            state_dim,
            action_dim,
            env_dim,
            step_seconds: u64::from(step_seconds),
            decay: 0.5f64.powf(1.0 / steps_per_half_life) as f32,
            sums: vec![0.0; bins],
            counts: vec![0.0; bins],
            history: (0..=horizon).map(|_| observed()).collect(),
            filled: 0,
            environment: vec![0.0; horizon * env_dim],
            actions: vec![0.0; horizon * action_dim],
            predicted: vec![0.0; horizon * state_dim],
            correction: vec![0.0; horizon * state_dim],
        })
    }

    fn bin(&self, lead: usize, hour: usize, occupied: bool) -> usize {
        ((lead * HOURS + hour) * 2 + usize::from(occupied)) * self.state_dim
    }

    fn hour(&self, sim_time_s: u64) -> usize {
        (sim_time_s % SECONDS_PER_DAY / 3600) as usize % HOURS
    }

    fn occupied(&self, environment: &[f32], zone: usize) -> bool {
        environment[Layout::OCCUPANCY_OFFSET + zone] > 0.5
    }

    /// Takes in observed step `step` (state `state`, reached through `action` under
    /// `environment`, both of step − 1) and, once H earlier steps are known without a gap,
    /// scores the model's H-step replay of them.
    pub fn observe(
        &mut self,
        model: &mut Ensemble,
        step: u64,
        sim_time_s: u64,
        state: &[f32],
        action: &[f32],
        environment: &[f32],
    ) -> Result<(), ShapeError> {
        let contiguous = self.filled > 0 && self.history[self.filled - 1].step + 1 == step;
        if !contiguous {
            self.filled = 0;
        }
        if self.filled == self.history.len() {
            self.history.rotate_left(1);
            self.filled -= 1;
        }
        let slot = &mut self.history[self.filled];
        slot.step = step;
        slot.sim_time_s = sim_time_s;
        slot.state.copy_from_slice(state);
        slot.action.copy_from_slice(action);
        slot.environment.copy_from_slice(environment);
        self.filled += 1;
        for v in self.sums.iter_mut().chain(self.counts.iter_mut()) {
            *v *= self.decay;
        }
        if self.filled == self.history.len() { self.score(model) } else { Ok(()) }
    }

    /// The replay from the oldest step of the history through the H transitions after it.
    fn score(&mut self, model: &mut Ensemble) -> Result<(), ShapeError> {
        let (h, s, a, e) = (self.horizon, self.state_dim, self.action_dim, self.env_dim);
        for (k, later) in self.history[1..].iter().enumerate() {
            self.environment[k * e..(k + 1) * e].copy_from_slice(&later.environment);
            self.actions[k * a..(k + 1) * a].copy_from_slice(&later.action);
        }
        model.rollout_into(&self.history[0].state, &self.environment, &self.actions, 1, h, &mut self.predicted)?;
        let per = ZONE_STATE_VARIABLES.len();
        for lead in 0..h {
            let target = &self.history[lead + 1];
            // The step that produced the state started one step before it was observed.
            let hour = self.hour(target.sim_time_s.saturating_sub(self.step_seconds));
            for zone in 0..self.zones {
                let bin = self.bin(lead, hour, self.occupied(&target.environment, zone));
                for j in zone * per..(zone + 1) * per {
                    self.sums[bin + j] += target.state[j] - self.predicted[lead * s + j];
                    self.counts[bin + j] += 1.0;
                }
            }
        }
        Ok(())
    }

    /// Adds the estimate to `out` (samples × steps × S), a rollout from the state of step
    /// `step` (starting at simulated time `sim_time_s`) under `environment` (steps × E). Steps
    /// beyond the estimator's horizon get the last lead's correction.
    pub fn correct(&mut self, sim_time_s: u64, environment: &[f32], out: &mut [f32]) {
        let (s, e) = (self.state_dim, self.env_dim);
        let steps = environment.len() / e;
        if steps == 0 || !out.len().is_multiple_of(steps * s) {
            return;
        }
        if self.correction.len() < steps * s {
            self.correction.resize(steps * s, 0.0);
        }
        let per = ZONE_STATE_VARIABLES.len();
        for k in 0..steps {
            let hour = self.hour(sim_time_s + k as u64 * self.step_seconds);
            let lead = k.min(self.horizon - 1);
            for zone in 0..self.zones {
                let bin = self.bin(lead, hour, self.occupied(&environment[k * e..(k + 1) * e], zone));
                for j in zone * per..(zone + 1) * per {
                    let c = self.sums[bin + j] / (self.counts[bin + j] + self.config.prior_samples as f32);
                    self.correction[k * s + j] = if c.is_finite() { c } else { 0.0 };
                }
            }
        }
        let correction = &self.correction[..steps * s];
        for sample in out.chunks_exact_mut(steps * s) {
            for (v, c) in sample.iter_mut().zip(correction) {
                *v += c;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: usize = 4;
    const MODEL_DELTA: [f32; 5] = [0.1, 0.0, 0.02, 0.0, 0.0];
    const TRUE_DELTA: [f32; 5] = [0.3, -0.5, 0.05, 0.1, 0.0];

    fn config(half_life_days: f64, prior_samples: f64) -> BiasConfig {
        BiasConfig { half_life_days, prior_samples }
    }

    /// `steps` observations of one zone whose state moves by [`TRUE_DELTA`] every step.
    fn feed(bias: &mut HorizonBias, model: &mut Ensemble, steps: impl Iterator<Item = u64>, occupied: bool) {
        let environment: Vec<f32> = (0..Layout::OCCUPANCY_OFFSET).map(|_| 0.0).chain([f32::from(occupied)]).collect();
        for step in steps {
            let state: Vec<f32> = TRUE_DELTA.iter().map(|d| 20.0 + d * step as f32).collect();
            bias.observe(model, step, step * 900, &state, &[21.0, 24.0], &environment).unwrap();
        }
    }

    fn corrected(bias: &mut HorizonBias, occupied: bool) -> Vec<f32> {
        let environment: Vec<f32> =
            (0..H).flat_map(|_| (0..Layout::OCCUPANCY_OFFSET).map(|_| 0.0).chain([f32::from(occupied)])).collect();
        let mut out = vec![0.0; 2 * H * 5];
        bias.correct(7 * 3600, &environment, &mut out);
        assert_eq!(out[..H * 5], out[H * 5..], "every sample gets the same correction");
        out.truncate(H * 5);
        out
    }

    #[test]
    fn the_correction_is_the_replays_residual_per_lead() {
        let mut model = mb2c_testkit::constant_delta_model(1, MODEL_DELTA);
        let mut bias = HorizonBias::new(config(1e6, 0.0), H, 1, 900, 2).unwrap();
        feed(&mut bias, &mut model, 0..2 * 96, true);
        let out = corrected(&mut bias, true);
        for (lead, step) in out.chunks_exact(5).enumerate() {
            for (j, &c) in step.iter().enumerate() {
                // After lead + 1 steps the truth has moved (lead + 1) · (true − model Δ) further.
                let expected = (lead + 1) as f32 * (TRUE_DELTA[j] - MODEL_DELTA[j]);
                assert!((c - expected).abs() < 1e-3, "lead {lead}, variable {j}: {c} against {expected}");
            }
        }
    }

    #[test]
    fn occupied_and_unoccupied_steps_have_their_own_correction() {
        let mut model = mb2c_testkit::constant_delta_model(1, MODEL_DELTA);
        let mut bias = HorizonBias::new(config(1e6, 0.0), H, 1, 900, 2).unwrap();
        feed(&mut bias, &mut model, 0..2 * 96, false);
        assert!(corrected(&mut bias, true).iter().all(|&c| c == 0.0), "no occupied residual seen yet");
        assert!((corrected(&mut bias, false)[0] - (TRUE_DELTA[0] - MODEL_DELTA[0])).abs() < 1e-3);
    }

    #[test]
    fn the_prior_shrinks_a_young_estimate_towards_no_correction() {
        let mut model = mb2c_testkit::constant_delta_model(1, MODEL_DELTA);
        let residual = TRUE_DELTA[0] - MODEL_DELTA[0];
        let mut bias = HorizonBias::new(config(1e6, 4.0), H, 1, 900, 2).unwrap();
        feed(&mut bias, &mut model, 0..96, true);
        let young = corrected(&mut bias, true)[0];
        feed(&mut bias, &mut model, 96..10 * 96, true);
        let old = corrected(&mut bias, true)[0];
        assert!(0.0 < young && young < old && old < residual, "{young} < {old} < {residual}");
        // Four samples of the bin per day, ten days: 40 / (40 + 4) of the residual.
        assert!((old - residual * 40.0 / 44.0).abs() < 1e-3, "{old}");
    }

    #[test]
    fn residuals_fade_with_the_half_life() {
        let mut model = mb2c_testkit::constant_delta_model(1, MODEL_DELTA);
        let mut bias = HorizonBias::new(config(1.0, 1.0), H, 1, 900, 2).unwrap();
        feed(&mut bias, &mut model, 0..2 * 96, true);
        let fresh = corrected(&mut bias, true)[0];
        // A day without occupied steps: the occupied bins only decay, to half their count.
        feed(&mut bias, &mut model, 2 * 96..3 * 96, false);
        let faded = corrected(&mut bias, true)[0];
        assert!(0.0 < faded && faded < fresh, "{faded} < {fresh}");
    }

    #[test]
    fn a_gap_in_the_steps_restarts_the_replay() {
        let mut model = mb2c_testkit::constant_delta_model(1, MODEL_DELTA);
        let mut bias = HorizonBias::new(config(1e6, 0.0), H, 1, 900, 2).unwrap();
        // From 06:00, so the replays' steps start in the hour `corrected` asks about (07:00).
        let (start, h) = (24, H as u64);
        feed(&mut bias, &mut model, (start..start + h).chain(start + h + 1..start + 2 * h + 1), true);
        assert!(corrected(&mut bias, true).iter().all(|&c| c == 0.0), "never H + 1 steps in a row");
        feed(&mut bias, &mut model, start + 2 * h + 1..start + 2 * h + 2, true);
        assert!(corrected(&mut bias, true).iter().any(|&c| c != 0.0));
    }

    #[test]
    fn settings_out_of_range_are_refused_by_name() {
        for (half_life, prior, field) in [
            (0.0, 1.0, "bias_half_life_days"),
            (f64::NAN, 1.0, "bias_half_life_days"),
            (1.0, -1.0, "bias_prior_samples"),
        ] {
            let e = HorizonBias::new(config(half_life, prior), H, 1, 900, 2).unwrap_err();
            assert!(e.contains(field), "{e}");
        }
    }

    #[test]
    fn the_predictor_serves_corrected_rollouts_only_when_asked() {
        use crate::{PredictorCore, PredictorSettings};
        use mb2c_msgs::{EnvironmentStep, Observation, RolloutHeader, Setpoints, Stamp, ZoneState};
        let info = mb2c_testkit::building("embedded", 1);
        let observation = |step: u64| Observation {
            stamp: Stamp { run_id: "bias".into(), step, sim_time_s: step * 900 },
            zones: vec![ZoneState {
                air_temperature_c: 20.0 + f64::from(TRUE_DELTA[0]) * step as f64,
                relative_humidity_pct: 40.0,
                pmv: 0.0,
                heating_kwh: 0.0,
                cooling_kwh: 0.0,
            }],
            environment: EnvironmentStep { environment: Default::default(), occupied: vec![true] },
            occupants: vec![0.0],
            hvac_electricity_kwh: 0.0,
            applied: Setpoints::uniform(1, 21.0, 24.0),
            fallback: false,
        };
        let serve = |bias: Option<(BiasConfig, usize)>| {
            let settings = PredictorSettings { bias, ..PredictorSettings::default() };
            let model = mb2c_testkit::constant_delta_model(1, MODEL_DELTA);
            let mut core = PredictorCore::new(&info, settings, model, 1, 4).unwrap();
            for step in 0..2 * 96 {
                core.observe(&observation(step)).unwrap();
            }
            let layout = core.layout();
            let (s, a, e) = (layout.state_dim(), layout.action_dim(), layout.environment_dim());
            let mut request = vec![0.0f32; s + H * (e + a)];
            request[0] = 20.0;
            request[s..s + H * e].chunks_exact_mut(e).for_each(|env| env[e - 1] = 1.0);
            let header = RolloutHeader {
                request_id: 1,
                step: 2 * 96 - 1,
                samples: 1,
                horizon: H as u32,
                state_dim: s as u32,
                action_dim: a as u32,
                env_dim: e as u32,
                ..Default::default()
            };
            let mut out = vec![0.0f32; H * s];
            core.serve(&header, &request, &mut out).unwrap();
            out.chunks_exact(s).map(|step| step[0]).collect::<Vec<_>>()
        };
        let plain = serve(None);
        let corrected = serve(Some((config(1e6, 0.0), H)));
        for (k, (p, c)) in plain.iter().zip(&corrected).enumerate() {
            assert!((p - (20.0 + MODEL_DELTA[0] * (k + 1) as f32)).abs() < 1e-4, "the model's own rollout");
            assert!((c - (20.0 + TRUE_DELTA[0] * (k + 1) as f32)).abs() < 1e-3, "step {k}: {c}, the truth's");
        }
    }
}
