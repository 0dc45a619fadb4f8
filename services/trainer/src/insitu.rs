//! The in-situ trainer's core, without the bus: a sliding window of observations, the retraining
//! schedule in simulated time, the retraining itself (a pure function, run by the shell in a
//! background thread), and the acceptance rule.
//!
//! - Every `retrain_every_days` (counted in steps from the episode's first observation, step 0:
//!   `TrainerSection::snapshot_step`) the newest `window_days` are snapshotted as transitions; the
//!   newest day of them is held out.
//! - A retraining trains a candidate on the rest (seed derived from the scenario seed and the
//!   retraining's index) and measures the candidate and the model in use on the held-out day:
//!   the one-step error of each, as the predictor would combine its members, on one fixed scale
//!   (the Δstate standard deviations of the candidate's training data).
//! - The candidate is published only if its error is at most that of the model in use (the last
//!   one published, or the one from `model.path`); with no model in use it is published.
//! - Every scheduled retraining gets exactly one verdict (`ModelUpdate`): the new model, or the
//!   reason there is none (too little data yet, a dropped snapshot, a failed or worse candidate).
//!   It names the step it applies from (`TrainerSection::apply_step`), and the simulator holds
//!   that step's observation back until the verdict is out.
//!
//! Determinism: snapshots are taken at fixed steps, and a retraining that becomes due while
//! another runs is queued and started (against the model in use then) once it finishes, so the
//! sequence of verdicts depends only on the data and the seed; with the simulator's hold, so do
//! the steps at which the predictor swaps models.

use crate::dataset::{Transitions, assemble};
use crate::evaluate::{Combination, Evaluation, evaluate, scaled_one_step_error};
use crate::offline::OfflineConfig;
use mb2c_model::{Ensemble, TrainConfig, WeightingConfig, train};
use mb2c_msgs::{BuildingInfo, FILE_MODEL_VERSION, ModelUpdate, Observation, Stamp};
use mb2c_scenario::{Scenario, TrainerSection};
use std::collections::VecDeque;

/// The schedule and the training settings.
#[derive(Debug, Clone, PartialEq)]
pub struct InSituConfig {
    /// When retrainings snapshot and when their verdicts apply (`retrain_every_days` 0 = never).
    pub schedule: TrainerSection,
    /// Control steps per simulated day of the building.
    pub steps_per_day: u64,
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
        let per_day = building.steps_per_day();
        let offline = OfflineConfig::from_model_section(&scenario.model, scenario.seed);
        Self {
            schedule: scenario.trainer.clone(),
            steps_per_day: per_day,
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
    /// Which scheduled retraining (1-based).
    pub index: u64,
    /// The step its verdict applies from.
    pub apply_step: u64,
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
    pub apply_step: u64,
    pub stamp: Stamp,
    pub candidate: Result<Ensemble, String>,
    /// One-step error on the held-out rows (scaled, see the module docs).
    pub candidate_error: f64,
    pub in_use_error: Option<f64>,
    pub candidate_evaluation: Option<Evaluation>,
    pub training_rows: usize,
    pub holdout_rows: usize,
}

/// Independent-looking seeds for successive retrainings from one scenario seed (SplitMix64's
/// mix of the seed and the index-th gamma).
pub fn derive_seed(seed: u64, index: u64) -> u64 {
    mb2c_hash::mix64(seed ^ index.wrapping_mul(mb2c_hash::GOLDEN_GAMMA))
}

/// Trains the candidate and scores both models (run in the background by the shell).
pub fn run_job(mut job: RetrainJob) -> RetrainOutcome {
    let failed = |job: &RetrainJob, why: String| RetrainOutcome {
        index: job.index,
        apply_step: job.apply_step,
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
    let candidate_evaluation =
        evaluate(&mut candidate, &job.holdout, mb2c_scenario::DEFAULT_HORIZON, candidate_combination).ok();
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
        apply_step: job.apply_step,
        stamp: job.stamp.clone(),
        candidate: Ok(candidate),
        candidate_error,
        in_use_error,
        candidate_evaluation,
        training_rows: job.training.len(),
        holdout_rows: job.holdout.len(),
    }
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
    /// Scheduled retraining points passed so far.
    snapshots: u64,
    pending: VecDeque<RetrainJob>,
    /// The retraining being trained, if any.
    running: Option<u64>,
    in_use: Option<Ensemble>,
    in_use_version: u64,
    published: u64,
    /// Verdicts decided without a training run (too little data, dropped), not yet published, in
    /// retraining order.
    verdicts: VecDeque<ModelUpdate>,
}

impl InSituTrainer {
    /// `in_use`: the model loaded from `model.path`, if any (its layout already checked).
    pub fn new(config: InSituConfig, building: BuildingInfo, in_use: Option<Ensemble>) -> Self {
        Self {
            window: VecDeque::with_capacity(config.window_steps + 1),
            config,
            building,
            snapshots: 0,
            pending: VecDeque::new(),
            running: None,
            // The file's model is version 1 to the predictor too; the first retrained one is 2.
            in_use_version: if in_use.is_some() { FILE_MODEL_VERSION } else { 0 },
            in_use,
            published: 0,
            verdicts: VecDeque::new(),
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
        self.running.is_some()
    }
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Verdicts decided without training (too little data, a dropped snapshot) that can be
    /// published now: those of retrainings before the one running or waiting, so that verdicts
    /// go out in retraining order (the simulator's hold counts on it: a dropped snapshot's verdict
    /// must not overtake the running retraining's).
    pub fn take_verdicts(&mut self) -> impl Iterator<Item = ModelUpdate> + '_ {
        let undecided = self.running.or_else(|| self.pending.front().map(|j| j.index));
        let ready = self.verdicts.iter().take_while(|v| undecided.is_none_or(|u| v.retraining < u)).count();
        self.verdicts.drain(..ready)
    }

    /// Queues a verdict decided without training, keeping the queue in retraining order.
    fn queue_verdict(&mut self, verdict: ModelUpdate) {
        let at = self.verdicts.iter().position(|v| v.retraining > verdict.retraining).unwrap_or(self.verdicts.len());
        self.verdicts.insert(at, verdict);
    }

    /// Fills the window with recorded history (oldest first) before the run's own observations;
    /// only the newest that fit are kept, and no retraining is scheduled by them. Their run id
    /// differs from the run's, so no transition joins the history to the run.
    pub fn prefill(&mut self, history: impl IntoIterator<Item = Observation>) {
        for obs in history {
            if self.window.len() == self.config.window_steps {
                self.window.pop_front();
            }
            self.window.push_back(obs);
        }
    }

    /// Observations in the window.
    pub fn window_len(&self) -> usize {
        self.window.len()
    }

    /// Adds an observation to the window; takes a snapshot if a retraining is due.
    pub fn push_observation(&mut self, obs: Observation) {
        let step = obs.stamp.step;
        if self.window.len() == self.config.window_steps {
            self.window.pop_front();
        }
        self.window.push_back(obs);
        if self.config.schedule.retrain_every_days == 0 {
            return;
        }
        let next = self.snapshots + 1;
        if step >= self.config.schedule.snapshot_step(next, self.config.steps_per_day) {
            self.snapshots = next;
            // A model that would apply after the last step could change nothing, and whether
            // its verdict made it into the recording would depend on timing.
            let apply_step = self.config.schedule.apply_step(next, self.config.steps_per_day);
            if apply_step > self.building.episode_steps {
                tracing::info!(index = next, apply_step, "retraining skipped: it would apply after the episode's end");
                return;
            }
            self.snapshot(next);
        }
    }

    /// The verdict "keep the model in use" for retraining `index`.
    fn keep(&self, index: u64, apply_step: u64, stamp: Stamp, reason: String) -> ModelUpdate {
        ModelUpdate {
            stamp,
            retraining: index,
            apply_step,
            version: self.in_use_version,
            parent_version: self.in_use_version,
            rejected: Some(reason),
            metrics: Vec::new(),
            model_file: Vec::new(),
        }
    }

    fn snapshot(&mut self, index: u64) {
        let stamp = self.window.back().map(|o| o.stamp.clone()).unwrap_or_default();
        let apply_step = self.config.schedule.apply_step(index, self.config.steps_per_day);
        let (transitions, skipped) = assemble(&self.building, self.window.iter());
        if !skipped.is_empty() {
            tracing::info!(%skipped, "gaps in the training window");
        }
        let holdout = self.config.holdout_steps;
        if transitions.len() < 2 * holdout.max(1) {
            tracing::info!(index, rows = transitions.len(), "too little data in the window for a retraining yet");
            let reason = format!("too little data: {} transitions, {} needed", transitions.len(), 2 * holdout.max(1));
            let verdict = self.keep(index, apply_step, stamp, reason);
            self.queue_verdict(verdict);
            return;
        }
        let (training, holdout) = transitions.split_last(holdout);
        let train = TrainConfig { seed: derive_seed(self.config.train.seed, index), ..self.config.train.clone() };
        if self.pending.len() >= self.config.max_pending
            && let Some(dropped) = self.pending.pop_front()
        {
            tracing::warn!(
                dropped = dropped.index,
                "retrainings are slower than the schedule: dropping the oldest waiting snapshot"
            );
            let reason = "dropped: retrainings were slower than the schedule".to_string();
            let verdict = self.keep(dropped.index, dropped.apply_step, dropped.stamp, reason);
            self.queue_verdict(verdict);
        }
        tracing::info!(index, step = stamp.step, apply_step, rows = training.len(), "retraining due");
        self.pending.push_back(RetrainJob {
            index,
            apply_step,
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
        if self.running.is_some() {
            return None;
        }
        let mut job = self.pending.pop_front()?;
        job.in_use = self.in_use.clone();
        self.running = Some(job.index);
        Some(job)
    }

    /// Applies the acceptance rule to a finished job: its verdict, a new model or the reason
    /// there is none.
    pub fn finish(&mut self, outcome: RetrainOutcome) -> ModelUpdate {
        self.running = None;
        let (index, apply_step) = (outcome.index, outcome.apply_step);
        let candidate = match outcome.candidate {
            Ok(c) => c,
            Err(reason) => return self.keep(index, apply_step, outcome.stamp, reason),
        };
        if !accepts(outcome.candidate_error, outcome.in_use_error) {
            let reason = format!(
                "candidate one-step error {:.6} on the held-out day is above the model in use's {:.6}",
                outcome.candidate_error,
                outcome.in_use_error.unwrap_or(f64::NAN)
            );
            return self.keep(index, apply_step, outcome.stamp, reason);
        }
        let bytes = match candidate.to_bytes() {
            Ok(b) => b,
            Err(e) => return self.keep(index, apply_step, outcome.stamp, format!("cannot encode the candidate: {e}")),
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
            retraining: index,
            apply_step,
            version: self.in_use_version + 1,
            parent_version: self.in_use_version,
            rejected: None,
            metrics,
            model_file: bytes,
        };
        self.in_use = Some(candidate);
        self.in_use_version = update.version;
        update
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
        scenario.model =
            ModelSection { members: 2, hidden, epochs, batch_size: 64, min_steps: 0, ..ModelSection::default() };
        InSituConfig::from_scenario(&scenario, &testdata::building("B"))
    }

    /// Feeds `days` of observations and runs every retraining in order, returning the verdicts.
    fn drive(trainer: &mut InSituTrainer, days: u64) -> Vec<ModelUpdate> {
        let mut verdicts = Vec::new();
        for obs in testdata::observations("r", 0, days * 96) {
            trainer.push_observation(obs);
            verdicts.extend(trainer.take_verdicts());
            while let Some(job) = trainer.start_next() {
                let outcome = run_job(job);
                verdicts.push(trainer.finish(outcome));
            }
        }
        verdicts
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
        // 5 days: snapshots at days 2 and 4 (every 2 days), each applying a day later.
        let verdicts = drive(&mut trainer, 5);
        assert_eq!(verdicts.len(), 2);
        let first = &verdicts[0];
        assert!(first.is_new_model(), "with no model in use the first is published: {:?}", first.rejected);
        assert_eq!((first.retraining, first.version, first.parent_version), (1, 1, 0));
        assert_eq!((first.stamp.step, first.apply_step), (2 * 96, 3 * 96));
        let model = Ensemble::from_bytes(&first.model_file).unwrap();
        // Day 2's window: 2 days of transitions, the newest day held out.
        assert_eq!(model.info().data_range.unwrap().rows, 96);
        assert!(first.metrics.iter().any(|(k, _)| k == "holdout/candidate_error"));
        let second = &verdicts[1];
        assert_eq!((second.retraining, second.stamp.step, second.apply_step), (2, 4 * 96, 5 * 96));
        if second.is_new_model() {
            assert_eq!((second.version, second.parent_version), (2, 1));
            // The window is 3 days: the second snapshot trains on days 1–3 (held out: day 4).
            let m = Ensemble::from_bytes(&second.model_file).unwrap();
            assert_eq!(m.info().data_range.unwrap().first_step, 96);
        } else {
            assert_eq!((second.version, second.parent_version), (1, 1), "a refusal keeps the version in use");
            assert!(second.model_file.is_empty());
        }
    }

    /// One member of one hidden layer, one epoch: training that costs nothing.
    fn one_epoch_model(width: usize) -> ModelSection {
        ModelSection {
            members: 1,
            hidden: vec![width],
            epochs: 1,
            batch_size: 64,
            min_steps: 0,
            ..ModelSection::default()
        }
    }

    #[test]
    fn every_scheduled_retraining_gets_a_verdict_even_without_data() {
        let mut scenario = Scenario::default();
        scenario.trainer.retrain_every_days = 1;
        scenario.trainer.apply_after_steps = 4;
        scenario.model = one_epoch_model(8);
        let config = InSituConfig::from_scenario(&scenario, &testdata::building("B"));
        let mut trainer = InSituTrainer::new(config, testdata::building("B"), None);
        let verdicts = drive(&mut trainer, 2);
        // Day 1 holds one day, which would all be held out: refused, but answered.
        let first = &verdicts[0];
        assert_eq!((first.retraining, first.apply_step), (1, 96 + 4));
        let reason = first.rejected.as_deref().expect("too little data");
        assert!(reason.contains("too little data"), "{reason}");
        assert!(first.model_file.is_empty());
        assert_eq!((first.version, first.parent_version), (0, 0));
        assert_eq!((verdicts[1].retraining, verdicts[1].apply_step), (2, 2 * 96 + 4));
        assert!(verdicts[1].is_new_model());
    }

    #[test]
    fn verdicts_go_out_in_retraining_order_when_snapshots_are_dropped() {
        let mut scenario = Scenario::default();
        scenario.trainer.retrain_every_days = 1;
        scenario.trainer.window_days = 2;
        scenario.model = one_epoch_model(4);
        let config = InSituConfig::from_scenario(&scenario, &testdata::building("B"));
        let mut trainer = InSituTrainer::new(config, testdata::building("B"), None);
        // Retraining 2 (the first with enough data) starts and stays running for 8 days, as on a
        // machine where it is much slower than the schedule: snapshots 3.. wait, then get dropped.
        let mut order = Vec::new();
        let mut held = None;
        for obs in testdata::observations("r", 0, 10 * 96) {
            trainer.push_observation(obs);
            order.extend(trainer.take_verdicts().map(|v| (v.retraining, v.rejected)));
            if held.is_none() {
                held = trainer.start_next();
            }
        }
        let held = held.expect("retraining 2 started");
        assert_eq!(held.index, 2);
        assert!(order.iter().all(|(i, _)| *i < 2), "verdicts overtook the running retraining: {order:?}");
        let verdict = trainer.finish(run_job(held));
        order.push((verdict.retraining, verdict.rejected));
        order.extend(trainer.take_verdicts().map(|v| (v.retraining, v.rejected)));
        while let Some(job) = trainer.start_next() {
            let verdict = trainer.finish(run_job(job));
            order.push((verdict.retraining, verdict.rejected));
            order.extend(trainer.take_verdicts().map(|v| (v.retraining, v.rejected)));
        }
        let indices: Vec<u64> = order.iter().map(|(i, _)| *i).collect();
        assert_eq!(indices, (1..=indices.len() as u64).collect::<Vec<_>>(), "{order:?}");
        let dropped = order.iter().filter(|(_, r)| r.as_deref().is_some_and(|r| r.starts_with("dropped"))).count();
        assert!(dropped >= 4, "snapshots 3.. were dropped while 2 ran: {order:?}");
    }

    #[test]
    fn history_fills_the_window_and_is_trained_on() {
        let building = testdata::building("B");
        let mut trainer = InSituTrainer::new(config(2, vec![8]), building, None);
        // Three days of another run's data; the window holds 3 days (+ 1 observation).
        trainer.prefill(testdata::observations("history", 0, 3 * 96));
        assert_eq!(trainer.window_len(), 3 * 96 + 1);
        // Two days of this run: the first retraining (end of day 2) trains on the history's
        // newest day (the window keeps 3 days) and the run's first day, and holds out day 2.
        let verdicts = drive(&mut trainer, 2);
        assert_eq!(verdicts.len(), 1);
        let model = Ensemble::from_bytes(&verdicts[0].model_file).unwrap();
        // The window's 289 observations: the history's newest 96 (95 transitions; none crosses
        // the run boundary) and the run's 193 (192, of which the newest 96 are held out).
        assert_eq!(model.info().data_range.unwrap().rows, 95 + 96);
    }

    #[test]
    fn no_retraining_is_started_that_would_apply_after_the_end() {
        let mut building = testdata::building("B");
        building.episode_steps = 4 * 96;
        let mut trainer = InSituTrainer::new(config(2, vec![8]), building, None);
        // Every 2 days, applying a day later: day 2's applies at step 288, day 4's would at 480.
        let verdicts = drive(&mut trainer, 4);
        assert_eq!(verdicts.iter().map(|v| v.retraining).collect::<Vec<_>>(), [1]);
        assert_eq!(trainer.pending(), 0);
    }

    #[test]
    fn models_published_over_a_model_file_never_reuse_its_version() {
        let building = testdata::building("B");
        let mut first = InSituTrainer::new(config(5, vec![16]), building.clone(), None);
        let in_use = Ensemble::from_bytes(&drive(&mut first, 3)[0].model_file).unwrap();
        // That model in use, as if from `model.path`.
        let mut trainer = InSituTrainer::new(config(5, vec![16]), building, Some(in_use));
        let verdicts = drive(&mut trainer, 3);
        let v = &verdicts[0];
        // The predictor serves the file as version 1, so the first verdict is 1 kept or 2 new.
        if v.is_new_model() {
            assert_eq!((v.version, v.parent_version), (FILE_MODEL_VERSION + 1, FILE_MODEL_VERSION));
        } else {
            assert_eq!((v.version, v.parent_version), (FILE_MODEL_VERSION, FILE_MODEL_VERSION));
        }
    }

    #[test]
    fn a_worse_model_is_not_published() {
        let building = testdata::building("B");
        // A good model in use: trained long on the same kind of data.
        let mut good = InSituTrainer::new(config(40, vec![32, 32]), building.clone(), None);
        let update = drive(&mut good, 3).remove(0);
        assert!(update.is_new_model(), "first model published");
        let in_use = Ensemble::from_bytes(&update.model_file).unwrap();
        // Candidates that cannot learn: one epoch of a one-unit network.
        let mut weak = InSituTrainer::new(config(1, vec![1]), building, Some(in_use));
        let verdicts = drive(&mut weak, 3);
        assert_eq!(verdicts.len(), 1);
        match &verdicts[0].rejected {
            Some(reason) => assert!(reason.contains("above the model in use"), "{reason}"),
            None => panic!("a worse model was published: {:?}", verdicts[0].metrics),
        }
        assert_eq!(weak.published(), 0);
    }

    #[test]
    fn retraining_is_deterministic() {
        let run = || {
            let mut t = InSituTrainer::new(config(5, vec![16]), testdata::building("B"), None);
            let v = drive(&mut t, 3).remove(0);
            assert!(v.is_new_model(), "{:?}", v.rejected);
            v.model_file
        };
        assert_eq!(run(), run());
    }
}
