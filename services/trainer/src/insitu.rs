//! The in-situ trainer's core, without the bus: a sliding window of observations, the retraining
//! schedule in simulated time, the retraining itself (a pure function, run by the shell in a
//! background thread), and the acceptance rule.
//!
//! - Every `retrain_every_days` of simulated time (counted from the first observation) the newest
//!   `window_days` are snapshotted as transitions; the newest day of them is held out.
//! - A retraining trains a candidate on the rest (seed derived from the scenario seed and the
//!   retraining's index) and measures the candidate and the model in use on the held-out day:
//!   the one-step error of each, as the predictor would combine its members, on one fixed scale
//!   (the Δstate standard deviations of the candidate's training data).
//! - The candidate is published only if its error is at most that of the model in use (the last
//!   one published, or the one from `model.path`); with no model in use it is published.
//!
//! Determinism: snapshots are taken at fixed simulated times, and a retraining that becomes due
//! while another runs is queued and started (against the model in use then) once it finishes, so
//! the sequence of published models depends only on the data and the seed — except that the run
//! may end before the last retraining finishes.

use crate::dataset::{Transitions, assemble, steps_per_day};
use crate::evaluate::{Combination, Evaluation, evaluate, scaled_one_step_error};
use crate::offline::{DEFAULT_HORIZON, OfflineConfig};
use mb2c_model::{Ensemble, TrainConfig, WeightingConfig, train};
use mb2c_msgs::{BuildingInfo, ModelUpdate, Observation, Stamp};
use mb2c_scenario::Scenario;
use std::collections::VecDeque;

/// The schedule and the training settings.
#[derive(Debug, Clone, PartialEq)]
pub struct InSituConfig {
    /// Simulated seconds between retrainings (0 = never).
    pub retrain_every_s: u64,
    /// Observations kept (the window).
    pub window_steps: usize,
    /// Newest transitions held out for the acceptance test.
    pub holdout_steps: usize,
    pub train: TrainConfig,
    pub weighting: WeightingConfig,
    /// Retraining snapshots waiting while another runs, at most (older ones are dropped).
    pub max_pending: usize,
}

impl InSituConfig {
    /// From the scenario's `[trainer]` and `[model]` sections, for this building.
    pub fn from_scenario(scenario: &Scenario, building: &BuildingInfo) -> Self {
        let per_day = steps_per_day(building);
        let offline = OfflineConfig::from_model_section(&scenario.model, scenario.seed);
        Self {
            retrain_every_s: u64::from(scenario.trainer.retrain_every_days) * 86_400,
            window_steps: (u64::from(scenario.trainer.window_days.max(1)) * per_day) as usize + 1,
            holdout_steps: per_day as usize,
            train: offline.train,
            weighting: offline.weighting,
            max_pending: 2,
        }
    }
}

/// A snapshot of the window, ready to be trained on.
#[derive(Debug, Clone)]
pub struct RetrainJob {
    /// 1-based count of retrainings started in this run.
    pub index: u64,
    /// Stamp of the newest observation in the snapshot.
    pub stamp: Stamp,
    pub train: TrainConfig,
    pub weighting: WeightingConfig,
    pub training: Transitions,
    pub holdout: Transitions,
    /// The model in use when the job started (compared against on the held-out day).
    pub in_use: Option<Ensemble>,
}

/// What a retraining produced.
#[derive(Debug)]
pub struct RetrainOutcome {
    pub index: u64,
    pub stamp: Stamp,
    pub candidate: Result<Ensemble, String>,
    /// One-step error on the held-out rows (scaled, see the module docs).
    pub candidate_error: f64,
    pub in_use_error: Option<f64>,
    pub candidate_evaluation: Option<Evaluation>,
    pub training_rows: usize,
    pub holdout_rows: usize,
}

/// splitmix64: independent-looking seeds for successive retrainings from one scenario seed.
pub fn derive_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Trains the candidate and scores both models (run in the background by the shell).
pub fn run_job(mut job: RetrainJob) -> RetrainOutcome {
    let failed = |job: &RetrainJob, why: String| RetrainOutcome {
        index: job.index,
        stamp: job.stamp.clone(),
        candidate: Err(why),
        candidate_error: f64::INFINITY,
        in_use_error: None,
        candidate_evaluation: None,
        training_rows: job.training.len(),
        holdout_rows: job.holdout.len(),
    };
    let mut candidate = match train(&job.training.data, &job.train, &|_| {}) {
        Ok(c) => c,
        Err(e) => return failed(&job, format!("training failed: {e}")),
    };
    let scale = candidate.delta_std().to_vec();
    let candidate_combination = Combination::for_mode(candidate.mode(), job.weighting);
    let candidate_error = match scaled_one_step_error(&mut candidate, &job.holdout, &scale, candidate_combination) {
        Ok(v) => v,
        Err(e) => return failed(&job, format!("scoring the candidate: {e}")),
    };
    let candidate_evaluation = evaluate(&mut candidate, &job.holdout, DEFAULT_HORIZON, candidate_combination).ok();
    let m = candidate.member_count();
    // Published models start from uniform weights; the predictor sets its own.
    let _ = candidate.set_member_weights(&vec![1.0; m]);
    let in_use_error = match job.in_use.as_mut() {
        Some(model) => {
            let combination = Combination::for_mode(model.mode(), job.weighting);
            match scaled_one_step_error(model, &job.holdout, &scale, combination) {
                Ok(v) => Some(v),
                Err(e) => return failed(&job, format!("scoring the model in use: {e}")),
            }
        }
        None => None,
    };
    RetrainOutcome {
        index: job.index,
        stamp: job.stamp.clone(),
        candidate: Ok(candidate),
        candidate_error,
        in_use_error,
        candidate_evaluation,
        training_rows: job.training.len(),
        holdout_rows: job.holdout.len(),
    }
}

/// The verdict on a retraining.
#[derive(Debug)]
pub enum Decision {
    /// Publish this update; it is now the model in use.
    Publish(Box<ModelUpdate>),
    /// Keep the model in use.
    Reject { reason: String },
}

/// The acceptance rule: a candidate at least as accurate as the model in use (or any candidate,
/// if none is in use). NaN errors never pass.
pub fn accepts(candidate_error: f64, in_use_error: Option<f64>) -> bool {
    match in_use_error {
        _ if candidate_error.is_nan() => false,
        Some(current) if current.is_nan() => true,
        Some(current) => candidate_error <= current,
        None => true,
    }
}

/// The trainer's state between messages.
pub struct InSituTrainer {
    config: InSituConfig,
    building: BuildingInfo,
    window: VecDeque<Observation>,
    /// Simulated time the schedule counts from (first observation, then each snapshot).
    last_snapshot_s: Option<u64>,
    snapshots: u64,
    pending: VecDeque<RetrainJob>,
    running: bool,
    in_use: Option<Ensemble>,
    in_use_version: u64,
    published: u64,
}

impl InSituTrainer {
    /// `in_use`: the model loaded from `model.path`, if any (its layout already checked).
    pub fn new(config: InSituConfig, building: BuildingInfo, in_use: Option<Ensemble>) -> Self {
        Self {
            window: VecDeque::with_capacity(config.window_steps + 1),
            config,
            building,
            last_snapshot_s: None,
            snapshots: 0,
            pending: VecDeque::new(),
            running: false,
            in_use,
            in_use_version: 0,
            published: 0,
        }
    }

    pub fn config(&self) -> &InSituConfig {
        &self.config
    }
    pub fn building(&self) -> &BuildingInfo {
        &self.building
    }
    pub fn published(&self) -> u64 {
        self.published
    }
    pub fn in_use(&self) -> Option<&Ensemble> {
        self.in_use.as_ref()
    }
    pub fn is_running(&self) -> bool {
        self.running
    }
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Adds an observation to the window; takes a snapshot if a retraining is due.
    pub fn push_observation(&mut self, obs: Observation) {
        let now = obs.stamp.sim_time_s;
        if self.window.len() == self.config.window_steps {
            self.window.pop_front();
        }
        self.window.push_back(obs);
        if self.config.retrain_every_s == 0 {
            return;
        }
        let since = *self.last_snapshot_s.get_or_insert(now);
        if now >= since + self.config.retrain_every_s {
            self.last_snapshot_s = Some(now);
            self.snapshot();
        }
    }

    fn snapshot(&mut self) {
        let (transitions, skipped) = assemble(&self.building, self.window.iter());
        if !skipped.is_empty() {
            tracing::info!(%skipped, "gaps in the training window");
        }
        let holdout = self.config.holdout_steps;
        if transitions.len() < 2 * holdout.max(1) {
            tracing::info!(rows = transitions.len(), "too little data in the window for a retraining yet");
            return;
        }
        let (training, holdout) = transitions.split_last(holdout);
        self.snapshots += 1;
        let index = self.snapshots;
        let stamp = self.window.back().map(|o| o.stamp.clone()).unwrap_or_default();
        let train = TrainConfig { seed: derive_seed(self.config.train.seed, index), ..self.config.train.clone() };
        if self.pending.len() >= self.config.max_pending {
            let dropped = self.pending.pop_front().map(|j| j.index);
            tracing::warn!(?dropped, "retrainings are slower than the schedule: dropping the oldest waiting snapshot");
        }
        tracing::info!(index, step = stamp.step, rows = training.len(), "retraining due");
        self.pending.push_back(RetrainJob {
            index,
            stamp,
            train,
            weighting: self.config.weighting,
            training,
            holdout,
            in_use: None,
        });
    }

    /// The next job to run, if none is running (it gets a copy of the model in use now).
    pub fn start_next(&mut self) -> Option<RetrainJob> {
        if self.running {
            return None;
        }
        let mut job = self.pending.pop_front()?;
        job.in_use = self.in_use.clone();
        self.running = true;
        Some(job)
    }

    /// Applies the acceptance rule to a finished job.
    pub fn finish(&mut self, outcome: RetrainOutcome) -> Decision {
        self.running = false;
        let candidate = match outcome.candidate {
            Ok(c) => c,
            Err(reason) => return Decision::Reject { reason },
        };
        if !accepts(outcome.candidate_error, outcome.in_use_error) {
            return Decision::Reject {
                reason: format!(
                    "candidate one-step error {:.6} on the held-out day is above the model in use's {:.6}",
                    outcome.candidate_error,
                    outcome.in_use_error.unwrap_or(f64::NAN)
                ),
            };
        }
        let bytes = match candidate.to_bytes() {
            Ok(b) => b,
            Err(e) => return Decision::Reject { reason: format!("cannot encode the candidate: {e}") },
        };
        let mut metrics = candidate.info().metrics.as_ref().map(|m| m.summary()).unwrap_or_default();
        metrics.push(("holdout/candidate_error".into(), outcome.candidate_error));
        if let Some(e) = outcome.in_use_error {
            metrics.push(("holdout/in_use_error".into(), e));
        }
        metrics.push(("holdout/rows".into(), outcome.holdout_rows as f64));
        metrics.push(("train/rows".into(), outcome.training_rows as f64));
        if let Some(evaluation) = &outcome.candidate_evaluation {
            metrics.extend(evaluation.summary("holdout/"));
        }
        self.published += 1;
        let update = ModelUpdate {
            stamp: outcome.stamp,
            version: self.published,
            parent_version: self.in_use_version,
            metrics,
            model_file: bytes,
        };
        self.in_use = Some(candidate);
        self.in_use_version = self.published;
        Decision::Publish(Box::new(update))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testdata;
    use mb2c_scenario::ModelSection;

    fn config(epochs: usize, hidden: Vec<usize>) -> InSituConfig {
        let mut scenario = Scenario::default();
        scenario.trainer.retrain_every_days = 2;
        scenario.trainer.window_days = 3;
        scenario.model = ModelSection { members: 2, hidden, epochs, batch_size: 64, ..ModelSection::default() };
        InSituConfig::from_scenario(&scenario, &testdata::building("B"))
    }

    /// Feeds `days` of observations and runs every retraining in order, returning the decisions.
    fn drive(trainer: &mut InSituTrainer, days: u64) -> Vec<Decision> {
        let mut decisions = Vec::new();
        for obs in testdata::observations("r", 0, days * 96) {
            trainer.push_observation(obs);
            while let Some(job) = trainer.start_next() {
                let outcome = run_job(job);
                decisions.push(trainer.finish(outcome));
            }
        }
        decisions
    }

    #[test]
    fn the_rule_accepts_only_as_good_or_better() {
        assert!(accepts(1.0, None));
        assert!(accepts(1.0, Some(1.0)));
        assert!(accepts(0.5, Some(1.0)));
        assert!(!accepts(1.5, Some(1.0)));
        assert!(!accepts(f64::NAN, Some(1.0)));
        assert!(!accepts(f64::NAN, None));
        assert!(accepts(1.0, Some(f64::NAN)));
    }

    #[test]
    fn schedule_window_and_versions() {
        let mut trainer = InSituTrainer::new(config(20, vec![32, 32]), testdata::building("B"), None);
        // 5 days: snapshots at days 2 and 4 (every 2 days of simulated time).
        let decisions = drive(&mut trainer, 5);
        assert_eq!(decisions.len(), 2);
        let Decision::Publish(first) = &decisions[0] else { panic!("with no model in use the first is published") };
        assert_eq!((first.version, first.parent_version), (1, 0));
        assert_eq!(first.stamp.step, 2 * 96);
        let model = Ensemble::from_bytes(&first.model_file).unwrap();
        // Day 2's window: 2 days of transitions, the newest day held out.
        assert_eq!(model.info().data_range.unwrap().rows, 96);
        assert!(first.metrics.iter().any(|(k, _)| k == "holdout/candidate_error"));
        if let Decision::Publish(second) = &decisions[1] {
            assert_eq!((second.version, second.parent_version), (2, 1));
            // The window is 3 days: the second snapshot trains on days 1–3 (held out: day 4).
            let m = Ensemble::from_bytes(&second.model_file).unwrap();
            assert_eq!(m.info().data_range.unwrap().first_step, 96);
        }
    }

    #[test]
    fn a_worse_model_is_not_published() {
        let building = testdata::building("B");
        // A good model in use: trained long on the same kind of data.
        let mut good = InSituTrainer::new(config(40, vec![32, 32]), building.clone(), None);
        let decisions = drive(&mut good, 3);
        let Some(Decision::Publish(update)) = decisions.into_iter().next() else { panic!("first model published") };
        let in_use = Ensemble::from_bytes(&update.model_file).unwrap();
        // Candidates that cannot learn: one epoch of a one-unit network.
        let mut weak = InSituTrainer::new(config(1, vec![1]), building, Some(in_use));
        let decisions = drive(&mut weak, 3);
        assert_eq!(decisions.len(), 1);
        match &decisions[0] {
            Decision::Reject { reason } => assert!(reason.contains("above the model in use"), "{reason}"),
            Decision::Publish(u) => panic!("a worse model was published: {:?}", u.metrics),
        }
        assert_eq!(weak.published(), 0);
    }

    #[test]
    fn retraining_is_deterministic() {
        let run = || {
            let mut t = InSituTrainer::new(config(5, vec![16]), testdata::building("B"), None);
            match drive(&mut t, 3).remove(0) {
                Decision::Publish(u) => u.model_file,
                Decision::Reject { reason } => panic!("{reason}"),
            }
        };
        assert_eq!(run(), run());
    }
}
