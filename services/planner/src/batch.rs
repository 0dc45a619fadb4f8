//! The part every sampling planner shares: sample sequences into the model's request buffer,
//! roll them out, and cost them, with buffers allocated once.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::cost::Cost;
use crate::plan::{CostStats, PlanError, Stopwatch};
use crate::rollout::{RolloutModel, RolloutStats, check_len};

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
}

/// Samples and their costs, for up to `max_samples` sequences of up to `max_horizon` steps.
#[derive(Debug)]
pub(crate) struct SampleBatch {
    action: usize,
    max_samples: usize,
    max_horizon: usize,
    /// The planner's own copy of what it sent (a sent request belongs to the server).
    samples: Vec<f32>,
    costs: Vec<f64>,
    /// (samples, horizon) of the last evaluation.
    shape: (usize, usize),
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
            costs: vec![0.0; max_samples],
            shape: (0, 0),
        }
    }

    /// Sequence `k` of the last evaluation (`horizon × action`).
    pub fn sample(&self, k: usize) -> &[f32] {
        let len = self.shape.1 * self.action;
        &self.samples[k * len..(k + 1) * len]
    }

    /// Costs of the last evaluation (non-finite ones replaced by +∞).
    pub fn costs(&self) -> &[f64] {
        &self.costs[..self.shape.0]
    }

    /// Fills `samples` sequences with `fill(k, sequence)` (each sequence must be feasible), writes
    /// them into the model's request buffer, rolls them out and costs them.
    pub fn evaluate<C: Cost + ?Sized>(
        &mut self,
        model: &mut dyn RolloutModel,
        cost: &C,
        problem: &Problem<'_>,
        iteration: u32,
        watch: &mut Stopwatch<'_>,
        fill: impl Fn(usize, &mut [f32]) + Sync,
    ) -> Result<Evaluation, PlanError> {
        let (horizon, samples) = (problem.horizon, problem.samples);
        debug_assert!(samples <= self.max_samples && horizon <= self.max_horizon);
        let rollout_err = |source| PlanError::Rollout { iteration, source };
        let seq_len = horizon * self.action;
        let own = &mut self.samples[..samples * seq_len];
        self.shape = (samples, horizon);

        let t = watch.now();
        let request = model.actions_mut(samples, horizon).map_err(rollout_err)?;
        watch.add_model(t);
        check_len("action buffer from the model", own.len(), request.len()).map_err(rollout_err)?;
        // Sample into our own buffer (read back later) and stream the same values into the
        // request; one task per sample, so the values do not depend on the thread count.
        request.par_chunks_exact_mut(seq_len).zip(own.par_chunks_exact_mut(seq_len)).enumerate().for_each(
            |(k, (out, mine))| {
                fill(k, mine);
                out.copy_from_slice(mine);
            },
        );

        let t = watch.now();
        let output = model.run(problem.state, problem.environment).map_err(rollout_err)?;
        watch.add_model(t);
        watch.add_call(output.stats.bus_ns);
        let state = problem.state.len();
        check_len("predicted states from the model", samples * horizon * state, output.predicted.len())
            .map_err(rollout_err)?;

        let (predicted, own, occupied, zones, action) = (output.predicted, &*own, problem.occupied, problem.zones, self.action);
        self.costs[..samples].par_iter_mut().with_min_len(COST_MIN_LEN).enumerate().for_each(|(k, c)| {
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
            *c = if total.is_finite() { total } else { f64::INFINITY };
        });
        let stats = output.stats;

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

/// The seed of a step's sampling noise, from the planner's seed and the step (a SplitMix64 mix,
/// so that neighbouring steps and seeds give unrelated streams).
pub fn noise_seed(seed: u64, step: u64) -> u64 {
    splitmix64(seed ^ splitmix64(step ^ 0x6d62_3263_706c_616e))
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Per-step ChaCha key; each (iteration, sample) draws from its own stream of it.
#[derive(Clone, Copy)]
pub(crate) struct NoiseKey([u8; 32]);

impl NoiseKey {
    pub fn new(noise_seed: u64) -> Self {
        let mut key = [0u8; 32];
        let mut x = noise_seed;
        for chunk in key.chunks_exact_mut(8) {
            x = splitmix64(x);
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
