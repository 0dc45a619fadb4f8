//! The cross-entropy method: sample from a Gaussian over sequences, refit its mean and standard
//! deviation to the J cheapest samples (the elites), repeat.

use rand::Rng;
use rand_distr::StandardNormal;

use crate::batch::{NoiseKey, Problem, SampleBatch, noise_seed};
use crate::cost::Cost;
use crate::noise::NoiseStd;
use crate::plan::{PlanError, PlanInput, PlanOutput, Planner, Stopwatch, check_input, check_sizes, project_sequence};
use crate::policy::BasePolicy;
use crate::rollout::RolloutModel;
use crate::warm::{MeanSequence, WarmStart};
use mb2c_control::RuleBased as CampusRule;

#[derive(Debug, Clone, PartialEq)]
pub struct CemConfig {
    pub samples: usize,
    pub horizon: usize,
    /// J: samples kept to refit the distribution.
    pub elites: usize,
    pub iterations: u32,
    /// σ of every step at the first iteration of a plan (°C).
    pub initial_std: NoiseStd,
    /// The refitted σ never falls below this (°C), so the search never collapses to a point.
    pub min_std_c: f64,
    /// Weight of the previous distribution in each refit (0 = replace it by the elites' fit).
    pub smoothing: f64,
    pub warm_start: WarmStart,
    pub seed: u64,
}

impl Default for CemConfig {
    /// K = 1000 and H = 20 like MPPI, with the scenario defaults of 5 iterations and 100 elites.
    fn default() -> Self {
        Self {
            samples: mb2c_scenario::DEFAULT_SAMPLES,
            horizon: mb2c_scenario::DEFAULT_HORIZON,
            elites: 100,
            iterations: 5,
            initial_std: NoiseStd::Uniform(1.0),
            min_std_c: 0.05,
            smoothing: 0.0,
            warm_start: WarmStart::AppendLast,
            seed: 0,
        }
    }
}

pub struct Cem<C, P = CampusRule> {
    config: CemConfig,
    zones: usize,
    initial_std: Vec<f64>,
    cost: C,
    policy: P,
    batch: SampleBatch,
    mean: MeanSequence,
    /// σ per (step, action dimension) of the current distribution.
    std: Vec<f64>,
    /// Sample indices, partially sorted by cost to find the elites.
    order: Vec<usize>,
    output: PlanOutput,
}

impl<C: Cost> Cem<C, CampusRule> {
    pub fn new(config: CemConfig, zones: usize, cost: C) -> Result<Self, PlanError> {
        Self::with_policy(config, zones, cost, CampusRule::default())
    }
}

impl<C: Cost, P: BasePolicy> Cem<C, P> {
    pub fn with_policy(config: CemConfig, zones: usize, cost: C, policy: P) -> Result<Self, PlanError> {
        check_sizes(zones, ("cem.horizon", config.horizon), Some(("cem.samples", config.samples)))?;
        if config.elites == 0 || config.elites > config.samples {
            return Err(PlanError::config(
                "cem.elites",
                format!("{} is not within 1..={} (the sample count)", config.elites, config.samples),
            ));
        }
        if config.iterations == 0 {
            return Err(PlanError::config("cem.iterations", "at least one iteration"));
        }
        if !(config.min_std_c.is_finite() && config.min_std_c >= 0.0) {
            return Err(PlanError::config("cem.min_std_c", format!("{} is not a finite σ ≥ 0", config.min_std_c)));
        }
        if !(0.0..1.0).contains(&config.smoothing) {
            return Err(PlanError::config("cem.smoothing", format!("{} is not in [0, 1)", config.smoothing)));
        }
        let initial_std = config.initial_std.resolve(zones, "cem.initial_std")?;
        let action = 2 * zones;
        let (k, h) = (config.samples, config.horizon);
        Ok(Self {
            initial_std,
            cost,
            policy,
            batch: SampleBatch::new(k, h, action),
            mean: MeanSequence::new(h, action),
            std: vec![0.0; h * action],
            order: (0..k).collect(),
            output: PlanOutput { planner: "cem", ..PlanOutput::default() },
            zones,
            config,
        })
    }

    pub fn config(&self) -> &CemConfig {
        &self.config
    }

    /// Refits mean and σ to the elites of the last evaluation (only samples with a finite cost
    /// qualify); returns the number of elites used.
    fn refit(&mut self, samples: usize, valid: usize, len: usize) -> usize {
        let elites = self.config.elites.min(valid);
        let costs = self.batch.costs();
        let order = &mut self.order[..samples];
        for (i, o) in order.iter_mut().enumerate() {
            *o = i;
        }
        // A total order (cost, then index) so that the elite set is unique.
        let by_cost = |a: &usize, b: &usize| costs[*a].total_cmp(&costs[*b]).then(a.cmp(b));
        if elites < samples {
            order.select_nth_unstable_by(elites - 1, by_cost);
        }
        let elite = &mut order[..elites];
        // Sum in index order: a fixed order for the reduction.
        elite.sort_unstable();
        let alpha = self.config.smoothing;
        let floor = self.config.min_std_c;
        let n = elites as f64;
        let mean = &mut self.mean.values_mut()[..len];
        for (i, (m, sd)) in mean.iter_mut().zip(&mut self.std[..len]).enumerate() {
            let mut sum = 0.0;
            for &k in elite.iter() {
                sum += f64::from(self.batch.sample(k)[i]);
            }
            let fit_mean = sum / n;
            let mut squares = 0.0;
            for &k in elite.iter() {
                let d = f64::from(self.batch.sample(k)[i]) - fit_mean;
                squares += d * d;
            }
            let fit_std = (squares / n).sqrt();
            *m = alpha * *m + (1.0 - alpha) * fit_mean;
            *sd = (alpha * *sd + (1.0 - alpha) * fit_std).max(floor);
        }
        elites
    }
}

impl<C: Cost, P: BasePolicy> Planner for Cem<C, P> {
    fn name(&self) -> &'static str {
        "cem"
    }

    fn reset(&mut self) {
        self.mean.reset();
    }

    fn plan(&mut self, input: &PlanInput<'_>, model: &mut dyn RolloutModel) -> Result<&PlanOutput, PlanError> {
        let mut watch = Stopwatch::start(input.clock);
        let dims = model.dims();
        let horizon = check_input(input, dims, self.zones, self.config.horizon)?;
        self.cost.check(dims, self.zones).map_err(PlanError::Cost)?;
        let (zones, samples, bounds) = (self.zones, self.config.samples, input.bounds);
        let action = 2 * zones;
        let len = horizon * action;
        self.mean.prepare(input.step, input.occupied, zones, &bounds, self.config.warm_start, &self.policy);
        for row in self.std.chunks_exact_mut(action) {
            row.copy_from_slice(&self.initial_std);
        }
        let seed = noise_seed(self.config.seed, input.step);
        let key = NoiseKey::new(seed);
        let problem = Problem::new(input, dims.environment, zones, horizon, samples);
        let mut last = None;
        for iteration in 0..self.config.iterations {
            let (mean, std) = (&self.mean.values()[..len], &self.std[..len]);
            let evaluation =
                self.batch.evaluate(model, &self.cost, &problem, iteration, &mut watch, |k, sequence, _| {
                    let mut rng = key.rng(iteration, k);
                    for ((out, m), s) in sequence.chunks_exact_mut(2).zip(mean.chunks_exact(2)).zip(std.chunks_exact(2))
                    {
                        let heating = m[0] + s[0] * rng.sample::<f64, _>(StandardNormal);
                        let cooling = m[1] + s[1] * rng.sample::<f64, _>(StandardNormal);
                        let (heating, cooling) = bounds.project(heating, cooling);
                        out[0] = heating as f32;
                        out[1] = cooling as f32;
                    }
                })?;
            let used = self.refit(samples, samples - evaluation.invalid, len);
            last = Some((evaluation, used));
        }
        let (evaluation, elites) = last.expect("iterations ≥ 1 is checked at construction");
        // The elites are feasible and their mean is a convex combination of them; smoothing mixes
        // in the previous (feasible) mean. Project anyway against rounding.
        project_sequence(&mut self.mean.values_mut()[..len], &bounds);

        let out = &mut self.output;
        out.set_sequence(self.mean.values(), horizon, zones);
        bounds.validate(&out.setpoints, zones)?;
        out.step = input.step;
        out.samples = samples;
        out.iterations = self.config.iterations;
        out.cost = Some(evaluation.cost);
        out.effective_sample_size = elites as f64;
        out.invalid_samples = evaluation.invalid;
        out.model_version = evaluation.stats.model_version;
        out.noise_seed = seed;
        // The last refit left the elites' indices at the front of `order`.
        let share = 1.0 / elites as f64;
        out.disagreement = self.batch.disagreement(self.order[..elites].iter().map(|&k| (k, share)));
        out.timing = watch.finish();
        Ok(&self.output)
    }
}
