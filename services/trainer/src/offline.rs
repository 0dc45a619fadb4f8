//! Offline training: the newest days held out, the rest trained on (with the model's own seeded
//! 80/20 validation split), then the held-out days evaluated one step and `horizon` steps ahead.

use crate::dataset::{RecordedData, Transitions};
use crate::evaluate::{Combination, Evaluation, evaluate};
use mb2c_model::{AdamConfig, Ensemble, EnsembleMode, TrainConfig, TrainError, TrainProgress, WeightingConfig, train};
use mb2c_scenario::{ModelSection, Weighting};
use std::fmt::Write as _;

/// Everything offline training needs besides the data.
#[derive(Debug, Clone, PartialEq)]
pub struct OfflineConfig {
    pub train: TrainConfig,
    pub weighting: WeightingConfig,
    /// The newest days of the data, never trained on, for the held-out evaluation.
    pub validation_days: u32,
    pub horizon: usize,
}

impl OfflineConfig {
    /// The scenario's `[model]` section (defaults: the paper's M = 5, 2 × 200, 40 epochs, batch
    /// 512, lr 1e-3, 80/20, with at least `min_steps` Adam steps and the two-step loss). One
    /// member means the single-network baseline.
    pub fn from_model_section(model: &ModelSection, seed: u64) -> Self {
        let mode = if model.members == 1 {
            EnsembleMode::SingleNetwork
        } else {
            match model.weighting {
                Weighting::Weighted => EnsembleMode::Weighted,
                Weighting::Uniform => EnsembleMode::Uniform,
            }
        };
        Self {
            train: TrainConfig {
                members: model.members,
                hidden: model.hidden.clone(),
                adam: AdamConfig { learning_rate: model.learning_rate as f32, ..AdamConfig::default() },
                batch_size: model.batch_size,
                epochs: model.epochs,
                min_steps: model.min_steps,
                validation_fraction: model.validation_fraction,
                seed,
                early_stopping: None,
                mode,
                rollout_steps: model.rollout_steps,
                bootstrap: model.bootstrap,
            },
            weighting: WeightingConfig { history: model.weight_history, discount: model.weight_discount },
            validation_days: 2,
            horizon: mb2c_scenario::DEFAULT_HORIZON,
        }
    }
}

/// Why offline training failed.
#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    #[error(
        "{rows} transitions leave none to train on after holding out the newest {held_out} ({days} days); use fewer --validation-days or more data"
    )]
    NothingToTrain { rows: usize, held_out: usize, days: u32 },
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error("evaluating on the held-out days: {0}")]
    Evaluate(#[from] mb2c_model::ShapeError),
}

/// The trained ensemble and what it was measured at.
#[derive(Debug)]
pub struct OfflineOutcome {
    pub ensemble: Ensemble,
    pub train_rows: usize,
    pub held_out_rows: usize,
    /// None when no day was held out.
    pub held_out: Option<Evaluation>,
}

/// The data's newest `days` held out: (train part, held-out part).
pub fn hold_out_days(data: &RecordedData, days: u32) -> (Transitions, Transitions) {
    let rows = (u64::from(days) * data.building.steps_per_day()) as usize;
    data.transitions.split_last(rows)
}

/// Trains on all but the newest days and evaluates on those (see the module docs).
pub fn train_offline(
    data: &RecordedData,
    config: &OfflineConfig,
    progress: &(dyn Fn(&TrainProgress) + Sync),
) -> Result<OfflineOutcome, OfflineError> {
    let (training, held_out) = hold_out_days(data, config.validation_days);
    if training.is_empty() {
        return Err(OfflineError::NothingToTrain {
            rows: data.transitions.len(),
            held_out: held_out.len(),
            days: config.validation_days,
        });
    }
    let mut ensemble = train(&training.data, &config.train, progress)?;
    let evaluation = if held_out.is_empty() {
        None
    } else {
        let combination = Combination::for_mode(ensemble.mode(), config.weighting);
        Some(evaluate(&mut ensemble, &held_out, config.horizon, combination)?)
    };
    // Predictions start from uniform weights; the predictor sets its own.
    let m = ensemble.member_count();
    ensemble.set_member_weights(&vec![1.0; m])?;
    Ok(OfflineOutcome { ensemble, train_rows: training.len(), held_out_rows: held_out.len(), held_out: evaluation })
}

/// The validation tables `mb2c train` prints: RMSE per state variable for every member and the
/// (uniformly averaged) ensemble on the random validation split, in each variable's own units,
/// then the held-out days' one-step and rollout errors.
pub fn format_report(outcome: &OfflineOutcome) -> String {
    let mut out = String::new();
    let info = outcome.ensemble.info();
    if let Some(metrics) = &info.metrics {
        let _ = writeln!(out, "validation split ({} rows): RMSE per state variable, own units", metrics.rows);
        let _ = write!(out, "{:<36}", "variable");
        for i in 0..metrics.members.len() {
            let _ = write!(out, " {:>9}", format!("member{i}"));
        }
        let _ = writeln!(out, " {:>9}", "ensemble");
        for (j, name) in metrics.state_names.iter().enumerate() {
            let _ = write!(out, "{name:<36}");
            for m in &metrics.members {
                let _ = write!(out, " {:>9.4}", m.errors.mse[j].sqrt());
            }
            let _ = writeln!(out, " {:>9.4}", metrics.ensemble.mse[j].sqrt());
        }
        let _ = write!(out, "{:<36}", "loss (normalised, ½‖·‖²)");
        for m in &metrics.members {
            let _ = write!(out, " {:>9.4}", m.validation_loss);
        }
        let _ = writeln!(out, " {:>9.4}", metrics.ensemble_loss);
    }
    match &outcome.held_out {
        Some(e) => {
            let _ = writeln!(
                out,
                "held-out newest days ({} rows, never trained on), {:?} ensemble, RMSE:",
                e.rows,
                outcome.ensemble.mode()
            );
            let _ = writeln!(out, "{:<28} {:>14} {:>10} {:>12}", "", "temperature °C", "PMV", "energy kWh");
            for (label, g) in [
                ("one step".to_string(), e.one_step),
                (format!("{}-step rollout, at step {}", e.horizon, e.horizon), e.rollout_final),
                (format!("{}-step rollout, mean", e.horizon), e.rollout_mean),
            ] {
                let _ = writeln!(out, "{label:<28} {:>14.4} {:>10.4} {:>12.4}", g.temperature_c, g.pmv, g.energy_kwh);
            }
            let _ = writeln!(out, "({} rollouts)", e.rollouts);
        }
        None => {
            let _ = writeln!(out, "no held-out days (--validation-days 0)");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::assemble;
    use crate::testdata;

    fn recorded(days: u64) -> RecordedData {
        let building = testdata::building("B");
        let obs = testdata::observations("r", 0, days * 96);
        let (transitions, skipped) = assemble(&building, &obs);
        RecordedData { building, transitions, skipped, files: Vec::new() }
    }

    fn small(epochs: usize) -> OfflineConfig {
        let model = ModelSection {
            members: 2,
            hidden: vec![32, 32],
            epochs,
            batch_size: 64,
            min_steps: 0,
            ..ModelSection::default()
        };
        let mut config = OfflineConfig::from_model_section(&model, 3);
        config.validation_days = 1;
        config
    }

    /// RMSE of "nothing changes" (s' = s) on the held-out zone temperatures.
    fn persistence_temperature_rmse(held: &Transitions) -> f64 {
        let (mut sse, mut n) = (0.0, 0.0);
        for r in 0..held.len() {
            for z in 0..testdata::ZONES {
                let j = z * 5;
                sse += (held.data.next_state(r)[j] as f64 - held.data.state(r)[j] as f64).powi(2);
                n += 1.0;
            }
        }
        (sse / n).sqrt()
    }

    #[test]
    fn the_scenario_bounds_min_steps_as_the_model_library_does() {
        assert_eq!(mb2c_scenario::limits::MAX_MIN_STEPS, mb2c_model::MAX_MIN_STEPS);
        let config = OfflineConfig::from_model_section(&ModelSection::default(), 1);
        assert_eq!(config.train.min_steps, mb2c_scenario::DEFAULT_MIN_STEPS);
    }

    #[test]
    fn training_lowers_the_error_on_held_out_days() {
        let data = recorded(6);
        let brief = train_offline(&data, &small(1), &|_| {}).unwrap();
        let long = train_offline(&data, &small(40), &|_| {}).unwrap();
        assert_eq!((long.train_rows, long.held_out_rows), (5 * 96, 96));
        let (b, l) = (brief.held_out.clone().unwrap(), long.held_out.clone().unwrap());
        let (_, held) = hold_out_days(&data, 1);
        let persistence = persistence_temperature_rmse(&held);
        assert!(l.one_step.temperature_c < 0.5 * b.one_step.temperature_c, "{:?} vs {:?}", l.one_step, b.one_step);
        assert!(l.one_step.temperature_c < 0.5 * persistence, "{:?} vs persistence {persistence}", l.one_step);
        assert!(l.rollout_final.temperature_c < b.rollout_final.temperature_c, "{l:?} vs {b:?}");
        assert_eq!(l.rows, 96);
        assert_eq!(l.rollouts, 96 - 20 + 1);
        let (vb, vl) =
            (brief.ensemble.info().metrics.as_ref().unwrap(), long.ensemble.info().metrics.as_ref().unwrap());
        assert!(vl.ensemble_loss < vb.ensemble_loss);
        // The report names every member and the held-out part.
        let report = format_report(&long);
        assert!(report.contains("member1") && report.contains("20-step rollout"), "{report}");
        // The model file keeps the training range: the held-out day is not in it.
        let range = long.ensemble.info().data_range.unwrap();
        assert_eq!((range.rows, range.last_step), (5 * 96, 5 * 96 - 1));
    }

    #[test]
    fn holding_out_everything_is_a_clear_error() {
        let data = recorded(1);
        let mut config = small(1);
        config.validation_days = 2;
        let err = train_offline(&data, &config, &|_| {}).unwrap_err().to_string();
        assert!(err.contains("--validation-days"), "{err}");
    }
}
