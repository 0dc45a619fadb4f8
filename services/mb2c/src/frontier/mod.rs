//! `mb2c frontier`: energy against comfort, per site and month, for whole families of controllers.
//!
//! Each family is a set of ordinary runs through the real services (scenario edits of one base
//! scenario, so any point can be re-run alone with `mb2c run`):
//! - the rule-based policy over occupied heating and cooling setpoint offsets and optimal-start
//!   leads (`[baseline]`),
//! - MB-ENN-MPPI (MB2C), MB-DNN-RS and the perfect-model planner (GT-MPPI) over a comfort knob of
//!   `[reward]` (ρ while occupied, or the comfort band).
//!
//! Every finished run is kept in the work directory under its scenario's hash, so a re-run or a
//! larger sweep only runs what is new; a failing run is reported and skipped. Cases run in
//! parallel (each its own set of processes, in its own iceoryx2 domain), up to `jobs` at once.

pub mod pareto;
pub mod plot;
pub mod report;

use crate::compare::{Config, TrainedModels};
use crate::launch::{self, RunRequest};
use anyhow::Context;
use mb2c_msgs::EpisodeKpis;
use mb2c_scenario::{BackendKind, NormaliserKind, Objective, Scenario};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The knob the model-based families are swept over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Knob {
    /// ρ while occupied (the paper's objective).
    Rho(f64),
    /// The comfort-band objective with this band (the scenario's steepness).
    Band(f64),
    /// The ensemble-disagreement penalty (`controller.disagreement_penalty`), at the base
    /// scenario's objective: puts MB2C without the penalty (0) on the same frontier.
    Penalty(f64),
}

impl Knob {
    pub fn label(&self) -> String {
        match self {
            Knob::Rho(rho) => format!("ρ = {rho}"),
            Knob::Band(band) => format!("band {band}"),
            Knob::Penalty(p) => format!("p = {p}"),
        }
    }

    fn apply(&self, scenario: &mut Scenario) {
        match *self {
            Knob::Rho(rho) => scenario.reward.rho_occupied = rho,
            Knob::Band(band) => {
                scenario.reward.objective = Objective::Band;
                scenario.reward.band = band;
            }
            Knob::Penalty(p) => scenario.controller.disagreement_penalty = p,
        }
    }

    /// Its value, which orders a family's runs.
    pub fn value(&self) -> f64 {
        match *self {
            Knob::Rho(v) | Knob::Band(v) | Knob::Penalty(v) => v,
        }
    }

    /// `rho:2,4,8`, `band:0.3,0.5` or `penalty:0,3`.
    pub fn parse_list(text: &str) -> anyhow::Result<Vec<Knob>> {
        let (kind, values) = text.split_once(':').context("a knob is `rho:V,V,…`, `band:V,V,…` or `penalty:V,V,…`")?;
        values
            .split(',')
            .map(|v| {
                let v: f64 = v.trim().parse().with_context(|| format!("`{v}` is not a number"))?;
                match kind {
                    "rho" => Ok(Knob::Rho(v)),
                    "band" => Ok(Knob::Band(v)),
                    "penalty" => Ok(Knob::Penalty(v)),
                    other => anyhow::bail!("unknown knob `{other}` (rho, band or penalty)"),
                }
            })
            .collect()
    }
}

/// What to sweep.
#[derive(Debug, Clone)]
pub struct FrontierRequest {
    pub base: Scenario,
    pub sites: Vec<String>,
    pub months: Vec<u32>,
    /// Days per run instead of the whole month.
    pub days: Option<u32>,
    /// Which families (rule-based, MB-ENN-MPPI, MB-DNN-RS, GT-MPPI).
    pub families: Vec<Config>,
    /// Added to the baseline's occupied heating / cooling setpoints (K).
    pub heating_offsets: Vec<f64>,
    pub cooling_offsets: Vec<f64>,
    /// Optimal-start leads (minutes).
    pub leads_min: Vec<u32>,
    pub knobs: Vec<Knob>,
    /// Where runs, recordings, data and models are kept.
    pub work: PathBuf,
    /// Where the tables and plots go.
    pub out: PathBuf,
    pub jobs: usize,
    /// Only report what the cache holds; run nothing (to write the tables of a sweep that
    /// another process is still running).
    pub cached_only: bool,
}

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct Case {
    pub site: String,
    pub month: u32,
    pub family: Config,
    /// What distinguishes it within its family ("21.6 / 23.3 °C, lead 30 min", "ρ = 4").
    pub label: String,
    pub knob: Option<Knob>,
    /// The scenario before the models are filled in (the learned families' models come later).
    pub scenario: Scenario,
}

/// A finished run, as kept in the cache.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Outcome {
    pub site: String,
    pub month: u32,
    pub family: String,
    pub label: String,
    pub knob: Option<Knob>,
    pub scenario_hash: String,
    pub recording: PathBuf,
    pub kpis: EpisodeKpis,
    pub wall_s: f64,
}

impl Outcome {
    /// Its knob's value (NaN for the rule-based runs, which have none): orders a family's runs.
    pub fn knob_value(&self) -> f64 {
        self.knob.map_or(f64::NAN, |k| k.value())
    }
}

/// What a sweep did.
#[derive(Debug, Default)]
pub struct SweepResult {
    pub outcomes: Vec<Outcome>,
    /// Cases that failed: (site, month, family, label, error).
    pub failures: Vec<(String, u32, String, String, String)>,
    /// Cases the setpoint bounds exclude: (label, why).
    pub skipped: Vec<(String, String)>,
    /// Cases neither cached nor run (`cached_only`).
    pub pending: usize,
    pub ran: usize,
    pub cached: usize,
    pub wall_s: f64,
}

const DAYS: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];

/// The site-month base scenario: the request's base at that site and month.
fn month_base(request: &FrontierRequest, site: &str, month: u32) -> anyhow::Result<Scenario> {
    anyhow::ensure!((1..=12).contains(&month), "month {month} is not within 1..=12");
    let mut base = request.base.clone();
    base.name = format!("{}-{site}-m{month:02}", request.base.name);
    base.simulator.weather = site.to_string();
    base.simulator.start = format!("{month:02}-01");
    base.simulator.days = request.days.unwrap_or(DAYS[(month - 1) as usize]);
    base.run.baseline = false;
    base.recording.dir = request.work.join("recordings");
    Ok(Scenario::from_toml(&base.to_toml(), "the frontier's base scenario")?)
}

/// A case the sweep leaves out: its label and why.
pub type Skipped = (String, String);

/// Every case of the sweep, cheapest family first (rule-based), then by knob so that each knob
/// value completes for every month before the next starts.
pub fn cases(request: &FrontierRequest) -> anyhow::Result<(Vec<Case>, Vec<Skipped>)> {
    let bounds = mb2c_msgs::SetpointBounds::default();
    let mut cases = Vec::new();
    let mut skipped = Vec::new();
    let mut months = Vec::new();
    for site in &request.sites {
        for &month in &request.months {
            months.push((site.clone(), month, month_base(request, site, month)?));
        }
    }
    if request.families.contains(&Config::RuleBased) {
        for (site, month, base) in &months {
            for &lead in &request.leads_min {
                for &dh in &request.heating_offsets {
                    for &dc in &request.cooling_offsets {
                        let mut s = base.clone();
                        let b = &mut s.baseline;
                        b.occupied_heating_c = round2(b.occupied_heating_c + dh);
                        b.occupied_cooling_c = round2(b.occupied_cooling_c + dc);
                        b.optimal_start_min = lead;
                        let label =
                            format!("{:.1} / {:.1} °C, lead {lead} min", b.occupied_heating_c, b.occupied_cooling_c);
                        let (h, c) = (b.occupied_heating_c, b.occupied_cooling_c);
                        if h > bounds.heating_max_c || c < bounds.cooling_min_c || c - h < bounds.min_deadband_k {
                            skipped.push((label, format!("outside the setpoint bounds ({bounds:?})")));
                            continue;
                        }
                        s.name = format!("{}-rb-h{h}-c{c}-l{lead}", base.name);
                        let scenario = Scenario::from_toml(&s.to_toml(), "a rule-based frontier case")
                            .with_context(|| format!("rule-based {label}"))?;
                        cases.push(Case {
                            site: site.clone(),
                            month: *month,
                            family: Config::RuleBased,
                            label,
                            knob: None,
                            scenario,
                        });
                    }
                }
            }
        }
    }
    for &family in request.families.iter().filter(|f| **f != Config::RuleBased) {
        for knob in &request.knobs {
            for (site, month, base) in &months {
                if family == Config::GtMppi && base.simulator.backend != BackendKind::Embedded {
                    skipped.push((
                        format!("{site} {month:02} GT-MPPI {}", knob.label()),
                        "the perfect model exists only for the embedded simulator".into(),
                    ));
                    continue;
                }
                let mut s = base.clone();
                knob.apply(&mut s);
                cases.push(Case {
                    site: site.clone(),
                    month: *month,
                    family,
                    label: knob.label(),
                    knob: Some(*knob),
                    scenario: s,
                });
            }
        }
    }
    Ok((cases, skipped))
}

fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

/// FNV-1a of the scenario file: the cache key of a run (the scenario fixes the run).
pub fn scenario_hash(scenario: &Scenario) -> String {
    format!("{:016x}", mb2c_hash::fnv1a(scenario.to_toml().as_bytes()))
}

/// The data a site-month's learned models are trained on depends on the period, building,
/// weather, seed and collection settings only, not on the controller being evaluated.
fn data_key(base: &Scenario) -> anyhow::Result<String> {
    let mut c = crate::job::collection_scenario(base)?;
    let defaults = Scenario::default();
    c.controller = mb2c_scenario::ControllerSection {
        kind: c.controller.kind,
        exploration: c.controller.exploration.clone(),
        ..defaults.controller
    };
    c.reward = defaults.reward;
    c.recording = defaults.recording;
    // The predictor's bias correction acts on served rollouts, not on what is collected or trained.
    c.model.bias_half_life_days = defaults.model.bias_half_life_days;
    c.model.bias_prior_samples = defaults.model.bias_prior_samples;
    Ok(scenario_hash(&c))
}

type ModelSlot = Arc<Mutex<Option<Result<TrainedModels, String>>>>;

/// Runs every case not in the cache; see the module docs. `on_outcome` sees each finished case.
pub fn run(request: &FrontierRequest, on_event: &(dyn Fn(&str) + Sync)) -> anyhow::Result<SweepResult> {
    let started = Instant::now();
    let (cases, skipped) = cases(request)?;
    let runs_dir = request.work.join("runs");
    std::fs::create_dir_all(&runs_dir).with_context(|| format!("cannot create {}", runs_dir.display()))?;
    let mut slots: BTreeMap<(String, u32), ModelSlot> = BTreeMap::new();
    for case in &cases {
        slots.entry((case.site.clone(), case.month)).or_default();
    }
    let queue = Mutex::new(cases.into_iter().enumerate().collect::<std::collections::VecDeque<_>>());
    let total = queue.lock().expect("fresh").len();
    let result = Mutex::new(SweepResult { skipped, ..Default::default() });
    let progress = indicatif::ProgressBar::new(total as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template("frontier [{bar:40}] {pos}/{len} runs ({elapsed}, eta {eta}) {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let say = |line: &str| {
        progress.suspend(|| on_event(line));
    };
    std::thread::scope(|scope| {
        for _ in 0..request.jobs.max(1) {
            scope.spawn(|| {
                loop {
                    let Some((index, case)) = queue.lock().expect("queue").pop_front() else { break };
                    let slot = slots[&(case.site.clone(), case.month)].clone();
                    let outcome = run_case(request, &case, &slot, &runs_dir, &say);
                    let mut r = result.lock().expect("result");
                    match outcome {
                        Ok(None) => r.pending += 1,
                        Ok(Some((outcome, cached))) => {
                            if cached {
                                r.cached += 1
                            } else {
                                r.ran += 1
                            }
                            say(&format!(
                                "[{}/{total}] {} {:02} {} {}: {:.1} kWh, {:.2} % violations{}",
                                index + 1,
                                case.site,
                                case.month,
                                case.family.name(),
                                case.label,
                                outcome.kpis.hvac_electricity_kwh,
                                100.0 * outcome.kpis.building.violation_rate,
                                if cached { " (cached)".to_string() } else { format!(" ({:.0} s)", outcome.wall_s) }
                            ));
                            r.outcomes.push(outcome);
                        }
                        Err(e) => {
                            say(&format!(
                                "[{}/{total}] {} {:02} {} {} FAILED: {e:#}",
                                index + 1,
                                case.site,
                                case.month,
                                case.family.name(),
                                case.label
                            ));
                            r.failures.push((
                                case.site.clone(),
                                case.month,
                                case.family.name().into(),
                                case.label.clone(),
                                format!("{e:#}"),
                            ));
                        }
                    }
                    progress.inc(1);
                }
            });
        }
    });
    progress.finish_and_clear();
    let mut result = result.into_inner().expect("workers joined");
    result.wall_s = started.elapsed().as_secs_f64();
    Ok(result)
}

/// One case: from the cache, or run (training the site-month's models first if it needs them
/// and no other worker has).
fn run_case(
    request: &FrontierRequest,
    case: &Case,
    slot: &ModelSlot,
    runs_dir: &Path,
    say: &(dyn Fn(&str) + Sync),
) -> anyhow::Result<Option<(Outcome, bool)>> {
    // A knob value the scenario rejects fails this case only.
    let mut scenario = Scenario::from_toml(&case.scenario.to_toml(), "the case's scenario")?;
    let needs_data = !matches!(case.family, Config::RuleBased | Config::GtMppi)
        || scenario.reward.normaliser == NormaliserKind::Fitted;
    if needs_data {
        let Some(models) = models_for(request, &case.scenario, slot, say)? else { return Ok(None) };
        scenario = case.family.scenario(&scenario, &models);
        crate::job::fit_reward_normaliser(&mut scenario, &models.training_data)?;
        if case.family == Config::RuleBased || case.family == Config::GtMppi {
            scenario.model.path = None;
        }
    } else {
        scenario = case.family.scenario(&scenario, &TrainedModels::default());
    }
    let hash = scenario_hash(&scenario);
    let cache = runs_dir.join(format!("{hash}.json"));
    if let Ok(text) = std::fs::read_to_string(&cache)
        && let Ok(outcome) = serde_json::from_str::<Outcome>(&text)
    {
        return Ok(Some((outcome, true)));
    }
    if request.cached_only {
        return Ok(None);
    }
    let recording = request.work.join("recordings").join(format!("{hash}.mcap"));
    let started = Instant::now();
    let run = launch::run(&RunRequest { scenario, recording: Some(recording.clone()), quiet: true })?;
    if let Some(why) = &run.aborted {
        anyhow::bail!("cut short: {why}");
    }
    let outcome = Outcome {
        site: case.site.clone(),
        month: case.month,
        family: case.family.name().into(),
        label: case.label.clone(),
        knob: case.knob,
        scenario_hash: hash,
        recording,
        kpis: run.kpis,
        wall_s: started.elapsed().as_secs_f64(),
    };
    let tmp = cache.with_extension("partial");
    std::fs::write(&tmp, serde_json::to_string_pretty(&outcome)?)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, &cache).with_context(|| format!("cannot write {}", cache.display()))?;
    Ok(Some((outcome, false)))
}

/// The site-month's models, trained once (the first worker to need them trains; the others wait);
/// `None` if they do not exist yet and the request runs nothing.
fn models_for(
    request: &FrontierRequest,
    base: &Scenario,
    slot: &ModelSlot,
    say: &(dyn Fn(&str) + Sync),
) -> anyhow::Result<Option<TrainedModels>> {
    let mut guard = slot.lock().map_err(|_| anyhow::anyhow!("a worker panicked while training"))?;
    if guard.is_none() {
        // One data set per site-month, whatever the case: the paper's baseline explored around.
        let base = &Scenario { baseline: Default::default(), ..base.clone() };
        let dir = request.work.join("data").join(data_key(base)?);
        if request.cached_only && !crate::compare::trained_models_exist(base, &dir) {
            return Ok(None);
        }
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        say(&format!("{}: collecting and training (or reusing) in {}", base.name, dir.display()));
        let trained = crate::compare::train_models_in(base, Some(&dir), true).map_err(|e| format!("{e:#}"));
        *guard = Some(trained);
    }
    match guard.as_ref().expect("just filled") {
        Ok(models) => Ok(Some(models.clone())),
        Err(e) => anyhow::bail!("training this site-month's models failed: {e}"),
    }
}

/// Reads every cached outcome in `work` (for reports over several sweeps).
pub fn cached_outcomes(work: &Path) -> anyhow::Result<Vec<Outcome>> {
    let mut out = Vec::new();
    let dir = work.join("runs");
    let Ok(entries) = std::fs::read_dir(&dir) else { return Ok(out) };
    for entry in entries {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "json") {
            let text = std::fs::read_to_string(&path)?;
            out.push(serde_json::from_str(&text).with_context(|| format!("{}", path.display()))?);
        }
    }
    Ok(out)
}

/// Writes per site-month `<out>/frontier-<backend>-<site>-m<MM>.{md,svg}` and the summary
/// `<out>/frontier-<backend>.md` (also returned).
pub fn write_reports(request: &FrontierRequest, result: &SweepResult) -> anyhow::Result<String> {
    std::fs::create_dir_all(&request.out).with_context(|| format!("cannot create {}", request.out.display()))?;
    let backend = match request.base.simulator.backend {
        BackendKind::Embedded => "embedded",
        BackendKind::Energyplus => "energyplus",
    };
    let mut groups = Vec::new();
    let mut index = format!("# Energy–comfort frontier ({backend} simulator)\n\n");
    for site in &request.sites {
        for &month in &request.months {
            let outcomes: Vec<&Outcome> =
                result.outcomes.iter().filter(|o| &o.site == site && o.month == month).collect();
            if outcomes.is_empty() {
                continue;
            }
            let title = format!("{site}, month {month:02} ({backend})");
            let stem = format!("frontier-{backend}-{site}-m{month:02}");
            let svg = plot::svg(&title, &outcomes)?;
            std::fs::write(request.out.join(format!("{stem}.svg")), svg)
                .with_context(|| format!("cannot write {stem}.svg"))?;
            let table = format!("{}\n![{title}]({stem}.svg)\n", report::site_month(&title, &outcomes));
            std::fs::write(request.out.join(format!("{stem}.md")), &table)
                .with_context(|| format!("cannot write {stem}.md"))?;
            let _ = std::fmt::Write::write_fmt(&mut index, format_args!("- [{title}]({stem}.md)\n"));
            groups.push((title, outcomes));
        }
    }
    index.push('\n');
    index.push_str(&report::summary(&groups, result));
    std::fs::write(request.out.join(format!("frontier-{backend}.md")), &index).context("cannot write the summary")?;
    Ok(index)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn knobs_parse_and_set_their_scenario_key() {
        assert_eq!(Knob::parse_list("rho:2,4").unwrap(), vec![Knob::Rho(2.0), Knob::Rho(4.0)]);
        assert_eq!(Knob::parse_list("penalty:0, 3").unwrap(), vec![Knob::Penalty(0.0), Knob::Penalty(3.0)]);
        for bad in ["rho", "temperature:1", "penalty:x"] {
            assert!(Knob::parse_list(bad).is_err(), "{bad}");
        }
        let mut s = Scenario::default();
        Knob::Penalty(0.0).apply(&mut s);
        assert_eq!(s.controller.disagreement_penalty, 0.0);
        assert_eq!((s.reward.rho_occupied, s.reward.objective), (4.0, Objective::Linear), "the objective stays");
        Knob::Band(0.3).apply(&mut s);
        assert_eq!((s.reward.objective, s.reward.band), (Objective::Band, 0.3));
        assert_eq!(Knob::Penalty(0.0).label(), "p = 0");
        assert_eq!(Knob::Rho(8.0).value(), 8.0);
    }

    #[test]
    fn the_data_key_ignores_what_does_not_change_the_data_or_its_training() {
        let base = Scenario::default();
        let mut other = base.clone();
        other.controller.samples = 400;
        other.controller.disagreement_penalty = 0.0;
        other.reward.rho_occupied = 8.0;
        other.model.bias_half_life_days = 4.0;
        assert_eq!(data_key(&base).unwrap(), data_key(&other).unwrap());
        other.model.min_steps = 10;
        assert_ne!(data_key(&base).unwrap(), data_key(&other).unwrap(), "the training settings count");
    }
}
