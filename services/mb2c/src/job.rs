//! The main job, `mb2c run`: for a learned-model controller without a model, first collect
//! exploration data just before the controlled period (through the same services, into a
//! recording) and train the ensemble on it; then control the period; then run the rule-based
//! baseline over the same period, so that the KPIs can be read side by side.
//!
//! Every stage is an ordinary run or `mb2c train` (same code, same recordings), so each one can
//! also be done by hand: `mb2c run --controller exploration`, `mb2c train --from …`, `mb2c run`
//! with `model.path`.

use crate::launch::{self, RunOutcome, RunRequest};
use anyhow::Context;
use mb2c_control::RewardNormaliser;
use mb2c_msgs::EpisodeKpis;
use mb2c_scenario::{ControllerKind, NormaliserKind, RolloutSource, Scenario};
use mb2c_trainer::offline::OfflineConfig;
use std::path::{Path, PathBuf};

/// The runs of one job: the controlled run first, then the baseline if asked for.
#[derive(Debug)]
pub struct JobOutcome {
    /// The recording the model was trained on, when this job collected it.
    pub collected: Option<PathBuf>,
    /// The model file this job trained, if it trained one.
    pub trained_model: Option<PathBuf>,
    pub controlled: RunOutcome,
    pub baseline: Option<RunOutcome>,
}

/// Runs the job for `scenario` (already validated); `recording` names the controlled run's file.
pub fn run(scenario: &Scenario, recording: Option<PathBuf>, quiet: bool) -> anyhow::Result<JobOutcome> {
    let mut scenario = scenario.clone();
    let needs_learned_model = scenario.controller.kind.needs_model()
        && scenario.controller.rollouts == RolloutSource::Learned
        && scenario.model.path.is_none();
    let (mut collected, mut trained_model) = (None, None);
    if needs_learned_model {
        let from = if scenario.model.training_data.is_empty() {
            let collection = collection_scenario(&scenario)?;
            println!(
                "no model given: collecting {} days of exploration data ({} {}) before the controlled period",
                collection.simulator.days, collection.simulator.start, collection.simulator.year
            );
            let outcome = launch::run(&RunRequest { scenario: collection, recording: None, quiet })
                .context("collecting the training data")?;
            if let Some(why) = &outcome.aborted {
                anyhow::bail!("collecting the training data was cut short: {why}");
            }
            collected = Some(outcome.recording.clone());
            vec![outcome.recording]
        } else {
            scenario.model.training_data.clone()
        };
        let out = model_path(&scenario, &from);
        println!("training the ensemble on {} recording(s) → {}", from.len(), out.display());
        let mut config = OfflineConfig::from_model_section(&scenario.model, scenario.seed);
        if collected.is_some() {
            config.validation_days = held_out_days(scenario.model.collect_days);
        }
        crate::train::train_model(&from, &config, &out, quiet).context("training the ensemble")?;
        scenario.model.path = Some(out.clone());
        // The in-situ trainer's sliding window starts with the same data.
        if scenario.trainer.history.is_empty() {
            scenario.trainer.history = from.clone();
        }
        trained_model = Some(out);
    }

    // A fitted normaliser is fitted on the data the model learnt from, written into the scenario
    // (so the services and the recording see the numbers used); the baseline shares it.
    let fit_on = if scenario.trainer.history.is_empty() {
        scenario.model.training_data.clone()
    } else {
        scenario.trainer.history.clone()
    };
    fit_reward_normaliser(&mut scenario, &fit_on)?;
    let baseline_recording = recording.as_deref().map(baseline_path);
    let controlled = launch::run(&RunRequest { scenario: scenario.clone(), recording, quiet })?;
    let baseline = if scenario.run.baseline
        && scenario.controller.kind != ControllerKind::RuleBased
        && controlled.aborted.is_none()
    {
        let mut rule = scenario.clone();
        rule.controller.kind = ControllerKind::RuleBased;
        println!("baseline: the rule-based controller over the same period");
        Some(
            launch::run(&RunRequest { scenario: rule, recording: baseline_recording, quiet })
                .context("the rule-based baseline")?,
        )
    } else {
        None
    };
    Ok(JobOutcome { collected, trained_model, controlled, baseline })
}

/// `reward.normaliser = "fitted"` without its ranges: fits them (min-max of |PMV| and zone step
/// energy, pooled over zones) on the recordings `from` and writes them into `scenario`.
pub(crate) fn fit_reward_normaliser(scenario: &mut Scenario, from: &[PathBuf]) -> anyhow::Result<()> {
    let r = &mut scenario.reward;
    if r.normaliser != NormaliserKind::Fitted || (r.pmv_range.is_some() && r.energy_range_kwh.is_some()) {
        return Ok(());
    }
    anyhow::ensure!(
        !from.is_empty(),
        "reward.normaliser = \"fitted\" needs data to fit on: model.training_data, trainer.history, or no model.path (then the data is collected first)"
    );
    let (_, observations, _) =
        mb2c_trainer::dataset::read_observations(from).context("reading the data to fit the reward normaliser on")?;
    let fitted = RewardNormaliser::fit(&observations).context("fitting the reward normaliser")?;
    r.pmv_range = Some([fitted.pmv_abs.0, fitted.pmv_abs.1]);
    r.energy_range_kwh = Some([fitted.energy_kwh.0, fitted.energy_kwh.1]);
    println!(
        "reward normaliser fitted on {} observations: |PMV| {:?}, zone energy {:?} kWh",
        observations.len(),
        fitted.pmv_abs,
        fitted.energy_kwh
    );
    Ok(())
}

/// The exploration run that precedes `scenario`'s period: `model.collect_days` days ending the day
/// before its first day (the data a building would have recorded before MB2C took over).
pub fn collection_scenario(scenario: &Scenario) -> anyhow::Result<Scenario> {
    let (month, day) = scenario.start_month_day();
    let days = scenario.model.collect_days;
    let (year, month, day) = days_before(scenario.simulator.year, month, day, days);
    let mut collection = scenario.clone();
    collection.name = format!("{}-collect", scenario.name);
    collection.controller.kind = ControllerKind::Exploration;
    collection.simulator.year = year;
    collection.simulator.start = format!("{month:02}-{day:02}");
    collection.simulator.days = days;
    collection.run.baseline = false;
    // The data comes before any fitted normaliser exists: its own KPIs use the default one.
    if collection.reward.normaliser == NormaliserKind::Fitted && collection.reward.pmv_range.is_none() {
        collection.reward.normaliser = NormaliserKind::Default;
        collection.reward.energy_range_kwh = None;
    }
    // Through the file format, so that the derived scenario is validated like any other.
    Ok(Scenario::from_toml(&collection.to_toml(), "the data-collection scenario")?)
}

/// Newest days of collected data held out for the accuracy report: two, or none when fewer than
/// ten days were collected (a short collection is for tests and quick looks; every day trains).
pub(crate) fn held_out_days(collect_days: u32) -> u32 {
    if collect_days >= 10 { 2 } else { 0 }
}

/// `year-month-day` minus `days` days in the 365-day calendar of TMY weather (no 29 February).
fn days_before(year: i32, month: u32, day: u32, days: u32) -> (i32, u32, u32) {
    const DAYS: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let day_of_year = DAYS[..(month - 1) as usize].iter().sum::<u32>() + day - 1;
    let total = i64::from(year) * 365 + i64::from(day_of_year) - i64::from(days);
    let (year, mut rest) = (total.div_euclid(365) as i32, total.rem_euclid(365) as u32);
    let mut month = 1;
    for length in DAYS {
        if rest < length {
            break;
        }
        rest -= length;
        month += 1;
    }
    (year, month, rest + 1)
}

/// `<model.dir>/<stem of the first recording>[+N].M<members>.enn`: named after its data, so that
/// the model of a recording is easy to find.
pub(crate) fn model_path(scenario: &Scenario, from: &[PathBuf]) -> PathBuf {
    let stem = from.first().and_then(|p| p.file_stem()).map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let more = if from.len() > 1 { format!("+{}", from.len() - 1) } else { String::new() };
    scenario.model.dir.join(format!("{stem}{more}.M{}.enn", scenario.model.members))
}

/// `run.mcap` → `run.baseline.mcap`.
fn baseline_path(recording: &Path) -> PathBuf {
    let stem = recording.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    recording.with_file_name(format!("{stem}.baseline.mcap"))
}

/// The controlled run's HVAC electricity and heating + cooling energy relative to the
/// baseline's (negative = less), and both violation rates, as one line.
pub fn compare(controlled: &EpisodeKpis, baseline: &EpisodeKpis) -> String {
    let relative = |a: f64, b: f64| if b.abs() > 0.0 { 100.0 * (a - b) / b } else { f64::NAN };
    let thermal = |k: &EpisodeKpis| k.building.heating_kwh + k.building.cooling_kwh;
    format!(
        "vs rule-based: HVAC electricity {:+.2} %, heating + cooling energy {:+.2} %, violation rate {:.2} % (rule-based {:.2} %), reward {:.2} (rule-based {:.2})",
        relative(controlled.hvac_electricity_kwh, baseline.hvac_electricity_kwh),
        relative(thermal(controlled), thermal(baseline)),
        100.0 * controlled.building.violation_rate,
        100.0 * baseline.building.violation_rate,
        controlled.reward,
        baseline.reward,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn days_before_crosses_months_and_years() {
        assert_eq!(days_before(1991, 1, 1, 60), (1990, 11, 2));
        assert_eq!(days_before(1991, 1, 1, 61), (1990, 11, 1));
        assert_eq!(days_before(1991, 7, 1, 61), (1991, 5, 1));
        assert_eq!(days_before(1991, 3, 1, 1), (1991, 2, 28));
        assert_eq!(days_before(1991, 3, 10, 0), (1991, 3, 10));
        assert_eq!(days_before(1991, 1, 1, 365), (1990, 1, 1));
    }

    #[test]
    fn the_collection_ends_the_day_before_the_controlled_period() {
        let scenario = Scenario::default();
        let c = collection_scenario(&scenario).unwrap();
        assert_eq!(c.controller.kind, ControllerKind::Exploration);
        assert_eq!((c.simulator.year, c.simulator.start.as_str(), c.simulator.days), (1990, "11-02", 60));
        assert_eq!(c.simulator.weather, scenario.simulator.weather);
        assert_ne!(launch::run_id(&c), launch::run_id(&scenario));
    }

    #[test]
    fn file_names() {
        assert_eq!(baseline_path(Path::new("out/run.mcap")), Path::new("out/run.baseline.mcap"));
        let s = Scenario::default();
        assert_eq!(model_path(&s, &[PathBuf::from("recordings/a.mcap")]), Path::new("models/a.M5.enn"));
        assert_eq!(
            model_path(&s, &[PathBuf::from("recordings/a.mcap"), PathBuf::from("b.mcap")]),
            Path::new("models/a+1.M5.enn")
        );
    }
}
