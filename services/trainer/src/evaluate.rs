//! Accuracy of an ensemble on held-out transitions: one-step errors and open-loop rollouts.
//!
//! Rows are visited in time order within each contiguous segment, as the predictor would see
//! them: with online weighting, the weights used at row i come from the members' errors on the
//! rows before it (the paper's C = 4 discounted history, reset at each segment start), and a
//! rollout from row i uses the weights of row i for all of its steps. A rollout from row i starts
//! at s_i and applies the recorded actions and environments of rows i … i + H − 1 (never its own
//! predictions of them), and is compared with s_{i+h} after h steps.

use crate::dataset::Transitions;
use mb2c_model::{Ensemble, EnsembleMode, EnsembleWeighter, ShapeError, WeightingConfig};
use mb2c_msgs::ZONE_STATE_VARIABLES;
use mb2c_msgs::layout::state_index;

/// How the members are combined during an evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Combination {
    /// The paper's weights from the recent one-step errors.
    Weighted(WeightingConfig),
    /// Plain average.
    Uniform,
}

impl Combination {
    /// The combination an ensemble was trained for (the single network is trivially uniform).
    pub fn for_mode(mode: EnsembleMode, weighting: WeightingConfig) -> Self {
        match mode {
            EnsembleMode::Weighted => Self::Weighted(weighting),
            EnsembleMode::Uniform | EnsembleMode::SingleNetwork => Self::Uniform,
        }
    }
}

/// Root-mean-square errors of the three quantities the paper reports.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroupErrors {
    /// Zone air temperature (°C), over zones and rows.
    pub temperature_c: f64,
    /// PMV, over zones and rows (unoccupied zones have PMV 0 in the data and count too).
    pub pmv: f64,
    /// Heating and cooling energy per zone and step (kWh).
    pub energy_kwh: f64,
}

/// Squared-error sums per state variable.
#[derive(Debug, Clone)]
struct Accumulator {
    sse: Vec<f64>,
    count: u64,
}

impl Accumulator {
    fn new(states: usize) -> Self {
        Self { sse: vec![0.0; states], count: 0 }
    }
    fn add(&mut self, predicted: &[f32], actual: &[f32]) {
        for ((s, &p), &y) in self.sse.iter_mut().zip(predicted).zip(actual) {
            let d = p as f64 - y as f64;
            *s += d * d;
        }
        self.count += 1;
    }
    fn rmse(&self) -> Vec<f64> {
        self.sse.iter().map(|s| (s / self.count.max(1) as f64).sqrt()).collect()
    }
    fn groups(&self) -> GroupErrors {
        let per = ZONE_STATE_VARIABLES.len();
        let zones = self.sse.len() / per;
        let n = (self.count.max(1) * zones.max(1) as u64) as f64;
        let sum = |vars: &[usize]| -> f64 {
            (0..zones).map(|z| vars.iter().map(|&v| self.sse[z * per + v]).sum::<f64>()).sum::<f64>()
        };
        GroupErrors {
            temperature_c: (sum(&[state_index::TEMPERATURE]) / n).sqrt(),
            pmv: (sum(&[state_index::PMV]) / n).sqrt(),
            energy_kwh: (sum(&[state_index::HEATING, state_index::COOLING]) / (2.0 * n)).sqrt(),
        }
    }
}

/// What [`evaluate`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Rows predicted one step ahead.
    pub rows: u64,
    /// RMSE per state variable of the one-step prediction (the variable's units).
    pub one_step_rmse: Vec<f64>,
    pub one_step: GroupErrors,
    pub horizon: usize,
    /// Rollouts of `horizon` steps (every row with `horizon` rows after it in its segment).
    pub rollouts: u64,
    /// Error after exactly `horizon` steps.
    pub rollout_final: GroupErrors,
    /// RMSE over every step 1 … `horizon` of every rollout.
    pub rollout_mean: GroupErrors,
}

impl Evaluation {
    /// Named scalars (for `ModelUpdate::metrics` and logs).
    pub fn summary(&self, prefix: &str) -> Vec<(String, f64)> {
        let h = self.horizon;
        let mut out = Vec::new();
        for (name, g) in [("1step", &self.one_step), (&*format!("{h}step"), &self.rollout_final)] {
            out.push((format!("{prefix}{name}/temperature_rmse_c"), g.temperature_c));
            out.push((format!("{prefix}{name}/pmv_rmse"), g.pmv));
            out.push((format!("{prefix}{name}/energy_rmse_kwh"), g.energy_kwh));
        }
        out
    }
}

/// One-step and `horizon`-step errors of `ensemble` on `data` (see the module docs). The
/// ensemble's member weights are left as the last row set them.
pub fn evaluate(
    ensemble: &mut Ensemble,
    data: &Transitions,
    horizon: usize,
    combination: Combination,
) -> Result<Evaluation, ShapeError> {
    let d = &data.data;
    let (s, a, e) = (ensemble.state_dim(), ensemble.action_dim(), ensemble.environment_dim());
    let m = ensemble.member_count();
    let mut weighter = match combination {
        Combination::Weighted(config) => Some(EnsembleWeighter::new(EnsembleMode::Weighted, m, config)),
        Combination::Uniform => None,
    };
    if weighter.is_none() {
        ensemble.set_member_weights(&vec![1.0; m])?;
    }
    let delta_std = ensemble.delta_std().to_vec();
    let mut one_step = Accumulator::new(s);
    let mut final_step = Accumulator::new(s);
    let mut all_steps = Accumulator::new(s);
    let mut prediction = vec![0.0f32; s];
    let mut members = vec![0.0f32; m * s];
    let mut env = vec![0.0f32; horizon * e];
    let mut actions = vec![0.0f32; horizon * a];
    let mut rollout = vec![0.0f32; horizon * s];
    let mut rollouts = 0u64;
    for segment in &data.segments {
        if let Some(w) = weighter.as_mut() {
            w.reset();
        }
        for i in segment.clone() {
            if let Some(w) = weighter.as_ref() {
                ensemble.set_member_weights(w.weights())?;
            }
            ensemble.predict_into(d.state(i), d.action(i), d.environment(i), &mut prediction)?;
            one_step.add(&prediction, d.next_state(i));
            if horizon > 0 && i + horizon <= segment.end {
                for h in 0..horizon {
                    env[h * e..(h + 1) * e].copy_from_slice(d.environment(i + h));
                    actions[h * a..(h + 1) * a].copy_from_slice(d.action(i + h));
                }
                ensemble.rollout_into(d.state(i), &env, &actions, 1, horizon, &mut rollout)?;
                for h in 0..horizon {
                    all_steps.add(&rollout[h * s..(h + 1) * s], d.next_state(i + h));
                }
                final_step.add(&rollout[(horizon - 1) * s..], d.next_state(i + horizon - 1));
                rollouts += 1;
            }
            if let Some(w) = weighter.as_mut() {
                ensemble.predict_members_into(d.state(i), d.action(i), d.environment(i), &mut members)?;
                w.record_prediction(&members, d.next_state(i), &delta_std)?;
            }
        }
    }
    Ok(Evaluation {
        rows: one_step.count,
        one_step_rmse: one_step.rmse(),
        one_step: one_step.groups(),
        horizon,
        rollouts,
        rollout_final: final_step.groups(),
        rollout_mean: all_steps.groups(),
    })
}

/// One-step error of `ensemble` on `data` as one number on a fixed scale: the mean over state
/// variables of the squared error divided by `scale²` (per variable). Used to compare two models
/// on the same rows with the same `scale`, whatever their own normalisations.
pub fn scaled_one_step_error(
    ensemble: &mut Ensemble,
    data: &Transitions,
    scale: &[f32],
    combination: Combination,
) -> Result<f64, ShapeError> {
    let evaluation = evaluate(ensemble, data, 0, combination)?;
    let n = evaluation.one_step_rmse.len().max(1) as f64;
    Ok(evaluation.one_step_rmse.iter().zip(scale).map(|(r, &sd)| (r / sd as f64).powi(2)).sum::<f64>() / n)
}
