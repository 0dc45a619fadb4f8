//! `mb2c compare`: the paper's comparison of controllers, each a full run through the services.
//!
//! For every site and month: collect `model.collect_days` of exploration data just before the
//! month (once), train the ensemble (M = 5) and the single network (M = 1) on it (once each),
//! then control the month with every configuration and tabulate the KPIs against the rule-based
//! baseline. The configurations are scenario edits of one base scenario, so each can be re-run
//! alone with `mb2c run` and the scenario recorded in its MCAP file.

use crate::launch::{self, RunRequest};
use anyhow::Context;
use mb2c_msgs::EpisodeKpis;
use mb2c_scenario::{ControllerKind, Objective, RolloutSource, Scenario};
use mb2c_trainer::offline::OfflineConfig;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One of the paper's configurations (Section "Baselines").
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Config {
    RuleBased,
    /// Single network + random shooting.
    MbDnnRs,
    MbEnnRs,
    MbEnnCem,
    /// MB2C.
    MbEnnMppi,
    /// MPPI over cloned embedded-simulator states (perfect model).
    GtMppi,
    /// MB-ENN-MPPI on the comfort-band objective: |PMV| up to [`BAND_TOLERANCE`] free, the
    /// paper's slope beyond it (not in the paper).
    MbEnnMppiBand,
    /// Model-free: a PPO policy trained (in process, `ppo_train`'s defaults: 10⁶ steps) in the
    /// days before the month, then run through the services like every other controller.
    Ppo,
}

/// |PMV| the band variant leaves free: 0.2 below the 0.7 comfort limit, a margin for model error.
pub const BAND_TOLERANCE: f64 = 0.5;

impl Config {
    pub const ALL: [Config; 6] =
        [Config::RuleBased, Config::MbDnnRs, Config::MbEnnRs, Config::MbEnnCem, Config::MbEnnMppi, Config::GtMppi];

    /// Whether the configuration runs over the models trained for its month.
    pub fn needs_trained_models(self) -> bool {
        !matches!(self, Config::RuleBased | Config::GtMppi | Config::Ppo)
    }

    pub fn name(self) -> &'static str {
        match self {
            Config::RuleBased => "rule-based",
            Config::MbDnnRs => "MB-DNN-RS",
            Config::MbEnnRs => "MB-ENN-RS",
            Config::MbEnnCem => "MB-ENN-CEM",
            Config::MbEnnMppi => "MB-ENN-MPPI",
            Config::GtMppi => "GT-MPPI",
            Config::MbEnnMppiBand => "MB-ENN-MPPI-band",
            Config::Ppo => "PPO",
        }
    }

    /// `base` set up for this configuration, with the trained models of its site and month (and
    /// the data they were trained on, which starts the in-situ trainer's window).
    /// Every sampling planner gets the base's rollout budget per decision
    /// ([`mb2c_scenario::ControllerSection::switch_kind`]): RS all of it in one batch, CEM split
    /// over its iterations with the best 10 % as elites, so the comparison is between planners,
    /// not between amounts of computation.
    pub fn scenario(self, base: &Scenario, models: &TrainedModels) -> Scenario {
        let mut s = base.clone();
        s.name = format!("{}-{}", base.name, self.name().to_ascii_lowercase());
        s.run.baseline = false;
        let c = &mut s.controller;
        c.rollouts = RolloutSource::Learned;
        s.model.path = Some(models.ensemble.clone());
        s.trainer.history = models.training_data.clone();
        match self {
            Config::RuleBased => {
                c.kind = ControllerKind::RuleBased;
                s.model.path = None;
            }
            Config::MbDnnRs => {
                c.switch_kind(ControllerKind::RandomShooting);
                s.model.path = Some(models.single.clone());
                s.model.members = 1;
            }
            Config::MbEnnRs => c.switch_kind(ControllerKind::RandomShooting),
            Config::MbEnnCem => c.switch_kind(ControllerKind::Cem),
            Config::MbEnnMppi => c.switch_kind(ControllerKind::Mppi),
            Config::GtMppi => {
                c.switch_kind(ControllerKind::Mppi);
                c.rollouts = RolloutSource::GroundTruth;
                s.model.path = None;
            }
            Config::MbEnnMppiBand => {
                c.switch_kind(ControllerKind::Mppi);
                s.reward.objective = Objective::Band;
                s.reward.band = BAND_TOLERANCE;
                s.reward.steepness = 1.0;
            }
            Config::Ppo => {
                c.kind = ControllerKind::Ppo;
                c.policy = models.policy.clone();
                s.model.path = None;
            }
        }
        s
    }
}

/// The models of one site and month, and the recordings they were trained on.
#[derive(Debug, Clone, Default)]
pub struct TrainedModels {
    /// M = `model.members`.
    pub ensemble: PathBuf,
    /// M = 1 (MB-DNN).
    pub single: PathBuf,
    pub training_data: Vec<PathBuf>,
    /// The PPO policy of the site and month (when PPO is compared).
    pub policy: Option<PathBuf>,
}

/// What to compare.
#[derive(Debug, Clone)]
pub struct CompareRequest {
    pub base: Scenario,
    pub sites: Vec<String>,
    pub months: Vec<u32>,
    /// Days per month run (the whole month if `None`).
    pub days: Option<u32>,
    pub configs: Vec<Config>,
    pub quiet: bool,
}

/// One configuration's run.
#[derive(Debug, Clone)]
pub struct Row {
    pub site: String,
    pub month: u32,
    pub config: Config,
    pub run_id: String,
    pub recording: PathBuf,
    pub kpis: EpisodeKpis,
    pub zone_names: Vec<String>,
    pub wall_s: f64,
}

/// A case of the sweep that did not finish: which, and why.
#[derive(Debug, Clone)]
pub struct Failure {
    pub site: String,
    pub month: u32,
    /// The configuration, or the stage every learned configuration of the month needs
    /// ("collecting and training").
    pub case: String,
    pub error: String,
}

/// What a sweep produced so far: every finished row and every failed case, in order.
#[derive(Debug, Clone, Default)]
pub struct Sweep {
    pub rows: Vec<Row>,
    pub failures: Vec<Failure>,
}

/// The case [`run`] just finished, for progress output.
#[derive(Debug, Clone, Copy)]
pub enum Finished<'a> {
    Row(&'a Row),
    Failed(&'a Failure),
}

/// Runs every (site, month, configuration) in that order. A case that fails is reported (in
/// the result and to `on_case`) and the sweep goes on with the others; a month whose models
/// cannot be made fails its learned configurations only. `on_case` sees the sweep after every
/// case, so that a caller can write what finished as it goes. Only a termination signal (or a
/// request that cannot be run at all) ends the sweep early.
pub fn run(request: &CompareRequest, mut on_case: impl FnMut(Finished<'_>, &Sweep)) -> anyhow::Result<Sweep> {
    for &month in &request.months {
        anyhow::ensure!((1..=12).contains(&month), "month {month} is not within 1..=12");
    }
    let mut sweep = Sweep::default();
    let fail = |sweep: &mut Sweep,
                on_case: &mut dyn FnMut(Finished<'_>, &Sweep),
                site: &str,
                month: u32,
                case: &str,
                error: anyhow::Error| {
        let failure = Failure { site: site.to_string(), month, case: case.to_string(), error: format!("{error:#}") };
        sweep.failures.push(failure);
        on_case(Finished::Failed(sweep.failures.last().expect("just pushed")), sweep);
    };
    'sweep: for site in &request.sites {
        for &month in &request.months {
            let base = match month_scenario(request, site, month) {
                Ok(base) => base,
                Err(e) => {
                    fail(&mut sweep, &mut on_case, site, month, "every configuration", e);
                    continue;
                }
            };
            let fitted = base.reward.normaliser == mb2c_scenario::NormaliserKind::Fitted;
            let learned = request.configs.iter().any(|c| c.needs_trained_models());
            let mut base = base;
            let models = if learned || fitted {
                train_models(&base, request.quiet)
                    .and_then(|models| {
                        crate::job::fit_reward_normaliser(&mut base, &models.training_data).map(|()| models)
                    })
                    .map_err(|e| format!("{e:#}"))
            } else {
                Ok(TrainedModels::default())
            };
            if let Err(why) = &models {
                fail(&mut sweep, &mut on_case, site, month, "collecting and training", anyhow::anyhow!("{why}"));
                if fitted {
                    // Every configuration's KPIs use the fitted normaliser: none can run.
                    continue;
                }
            }
            let policy = if request.configs.contains(&Config::Ppo) {
                let policy = base.model.dir.join(format!("{}.ppo", launch::run_id(&base)));
                println!("{site} month {month:02}: training PPO → {}", policy.display());
                let trained = std::fs::create_dir_all(&base.model.dir).map_err(anyhow::Error::from).and_then(|()| {
                    crate::ppo_train::train(&base, &crate::ppo_train::PpoRun::default(), &policy, request.quiet, |_| {})
                });
                match trained {
                    Ok(_) => Some(policy),
                    Err(e) => {
                        fail(&mut sweep, &mut on_case, site, month, Config::Ppo.name(), e.context("training PPO"));
                        None
                    }
                }
            } else {
                None
            };
            for &config in &request.configs {
                if mb2c_bus::termination_requested() {
                    break 'sweep;
                }
                let models = match (&models, config.needs_trained_models()) {
                    (Ok(models), _) => models,
                    (Err(_), false) => &TrainedModels::default(),
                    (Err(why), true) => {
                        fail(&mut sweep, &mut on_case, site, month, config.name(), anyhow::anyhow!("no models: {why}"));
                        continue;
                    }
                };
                let with_policy;
                let models = if config == Config::Ppo {
                    // A failed PPO training is reported above, once.
                    let Some(policy) = &policy else { continue };
                    with_policy = TrainedModels { policy: Some(policy.clone()), ..models.clone() };
                    &with_policy
                } else {
                    models
                };
                match run_case(request, &base, config, models, site, month) {
                    Ok(row) => {
                        sweep.rows.push(row);
                        on_case(Finished::Row(sweep.rows.last().expect("just pushed")), &sweep);
                    }
                    Err(e) => fail(&mut sweep, &mut on_case, site, month, config.name(), e),
                }
            }
        }
    }
    Ok(sweep)
}

/// The base scenario of one site and month.
fn month_scenario(request: &CompareRequest, site: &str, month: u32) -> anyhow::Result<Scenario> {
    const DAYS: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let mut base = request.base.clone();
    base.name = format!("{}-{}-m{month:02}", request.base.name, crate::names::site_label(site));
    base.simulator.weather = site.to_string();
    base.simulator.start = format!("{month:02}-01");
    base.simulator.days = request.days.unwrap_or(DAYS[(month - 1) as usize]);
    Ok(Scenario::from_toml(&base.to_toml(), "the comparison's base scenario")?)
}

/// One configuration's run over one site and month.
fn run_case(
    request: &CompareRequest,
    base: &Scenario,
    config: Config,
    models: &TrainedModels,
    site: &str,
    month: u32,
) -> anyhow::Result<Row> {
    let scenario = config.scenario(base, models);
    println!("{site} month {month:02}: {} ({})", config.name(), launch::run_id(&scenario));
    let started = std::time::Instant::now();
    let outcome = launch::run(&RunRequest { scenario, recording: None, quiet: request.quiet })?;
    if let Some(why) = &outcome.aborted {
        anyhow::bail!("cut short: {why}");
    }
    Ok(Row {
        site: site.to_string(),
        month,
        config,
        run_id: outcome.run_id,
        recording: outcome.recording,
        kpis: outcome.kpis,
        zone_names: outcome.zone_names,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Markdown list of the failed cases (empty when none failed).
pub fn failure_list(failures: &[Failure]) -> String {
    let mut out = String::new();
    if failures.is_empty() {
        return out;
    }
    let _ = writeln!(out, "\n{} case(s) failed:\n", failures.len());
    for f in failures {
        // One line per case: the error's own line breaks would break the list.
        let _ = writeln!(out, "- {} month {:02}, {}: {}", f.site, f.month, f.case, f.error.replace('\n', " "));
    }
    out
}

/// Collects the exploration data before `base`'s period and trains M = model.members and M = 1.
fn train_models(base: &Scenario, quiet: bool) -> anyhow::Result<TrainedModels> {
    train_models_in(base, None, quiet)
}

/// Whether [`train_models_in`] would reuse the data and models in `dir`.
pub fn trained_models_exist(base: &Scenario, dir: &Path) -> bool {
    let data = dir.join("collect.mcap");
    data.exists() && model_paths(base, dir, std::slice::from_ref(&data)).iter().all(|(_, m)| has_current_layout(m))
}

/// The M = model.members and M = 1 model files of `from` in `dir`.
fn model_paths(base: &Scenario, dir: &Path, from: &[PathBuf]) -> Vec<(usize, PathBuf)> {
    [base.model.members, 1]
        .into_iter()
        .map(|members| {
            let model = mb2c_scenario::ModelSection { members, dir: dir.to_path_buf(), ..base.model.clone() };
            (members, crate::job::model_path(&Scenario { model, ..base.clone() }, from))
        })
        .collect()
}

/// Whether the model file at `path` exists and has this build's inputs: a cache of models an
/// older mb2c trained (before the time of day, say) is trained again on its data.
fn has_current_layout(path: &Path) -> bool {
    mb2c_model::Ensemble::load(path).is_ok_and(|model| model.names().is_current_layout())
}

/// [`train_models`] with fixed file names in `dir` (`collect.mcap`, `collect.M<m>.enn`): the
/// data is reused when it exists, each model when it exists with this build's inputs, so a sweep
/// that is re-run does not collect and train again. Files are written under temporary names and
/// renamed when complete, so an interrupted run leaves none that looks finished.
pub fn train_models_in(base: &Scenario, dir: Option<&Path>, quiet: bool) -> anyhow::Result<TrainedModels> {
    let collection = crate::job::collection_scenario(base)?;
    let model_dir = dir.map_or_else(|| base.model.dir.clone(), Path::to_path_buf);
    let recording = dir.map(|d| d.join("collect.mcap"));
    let data = match &recording {
        Some(r) if r.exists() => r.clone(),
        _ => {
            let partial = recording.as_ref().map(|r| r.with_extension("partial.mcap"));
            let outcome = launch::run(&RunRequest { scenario: collection, recording: partial.clone(), quiet })
                .context("collecting the training data")?;
            if let Some(why) = &outcome.aborted {
                anyhow::bail!("collecting the training data was cut short: {why}");
            }
            match (&partial, &recording) {
                (Some(p), Some(r)) => {
                    std::fs::rename(p, r)
                        .with_context(|| format!("cannot rename {} to {}", p.display(), r.display()))?;
                    r.clone()
                }
                _ => outcome.recording,
            }
        }
    };
    let from = vec![data];
    let mut paths = Vec::new();
    for (members, out) in model_paths(base, &model_dir, &from) {
        if dir.is_none() || !has_current_layout(&out) {
            let model = mb2c_scenario::ModelSection { members, dir: model_dir.clone(), ..base.model.clone() };
            let mut config = OfflineConfig::from_model_section(&model, base.seed);
            config.validation_days = crate::job::held_out_days(base.model.collect_days);
            let tmp = out.with_extension("partial.enn");
            crate::train::train_model(&from, &config, &tmp, quiet)?;
            std::fs::rename(&tmp, &out)
                .with_context(|| format!("cannot rename {} to {}", tmp.display(), out.display()))?;
        }
        paths.push(out);
    }
    Ok(TrainedModels { ensemble: paths[0].clone(), single: paths[1].clone(), training_data: from, policy: None })
}

/// Markdown: per site and month, one line per configuration with the energy relative to the
/// rule-based run of the same month.
pub fn summary_table(rows: &[Row]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| site | month | configuration | HVAC el. kWh | Δ vs rule-based | heat+cool kWh | Δ vs rule-based | PMV mean | PMV std | viol. % | reward | fallback steps | wall s |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let thermal = |k: &EpisodeKpis| k.building.heating_kwh + k.building.cooling_kwh;
    for row in rows {
        let baseline =
            rows.iter().find(|r| r.site == row.site && r.month == row.month && r.config == Config::RuleBased);
        let delta = |f: &dyn Fn(&EpisodeKpis) -> f64| {
            baseline.map_or_else(
                || "–".to_string(),
                |b| format!("{:+.2} %", 100.0 * (f(&row.kpis) - f(&b.kpis)) / f(&b.kpis)),
            )
        };
        let k = &row.kpis;
        let _ = writeln!(
            out,
            "| {} | {:02} | {} | {:.1} | {} | {:.1} | {} | {:.3} | {:.3} | {:.2} | {:.2} | {} | {:.0} |",
            row.site,
            row.month,
            row.config.name(),
            k.hvac_electricity_kwh,
            delta(&|k| k.hvac_electricity_kwh),
            thermal(k),
            delta(&thermal),
            k.building.pmv_mean,
            k.building.pmv_std,
            100.0 * k.building.violation_rate,
            k.reward,
            k.fallback_steps,
            row.wall_s
        );
    }
    out
}

/// One report of a site and month: `<site>-m<MM>`, its recordings with MB-ENN-MPPI's first,
/// their labels, the rule-based run's index.
pub type ReportGroup = (String, Vec<PathBuf>, Vec<String>, Option<usize>);

/// One report per site and month.
pub fn report_groups(rows: &[Row]) -> Vec<ReportGroup> {
    let mut groups: Vec<(&str, u32)> = rows.iter().map(|r| (r.site.as_str(), r.month)).collect();
    groups.dedup();
    groups
        .into_iter()
        .map(|(site, month)| {
            let mut group: Vec<&Row> = rows.iter().filter(|r| r.site == site && r.month == month).collect();
            // MB2C first: the report shows the first run in detail.
            group.sort_by_key(|r| r.config != Config::MbEnnMppi);
            let site_name: String = site.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
            let baseline = group.iter().position(|r| r.config == Config::RuleBased);
            (
                format!("{site_name}-m{month:02}"),
                group.iter().map(|r| r.recording.clone()).collect(),
                group.iter().map(|r| r.config.name().to_string()).collect(),
                baseline,
            )
        })
        .collect()
}

/// The per-zone KPI tables (the `mb2c run` table) of each site and month.
pub fn zone_tables(rows: &[Row]) -> String {
    let mut out = String::new();
    let mut groups: Vec<(&str, u32)> = rows.iter().map(|r| (r.site.as_str(), r.month)).collect();
    groups.dedup();
    for (site, month) in groups {
        let group: Vec<&Row> = rows.iter().filter(|r| r.site == site && r.month == month).collect();
        let runs: Vec<(&str, &EpisodeKpis)> = group.iter().map(|r| (r.config.name(), &r.kpis)).collect();
        let names = &group[0].zone_names;
        let _ = writeln!(out, "\n{site}, month {month:02}:\n```");
        out.push_str(&mb2c_control::kpi::format_table_named(&runs, names));
        let _ = writeln!(out, "```");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cached_model_without_the_time_of_day_is_not_reused() {
        let dir = std::env::temp_dir().join(format!("mb2c-cache-layout-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let current = mb2c_testkit::random_ensemble(3, &[8], 2, 1);
        current.save(&dir.join("current.enn")).unwrap();
        assert!(has_current_layout(&dir.join("current.enn")));
        let mut names = current.names().clone();
        names.environment.retain(|n| !mb2c_msgs::CLOCK_VARIABLES.contains(&n.as_str()));
        let (shape, norm, members) = mb2c_testkit::random_members(&names, &[8], 2, 1);
        let info = current.info().clone();
        let old =
            mb2c_model::Ensemble::new(names, shape, norm, members, mb2c_model::EnsembleMode::Weighted, info).unwrap();
        old.save(&dir.join("old.enn")).unwrap();
        assert!(!has_current_layout(&dir.join("old.enn")), "trained again, not loaded into a failing run");
        assert!(!has_current_layout(&dir.join("absent.enn")));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn one_report_per_site_and_month_with_mb2c_first_and_rule_based_as_baseline() {
        let row = |site: &str, month, config: Config| Row {
            site: site.into(),
            month,
            config,
            run_id: String::new(),
            recording: PathBuf::from(format!("{site}-{month}-{}.mcap", config.name())),
            kpis: EpisodeKpis::default(),
            zone_names: Vec::new(),
            wall_s: 0.0,
        };
        let rows = [
            row("chicago", 1, Config::RuleBased),
            row("chicago", 1, Config::MbDnnRs),
            row("chicago", 1, Config::MbEnnMppi),
            row("data/x y.epw", 7, Config::MbEnnRs),
        ];
        let groups = report_groups(&rows);
        assert_eq!(groups.len(), 2);
        let (name, recordings, labels, baseline) = &groups[0];
        assert_eq!(name, "chicago-m01");
        assert_eq!(labels, &["MB-ENN-MPPI", "rule-based", "MB-DNN-RS"]);
        assert_eq!(recordings[0], PathBuf::from("chicago-1-MB-ENN-MPPI.mcap"));
        assert_eq!(*baseline, Some(1));
        assert_eq!((groups[1].0.as_str(), groups[1].3), ("data_x_y_epw-m07", None));
    }

    #[test]
    fn configurations_are_the_papers() {
        let base = Scenario::default();
        let (e, s) = (PathBuf::from("e.enn"), PathBuf::from("s.enn"));
        let data = vec![PathBuf::from("collect.mcap")];
        let models = TrainedModels {
            ensemble: e.clone(),
            single: s.clone(),
            training_data: data.clone(),
            policy: Some("p.ppo".into()),
        };
        let kinds: Vec<_> = Config::ALL.iter().map(|c| c.scenario(&base, &models)).collect();
        assert_eq!(kinds[0].controller.kind, ControllerKind::RuleBased);
        assert_eq!(
            (kinds[1].controller.kind, kinds[1].model.path.as_ref()),
            (ControllerKind::RandomShooting, Some(&s))
        );
        assert_eq!(
            (kinds[2].controller.kind, kinds[2].model.path.as_ref()),
            (ControllerKind::RandomShooting, Some(&e))
        );
        let cem = &kinds[3].controller;
        assert_eq!(cem.kind, ControllerKind::Cem);
        let budget = base.controller.rollout_budget();
        assert_eq!(cem.samples * cem.cem.iterations as usize, budget, "equal rollout budget");
        assert!(kinds[1..3].iter().all(|k| k.controller.samples == budget), "RS: the whole budget at once");
        assert!(cem.cem.elites <= cem.samples);
        assert_eq!(kinds[4].controller.kind, ControllerKind::Mppi);
        assert_eq!((kinds[5].controller.rollouts, kinds[5].model.path.as_ref()), (RolloutSource::GroundTruth, None));
        // The learned configurations' in-situ trainers start from the models' training data.
        assert!(kinds[1..5].iter().all(|k| k.trainer.history == data));
        let band = Config::MbEnnMppiBand.scenario(&base, &models);
        assert_eq!((band.controller.kind, band.reward.comfort_band()), (ControllerKind::Mppi, (BAND_TOLERANCE, 1.0)));
        let ppo = Config::Ppo.scenario(&base, &models);
        assert_eq!(
            (ppo.controller.kind, ppo.controller.policy.as_deref(), ppo.model.path.as_ref()),
            (ControllerKind::Ppo, Some("p.ppo".as_ref()), None)
        );
        for s in &kinds {
            Scenario::from_toml(&s.to_toml(), "<test>").unwrap();
        }
    }
}
