//! What a report reads from one recording: the building, the observations, the planner's and the
//! ensemble's topics, the retraining verdicts, the KPIs (whole run and per day) and the scenario.

use crate::ReportError;
use mb2c_control::kpi::{DayKpis, KpiAccumulator, PMV_LIMIT};
use mb2c_control::reward::Reward;
use mb2c_msgs::{
    BuildingInfo, EnsembleWeights, EpisodeEvent, EpisodeEventKind, EpisodeKpis, Message, ModelUpdate, Observation, Plan,
};
use mb2c_recording::{Recording, RunMetadata};
use std::path::Path;

/// The |PMV| limit of the comfort band when the scenario does not name one (`reward.pmv_limit`).
pub const DEFAULT_PMV_LIMIT: f64 = PMV_LIMIT;

/// One retraining verdict of the in-situ trainer, without the model's bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub retraining: u64,
    /// Simulated time of the retraining's newest observation (s since 1 January of the first year).
    pub sim_time_s: u64,
    pub apply_step: u64,
    pub version: u64,
    pub rejected: Option<String>,
    pub metrics: Vec<(String, f64)>,
}

/// One recorded run, loaded for a report. The recording stays open so that a section can read
/// topics this struct does not extract (see [`Run::recording`]).
#[derive(Debug)]
pub struct Run {
    /// How the report names the run (legend, table columns).
    pub label: String,
    pub metadata: Option<RunMetadata>,
    /// The scenario the run was made with (from the metadata record), if it parses.
    pub scenario: Option<toml::Table>,
    pub building: BuildingInfo,
    pub observations: Vec<Observation>,
    pub plans: Vec<Plan>,
    pub weights: Vec<EnsembleWeights>,
    pub verdicts: Vec<Verdict>,
    /// The simulator's episode KPIs, or (for a run cut short) those of the recorded observations.
    pub kpis: EpisodeKpis,
    /// How the episode ended (`None`: no end marker was recorded).
    pub end: Option<EpisodeEventKind>,
    pub days: Vec<DayKpis>,
    recording: Recording,
}

impl Run {
    /// Reads the topics a report shows from a finished recording.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ReportError> {
        let recording = Recording::open(path.as_ref())?;
        let path = recording.path().to_path_buf();
        let invalid = |reason: String| ReportError::Invalid { path: path.clone(), reason };
        let metadata = recording.run_metadata()?;
        let scenario = metadata.as_ref().and_then(|m| m.scenario_toml.parse::<toml::Table>().ok());
        let building = read_all::<BuildingInfo>(&recording)?
            .into_iter()
            .next()
            .ok_or_else(|| invalid("no `building` message: not the recording of a run".into()))?;
        let observations = read_all::<Observation>(&recording)?;
        if observations.is_empty() {
            return Err(invalid("no `obs` messages: the run recorded no step".into()));
        }
        let plans = read_all::<Plan>(&recording)?;
        let weights = read_all::<EnsembleWeights>(&recording)?;
        let verdicts = read_all::<ModelUpdate>(&recording)?
            .into_iter()
            .map(|u| Verdict {
                retraining: u.retraining,
                sim_time_s: u.stamp.sim_time_s,
                apply_step: u.apply_step,
                version: u.version,
                rejected: u.rejected,
                metrics: u.metrics,
            })
            .collect();
        let events = read_all::<EpisodeEvent>(&recording)?;
        let (kpis_recorded, end) = match events.iter().rev().find(|e| e.kind != EpisodeEventKind::Start) {
            Some(e) => (e.kpis.clone(), Some(e.kind)),
            None => (None, None),
        };
        // Per-day sums with the simulator's own accumulator (the reward does not matter here:
        // the report shows the days' energies and comfort, not their rewards).
        let zones = building.zones.len();
        let pmv_limit = pmv_limit(scenario.as_ref());
        let mut accumulator = KpiAccumulator::new(zones, building.step_seconds, Reward::PAPER, pmv_limit)
            .map_err(|e| invalid(format!("building message: {e}")))?;
        for obs in &observations {
            accumulator.push(obs).map_err(|e| invalid(format!("obs step {}: {e}", obs.stamp.step)))?;
        }
        let kpis = kpis_recorded.unwrap_or_else(|| accumulator.finish());
        let label = plans.first().map(|p| p.planner.clone()).unwrap_or_else(|| building.stamp.run_id.clone());
        Ok(Self {
            label,
            metadata,
            scenario,
            building,
            observations,
            plans,
            weights,
            verdicts,
            kpis,
            end,
            days: accumulator.days(),
            recording,
        })
    }

    /// The same run under another name.
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    /// The open recording, for sections that read further topics.
    pub fn recording(&self) -> &Recording {
        &self.recording
    }

    pub fn path(&self) -> &Path {
        self.recording.path()
    }

    pub fn run_id(&self) -> &str {
        &self.building.stamp.run_id
    }

    /// A value of the run's scenario, by dotted key (`reward.pmv_limit`).
    pub fn scenario_value(&self, key: &str) -> Option<&toml::Value> {
        scenario_value(self.scenario.as_ref()?, key)
    }

    /// The |PMV| limit the run's KPIs count violations against.
    pub fn pmv_limit(&self) -> f64 {
        pmv_limit(self.scenario.as_ref())
    }

    /// The action deadline the simulator held (ms), if the scenario says.
    pub fn action_deadline_ms(&self) -> Option<f64> {
        self.scenario_value("simulator.action_deadline_ms").and_then(|v| v.as_integer()).map(|v| v as f64)
    }

    pub fn step_s(&self) -> u64 {
        u64::from(self.building.step_seconds.max(1))
    }

    /// Where the run sits on the report's time axis: days since 1 January of the first year.
    pub fn first_last_s(&self) -> (u64, u64) {
        let first = self.observations.first().map_or(0, |o| o.stamp.sim_time_s);
        let last = self.observations.last().map_or(first, |o| o.stamp.sim_time_s);
        (first, last.max(first + 1))
    }
}

fn scenario_value<'t>(scenario: &'t toml::Table, key: &str) -> Option<&'t toml::Value> {
    let mut parts = key.split('.');
    let mut value = scenario.get(parts.next()?)?;
    for part in parts {
        value = value.as_table()?.get(part)?;
    }
    Some(value)
}

/// The scenario's `reward.pmv_limit` (recordings made before it existed: the paper's 0.7).
fn pmv_limit(scenario: Option<&toml::Table>) -> f64 {
    scenario
        .and_then(|s| scenario_value(s, "reward.pmv_limit"))
        .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(DEFAULT_PMV_LIMIT)
}

/// Every message of `M`'s topic, decoded (an empty list if the topic is absent).
fn read_all<M: Message>(recording: &Recording) -> Result<Vec<M>, ReportError> {
    let mut out = Vec::new();
    for item in recording.messages::<M>()? {
        out.push(item?.1);
    }
    Ok(out)
}
