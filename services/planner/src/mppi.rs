//! Model Predictive Path Integral control (the paper's Algorithm 1).
//!
//! Per iteration: sample K perturbations ε^k ~ N(0, σ²) of the mean sequence, project every
//! perturbed (heating, cooling) pair into the feasible set, roll the K sequences out, cost them
//! (C_k = Σ_t −R(ŝ_{t+1}, occupancy_t)), and update a_t += Σ_k ω_k ε'^k_t with
//! ω_k = exp(−(C_k − β)/λ) / η, β = min_k C_k, η = Σ_k exp(−(C_k − β)/λ).
//!
//! Two deliberate departures from the paper's listing:
//! - its line 12 writes ω = exp(C_k − β)/η, dropping the −1/λ of line 11; that would give the
//!   *most* costly samples the most weight. We use the correct exp(−(C_k − β)/λ).
//! - the samples are projected into the bounds before they are rolled out, but the update uses
//!   the *raw* perturbations ε^k, and only the planned output is projected. Updating with the
//!   projected perturbations (projected sample − mean) keeps the mean a convex combination of
//!   feasible sequences, but biases it away from every bound: at a bound all projected
//!   perturbations point inwards, so unless the weights are concentrated the mean is pushed off
//!   the bound even when the bound is the cheapest action. Energy-optimal setpoints often sit on
//!   a bound (the set-back of an empty zone), and on the 5-zone building this bias cost 15 % more
//!   energy than the rule-based policy (unoccupied heating setpoints 19.5 °C instead of 18.3 °C;
//!   measured, see `services/planner/README.md`). With the raw noise, flat weights leave the mean
//!   where it is, and a mean beyond a bound (which happens when the bound is best) projects onto
//!   it. `MppiConfig::projected_update` restores the convex update for comparison.
//!
//! After planning, the sequence is kept and shifted at the next step (Algorithm 1, lines 15–17),
//! the entering step being the last action repeated or the rule-based action ([`WarmStart`]).

use rand::Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use mb2c_msgs::SetpointBounds;

use crate::batch::{NoiseKey, Problem, SampleBatch, noise_seed};
use crate::cost::Cost;
use crate::noise::NoiseStd;
use crate::plan::{PlanError, PlanInput, PlanOutput, Planner, Stopwatch, check_input, check_sizes, project_sequence};
use crate::policy::BasePolicy;
use crate::rollout::RolloutModel;
use crate::warm::{MeanSequence, WarmStart};
use mb2c_control::RuleBased as CampusRule;

/// Largest action vector the correlated noise supports (its recursion state lives on the stack).
const MAX_ACTION: usize = 64;

/// The perturbation of sample `k` in `iteration`, step by step: ε_0 = σ_0 n_0 and
/// ε_t = ρ ε_{t−1} + √(1 − ρ²) σ_t n_t (with one σ for every step a stationary AR(1) with standard
/// deviation σ at every step; ρ = 0 is white noise). `sigma` is σ per action dimension, repeated
/// for every step, or one σ per (step, dimension) when it is as long as `len` (the adapted σ).
/// Calls `f(i, ε)` for i over the `horizon × action` values in order. Sampling and the raw-noise
/// update both draw through here, so they see the same ε.
#[inline]
fn perturbation(
    key: &NoiseKey,
    iteration: u32,
    k: usize,
    (sigma, action): (&[f64], usize),
    rho: f64,
    len: usize,
    mut f: impl FnMut(usize, f64),
) {
    let mut rng = key.rng(iteration, k);
    let mut previous = [0.0f64; MAX_ACTION];
    let innovation = (1.0 - rho * rho).sqrt();
    let per_step = sigma.len() >= len;
    for i in 0..len {
        let d = i % action;
        let s = if per_step { sigma[i] } else { sigma[d] };
        let n: f64 = rng.sample(StandardNormal);
        let e = if i < action { s * n } else { rho * previous[d] + innovation * s * n };
        previous[d] = e;
        f(i, e);
    }
}

/// The σ the samples of an iteration are drawn with: per action dimension, or per (step,
/// dimension) when adapted (`len` = horizon × action values).
fn sampling_sigma<'a>(config: &MppiConfig, sigma: &'a [f64], step_sigma: &'a [f64], len: usize) -> &'a [f64] {
    if config.adapted_sigma_floor_c.is_some() { &step_sigma[..len] } else { sigma }
}

/// Samples per partial sum of the update. Fixed (not per thread), so that the sum is taken in
/// the same order whatever the thread count.
const UPDATE_CHUNK: usize = 64;

#[derive(Debug, Clone, PartialEq)]
pub struct MppiConfig {
    /// K.
    pub samples: usize,
    /// H (shortened to the forecast near the end of an episode).
    pub horizon: usize,
    /// σ per action dimension (°C).
    pub noise_std: NoiseStd,
    /// λ, in cost units: smaller concentrates the weights on the best samples.
    pub temperature: f64,
    /// Sample–weight–update rounds per step (each is one rollout call).
    pub iterations: u32,
    pub warm_start: WarmStart,
    /// Seeds the noise, with the step: same seed and step → same samples.
    pub seed: u64,
    /// Update with the projected perturbations instead of the raw ones (see the module docs).
    pub projected_update: bool,
    /// Step-to-step correlation ρ of each sample's perturbation (0 = white noise). The paper
    /// samples "with Brownian motion": correlated perturbations are held for hours, the time
    /// scale on which a zone responds, instead of flickering every 15 minutes.
    pub noise_correlation: f64,
    /// Adapt λ per iteration so that the effective sample size of the weights is this many samples
    /// (within [`ESS_TOLERANCE`]); `temperature` is then only the fallback when no λ in
    /// [`LAMBDA_RANGE`] reaches it. `None`: the fixed `temperature` (the paper).
    pub target_ess: Option<f64>,
    /// Adapt σ between iterations: after each update, σ of every (step, dimension) becomes the
    /// importance-weighted standard deviation of the samples' perturbations around the update, never
    /// below this floor (°C); every plan starts again from `noise_std`. With several iterations
    /// this narrows the search onto the optimum the way the cross-entropy method's refit does,
    /// with MPPI's soft weights instead of hard elites. `None`: σ fixed (the paper).
    pub adapted_sigma_floor_c: Option<f64>,
}

/// Relative tolerance of the adapted λ's effective sample size.
pub const ESS_TOLERANCE: f64 = 0.05;
/// The λ an adaptation may choose (cost units).
pub const LAMBDA_RANGE: (f64, f64) = (1e-6, 1e6);

impl Default for MppiConfig {
    /// The paper's K = 1000, H = 20, with the scenario defaults σ = 1 °C, λ = 0.2, ρ = 0.9, one
    /// iteration.
    fn default() -> Self {
        Self {
            samples: mb2c_scenario::DEFAULT_SAMPLES,
            horizon: mb2c_scenario::DEFAULT_HORIZON,
            noise_std: NoiseStd::Uniform(1.0),
            temperature: 0.2,
            iterations: 1,
            warm_start: WarmStart::AppendLast,
            seed: 0,
            projected_update: false,
            noise_correlation: 0.9,
            target_ess: None,
            adapted_sigma_floor_c: None,
        }
    }
}

pub struct Mppi<C, P = CampusRule> {
    config: MppiConfig,
    zones: usize,
    sigma: Vec<f64>,
    /// σ per (step, dimension) of the current iteration when σ is adapted (`horizon × action`).
    step_sigma: Vec<f64>,
    cost: C,
    policy: P,
    batch: SampleBatch,
    mean: MeanSequence,
    weights: Vec<f64>,
    /// One `horizon × action` partial sum per UPDATE_CHUNK samples; with an adapted σ followed by
    /// the partial sums of ω ε² (a second `horizon × action` block per chunk).
    partials: Vec<f64>,
    /// The mean projected into the bounds: the planned sequence.
    planned: Vec<f64>,
    output: PlanOutput,
}

impl<C: Cost> Mppi<C, CampusRule> {
    pub fn new(config: MppiConfig, zones: usize, cost: C) -> Result<Self, PlanError> {
        Self::with_policy(config, zones, cost, CampusRule::default())
    }
}

impl<C: Cost, P: BasePolicy> Mppi<C, P> {
    /// Allocates every buffer for `config.samples × config.horizon` once.
    pub fn with_policy(config: MppiConfig, zones: usize, cost: C, policy: P) -> Result<Self, PlanError> {
        check_sizes(zones, ("mppi.horizon", config.horizon), Some(("mppi.samples", config.samples)))?;
        if !(config.temperature.is_finite() && config.temperature > 0.0) {
            return Err(PlanError::config(
                "mppi.temperature",
                format!("{} is not a positive number", config.temperature),
            ));
        }
        if config.iterations == 0 {
            return Err(PlanError::config("mppi.iterations", "at least one iteration"));
        }
        if !(0.0..1.0).contains(&config.noise_correlation) {
            return Err(PlanError::config(
                "mppi.noise_correlation",
                format!("{} is not within [0, 1)", config.noise_correlation),
            ));
        }
        if let Some(target) = config.target_ess
            && !(target.is_finite() && target >= 1.0 && target <= config.samples as f64)
        {
            return Err(PlanError::config(
                "mppi.target_ess",
                format!("{target} is not within 1..=samples ({})", config.samples),
            ));
        }
        if let Some(floor) = config.adapted_sigma_floor_c
            && !(floor.is_finite() && floor > 0.0)
        {
            return Err(PlanError::config("mppi.adapted_sigma_floor_c", format!("{floor} is not a positive number")));
        }
        if 2 * zones > MAX_ACTION {
            return Err(PlanError::config("zones", format!("{zones} zones: at most {} supported", MAX_ACTION / 2)));
        }
        let sigma = config.noise_std.resolve(zones, "mppi.noise_std")?;
        let action = 2 * zones;
        let (k, h) = (config.samples, config.horizon);
        let blocks = if config.adapted_sigma_floor_c.is_some() { 2 } else { 1 };
        Ok(Self {
            sigma,
            step_sigma: vec![0.0; if blocks == 2 { h * action } else { 0 }],
            cost,
            policy,
            batch: SampleBatch::new(k, h, action),
            mean: MeanSequence::new(h, action),
            weights: vec![0.0; k],
            partials: vec![0.0; k.div_ceil(UPDATE_CHUNK) * blocks * h * action],
            planned: vec![0.0; h * action],
            output: PlanOutput { planner: "mppi", ..PlanOutput::default() },
            zones,
            config,
        })
    }

    pub fn config(&self) -> &MppiConfig {
        &self.config
    }

    /// The current mean sequence (`horizon × action`): the warm start of the next step (it may
    /// lie beyond a bound; the planned sequence is its projection).
    pub fn mean_sequence(&self) -> &[f64] {
        self.mean.values()
    }

    /// Normalised importance weights ω_k = exp(−(C_k − β)/λ)/η with the configured λ, or the λ
    /// adapted to the target effective sample size; returns (effective sample size, λ).
    fn weigh(&mut self, samples: usize) -> (f64, f64) {
        let lambda = match self.config.target_ess {
            Some(target) => self.adapted_lambda(samples, target),
            None => self.config.temperature,
        };
        (self.weigh_with(samples, lambda), lambda)
    }

    /// ω_k for λ = `lambda`; returns the effective sample size 1 / Σ ω².
    fn weigh_with(&mut self, samples: usize, lambda: f64) -> f64 {
        let costs = self.batch.costs();
        let beta = costs.iter().copied().fold(f64::INFINITY, f64::min);
        let mut eta = 0.0;
        for (w, &c) in self.weights[..samples].iter_mut().zip(costs) {
            // Non-finite costs were mapped to +∞ and get zero weight.
            *w = (-(c - beta) / lambda).exp();
            eta += *w;
        }
        // eta ≥ 1: the best sample has weight exp(0).
        let mut squares = 0.0;
        for w in &mut self.weights[..samples] {
            *w /= eta;
            squares += *w * *w;
        }
        1.0 / squares
    }

    /// The λ whose weights have `target` effective samples: the effective sample size grows
    /// monotonically with λ (1 as λ → 0, the finite samples as λ → ∞), so bisect on log λ from
    /// [`LAMBDA_RANGE`] until it is within [`ESS_TOLERANCE`] of the target. Deterministic (a fixed
    /// sequence of trials for the same costs) and allocation-free.
    fn adapted_lambda(&mut self, samples: usize, target: f64) -> f64 {
        let (mut low, mut high) = (LAMBDA_RANGE.0.ln(), LAMBDA_RANGE.1.ln());
        let finite = self.batch.costs().iter().filter(|c| c.is_finite()).count() as f64;
        if finite <= target {
            // Not reachable (too few valid samples): as flat as the range allows.
            return LAMBDA_RANGE.1;
        }
        let mut best = (f64::INFINITY, self.config.temperature);
        for _ in 0..60 {
            let mid = 0.5 * (low + high);
            let lambda = mid.exp();
            let ess = self.weigh_with(samples, lambda);
            let miss = (ess / target - 1.0).abs();
            if miss < best.0 {
                best = (miss, lambda);
            }
            if miss <= ESS_TOLERANCE {
                break;
            }
            if ess < target {
                low = mid;
            } else {
                high = mid;
            }
        }
        best.1
    }

    /// mean_t += Σ_k ω_k ε^k_t, in fixed sample chunks reduced in order. ε^k is the raw noise
    /// (the draws kept beside the samples: `SampleBatch::noise`), or with `projected_update` the
    /// projected perturbation sample^k − mean. With an adapted σ the same pass sums ω ε², and σ
    /// becomes the weighted spread √(Σ ω ε² − Δ²) around the update Δ.
    fn update(&mut self, samples: usize, horizon: usize, bounds: &SetpointBounds) {
        let action = 2 * self.zones;
        let len = horizon * action;
        let chunks = samples.div_ceil(UPDATE_CHUNK);
        let floor = self.config.adapted_sigma_floor_c;
        let block = if floor.is_some() { 2 * len } else { len };
        let mean = &self.mean.values()[..len];
        let (batch, weights) = (&self.batch, &self.weights[..samples]);
        let projected = self.config.projected_update;
        self.partials[..chunks * block].par_chunks_exact_mut(block).enumerate().for_each(|(c, partial)| {
            partial.fill(0.0);
            let (sums, squares) = partial.split_at_mut(len);
            let mut add = |i: usize, w: f64, e: f64| {
                sums[i] += w * e;
                if let Some(q) = squares.get_mut(i) {
                    *q += w * e * e;
                }
            };
            let end = ((c + 1) * UPDATE_CHUNK).min(samples);
            for (k, &w) in weights.iter().enumerate().take(end).skip(c * UPDATE_CHUNK) {
                if w == 0.0 {
                    continue;
                }
                if projected {
                    for (i, (&s, &m)) in batch.sample(k).iter().zip(mean).enumerate() {
                        add(i, w, f64::from(s) - m);
                    }
                } else {
                    for (i, &e) in batch.noise(k).iter().enumerate() {
                        add(i, w, e);
                    }
                }
            }
        });
        match floor {
            None => {
                let (partials, mean) = (&self.partials, &mut self.mean.values_mut()[..len]);
                for partial in partials[..chunks * len].chunks_exact(len) {
                    for (m, &p) in mean.iter_mut().zip(partial) {
                        *m += p;
                    }
                }
            }
            Some(floor) => self.apply_adapted(chunks, len, floor),
        }
        // Keep the mean within reach of the bounds (two σ beyond them at most), so that a long
        // stretch on a bound cannot carry it far away.
        let mean = &mut self.mean.values_mut()[..len];
        for (pair, s) in mean.chunks_exact_mut(2).zip(self.sigma.chunks_exact(2).cycle()) {
            pair[0] = pair[0].clamp(bounds.heating_min_c - 2.0 * s[0], bounds.heating_max_c + 2.0 * s[0]);
            pair[1] = pair[1].clamp(bounds.cooling_min_c - 2.0 * s[1], bounds.cooling_max_c + 2.0 * s[1]);
        }
        if projected {
            // Rounding could leave the convex combination a hair outside the bounds.
            project_sequence(mean, bounds);
        }
    }

    /// Reduces the chunks' (Σ ω ε, Σ ω ε²) into the first chunk in order, moves the mean by
    /// Δ = Σ ω ε and sets σ = max(floor, √(Σ ω ε² − Δ²)) (the weights sum to one).
    fn apply_adapted(&mut self, chunks: usize, len: usize, floor: f64) {
        let (first, rest) = self.partials[..chunks * 2 * len].split_at_mut(2 * len);
        for partial in rest.chunks_exact(2 * len) {
            for (a, &b) in first.iter_mut().zip(partial) {
                *a += b;
            }
        }
        let (sums, squares) = first.split_at(len);
        let mean = &mut self.mean.values_mut()[..len];
        for (((m, s), &delta), &square) in mean.iter_mut().zip(&mut self.step_sigma[..len]).zip(sums).zip(squares) {
            *m += delta;
            *s = (square - delta * delta).max(0.0).sqrt().max(floor);
        }
    }
}

impl<C: Cost, P: BasePolicy> Planner for Mppi<C, P> {
    fn name(&self) -> &'static str {
        "mppi"
    }

    fn reset(&mut self) {
        self.mean.reset();
    }

    fn plan(&mut self, input: &PlanInput<'_>, model: &mut dyn RolloutModel) -> Result<&PlanOutput, PlanError> {
        let mut watch = Stopwatch::start(input.clock);
        let dims = model.dims();
        let horizon = check_input(input, dims, self.zones, self.config.horizon)?;
        self.cost.check(dims, self.zones).map_err(PlanError::Cost)?;
        let bounds = input.bounds;
        let (zones, samples) = (self.zones, self.config.samples);
        let action = 2 * zones;
        self.mean.prepare(input.step, input.occupied, zones, &bounds, self.config.warm_start, &self.policy);

        let seed = noise_seed(self.config.seed, input.step);
        let key = NoiseKey::new(seed);
        let problem = Problem::new(input, dims.environment, zones, horizon, samples);
        let (mut ess, mut lambda) = (0.0, self.config.temperature);
        if self.config.adapted_sigma_floor_c.is_some() {
            for row in self.step_sigma.chunks_exact_mut(action) {
                row.copy_from_slice(&self.sigma);
            }
        }
        let mut last = None;
        for iteration in 0..self.config.iterations {
            let len = horizon * action;
            let (mean, sigma) =
                (&self.mean.values()[..len], sampling_sigma(&self.config, &self.sigma, &self.step_sigma, len));
            let rho = self.config.noise_correlation;
            let evaluation =
                self.batch.evaluate(model, &self.cost, &problem, iteration, &mut watch, |k, sequence, noise| {
                    // Perturb (the raw noise kept for the update), then project each (heating,
                    // cooling) pair once both are drawn.
                    let mut heating = 0.0;
                    perturbation(&key, iteration, k, (sigma, action), rho, sequence.len(), |i, e| {
                        noise[i] = e;
                        let value = mean[i] + e;
                        if i % 2 == 0 {
                            heating = value;
                        } else {
                            let (h, c) = bounds.project(heating, value);
                            sequence[i - 1] = h as f32;
                            sequence[i] = c as f32;
                        }
                    });
                })?;
            (ess, lambda) = self.weigh(samples);
            self.update(samples, horizon, &bounds);
            last = Some(evaluation);
        }
        let evaluation = last.expect("iterations ≥ 1 is checked at construction");

        let planned = &mut self.planned[..horizon * action];
        planned.copy_from_slice(&self.mean.values()[..horizon * action]);
        project_sequence(planned, &bounds);
        let out = &mut self.output;
        out.set_sequence(planned, horizon, zones);
        bounds.validate(&out.setpoints, zones)?;
        out.step = input.step;
        out.samples = samples;
        out.iterations = self.config.iterations;
        out.cost = Some(evaluation.cost);
        out.effective_sample_size = ess;
        out.temperature = Some(lambda);
        out.invalid_samples = evaluation.invalid;
        out.model_version = evaluation.stats.model_version;
        out.noise_seed = seed;
        out.disagreement = self.batch.disagreement(self.weights[..samples].iter().copied().enumerate());
        out.timing = watch.finish();
        Ok(&self.output)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AR(1) perturbation has σ at every step and lag-one correlation ρ; ρ = 0 is white.
    #[test]
    fn correlated_perturbations_have_the_configured_sigma_and_correlation() {
        let key = NoiseKey::new(5);
        let sigma = [0.5, 2.0];
        let (horizon, samples) = (10, 4000);
        for rho in [0.0, 0.9] {
            let mut e = vec![0.0; horizon * 2];
            let (mut var, mut cov) = ([0.0f64; 2], [0.0f64; 2]);
            for k in 0..samples {
                perturbation(&key, 0, k, (&sigma, 2), rho, e.len(), |i, x| e[i] = x);
                for d in 0..2 {
                    // The last two steps of the horizon: stationary, so σ² and ρσ².
                    let (a, b) = (e[(horizon - 2) * 2 + d], e[(horizon - 1) * 2 + d]);
                    var[d] += b * b;
                    cov[d] += a * b;
                }
            }
            for d in 0..2 {
                let std = (var[d] / samples as f64).sqrt();
                let corr = cov[d] / var[d];
                assert!((std / sigma[d] - 1.0).abs() < 0.05, "ρ {rho}, dim {d}: σ {std}");
                assert!((corr - rho).abs() < 0.05, "ρ {rho}, dim {d}: correlation {corr}");
            }
        }
    }
}
