//! Scenario files: what a run simulates and how it is controlled.
//!
//! A scenario is a TOML file; every key has a default, so an empty file (or none) is the embedded
//! default: MB2C (MPPI over the learned ensemble, trained first on two months of exploration data)
//! controlling the embedded 5-zone building in Chicago, January 1991. Unknown keys are errors (a
//! typo must never be silently ignored), and every error names the file, the line and the key.
//!
//! ```toml
//! name = "chicago-january"
//! seed = 7
//!
//! [simulator]
//! backend = "embedded"      # or "energyplus"
//! weather = "chicago"       # built-in name ("chicago", "fresno") or a path to an EPW file
//! start = "01-01"           # MM-DD
//! year = 1991
//! days = 31
//!
//! [controller]
//! kind = "mppi"             # mppi (default) | rule-based | exploration | random-shooting | cem
//! disagreement_penalty = 3  # cost per step per Δ-std of ensemble disagreement (0 = off)
//! comfort_weight = 1.0      # the planners' comfort term in multiples of the reward's ρ
//!
//! [model]
//! arrival_pmv_steps = 4     # first occupied steps whose PMV comes from the online comfort map (0 = off)
//!
//! [reward]                  # what every planner optimises and the KPIs score
//! rho_occupied = 4.0        # the paper's ρ
//! rho_unoccupied = 0.1
//! normaliser = "default"    # or "fitted": min-max ranges from the training data
//! pmv_limit = 0.7           # |PMV| beyond which an occupied zone-step is a violation
//! objective = "linear"      # the paper's ρ·Norm(|PMV|), or "band": ρ·steepness·Norm(max(0, |PMV| − band))
//!
//! [baseline]                # the rule-based policy (also the simulator's fallback)
//! occupied_heating_c = 21.1
//! occupied_cooling_c = 23.3
//! optimal_start_min = 0     # occupied setpoints this long before a zone's occupancy begins
//! ```

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// TOML syntax errors and unknown or mistyped keys; the message carries line, column and key.
    #[error("scenario {origin}: {message}")]
    Parse { origin: String, message: String },
    /// A value out of range; `line` is where the key is set (`None`: not in the file, i.e. its
    /// default, or an override from the command line, which `origin` then names).
    #[error("scenario {origin}{}: key `{key}`: {message}", line.map(|l| format!(": line {l}")).unwrap_or_default())]
    Invalid { origin: String, line: Option<usize>, key: String, message: String },
}

pub mod limits;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// A label for the run (used in recording names).
    pub name: String,
    /// Master seed; every service derives its own streams from it.
    pub seed: u64,
    pub simulator: SimulatorSection,
    pub controller: ControllerSection,
    pub model: ModelSection,
    pub trainer: TrainerSection,
    pub reward: RewardSection,
    pub baseline: BaselineSection,
    pub recording: RecordingSection,
    pub run: RunSection,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "default".into(),
            seed: 1,
            simulator: SimulatorSection::default(),
            controller: ControllerSection::default(),
            model: ModelSection::default(),
            trainer: TrainerSection::default(),
            reward: RewardSection::default(),
            baseline: BaselineSection::default(),
            recording: RecordingSection::default(),
            run: RunSection::default(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackendKind {
    Embedded,
    Energyplus,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulatorSection {
    pub backend: BackendKind,
    /// Built-in building name or a path to an epJSON file.
    pub building: String,
    /// Built-in weather name (`chicago`, `fresno`) or a path to an EPW file.
    pub weather: String,
    /// First day, `MM-DD`.
    pub start: String,
    /// Calendar year of the first day (sets the weekdays).
    pub year: i32,
    /// Episode length in days.
    pub days: u32,
    /// Probability that a weekday evening has people working late (0 = the building's schedule exactly).
    pub late_occupancy_probability: f64,
    /// How long the simulator waits for an action before applying the rule-based fallback.
    pub action_deadline_ms: u64,
    /// Forecast length published with each observation (steps).
    pub forecast_steps: usize,
}

impl Default for SimulatorSection {
    fn default() -> Self {
        Self {
            backend: BackendKind::Embedded,
            building: "5ZoneAutoDXVAV".into(),
            weather: "chicago".into(),
            start: "01-01".into(),
            year: 1991,
            days: 31,
            late_occupancy_probability: 0.0,
            action_deadline_ms: 5_000,
            forecast_steps: 40,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    RuleBased,
    /// Rule-based with seeded setpoint perturbations, for collecting training data.
    Exploration,
    RandomShooting,
    Cem,
    Mppi,
    /// A policy trained with PPO (`controller.policy`, written by `mb2c learning-curve` or
    /// `mb2c ppo train`): model-free, no rollouts.
    Ppo,
}

impl ControllerKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::RuleBased => "rule-based",
            Self::Exploration => "exploration",
            Self::RandomShooting => "random-shooting",
            Self::Cem => "cem",
            Self::Mppi => "mppi",
            Self::Ppo => "ppo",
        }
    }
    /// Whether this controller needs a dynamics model (learned or ground truth).
    pub fn needs_model(self) -> bool {
        matches!(self, Self::RandomShooting | Self::Cem | Self::Mppi)
    }
}

/// Which dynamics the model-based planners roll out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RolloutSource {
    /// The learned ensemble served by the predictor process.
    Learned,
    /// Cloned embedded-simulator states: the paper's "ground-truth model" experiment.
    GroundTruth,
}

/// The paper's K: action sequences sampled per decision (the planner libraries' default, and the
/// main job's rollout budget per decision: [`ControllerSection::rollout_budget`]).
pub const DEFAULT_SAMPLES: usize = 1000;

/// The main job's least Adam steps per member (`model.min_steps`): the paper's fixed 40 epochs are
/// 360 steps on its two months of data (batch 512) and 40 on a week; the 20-step held-out
/// temperature error of the 60-day Chicago collection falls from 0.390 to 0.305 °C at 120 epochs
/// and no further at 240, and giving the model the construction's true temperatures gains
/// nothing (`services/trainer/README.md`). 0 is the paper's.
pub const DEFAULT_MIN_STEPS: usize = 1000;

/// The main job's MPPI iterations per decision: the paper's K = 1000 rollouts split into 5 × 200,
/// λ adapted to [`DEFAULT_TARGET_ESS`] effective samples and σ adapted between the iterations
/// (floor [`DEFAULT_ADAPTED_SIGMA_FLOOR_C`]): the best of the candidates on the two tuning
/// fortnights that are never reported (`services/planner/README.md`). The paper: 1 × 1000.
pub const DEFAULT_MPPI_ITERATIONS: u32 = 5;
/// See [`DEFAULT_MPPI_ITERATIONS`].
pub const DEFAULT_TARGET_ESS: f64 = 20.0;
/// See [`DEFAULT_MPPI_ITERATIONS`].
pub const DEFAULT_ADAPTED_SIGMA_FLOOR_C: f64 = 0.05;
/// The paper's H: steps of each sequence, 5 hours of 15-minute steps (also the trainer's
/// open-loop evaluation horizon).
pub const DEFAULT_HORIZON: usize = 20;

/// The ensemble-disagreement penalty of the main job (`controller.disagreement_penalty`): the best
/// of 0, 0.3, 1, 3 and 10 on the two tuning fortnights that are never reported (Chicago 1–14 March,
/// Fresno 1–14 November; `services/planner/README.md`). Not in the paper (its value would be 0).
pub const DEFAULT_DISAGREEMENT_PENALTY: f64 = 3.0;

fn is_one(value: &f64) -> bool {
    *value == 1.0
}

/// K × H: the largest rollout batch of one planner call, from [`ControllerSection::rollout_batch`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutBatch {
    pub samples: usize,
    pub horizon: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    pub kind: ControllerKind,
    pub rollouts: RolloutSource,
    pub samples: usize,
    pub horizon: usize,
    /// The policy file of `kind = "ppo"` (relative paths: to the working directory).
    pub policy: Option<PathBuf>,
    /// Cost units per step per unit of the ensemble members' disagreement (their spread in Δ
    /// standard deviations, `mb2c_msgs::PlanDisagreement`), added to every sampled trajectory's
    /// cost by the sampling planners: uncertainty-aware planning keeps to where the members agree.
    /// [`DEFAULT_DISAGREEMENT_PENALTY`] by default; 0 = off, the plans of the code before the
    /// penalty bit for bit. Always written out: a recording made while the default was 0 left the
    /// key out, which [`Scenario::from_recorded_toml`] reads as 0.
    pub disagreement_penalty: f64,
    /// The planners' comfort weight as a multiple of the reward's ρ (their cost charges
    /// `comfort_weight · ρ · Norm(|PMV|)`; the KPIs keep the reward's ρ). 1, the default, plans on
    /// the reward itself; more trades energy for comfort where a learned model understates what
    /// heating or cooling does for comfort. Written only when not 1.
    #[serde(skip_serializing_if = "is_one")]
    pub comfort_weight: f64,
    pub mppi: MppiSection,
    pub cem: CemSection,
    pub exploration: ExplorationSection,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Mppi,
            rollouts: RolloutSource::Learned,
            samples: DEFAULT_SAMPLES / DEFAULT_MPPI_ITERATIONS as usize,
            horizon: DEFAULT_HORIZON,
            policy: None,
            disagreement_penalty: DEFAULT_DISAGREEMENT_PENALTY,
            comfort_weight: 1.0,
            mppi: MppiSection::default(),
            cem: CemSection::default(),
            exploration: ExplorationSection::default(),
        }
    }
}

impl ControllerSection {
    /// The rollout batch the planner's request buffers and the predictor's response and model
    /// buffers are both sized for: every sampling planner sends at most K samples of H steps.
    pub fn rollout_batch(&self) -> RolloutBatch {
        RolloutBatch { samples: self.samples, horizon: self.horizon }
    }

    /// Rollouts per decision of the configured sampling planner: `samples × iterations` for MPPI
    /// (1000 by default) and CEM, `samples` for random shooting and the others.
    pub fn rollout_budget(&self) -> usize {
        let iterations = match self.kind {
            ControllerKind::Mppi => self.mppi.iterations,
            ControllerKind::Cem => self.cem.iterations,
            _ => 1,
        };
        self.samples * iterations.max(1) as usize
    }

    /// Switches to `kind` at the same rollout budget per decision, so that planners are compared,
    /// not amounts of computation: random shooting gets the whole budget in one batch, CEM the
    /// budget split over its iterations with the best 10 % as elites, MPPI the budget split over
    /// its iterations. Other kinds only change the kind.
    pub fn switch_kind(&mut self, kind: ControllerKind) {
        let budget = self.rollout_budget();
        self.kind = kind;
        match kind {
            ControllerKind::RandomShooting => self.samples = budget,
            ControllerKind::Cem => {
                self.samples = (budget / self.cem.iterations.max(1) as usize).max(1);
                self.cem.elites = (self.samples / 10).max(1);
            }
            ControllerKind::Mppi => self.samples = (budget / self.mppi.iterations.max(1) as usize).max(1),
            _ => {}
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MppiSection {
    /// Sampling noise standard deviation (°C) of every setpoint.
    pub sigma_c: f64,
    /// Temperature λ of the importance weights (in cost units).
    pub lambda: f64,
    pub iterations: u32,
    /// Update the mean with the projected perturbations (biased away from the bounds; for
    /// comparison) instead of the raw noise.
    pub projected_update: bool,
    /// Step-to-step correlation of each sample's perturbation, in [0, 1) (0 = white noise).
    pub noise_correlation: f64,
    /// Adapt λ at every iteration so that the importance weights have this many effective samples
    /// (≥ 1; at most `controller.samples` are used, a larger target weighs every sample alike);
    /// 0: the fixed `lambda` (the paper).
    pub target_ess: f64,
    /// Adapt σ between iterations to the importance-weighted spread of the perturbations, per step
    /// and setpoint, never below this floor (°C); 0: σ fixed at `sigma_c` (the paper).
    pub adapted_sigma_floor_c: f64,
}

impl Default for MppiSection {
    fn default() -> Self {
        // λ and ρ from a sweep on the embedded building (Chicago, 8–14 January, model trained on
        // the 60 days before; services/planner/README.md): white noise and λ = 1 lost to the
        // rule-based policy on the paper's reward, λ = 0.2 with ρ = 0.9 beat it. λ is only the
        // fallback now that it is adapted to the target effective sample size.
        Self {
            sigma_c: 1.0,
            lambda: 0.2,
            iterations: DEFAULT_MPPI_ITERATIONS,
            projected_update: false,
            noise_correlation: 0.9,
            target_ess: DEFAULT_TARGET_ESS,
            adapted_sigma_floor_c: DEFAULT_ADAPTED_SIGMA_FLOOR_C,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CemSection {
    pub iterations: u32,
    pub elites: usize,
}

impl Default for CemSection {
    fn default() -> Self {
        Self { iterations: 5, elites: 100 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExplorationSection {
    /// Largest offset added to a setpoint (K).
    pub amplitude_k: f64,
    /// Chance that a window of `max_hold_steps` steps holds one perturbation (per zone).
    pub probability: f64,
    /// Shortest a perturbation is held (steps).
    pub min_hold_steps: u32,
    /// Longest a perturbation is held (steps); also the window length.
    pub max_hold_steps: u32,
}

impl Default for ExplorationSection {
    /// The same as `mb2c_control::ExplorationConfig::default()` (a planner test checks it): holds
    /// of 1–4 h, offsets up to ±5 K, a perturbation in every window (about 62 % of the zone-steps
    /// perturbed). Measured in `services/trainer/README.md` (exploration data cuts the 20-step
    /// error on off-rule setpoints) and in `docs/perfect-model-gap.md` ("More exploration": ±5 K in
    /// every window controls both tuning fortnights better than ±3 K in half of them).
    fn default() -> Self {
        Self { amplitude_k: 5.0, probability: 1.0, min_hold_steps: 4, max_hold_steps: 16 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Weighting {
    /// The paper's error-based weights.
    Weighted,
    Uniform,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSection {
    /// A model file to load; if absent, `mb2c run` trains one first (from `training_data`, or
    /// from `collect_days` of exploration data it collects just before the controlled period).
    pub path: Option<PathBuf>,
    /// Recordings to train on when `path` is absent.
    pub training_data: Vec<PathBuf>,
    /// Days of exploration data collected before the controlled period when there is neither a
    /// model nor training data (the paper's sliding window is two months).
    pub collect_days: u32,
    /// Where `mb2c run` writes the models it trains.
    pub dir: PathBuf,
    pub members: usize,
    pub hidden: Vec<usize>,
    pub epochs: usize,
    /// At least this many Adam steps per member: on few rows the epochs grow until they give
    /// them (0: exactly `epochs`, the paper's). See [`DEFAULT_MIN_STEPS`].
    pub min_steps: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub validation_fraction: f64,
    pub weighting: Weighting,
    /// Steps of history in the ensemble weights (C) and its discount (φ).
    pub weight_history: usize,
    pub weight_discount: f64,
    /// Steps of the multi-step (rollout) training loss (1 = the paper's one-step loss).
    pub rollout_steps: usize,
    /// Each member trains on its own bootstrap resample of the training rows.
    pub bootstrap: bool,
    /// The predictor's online correction of the rollouts' systematic error, per lead, hour of
    /// day and occupancy (`mb2c_predictor::bias`): residuals count half after this many days;
    /// 0 turns it off.
    pub bias_half_life_days: f64,
    /// Pseudo-samples of "no error" in every bin of that correction (shrinkage while a bin has
    /// few residuals).
    pub bias_prior_samples: f64,
    /// Occupied steps after each arrival whose PMV the predictor takes from an online comfort
    /// map of the zone's air temperature and humidity instead of the ensemble
    /// (`mb2c_predictor::arrival`: the building reports no PMV before people arrive, so the
    /// ensemble learns the first occupied PMV from a few dozen arrivals); 0 turns it off.
    /// [`DEFAULT_ARRIVAL_PMV_STEPS`] by default. Always written: recordings made before the key
    /// existed read as 0 ([`Scenario::from_recorded_toml`]).
    pub arrival_pmv_steps: usize,
    /// Days after which an occupied observation counts half in that map's fit.
    pub arrival_pmv_half_life_days: f64,
}

/// The first occupied hour (4 steps of 15 minutes) from the comfort map: on the two tuning
/// fortnights that are never reported 4, 8 and 16 are a plateau within 0.3 % of each other, well
/// ahead of 0 and 1; 4 is its smallest value (`docs/perfect-model-gap.md`, "The first occupied
/// quarter-hour").
pub const DEFAULT_ARRIVAL_PMV_STEPS: usize = 4;

/// At most a day of 15-minute steps from the comfort map (each step is an offset the map fits
/// per zone, so its normal equations grow with the square of this).
pub const MAX_ARRIVAL_PMV_STEPS: usize = 96;

/// The comfort map's memory: two weeks (clothing and the walls' state change with the season).
pub const DEFAULT_ARRIVAL_PMV_HALF_LIFE_DAYS: f64 = 14.0;

impl Default for ModelSection {
    fn default() -> Self {
        Self {
            path: None,
            training_data: Vec::new(),
            collect_days: 60,
            dir: PathBuf::from("models"),
            members: 5,
            hidden: vec![200, 200],
            epochs: 40,
            min_steps: DEFAULT_MIN_STEPS,
            batch_size: 512,
            learning_rate: 1e-3,
            validation_fraction: 0.2,
            weighting: Weighting::Weighted,
            weight_history: 4,
            weight_discount: 0.9,
            // Two-step loss: 20-step held-out temperature RMSE 0.454 → 0.391 °C over four seeds
            // (Chicago, the main job's 60-day collection; services/trainer/README.md).
            rollout_steps: 2,
            bootstrap: false,
            bias_half_life_days: 0.0,
            bias_prior_samples: 4.0,
            arrival_pmv_steps: DEFAULT_ARRIVAL_PMV_STEPS,
            arrival_pmv_half_life_days: DEFAULT_ARRIVAL_PMV_HALF_LIFE_DAYS,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainerSection {
    /// Retrain in situ every this many simulated days (0 = never).
    pub retrain_every_days: u32,
    /// Sliding window of the newest data used for each retraining.
    pub window_days: u32,
    /// Control steps between a retraining's snapshot and the step its model takes effect. The
    /// simulator holds that step's observation back until the trainer's verdict is out, so the
    /// steps at which models change never depend on how long training took (a day of 15-minute
    /// steps by default: in a deployment, the time the retraining may take).
    pub apply_after_steps: u32,
    /// How long the simulator waits for a verdict before going on without it (the run is then no
    /// longer reproducible, and says so).
    pub verdict_deadline_ms: u64,
    /// Recordings whose newest observations fill the window before the run's own (the data the
    /// model was trained on: `mb2c run` and `mb2c compare` set it), so that every retraining
    /// trains on a full sliding window, as the paper's two months, and not on the run so far.
    pub history: Vec<PathBuf>,
}

impl Default for TrainerSection {
    fn default() -> Self {
        Self {
            retrain_every_days: 7,
            window_days: 60,
            apply_after_steps: 96,
            verdict_deadline_ms: 600_000,
            history: Vec::new(),
        }
    }
}

impl TrainerSection {
    /// The step at which scheduled retraining `index` (1-based) snapshots its window: every
    /// `retrain_every_days` from the episode's first observation (step 0).
    pub fn snapshot_step(&self, index: u64, steps_per_day: u64) -> u64 {
        index * u64::from(self.retrain_every_days) * steps_per_day
    }

    /// The first step whose observation is handled with the outcome of retraining `index`.
    pub fn apply_step(&self, index: u64, steps_per_day: u64) -> u64 {
        self.snapshot_step(index, steps_per_day) + u64::from(self.apply_after_steps)
    }
}

/// How the comfort term of the reward charges |PMV|.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// The paper's: ρ · Norm(|PMV|), every bit of |PMV| costs.
    Linear,
    /// Energy subject to comfort: nothing inside |PMV| ≤ `band`, ρ · `steepness` · Norm(|PMV| − band) beyond it.
    Band,
}

/// Where the reward's min-max ranges come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormaliserKind {
    /// |PMV| over [0, 3], zone energy over [0, 2.2] kWh per step (`mb2c_control::RewardNormaliser::default`).
    Default,
    /// Fitted to the training data (the paper's min-max normalisation): `mb2c run`, `compare` and
    /// `frontier` fit `pmv_range` and `energy_range_kwh` on the recordings the model is trained
    /// on and write them here, so every service and the recording see the same numbers.
    Fitted,
}

/// The objective every planner optimises and the KPIs score (reward, violations).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardSection {
    /// ρ while a zone is occupied and while it is not (the paper: 4 and 0.1).
    pub rho_occupied: f64,
    pub rho_unoccupied: f64,
    pub normaliser: NormaliserKind,
    /// `normaliser = "fitted"`: the fitted ranges (min, max) of |PMV| and of a zone's step energy.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pmv_range: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy_range_kwh: Option<[f64; 2]>,
    /// |PMV| above which an occupied zone-step counts as a violation (and PMV-hours accrue).
    pub pmv_limit: f64,
    pub objective: Objective,
    /// `objective = "band"`: the |PMV| that costs nothing, and the slope factor beyond it.
    pub band: f64,
    pub steepness: f64,
}

impl Default for RewardSection {
    /// The paper's reward: ρ = 4 / 0.1, linear in |PMV|, violations beyond 0.7.
    fn default() -> Self {
        Self {
            rho_occupied: 4.0,
            rho_unoccupied: 0.1,
            normaliser: NormaliserKind::Default,
            pmv_range: None,
            energy_range_kwh: None,
            pmv_limit: 0.7,
            objective: Objective::Linear,
            band: 0.5,
            steepness: 10.0,
        }
    }
}

impl RewardSection {
    /// The comfort term's (band, steepness): (0, 1) for the paper's linear objective.
    pub fn comfort_band(&self) -> (f64, f64) {
        match self.objective {
            Objective::Linear => (0.0, 1.0),
            Objective::Band => (self.band, self.steepness),
        }
    }
}

/// The rule-based policy: the paper's campus policy by default, with the classical knobs of a
/// tuned one (setpoints, optimal start). The `rule-based` controller and the simulator's fallback use it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineSection {
    pub occupied_heating_c: f64,
    pub occupied_cooling_c: f64,
    pub unoccupied_heating_c: f64,
    pub unoccupied_cooling_c: f64,
    /// Optimal start: a zone gets its occupied setpoints this many minutes before its occupancy
    /// begins (a multiple of the 15-minute step; 0 = the paper's policy).
    pub optimal_start_min: u32,
}

impl Default for BaselineSection {
    /// The paper's: 21.1 / 23.3 °C occupied, 18.3 / 26.7 °C otherwise, no optimal start.
    fn default() -> Self {
        Self {
            occupied_heating_c: 21.1,
            occupied_cooling_c: 23.3,
            unoccupied_heating_c: 18.3,
            unoccupied_cooling_c: 26.7,
            optimal_start_min: 0,
        }
    }
}

impl BaselineSection {
    /// The control step the optimal-start lead is counted in.
    pub const STEP_MIN: u32 = 15;

    /// The optimal-start lead in control steps.
    pub fn optimal_start_steps(&self) -> usize {
        (self.optimal_start_min / Self::STEP_MIN) as usize
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingSection {
    /// Directory the recording is written to.
    pub dir: PathBuf,
}

impl Default for RecordingSection {
    fn default() -> Self {
        Self { dir: PathBuf::from("recordings") }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// How long the launcher waits for every service to connect before giving up.
    pub startup_timeout_ms: u64,
    /// `mb2c run` also runs the rule-based controller over the same period and prints both.
    pub baseline: bool,
}

impl Default for RunSection {
    fn default() -> Self {
        Self { startup_timeout_ms: 20_000, baseline: true }
    }
}

impl Scenario {
    /// Parses scenario TOML; `origin` names the source in errors (a path or `<inline>`).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let scenario: Scenario = toml::from_str(text)
            .map_err(|e| ScenarioError::Parse { origin: origin.to_string(), message: describe_toml_error(text, &e) })?;
        scenario.check().map_err(|(key, message)| ScenarioError::Invalid {
            origin: origin.to_string(),
            line: key_line(text, key).or_else(|| related_keys(key).iter().find_map(|k| key_line(text, k))),
            key: key.to_string(),
            message,
        })?;
        Ok(scenario)
    }

    /// Validates a scenario built or changed in code (command-line overrides, sweeps); `origin`
    /// names what changed it, since there is no file line to point at.
    pub fn validated(self, origin: &str) -> Result<Self, ScenarioError> {
        match self.check() {
            Ok(()) => Ok(self),
            Err((key, message)) => {
                Err(ScenarioError::Invalid { origin: origin.to_string(), line: None, key: key.to_string(), message })
            }
        }
    }

    /// Parses the scenario a recording's run metadata holds. Recordings made while the
    /// disagreement penalty defaulted to 0 wrote no `controller.disagreement_penalty` key when it
    /// was 0, so here an absent key means 0, not today's default. The same for
    /// `model.arrival_pmv_steps`, which recordings made before the comfort map do not have.
    pub fn from_recorded_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let mut scenario = Self::from_toml(text, origin)?;
        if key_line(text, "controller.disagreement_penalty").is_none() {
            scenario.controller.disagreement_penalty = 0.0;
        }
        if key_line(text, "model.arrival_pmv_steps").is_none() {
            scenario.model.arrival_pmv_steps = 0;
        }
        Ok(scenario)
    }

    pub fn from_path(path: &Path) -> Result<Self, ScenarioError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| ScenarioError::Io { path: path.to_path_buf(), source })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises to TOML")
    }

    /// A seed for one purpose (`"mppi"`, `"exploration"`, …) derived from the master seed, so
    /// that the random streams of different consumers of one scenario are unrelated.
    pub fn seed_for(&self, purpose: &str) -> u64 {
        // FNV-1a of the purpose, then SplitMix64 over it and the master seed.
        mb2c_hash::splitmix64(self.seed ^ mb2c_hash::fnv1a(purpose.as_bytes()))
    }

    /// Whether this run has an in-situ trainer: a controller that rolls out the learned model,
    /// which the trainer's models would replace, and a retraining schedule.
    pub fn retrains_in_situ(&self) -> bool {
        self.trainer.retrain_every_days > 0 && self.uses_learned_model()
    }

    /// Whether the controller rolls out the learned model (served by the predictor).
    pub fn uses_learned_model(&self) -> bool {
        self.controller.kind.needs_model() && self.controller.rollouts == RolloutSource::Learned
    }

    /// The first day as (month, day).
    pub fn start_month_day(&self) -> (u32, u32) {
        parse_month_day(&self.simulator.start).expect("validated on load")
    }

    /// The first out-of-range value, as (key, what is wrong).
    fn check(&self) -> Result<(), (&'static str, String)> {
        let invalid = |key: &'static str, message: String| (key, message);
        limits::check_sizes(self)?;
        if let Err(message) = parse_month_day(&self.simulator.start) {
            return Err(invalid("simulator.start", message));
        }
        if self.simulator.days == 0 {
            return Err(invalid("simulator.days", "must be at least 1".into()));
        }
        if !(0.0..=1.0).contains(&self.simulator.late_occupancy_probability) {
            return Err(invalid("simulator.late_occupancy_probability", "must be within [0, 1]".into()));
        }
        if self.simulator.forecast_steps < self.controller.horizon {
            return Err(invalid(
                "simulator.forecast_steps",
                format!("must be at least controller.horizon ({})", self.controller.horizon),
            ));
        }
        if self.controller.kind == ControllerKind::Ppo && self.controller.policy.is_none() {
            return Err(invalid(
                "controller.policy",
                "is missing: controller.kind = \"ppo\" needs a policy file".into(),
            ));
        }
        if self.controller.samples == 0 {
            return Err(invalid("controller.samples", "must be at least 1".into()));
        }
        if self.controller.horizon == 0 {
            return Err(invalid("controller.horizon", "must be at least 1".into()));
        }
        // NaN fails too.
        if self.controller.mppi.sigma_c.is_nan() || self.controller.mppi.sigma_c <= 0.0 {
            return Err(invalid("controller.mppi.sigma_c", "must be positive".into()));
        }
        if !(0.0..1.0).contains(&self.controller.mppi.noise_correlation) {
            return Err(invalid("controller.mppi.noise_correlation", "must be within [0, 1)".into()));
        }
        if self.controller.mppi.lambda.is_nan() || self.controller.mppi.lambda <= 0.0 {
            return Err(invalid("controller.mppi.lambda", "must be positive".into()));
        }
        let target = self.controller.mppi.target_ess;
        if !(target == 0.0 || (target.is_finite() && target >= 1.0)) {
            return Err(invalid(
                "controller.mppi.target_ess",
                format!("{target} must be 0 (the fixed lambda) or a number of samples ≥ 1"),
            ));
        }
        let floor = self.controller.mppi.adapted_sigma_floor_c;
        if !(floor.is_finite() && floor >= 0.0) {
            return Err(invalid(
                "controller.mppi.adapted_sigma_floor_c",
                format!("{floor} must be 0 (σ fixed) or a positive number"),
            ));
        }
        let penalty = self.controller.disagreement_penalty;
        if !(penalty.is_finite() && penalty >= 0.0) {
            return Err(invalid("controller.disagreement_penalty", format!("{penalty} must be a finite number ≥ 0")));
        }
        if self.model.arrival_pmv_steps > MAX_ARRIVAL_PMV_STEPS {
            return Err(invalid(
                "model.arrival_pmv_steps",
                format!("{} must be at most {MAX_ARRIVAL_PMV_STEPS} (a day of steps)", self.model.arrival_pmv_steps),
            ));
        }
        let half_life = self.model.arrival_pmv_half_life_days;
        if !(half_life.is_finite() && half_life > 0.0) {
            return Err(invalid(
                "model.arrival_pmv_half_life_days",
                format!("{half_life} must be a number of days > 0"),
            ));
        }
        let weight = self.controller.comfort_weight;
        if !(weight.is_finite() && weight > 0.0) {
            return Err(invalid("controller.comfort_weight", format!("{weight} must be a finite number > 0")));
        }
        if self.controller.cem.elites == 0 || self.controller.cem.elites > self.controller.samples {
            return Err(invalid("controller.cem.elites", "must be within 1..=controller.samples".into()));
        }
        let e = &self.controller.exploration;
        if !(0.0..=1.0).contains(&e.probability) {
            return Err(invalid("controller.exploration.probability", "must be within [0, 1]".into()));
        }
        if !(e.amplitude_k.is_finite() && e.amplitude_k >= 0.0) {
            return Err(invalid("controller.exploration.amplitude_k", "must be a finite number ≥ 0".into()));
        }
        if e.min_hold_steps == 0 || e.min_hold_steps > e.max_hold_steps {
            return Err(invalid(
                "controller.exploration.min_hold_steps",
                format!("must be within 1..=max_hold_steps ({})", e.max_hold_steps),
            ));
        }
        if !(1..=48).contains(&self.model.rollout_steps) {
            return Err(invalid("model.rollout_steps", "must be within 1..=48".into()));
        }
        if self.model.path.is_none()
            && self.model.training_data.is_empty()
            && self.model.collect_days == 0
            && self.controller.kind.needs_model()
            && self.controller.rollouts == RolloutSource::Learned
        {
            return Err(invalid(
                "model.collect_days",
                "is 0 while neither model.path nor model.training_data is given: there is nothing to learn from".into(),
            ));
        }
        if self.model.members == 0 {
            return Err(invalid("model.members", "must be at least 1".into()));
        }
        if self.model.hidden.is_empty() || self.model.hidden.contains(&0) {
            return Err(invalid("model.hidden", "needs at least one layer, each of at least one unit".into()));
        }
        if !(self.model.validation_fraction > 0.0 && self.model.validation_fraction < 1.0) {
            return Err(invalid("model.validation_fraction", "must be within (0, 1)".into()));
        }
        if !(self.model.bias_half_life_days.is_finite() && self.model.bias_half_life_days >= 0.0) {
            return Err(invalid("model.bias_half_life_days", "must be a number ≥ 0 (0: no correction)".into()));
        }
        if !(self.model.bias_prior_samples.is_finite() && self.model.bias_prior_samples >= 0.0) {
            return Err(invalid("model.bias_prior_samples", "must be a number ≥ 0".into()));
        }
        if !(0.0..=1.0).contains(&self.model.weight_discount) {
            return Err(invalid("model.weight_discount", "must be within [0, 1]".into()));
        }
        self.validate_reward().map_err(|(key, message)| invalid(key, message))?;
        self.validate_baseline().map_err(|(key, message)| invalid(key, message))?;
        Ok(())
    }

    fn validate_reward(&self) -> Result<(), (&'static str, String)> {
        let r = &self.reward;
        for (key, rho) in [("reward.rho_occupied", r.rho_occupied), ("reward.rho_unoccupied", r.rho_unoccupied)] {
            if !(rho.is_finite() && rho >= 0.0) {
                return Err((key, format!("{rho} must be a finite number ≥ 0")));
            }
        }
        if !(r.pmv_limit.is_finite() && r.pmv_limit > 0.0 && r.pmv_limit < 3.0) {
            return Err(("reward.pmv_limit", format!("{} must be within (0, 3)", r.pmv_limit)));
        }
        if !(r.band.is_finite() && (0.0..3.0).contains(&r.band)) {
            return Err(("reward.band", format!("{} must be within [0, 3)", r.band)));
        }
        if !(r.steepness.is_finite() && r.steepness > 0.0) {
            return Err(("reward.steepness", format!("{} must be a finite number > 0", r.steepness)));
        }
        for (key, range) in [("reward.pmv_range", r.pmv_range), ("reward.energy_range_kwh", r.energy_range_kwh)] {
            if let Some([lo, hi]) = range {
                if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                    return Err((key, format!("[{lo}, {hi}] must be finite with max > min")));
                }
                if r.normaliser == NormaliserKind::Default {
                    return Err((key, "is only read with normaliser = \"fitted\"".into()));
                }
            }
        }
        if r.normaliser == NormaliserKind::Fitted && r.pmv_range.is_some() != r.energy_range_kwh.is_some() {
            return Err((
                "reward.normaliser",
                "\"fitted\" needs both pmv_range and energy_range_kwh, or neither (then the launcher fits them)".into(),
            ));
        }
        Ok(())
    }

    fn validate_baseline(&self) -> Result<(), (&'static str, String)> {
        let b = &self.baseline;
        let pairs = [
            ("baseline.occupied_heating_c", b.occupied_heating_c, "baseline.occupied_cooling_c", b.occupied_cooling_c),
            (
                "baseline.unoccupied_heating_c",
                b.unoccupied_heating_c,
                "baseline.unoccupied_cooling_c",
                b.unoccupied_cooling_c,
            ),
        ];
        for (heating_key, heating, cooling_key, cooling) in pairs {
            for (key, value) in [(heating_key, heating), (cooling_key, cooling)] {
                if !(value.is_finite() && (10.0..=35.0).contains(&value)) {
                    return Err((key, format!("{value} °C must be within [10, 35]")));
                }
            }
            if heating >= cooling {
                return Err((heating_key, format!("{heating} °C must be below the cooling setpoint ({cooling} °C)")));
            }
        }
        let step = BaselineSection::STEP_MIN;
        if !b.optimal_start_min.is_multiple_of(step) {
            return Err((
                "baseline.optimal_start_min",
                format!("{} must be a multiple of the {step}-minute step", b.optimal_start_min),
            ));
        }
        if b.optimal_start_steps() >= self.controller.horizon {
            return Err((
                "baseline.optimal_start_min",
                format!(
                    "{} min must be shorter than the {} steps of occupancy the controller sees (controller.horizon)",
                    b.optimal_start_min, self.controller.horizon
                ),
            ));
        }
        Ok(())
    }
}

/// The line on which `key` (`section.sub.name`) is written in scenario TOML, if it is.
fn key_line(text: &str, key: &str) -> Option<usize> {
    let (table, name) = key.rsplit_once('.').unwrap_or(("", key));
    let mut current = String::new();
    for (index, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(header) = line.strip_prefix('[').and_then(|l| l.split(']').next()) {
            current = header.trim().to_string();
            continue;
        }
        let Some((k, _)) = line.split_once('=') else { continue };
        let k = k.trim().trim_matches('"');
        // A dotted key (`reward.band = 1`) at the top or in a parent table counts too.
        let full = if current.is_empty() { k.to_string() } else { format!("{current}.{k}") };
        if full == key || (current == table && k == name) {
            return Some(index + 1);
        }
    }
    None
}

/// Keys whose values a check on `key` also involves (a product, an ordering): when `key` itself
/// is not in the file (its default), the line of one of these is the one to look at.
fn related_keys(key: &str) -> &'static [&'static str] {
    match key {
        "simulator.forecast_steps" | "controller.samples" => &["controller.horizon"],
        "controller.mppi.iterations" | "controller.cem.iterations" => &["controller.samples", "controller.horizon"],
        "controller.cem.elites" => &["controller.samples"],
        "controller.exploration.min_hold_steps" => &["controller.exploration.max_hold_steps"],
        "model.hidden" => &["model.members"],
        "model.batch_size" => &["model.members", "model.hidden"],
        "model.collect_days" => &["controller.kind"],
        _ => &[],
    }
}

fn parse_month_day(text: &str) -> Result<(u32, u32), String> {
    const DAYS: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let bad = || format!("\"{text}\" is not a date as MM-DD (for example \"07-01\")");
    let (m, d) = text.split_once('-').ok_or_else(bad)?;
    let month: u32 = m.parse().map_err(|_| bad())?;
    let day: u32 = d.parse().map_err(|_| bad())?;
    if !(1..=12).contains(&month) || day == 0 || day > DAYS[(month - 1) as usize] {
        return Err(bad());
    }
    Ok((month, day))
}

/// toml's messages already name the key; add the line number, which people look for first.
fn describe_toml_error(text: &str, error: &toml::de::Error) -> String {
    let message = error.message().trim().to_string();
    match error.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            let snippet = text.lines().nth(line - 1).unwrap_or("").trim();
            format!("line {line} (`{snippet}`): {message}")
        }
        None => message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_is_the_embedded_default() {
        let s = Scenario::from_toml("", "<inline>").unwrap();
        assert_eq!(s, Scenario::default());
        assert_eq!(s.simulator.backend, BackendKind::Embedded);
        assert_eq!(s.controller.kind, ControllerKind::Mppi);
        assert_eq!(s.controller.rollouts, RolloutSource::Learned);
        assert!(s.model.path.is_none() && s.model.collect_days == 60 && s.run.baseline);
        assert_eq!(s.start_month_day(), (1, 1));
    }

    #[test]
    fn purpose_seeds_differ_and_follow_the_master_seed() {
        let mut s = Scenario::default();
        let (a, b) = (s.seed_for("mppi"), s.seed_for("exploration"));
        assert_ne!(a, b);
        assert_eq!(a, s.seed_for("mppi"));
        s.seed += 1;
        assert_ne!(a, s.seed_for("mppi"));
    }

    #[test]
    fn round_trips_through_toml() {
        let mut s = Scenario::default();
        s.controller.kind = ControllerKind::Mppi;
        s.simulator.weather = "fresno".into();
        s.model.path = Some("models/a.enn".into());
        let again = Scenario::from_toml(&s.to_toml(), "<inline>").unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let err = Scenario::from_toml("seed = 3\n[controller]\nsamplse = 10\n", "x.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("x.toml"), "{msg}");
        assert!(msg.contains("line 3"), "{msg}");
        assert!(msg.contains("samplse"), "{msg}");
    }

    #[test]
    fn the_removed_full_rollouts_option_is_refused_by_name() {
        // It was read nowhere: a scenario setting it now learns so instead of being ignored.
        let err = Scenario::from_toml("[recording]\nfull_rollouts = true\n", "r.toml").unwrap_err().to_string();
        assert!(err.contains("r.toml") && err.contains("line 2") && err.contains("full_rollouts"), "{err}");
    }

    #[test]
    fn wrong_type_is_named() {
        let msg = Scenario::from_toml("[simulator]\ndays = \"many\"\n", "y.toml").unwrap_err().to_string();
        assert!(msg.contains("line 2") && msg.contains("days"), "{msg}");
        let msg = Scenario::from_toml("[controller]\nkind = \"ppo\"\n", "y.toml").unwrap_err().to_string();
        assert!(msg.contains("kind") || msg.contains("ppo"), "{msg}");
    }

    #[test]
    fn reward_and_baseline_default_to_the_papers() {
        let s = Scenario::default();
        let r = &s.reward;
        assert_eq!((r.rho_occupied, r.rho_unoccupied, r.pmv_limit), (4.0, 0.1, 0.7));
        assert_eq!(
            (r.normaliser, r.objective, r.comfort_band()),
            (NormaliserKind::Default, Objective::Linear, (0.0, 1.0))
        );
        let b = &s.baseline;
        assert_eq!(
            (b.occupied_heating_c, b.occupied_cooling_c, b.unoccupied_heating_c, b.unoccupied_cooling_c),
            (21.1, 23.3, 18.3, 26.7)
        );
        assert_eq!(b.optimal_start_steps(), 0);
        let text = "[reward]\nobjective = \"band\"\nband = 0.4\nsteepness = 5.0\n[baseline]\noptimal_start_min = 45\n";
        let s = Scenario::from_toml(text, "<inline>").unwrap();
        assert_eq!((s.reward.comfort_band(), s.baseline.optimal_start_steps()), ((0.4, 5.0), 3));
    }

    #[test]
    fn a_bad_reward_or_baseline_value_names_file_line_and_key() {
        for (text, line, key) in [
            ("seed = 2\n[reward]\nrho_occupied = -1.0\n", 3, "reward.rho_occupied"),
            ("[reward]\nobjective = \"band\"\n\nsteepness = 0.0\n", 4, "reward.steepness"),
            ("[reward]\npmv_limit = 0.0\n", 2, "reward.pmv_limit"),
            ("[reward]\npmv_range = [0.0, 2.0]\n", 2, "reward.pmv_range"),
            ("[reward]\nnormaliser = \"fitted\"\nenergy_range_kwh = [1.0, 1.0]\n", 3, "reward.energy_range_kwh"),
            ("[baseline]\noccupied_heating_c = 24.0\n", 2, "baseline.occupied_heating_c"),
            (
                "[controller]\nhorizon = 20\n[baseline]\nunoccupied_cooling_c = 40.0\n",
                4,
                "baseline.unoccupied_cooling_c",
            ),
            ("[baseline]\noptimal_start_min = 20\n", 2, "baseline.optimal_start_min"),
            ("[baseline]\noptimal_start_min = 300\n", 2, "baseline.optimal_start_min"),
        ] {
            let msg = Scenario::from_toml(text, "bad.toml").unwrap_err().to_string();
            assert!(
                msg.contains("bad.toml") && msg.contains(&format!("line {line}")) && msg.contains(key),
                "{text:?} gave {msg}"
            );
        }
        // Mistyped or unknown keys in the new sections are named with their line by the parser.
        let msg = Scenario::from_toml("[reward]\nobjective = \"quadratic\"\n", "bad.toml").unwrap_err().to_string();
        assert!(msg.contains("line 2") && msg.contains("quadratic"), "{msg}");
        let msg = Scenario::from_toml("[baseline]\n\nlead = 2\n", "bad.toml").unwrap_err().to_string();
        assert!(msg.contains("line 3") && msg.contains("lead"), "{msg}");
    }

    #[test]
    fn the_arrival_comfort_map_is_on_for_the_first_occupied_hour_and_its_memory_validated() {
        let s = Scenario::default();
        assert_eq!((s.model.arrival_pmv_steps, s.model.arrival_pmv_half_life_days), (4, 14.0));
        let off = Scenario::from_toml("[model]\narrival_pmv_steps = 0\n", "<inline>").unwrap();
        assert_eq!(Scenario::from_toml(&off.to_toml(), "<again>").unwrap(), off);
        refused_on_line_3("model.arrival_pmv_half_life_days", &["0.0", "-2.0", "inf", "nan"]);
        refused_on_line_3("model.arrival_pmv_steps", &["97", "1000000000"]);
    }

    /// Each value of `key` (`table.name`), set on line 3 of a file, is refused naming the file, the
    /// line and the key.
    fn refused_on_line_3(key: &str, values: &[&str]) {
        let (table, name) = key.rsplit_once('.').unwrap();
        for value in values {
            let text = format!("seed = 2\n[{table}]\n{name} = {value}\n");
            let msg = Scenario::from_toml(&text, "k.toml").unwrap_err().to_string();
            assert!(msg.contains("k.toml") && msg.contains("line 3") && msg.contains(key), "{value}: {msg}");
        }
    }

    #[test]
    fn the_comfort_weight_defaults_to_the_reward_is_validated_and_written_only_when_set() {
        assert_eq!(Scenario::default().controller.comfort_weight, 1.0);
        // Left out at 1, so the scenarios (and hashes) of runs before the key stay what they were.
        assert!(!Scenario::default().to_toml().contains("comfort_weight"));
        let s = Scenario::from_toml("[controller]\ncomfort_weight = 1.5\n", "<inline>").unwrap();
        assert_eq!(s.controller.comfort_weight, 1.5);
        assert!(s.to_toml().contains("comfort_weight = 1.5"));
        assert_eq!(Scenario::from_toml(&s.to_toml(), "<again>").unwrap(), s);
        refused_on_line_3("controller.comfort_weight", &["0.0", "-1.0", "inf", "nan"]);
    }

    #[test]
    fn the_disagreement_penalty_defaults_to_the_tuned_value_is_validated_and_always_written() {
        let s = Scenario::from_toml("[controller]\ndisagreement_penalty = 0.5\n", "<inline>").unwrap();
        assert_eq!(s.controller.disagreement_penalty, 0.5);
        assert!(s.to_toml().contains("disagreement_penalty = 0.5"));
        assert_eq!(Scenario::default().controller.disagreement_penalty, DEFAULT_DISAGREEMENT_PENALTY);
        assert_eq!(Scenario::from_toml("", "<inline>").unwrap(), Scenario::default());
        assert!(Scenario::default().to_toml().contains("disagreement_penalty = 3"));
        let off = Scenario::from_toml("[controller]\ndisagreement_penalty = 0.0\n", "<inline>").unwrap();
        assert_eq!(off.controller.disagreement_penalty, 0.0);
        assert!(off.to_toml().contains("disagreement_penalty = 0.0"), "0 is written out: {}", off.to_toml());
        assert_eq!(Scenario::from_toml(&off.to_toml(), "<again>").unwrap(), off);
        refused_on_line_3("controller.disagreement_penalty", &["-1.0", "inf", "nan"]);
    }

    /// A recording made while the default was 0 has no key when the penalty was off; one made
    /// since has it whatever its value.
    #[test]
    fn a_recorded_scenario_without_the_penalty_key_was_unpenalised() {
        let old = Scenario::from_recorded_toml("seed = 3\n[controller]\nkind = \"mppi\"\n", "<old>").unwrap();
        assert_eq!(old.controller.disagreement_penalty, 0.0);
        assert_eq!(old.model.arrival_pmv_steps, 0, "recorded before the comfort map: none");
        let new = Scenario::default().to_toml();
        assert!(new.contains("arrival_pmv_steps = 4"), "{new}");
        assert_eq!(Scenario::from_recorded_toml(&new, "<new>").unwrap(), Scenario::default());
        let dotted = Scenario::from_recorded_toml("controller.disagreement_penalty = 1.5\n", "<dotted>").unwrap();
        assert_eq!(dotted.controller.disagreement_penalty, 1.5);
        let msg = Scenario::from_recorded_toml("[controller]\nsamples = 0\n", "rec.mcap").unwrap_err().to_string();
        assert!(msg.contains("rec.mcap") && msg.contains("controller.samples"), "{msg}");
    }

    #[test]
    fn key_lines_follow_tables_and_dotted_keys() {
        let text = "seed = 1\nreward.band = 0.3\n[controller.mppi]\nlambda = 1\n[reward]\nband = 2\n";
        assert_eq!(key_line(text, "controller.mppi.lambda"), Some(4));
        assert_eq!(key_line(text, "reward.band"), Some(2));
        assert_eq!(key_line(text, "simulator.days"), None);
    }

    #[test]
    fn invalid_values_name_the_key() {
        for (text, key) in [
            ("[simulator]\nstart = \"13-01\"\n", "simulator.start"),
            ("[simulator]\ndays = 0\n", "simulator.days"),
            ("[controller]\nsamples = 0\n", "controller.samples"),
            ("[controller.mppi]\nlambda = -1.0\n", "controller.mppi.lambda"),
            ("[controller.mppi]\nadapted_sigma_floor_c = -1.0\n", "controller.mppi.adapted_sigma_floor_c"),
            ("[controller.mppi]\ntarget_ess = 0.5\n", "controller.mppi.target_ess"),
            ("[model]\nhidden = []\n", "model.hidden"),
            ("[controller]\nhorizon = 80\n", "simulator.forecast_steps"),
            ("[controller.exploration]\nmin_hold_steps = 20\n", "controller.exploration.min_hold_steps"),
        ] {
            let msg = Scenario::from_toml(text, "z.toml").unwrap_err().to_string();
            assert!(msg.contains(key), "{text:?} gave {msg}");
        }
    }
}

/// The arguments every service process takes: which domain, which run, which scenario.
/// The launcher passes them; a person deploying a service alone passes them by hand.
#[derive(Debug, Clone, clap::Args)]
pub struct ServiceArgs {
    /// iceoryx2 domain (shared-memory prefix) of the run; every process of a run uses the same one.
    #[arg(long)]
    pub domain: String,
    /// Run id stamped on every message.
    #[arg(long, default_value = "run")]
    pub run_id: String,
    /// Scenario file (TOML); the embedded default if absent.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
}

impl ServiceArgs {
    pub fn load_scenario(&self) -> Result<Scenario, ScenarioError> {
        match &self.scenario {
            Some(path) => Scenario::from_path(path),
            None => Ok(Scenario::default()),
        }
    }
}

/// Printed on stdout by a service once all its ports exist, so a launcher can start the next one
/// knowing nothing published from then on is lost (the sd_notify idea, on a pipe).
pub const READY_LINE: &str = "mb2c-ready";

/// Tells the launcher (if any) that this service is connected.
pub fn announce_ready(service: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{READY_LINE} {service}");
    let _ = out.flush();
}
