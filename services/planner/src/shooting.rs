//! Random shooting: K sequences drawn uniformly from the feasible set, keep the cheapest.

use mb2c_msgs::SetpointBounds;
use rand::Rng;

use crate::batch::{NoiseKey, Problem, SampleBatch, noise_seed};
use crate::cost::Cost;
use crate::plan::{PlanError, PlanInput, PlanOutput, Planner, Stopwatch, check_input, check_sizes};
use crate::rollout::RolloutModel;

/// Draws per pair before falling back to projecting the last draw (only reached when the deadband
/// cuts away most of the bounds' rectangle).
const MAX_REJECTIONS: usize = 32;

#[derive(Debug, Clone, PartialEq)]
pub struct RandomShootingConfig {
    pub samples: usize,
    pub horizon: usize,
    pub seed: u64,
}

impl Default for RandomShootingConfig {
    fn default() -> Self {
        Self { samples: mb2c_scenario::DEFAULT_SAMPLES, horizon: mb2c_scenario::DEFAULT_HORIZON, seed: 0 }
    }
}

pub struct RandomShooting<C> {
    config: RandomShootingConfig,
    zones: usize,
    cost: C,
    batch: SampleBatch,
    best: Vec<f64>,
    output: PlanOutput,
}

impl<C: Cost> RandomShooting<C> {
    pub fn new(config: RandomShootingConfig, zones: usize, cost: C) -> Result<Self, PlanError> {
        check_sizes(
            zones,
            ("random_shooting.horizon", config.horizon),
            Some(("random_shooting.samples", config.samples)),
        )?;
        let action = 2 * zones;
        Ok(Self {
            batch: SampleBatch::new(config.samples, config.horizon, action),
            best: vec![0.0; config.horizon * action],
            output: PlanOutput { planner: "random-shooting", ..PlanOutput::default() },
            zones,
            cost,
            config,
        })
    }
}

/// A (heating, cooling) pair uniform over the feasible set {bounds, heating ≤ cooling − deadband}
/// (by rejection from the bounds' rectangle).
pub(crate) fn uniform_pair(rng: &mut impl Rng, b: &SetpointBounds) -> (f64, f64) {
    let mut draw = (b.heating_min_c, b.cooling_max_c);
    for _ in 0..MAX_REJECTIONS {
        let h = b.heating_min_c + (b.heating_max_c - b.heating_min_c) * rng.random::<f64>();
        let c = b.cooling_min_c + (b.cooling_max_c - b.cooling_min_c) * rng.random::<f64>();
        draw = (h, c);
        if h <= c - b.min_deadband_k {
            return draw;
        }
    }
    b.project(draw.0, draw.1)
}

impl<C: Cost> Planner for RandomShooting<C> {
    fn name(&self) -> &'static str {
        "random-shooting"
    }

    fn reset(&mut self) {}

    fn plan(&mut self, input: &PlanInput<'_>, model: &mut dyn RolloutModel) -> Result<&PlanOutput, PlanError> {
        let mut watch = Stopwatch::start(input.clock);
        let dims = model.dims();
        let horizon = check_input(input, dims, self.zones, self.config.horizon)?;
        self.cost.check(dims, self.zones).map_err(PlanError::Cost)?;
        let (zones, samples, bounds) = (self.zones, self.config.samples, input.bounds);
        let seed = noise_seed(self.config.seed, input.step);
        let key = NoiseKey::new(seed);
        let problem = Problem::new(input, dims.environment, zones, horizon, samples);
        let evaluation = self.batch.evaluate(model, &self.cost, &problem, 0, &mut watch, |k, sequence, _| {
            let mut rng = key.rng(0, k);
            for pair in sequence.chunks_exact_mut(2) {
                let (h, c) = uniform_pair(&mut rng, &bounds);
                pair[0] = h as f32;
                pair[1] = c as f32;
            }
        })?;
        // Lowest cost; the lowest index among equals.
        let costs = self.batch.costs();
        let mut best = 0;
        for (k, &c) in costs.iter().enumerate() {
            if c < costs[best] {
                best = k;
            }
        }
        let len = horizon * 2 * zones;
        for (b, &s) in self.best[..len].iter_mut().zip(self.batch.sample(best)) {
            *b = f64::from(s);
        }
        let out = &mut self.output;
        out.set_sequence(&self.best, horizon, zones);
        bounds.validate(&out.setpoints, zones)?;
        out.step = input.step;
        out.samples = samples;
        out.iterations = 1;
        out.cost = Some(evaluation.cost);
        out.effective_sample_size = 1.0;
        out.invalid_samples = evaluation.invalid;
        out.model_version = evaluation.stats.model_version;
        out.noise_seed = seed;
        out.disagreement = self.batch.disagreement(std::iter::once((best, 1.0)));
        out.timing = watch.finish();
        Ok(&self.output)
    }
}
