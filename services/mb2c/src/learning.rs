//! `mb2c learning-curve`: evaluation reward and KPIs against the environment steps of data each
//! method used, on fixed evaluation months (the paper's convergence figure).
//!
//! - rule-based: one run of the evaluation month (a line);
//! - PPO: trained in the days before the month, evaluated untrained (0 steps) and every
//!   `evaluate_every` steps;
//! - MB-ENN-MPPI and MB-DNN-RS: for each amount of data (7 … 365 days, 96 steps a day), that many
//!   days collected just before the month (exploration around the rule-based policy, or the
//!   rule-based policy alone), a model trained on all of it, the month controlled through the
//!   services with that model held fixed (no in-situ retraining, so the data used is exactly the
//!   collected days).
//!
//! Every finished case is cached as JSON under the cache directory (keyed by its settings and a
//! fingerprint of the base scenario), so a re-run only runs what is new; a failing case is
//! reported and skipped. The table and plots are rewritten after every case.

use crate::compare::{Config, TrainedModels};
use crate::launch::{self, RunRequest};
use crate::ppo_train::{self, PpoRun};
use anyhow::Context;
use mb2c_msgs::EpisodeKpis;
use mb2c_scenario::{ControllerKind, Scenario};
use mb2c_trainer::offline::OfflineConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A method on the curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Method {
    Ppo,
    MbEnnMppi,
    MbDnnRs,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Ppo => "PPO",
            Method::MbEnnMppi => "MB-ENN-MPPI",
            Method::MbDnnRs => "MB-DNN-RS",
        }
    }
}

/// Which policy collected the model-based methods' data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum DataKind {
    /// Seeded exploration around the rule-based policy (`mb2c run`'s default collection).
    Exploration,
    /// The rule-based policy alone (as the paper collected).
    RuleBased,
}

impl DataKind {
    pub fn name(self) -> &'static str {
        match self {
            DataKind::Exploration => "exploration",
            DataKind::RuleBased => "rule-based",
        }
    }
}

#[derive(Debug, Clone)]
pub struct CurveRequest {
    pub base: Scenario,
    pub sites: Vec<String>,
    pub month: u32,
    pub methods: Vec<Method>,
    pub data: Vec<DataKind>,
    /// Days of collected data, in the order the cases run.
    pub days: Vec<u32>,
    pub ppo: PpoRun,
    pub cache: PathBuf,
    /// Where the table (`learning-curve.md`) and plots go.
    pub out: PathBuf,
    pub quiet: bool,
    /// Run nothing: tabulate the cached cases and list the others as not run.
    pub cached_only: bool,
}

/// One point of a curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub site: String,
    /// `rule-based`, `PPO`, `MB-ENN-MPPI`, `MB-DNN-RS`.
    pub method: String,
    /// The collecting policy for the model-based methods; empty otherwise.
    pub data: String,
    /// Environment steps of data used (training interactions for PPO).
    pub steps: u64,
    pub kpis: EpisodeKpis,
    pub wall_s: f64,
}

/// A finished case as cached: its points (one, or PPO's whole curve).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct CaseResult {
    key: String,
    points: Vec<Point>,
    /// PPO: environment steps per second of training (evaluations included).
    steps_per_s: Option<f64>,
}

/// The cases of a request, cheapest first: rule-based lines, PPO, then the model-based cases in
/// the order of `days`.
#[derive(Debug, Clone, PartialEq)]
enum Case {
    RuleBased { site: String },
    Ppo { site: String },
    ModelBased { site: String, method: Method, data: DataKind, days: u32 },
}

impl Case {
    fn label(&self) -> String {
        match self {
            Case::RuleBased { site } => format!("{site}: rule-based"),
            Case::Ppo { site } => format!("{site}: PPO"),
            Case::ModelBased { site, method, data, days } => {
                format!("{site}: {} on {days} days of {} data", method.name(), data.name())
            }
        }
    }
}

fn cases(request: &CurveRequest) -> Vec<Case> {
    let mut cases: Vec<Case> = request.sites.iter().map(|s| Case::RuleBased { site: s.clone() }).collect();
    if request.methods.contains(&Method::Ppo) {
        cases.extend(request.sites.iter().map(|s| Case::Ppo { site: s.clone() }));
    }
    for &days in &request.days {
        for &data in &request.data {
            for &method in request.methods.iter().filter(|m| **m != Method::Ppo) {
                for site in &request.sites {
                    cases.push(Case::ModelBased { site: site.clone(), method, data, days });
                }
            }
        }
    }
    cases
}

/// The evaluation month of `site` on `base`.
fn month_scenario(base: &Scenario, site: &str, month: u32) -> anyhow::Result<Scenario> {
    const DAYS: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    anyhow::ensure!((1..=12).contains(&month), "month {month} is not within 1..=12");
    let mut s = base.clone();
    s.name = format!("{}-lc-{site}-m{month:02}", base.name);
    s.simulator.weather = site.to_string();
    s.simulator.start = format!("{month:02}-01");
    s.simulator.days = DAYS[(month - 1) as usize];
    s.run.baseline = false;
    // The model is fixed: the data used is exactly what was collected.
    s.trainer.retrain_every_days = 0;
    Ok(Scenario::from_toml(&s.to_toml(), "the learning curve's evaluation scenario")?)
}

/// FNV-1a of a text, hex (cache keys).
fn fingerprint(text: &str) -> String {
    format!("{:016x}", mb2c_hash::fnv1a(text.as_bytes()))
}

/// The base scenario's fingerprint without the folders its runs write to (the cache's own
/// `recordings/` and `models/`): a cache moved or copied elsewhere keeps its keys.
fn base_fingerprint(base: &Scenario) -> String {
    let mut base = base.clone();
    base.recording.dir = PathBuf::new();
    base.model.dir = PathBuf::new();
    fingerprint(&base.to_toml())
}

fn case_key(request: &CurveRequest, case: &Case) -> String {
    let base = base_fingerprint(&request.base);
    let m = request.month;
    match case {
        Case::RuleBased { site } => format!("{site}-m{m:02}-rule-based-{base}"),
        Case::Ppo { site } => {
            let ppo = fingerprint(&serde_json::to_string(&request.ppo).expect("serialisable"));
            format!("{site}-m{m:02}-ppo-{ppo}-{base}")
        }
        Case::ModelBased { site, method, data, days } => {
            format!("{site}-m{m:02}-{}-{}-{days}d-{base}", method.name().to_ascii_lowercase(), data.name())
        }
    }
}

/// What a run left out of its table.
#[derive(Debug, Default)]
pub struct Skipped {
    /// Cases that failed, with the error.
    pub failed: Vec<String>,
    /// Cases neither cached nor run (`cached_only`).
    pub not_run: Vec<String>,
}

/// Runs every case not in the cache yet (none with `cached_only`); returns every point (cached
/// and new) and the cases left out.
pub fn run(request: &CurveRequest) -> anyhow::Result<(Vec<Point>, Skipped)> {
    std::fs::create_dir_all(&request.cache).with_context(|| format!("cannot create {}", request.cache.display()))?;
    std::fs::create_dir_all(&request.out).with_context(|| format!("cannot create {}", request.out.display()))?;
    let mut results: Vec<CaseResult> = Vec::new();
    let mut skipped = Skipped::default();
    let all = cases(request);
    for (i, case) in all.iter().enumerate() {
        let key = case_key(request, case);
        let path = request.cache.join(format!("{key}.json"));
        if let Some(cached) = read_cached(&path) {
            println!("[{}/{}] {} (cached)", i + 1, all.len(), case.label());
            results.push(cached);
            continue;
        }
        if request.cached_only {
            println!("[{}/{}] {} (not cached: not run)", i + 1, all.len(), case.label());
            skipped.not_run.push(case.label());
            continue;
        }
        println!("[{}/{}] {}", i + 1, all.len(), case.label());
        let started = std::time::Instant::now();
        match run_case(request, case, &key) {
            Ok(mut result) => {
                println!("  done in {:.0} s", started.elapsed().as_secs_f64());
                for p in &mut result.points {
                    if p.wall_s == 0.0 {
                        p.wall_s = started.elapsed().as_secs_f64();
                    }
                }
                let json = serde_json::to_string_pretty(&result)?;
                std::fs::write(&path, json).with_context(|| format!("cannot write {}", path.display()))?;
                results.push(result);
            }
            Err(e) => {
                let line = format!("{}: {e:#}", case.label());
                eprintln!("  FAILED (skipped): {e:#}");
                skipped.failed.push(line);
            }
        }
        write_outputs(request, &results, &skipped)?;
    }
    write_outputs(request, &results, &skipped)?;
    Ok((results.into_iter().flat_map(|r| r.points).collect(), skipped))
}

fn read_cached(path: &Path) -> Option<CaseResult> {
    let text = std::fs::read_to_string(path).ok()?;
    match serde_json::from_str(&text) {
        Ok(r) => Some(r),
        Err(e) => {
            eprintln!("{}: unreadable cache entry ({e}); running the case again", path.display());
            None
        }
    }
}

fn run_case(request: &CurveRequest, case: &Case, key: &str) -> anyhow::Result<CaseResult> {
    let point = |site: &str, method: &str, data: &str, steps: u64, kpis: EpisodeKpis| Point {
        site: site.to_string(),
        method: method.to_string(),
        data: data.to_string(),
        steps,
        kpis,
        wall_s: 0.0,
    };
    match case {
        Case::RuleBased { site } => {
            let mut s = month_scenario(&request.base, site, request.month)?;
            s.controller.kind = ControllerKind::RuleBased;
            s.model.path = None;
            let kpis = run_services(s)?;
            Ok(CaseResult {
                key: key.to_string(),
                points: vec![point(site, "rule-based", "", 0, kpis)],
                steps_per_s: None,
            })
        }
        Case::Ppo { site } => {
            let s = month_scenario(&request.base, site, request.month)?;
            let policy = request.cache.join(format!("{key}.ppo"));
            let outcome = ppo_train::train(&s, &request.ppo, &policy, request.quiet, |e| {
                println!(
                    "  PPO {:>8} steps: reward {:.1}, violations {:.2} %",
                    e.steps,
                    e.kpis.reward,
                    100.0 * e.kpis.building.violation_rate
                );
            })?;
            // The final policy once more through the real processes, recorded like every run; it
            // must agree with the in-process evaluation.
            let last = outcome.evaluations.last().context("PPO made no evaluation")?;
            let kpis = run_services(ppo_train::ppo_scenario(&s, &policy)?)?;
            anyhow::ensure!(
                (kpis.reward - last.kpis.reward).abs() <= 1e-6 * last.kpis.reward.abs().max(1.0),
                "the final policy through the services scored {}, in process {}",
                kpis.reward,
                last.kpis.reward
            );
            let points = outcome.evaluations.iter().map(|e| point(site, "PPO", "", e.steps, e.kpis.clone())).collect();
            Ok(CaseResult { key: key.to_string(), points, steps_per_s: Some(outcome.steps_per_s) })
        }
        Case::ModelBased { site, method, data, days } => {
            let s = month_scenario(&request.base, site, request.month)?;
            let models = collect_and_train(&s, *data, *days, *method, request.quiet)?;
            let config = match method {
                Method::MbEnnMppi => Config::MbEnnMppi,
                Method::MbDnnRs => Config::MbDnnRs,
                Method::Ppo => unreachable!("PPO is not model-based"),
            };
            let mut scenario = config.scenario(&s, &models);
            scenario.trainer.retrain_every_days = 0;
            scenario.trainer.history.clear();
            let kpis = run_services(scenario)?;
            let steps = u64::from(*days) * 96;
            Ok(CaseResult {
                key: key.to_string(),
                points: vec![point(site, method.name(), data.name(), steps, kpis)],
                steps_per_s: None,
            })
        }
    }
}

/// One run through the services; its KPIs.
fn run_services(scenario: Scenario) -> anyhow::Result<EpisodeKpis> {
    let name = scenario.name.clone();
    let outcome =
        launch::run(&RunRequest { scenario, recording: None, quiet: true }).with_context(|| format!("run {name}"))?;
    if let Some(why) = outcome.aborted {
        anyhow::bail!("run {name} was cut short: {why}");
    }
    Ok(outcome.kpis)
}

/// `days` of `data` collected just before `month`'s period and the model `method` plans over,
/// trained on all of them (no days held out). Reuses a model file already in `model.dir`.
fn collect_and_train(
    month: &Scenario,
    data: DataKind,
    days: u32,
    method: Method,
    quiet: bool,
) -> anyhow::Result<TrainedModels> {
    let mut s = month.clone();
    s.model.collect_days = days;
    let mut collection = crate::job::collection_scenario(&s)?;
    if data == DataKind::RuleBased {
        collection.controller.kind = ControllerKind::RuleBased;
        collection.name = format!("{}-rb", collection.name);
    }
    let mut model = s.model.clone();
    model.members = if method == Method::MbDnnRs { 1 } else { s.model.members };
    let out = s.model.dir.join(format!("{}.M{}.enn", launch::run_id(&collection), model.members));
    if !out.exists() {
        // Named after its run id, so the other method on the same data reuses it.
        let recording = s.recording.dir.join(format!("{}.mcap", launch::run_id(&collection)));
        if !recording.exists() {
            let partial = recording.with_extension("partial.mcap");
            let outcome = launch::run(&RunRequest { scenario: collection, recording: Some(partial.clone()), quiet })
                .context("collecting the data")?;
            if let Some(why) = &outcome.aborted {
                anyhow::bail!("collecting the data was cut short: {why}");
            }
            std::fs::rename(&partial, &recording).with_context(|| format!("cannot rename {}", partial.display()))?;
        }
        let mut config = OfflineConfig::from_model_section(&model, s.seed);
        config.validation_days = 0;
        crate::train::train_model(&[recording], &config, &out, quiet).context("training the model")?;
    }
    Ok(TrainedModels { ensemble: out.clone(), single: out, training_data: Vec::new(), policy: None })
}

/// Writes the table and the plots from the results so far.
fn write_outputs(request: &CurveRequest, results: &[CaseResult], skipped: &Skipped) -> anyhow::Result<()> {
    let points: Vec<Point> = results.iter().flat_map(|r| r.points.iter().cloned()).collect();
    let throughput: Vec<(String, f64)> = results
        .iter()
        .filter_map(|r| r.steps_per_s.map(|s| (r.points.first().map(|p| p.site.clone()).unwrap_or_default(), s)))
        .collect();
    let md = crate::learning_report::markdown(request, &points, &throughput, skipped);
    let path = request.out.join("learning-curve.md");
    std::fs::write(&path, md).with_context(|| format!("cannot write {}", path.display()))?;
    for site in &request.sites {
        let svg = request.out.join(format!("learning-curve-{site}-m{:02}.svg", request.month));
        crate::learning_report::plot(&points, site, request.month, &svg)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cached_only_runs_nothing_and_names_what_it_left_out() {
        let dir = std::env::temp_dir().join(format!("mb2c-lc-cached-only-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let request = CurveRequest {
            base: Scenario::default(),
            sites: vec!["chicago".into()],
            month: 1,
            methods: vec![Method::MbEnnMppi],
            data: vec![DataKind::Exploration],
            days: vec![7],
            ppo: PpoRun::default(),
            cache: dir.join("cache"),
            out: dir.join("out"),
            quiet: true,
            cached_only: true,
        };
        std::fs::create_dir_all(&request.cache).unwrap();
        let rule = Case::RuleBased { site: "chicago".into() };
        let key = case_key(&request, &rule);
        let kpis = EpisodeKpis { reward: -4236.8, ..EpisodeKpis::default() };
        let point = Point {
            site: "chicago".into(),
            method: "rule-based".into(),
            data: String::new(),
            steps: 0,
            kpis,
            wall_s: 1.0,
        };
        let cached = CaseResult { key: key.clone(), points: vec![point.clone()], steps_per_s: None };
        std::fs::write(request.cache.join(format!("{key}.json")), serde_json::to_string(&cached).unwrap()).unwrap();

        let (points, skipped) = run(&request).expect("nothing to run");
        assert_eq!(points, vec![point]);
        assert!(skipped.failed.is_empty());
        assert_eq!(skipped.not_run, vec!["chicago: MB-ENN-MPPI on 7 days of exploration data".to_string()]);
        let md = std::fs::read_to_string(request.out.join("learning-curve.md")).unwrap();
        assert!(md.contains("-4236.8") && md.contains("## Not run") && md.contains("7 days of exploration"), "{md}");
        assert!(!request.cache.join("recordings").exists(), "nothing was collected");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn cache_keys_do_not_depend_on_where_the_cache_is() {
        let at = |dir: &str| {
            let mut s = Scenario::default();
            s.recording.dir = PathBuf::from(dir).join("recordings");
            s.model.dir = PathBuf::from(dir).join("models");
            base_fingerprint(&s)
        };
        assert_eq!(at("cache"), at("/elsewhere/cache-copy"));
        let mut other = Scenario::default();
        other.seed += 1;
        assert_ne!(at("cache"), base_fingerprint(&other), "what the runs are still counts");
    }
}
