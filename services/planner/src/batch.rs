//! The part every sampling planner shares: sample sequences into the model's request buffer,
//! roll them out, and cost them, with buffers allocated once.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use mb2c_msgs::PlanDisagreement;

use crate::cost::Cost;
use crate::plan::{Clock, CostStats, PlanError, PlanInput, Stopwatch};
use crate::rollout::{RolloutError, RolloutIo, RolloutModel, RolloutRequest, RolloutStats, check_len};

/// Samples per rayon task when costing (enough work per task to amortise the scheduling).
const COST_MIN_LEN: usize = 8;

/// The problem one batch is evaluated on.
pub(crate) struct Problem<'a> {
    pub state: &'a [f32],
    /// `horizon × environment`.
    pub environment: &'a [f32],
    /// `horizon × zones`.
    pub occupied: &'a [bool],
    pub zones: usize,
    pub horizon: usize,
    /// Sequences per evaluation.
    pub samples: usize,
    /// The control step being planned (for the model's request header).
    pub step: u64,
}

impl<'a> Problem<'a> {
    /// The first `horizon` steps of a checked input ([`crate::plan::check_input`]).
    pub fn new(input: &PlanInput<'a>, environment: usize, zones: usize, horizon: usize, samples: usize) -> Self {
        Problem {
            state: input.state,
            environment: &input.forecast_env[..horizon * environment],
            occupied: &input.occupied[..horizon * zones],
            zones,
            horizon,
            samples,
            step: input.step,
        }
    }
}

/// Samples and their costs, for up to `max_samples` sequences of up to `max_horizon` steps.
#[derive(Debug)]
pub(crate) struct SampleBatch {
    action: usize,
    max_samples: usize,
    max_horizon: usize,
    /// The planner's own copy of what it sent (a sent request belongs to the server).
    samples: Vec<f32>,
    /// What the planner drew for each sample, kept beside it (MPPI's raw noise, which its update
    /// sums again: drawing it twice cost as much as the rest of its selection).
    noise: Vec<f64>,
    costs: Vec<f64>,
    /// The members' spread per sample (when the cost penalises it): (Σ_t √v_t, √v_0).
    spreads: Vec<(f64, f64)>,
    /// (samples, horizon) of the last evaluation.
    shape: (usize, usize),
    /// Whether the last evaluation asked for the disagreement (the cost penalises it).
    penalised: bool,
}

pub(crate) struct Evaluation {
    pub stats: RolloutStats,
    pub cost: CostStats,
    pub invalid: usize,
}

impl SampleBatch {
    pub fn new(max_samples: usize, max_horizon: usize, action: usize) -> Self {
        Self {
            action,
            max_samples,
            max_horizon,
            samples: vec![0.0; max_samples * max_horizon * action],
            noise: vec![0.0; max_samples * max_horizon * action],
            costs: vec![0.0; max_samples],
            spreads: vec![(0.0, 0.0); max_samples],
            shape: (0, 0),
            penalised: false,
        }
    }

    /// Sequence `k` of the last evaluation (`horizon × action`).
    pub fn sample(&self, k: usize) -> &[f32] {
        let len = self.shape.1 * self.action;
        &self.samples[k * len..(k + 1) * len]
    }

    /// What the fill kept for sequence `k` of the last evaluation (`horizon × action`).
    pub fn noise(&self, k: usize) -> &[f64] {
        let len = self.shape.1 * self.action;
        &self.noise[k * len..(k + 1) * len]
    }

    /// Costs of the last evaluation (non-finite ones replaced by +∞).
    pub fn costs(&self) -> &[f64] {
        &self.costs[..self.shape.0]
    }

    /// The members' disagreement along the last evaluation's samples, averaged with `weights`
    /// (sample, weight) summing to 1, or `None` if the cost did not penalise it. Samples with
    /// weight 0 (e.g. a non-finite cost) are left out.
    pub fn disagreement(&self, weights: impl Iterator<Item = (usize, f64)>) -> Option<PlanDisagreement> {
        if !self.penalised {
            return None;
        }
        let mut mean = PlanDisagreement::default();
        for (k, w) in weights.filter(|&(_, w)| w != 0.0) {
            let (sum, first) = self.spreads[k];
            mean.horizon_sum += w * sum;
            mean.first_step += w * first;
        }
        Some(mean)
    }

    /// Fills `samples` sequences with `fill(k, sequence, kept)` (each sequence must be feasible;
    /// `kept`, as long, is the planner's to keep what it drew: [`Self::noise`]) straight into the
    /// model's request buffer, rolls them out and costs them from the model's response.
    pub fn evaluate<C: Cost + ?Sized>(
        &mut self,
        model: &mut dyn RolloutModel,
        cost: &C,
        problem: &Problem<'_>,
        iteration: u32,
        watch: &mut Stopwatch<'_>,
        fill: impl Fn(usize, &mut [f32], &mut [f64]) + Sync,
    ) -> Result<Evaluation, PlanError> {
        let (horizon, samples) = (problem.horizon, problem.samples);
        debug_assert!(samples <= self.max_samples && horizon <= self.max_horizon);
        let rollout_err = |source| PlanError::Rollout { iteration, source };
        let seq_len = horizon * self.action;
        self.shape = (samples, horizon);
        self.penalised = cost.disagreement_penalty() > 0.0;
        let request = RolloutRequest {
            initial_state: problem.state,
            environment: problem.environment,
            samples,
            horizon,
            step: problem.step,
            iteration,
        };
        let mut io = BatchIo {
            fill: &fill,
            cost,
            problem,
            seq_len,
            action: self.action,
            own: &mut self.samples[..samples * seq_len],
            kept: &mut self.noise[..samples * seq_len],
            costs: &mut self.costs[..samples],
            spreads: &mut self.spreads[..samples],
            penalty: cost.disagreement_penalty(),
            clock: watch.clock(),
            callback_ns: 0,
            wrote: false,
            read: false,
            error: None,
        };
        let start = watch.now();
        let stats = model.rollout(&request, &mut io).map_err(rollout_err)?;
        let elapsed = watch.now().saturating_sub(start);
        watch.add_model_ns(elapsed.saturating_sub(io.callback_ns));
        watch.add_call(stats.bus_ns);
        if let Some(error) = io.error {
            return Err(rollout_err(error));
        }
        if !io.wrote || !io.read {
            let missing = if io.wrote { "returned no predictions" } else { "never asked for the actions" };
            return Err(rollout_err(RolloutError::Protocol(format!("the model {missing}"))));
        }

        let (mut min, mut max, mut sum, mut valid) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for &c in &self.costs[..samples] {
            if c.is_finite() {
                min = min.min(c);
                max = max.max(c);
                sum += c;
                valid += 1;
            }
        }
        if valid == 0 {
            return Err(PlanError::AllSamplesInvalid { iteration, samples });
        }
        Ok(Evaluation { stats, cost: CostStats { min, mean: sum / valid as f64, max }, invalid: samples - valid })
    }
}

/// The planner's side of one rollout call: samples into the lent request buffer, costs from the
/// lent response.
struct BatchIo<'a, F, C: ?Sized> {
    fill: &'a F,
    cost: &'a C,
    problem: &'a Problem<'a>,
    seq_len: usize,
    action: usize,
    /// The planner's own copy of what it sent (a sent request belongs to the server).
    own: &'a mut [f32],
    /// What the fill keeps per sample.
    kept: &'a mut [f64],
    costs: &'a mut [f64],
    /// (Σ_t √v_t, √v_0) per sample, filled when `penalty` > 0.
    spreads: &'a mut [(f64, f64)],
    /// The cost's disagreement penalty (0: not asked for).
    penalty: f64,
    clock: Option<Clock<'a>>,
    /// Time spent in these callbacks (selection time, not model time).
    callback_ns: u64,
    wrote: bool,
    read: bool,
    error: Option<RolloutError>,
}

impl<F, C> BatchIo<'_, F, C>
where
    F: Fn(usize, &mut [f32], &mut [f64]) + Sync,
    C: Cost + ?Sized,
{
    fn now(&self) -> u64 {
        self.clock.map_or(0, |c| c())
    }
}

impl<F, C> RolloutIo for BatchIo<'_, F, C>
where
    F: Fn(usize, &mut [f32], &mut [f64]) + Sync,
    C: Cost + ?Sized,
{
    fn write_actions(&mut self, actions: &mut [f32]) {
        let start = self.now();
        if let Err(e) = check_len("action buffer from the model", self.own.len(), actions.len()) {
            self.error = Some(e);
            return;
        }
        let (fill, seq_len) = (self.fill, self.seq_len);
        // Sample into our own buffer (read back later) and stream the same values into the
        // request; one task per sample, so the values do not depend on the thread count.
        let kept = self.kept.par_chunks_exact_mut(seq_len);
        actions
            .par_chunks_exact_mut(seq_len)
            .zip(self.own.par_chunks_exact_mut(seq_len))
            .zip(kept)
            .enumerate()
            .for_each(|(k, ((out, mine), kept))| {
                fill(k, mine, kept);
                out.copy_from_slice(mine);
            });
        self.wrote = true;
        self.callback_ns += self.now().saturating_sub(start);
    }

    fn read_predictions(&mut self, predicted: &[f32]) {
        self.read_rollout(predicted, None);
    }

    fn wants_disagreement(&self) -> bool {
        self.penalty > 0.0
    }

    fn read_rollout(&mut self, predicted: &[f32], disagreement: Option<&[f32]>) {
        let start = self.now();
        let p = self.problem;
        let (horizon, zones, state, action, seq_len) = (p.horizon, p.zones, p.state.len(), self.action, self.seq_len);
        if let Err(e) = check_len("predicted states from the model", p.samples * horizon * state, predicted.len()) {
            self.error = Some(e);
            return;
        }
        if let Some(Err(e)) =
            disagreement.map(|d| check_len("disagreement from the model", p.samples * horizon, d.len()))
        {
            self.error = Some(e);
            return;
        }
        let (own, cost, occupied, penalty) = (&*self.own, self.cost, p.occupied, self.penalty);
        let costs = self.costs.par_iter_mut().zip(self.spreads.par_iter_mut());
        costs.with_min_len(COST_MIN_LEN).enumerate().for_each(|(k, (c, spread))| {
            let trajectory = &predicted[k * horizon * state..(k + 1) * horizon * state];
            let sequence = &own[k * seq_len..(k + 1) * seq_len];
            // Fixed order within a sample: step 0 first.
            let mut total = 0.0f64;
            for t in 0..horizon {
                total += cost.step_cost(
                    t,
                    &trajectory[t * state..(t + 1) * state],
                    &sequence[t * action..(t + 1) * action],
                    &occupied[t * zones..(t + 1) * zones],
                );
            }
            if penalty > 0.0 {
                // A model without members returns none: no disagreement.
                *spread = disagreement.map_or((0.0, 0.0), |d| spread_of(&d[k * horizon..(k + 1) * horizon]));
                total += penalty * spread.0;
            }
            *c = if total.is_finite() { total } else { f64::INFINITY };
        });
        self.read = true;
        self.callback_ns += self.now().saturating_sub(start);
    }
}

/// (Σ_t √v_t, √v_0) of one sample's per-step disagreement v (a variance, ≥ 0; a negative or NaN
/// value from a broken model stays NaN and makes the cost non-finite).
fn spread_of(variances: &[f32]) -> (f64, f64) {
    let root = |v: f32| f64::from(v).sqrt();
    (variances.iter().map(|&v| root(v)).sum(), variances.first().map_or(0.0, |&v| root(v)))
}

/// The seed of a step's sampling noise, from the planner's seed and the step (a SplitMix64 mix,
/// so that neighbouring steps and seeds give unrelated streams).
pub fn noise_seed(seed: u64, step: u64) -> u64 {
    mb2c_hash::splitmix64(seed ^ mb2c_hash::splitmix64(step ^ 0x6d62_3263_706c_616e))
}

/// Per-step ChaCha key; each (iteration, sample) draws from its own stream of it.
#[derive(Clone, Copy)]
pub(crate) struct NoiseKey([u8; 32]);

impl NoiseKey {
    pub fn new(noise_seed: u64) -> Self {
        let mut key = [0u8; 32];
        let mut x = noise_seed;
        for chunk in key.chunks_exact_mut(8) {
            x = mb2c_hash::splitmix64(x);
            chunk.copy_from_slice(&x.to_le_bytes());
        }
        Self(key)
    }
    /// The generator of sample `k` in iteration `iteration`.
    pub fn rng(&self, iteration: u32, k: usize) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::from_seed(self.0);
        rng.set_stream((u64::from(iteration) << 40) | k as u64);
        rng
    }
}
