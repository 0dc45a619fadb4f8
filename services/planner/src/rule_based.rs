//! The rule-based controller behind the [`Planner`] interface, so that every controller is
//! driven, recorded and compared the same way.

use crate::batch::{Problem, SampleBatch};
use crate::cost::Cost;
use crate::plan::{PlanError, PlanInput, PlanOutput, Planner, Stopwatch, check_input, check_sizes};
use crate::policy::BasePolicy;
use crate::rollout::RolloutModel;
use mb2c_control::RuleBased as CampusRule;

/// Applies the base policy to each forecast step. The model is called only if an evaluation
/// cost was given (to report the predicted cost of the rule-based sequence on equal terms with
/// the sampling planners); otherwise any model (e.g. [`crate::rollout::NoModel`]) will do.
pub struct RuleBased<P = CampusRule> {
    zones: usize,
    horizon: usize,
    policy: P,
    /// Optimal start: a zone occupied within this many steps ahead counts as occupied.
    lead: usize,
    /// One step's occupancy with the lead applied.
    occupied_soon: Vec<bool>,
    evaluation: Option<(Box<dyn Cost + Send>, SampleBatch)>,
    sequence: Vec<f64>,
    output: PlanOutput,
}

impl RuleBased<CampusRule> {
    pub fn new(zones: usize, horizon: usize) -> Result<Self, PlanError> {
        Self::with_policy(zones, horizon, CampusRule::default())
    }
}

impl<P: BasePolicy> RuleBased<P> {
    pub fn with_policy(zones: usize, horizon: usize, policy: P) -> Result<Self, PlanError> {
        check_sizes(zones, ("rule_based.horizon", horizon), None)?;
        Ok(Self {
            zones,
            horizon,
            policy,
            lead: 0,
            occupied_soon: vec![false; zones],
            evaluation: None,
            sequence: vec![0.0; horizon * 2 * zones],
            output: PlanOutput { planner: "rule-based", ..PlanOutput::default() },
        })
    }

    /// Optimal start: each step, a zone that is occupied within the next `steps` steps (of the
    /// forecast the planner sees) gets the policy's occupied action.
    pub fn with_optimal_start(mut self, steps: usize) -> Self {
        self.lead = steps;
        self
    }

    /// Also roll the rule-based sequence out through the model and report its cost.
    pub fn evaluated_with(mut self, cost: impl Cost + Send + 'static) -> Self {
        self.evaluation = Some((Box::new(cost), SampleBatch::new(1, self.horizon, 2 * self.zones)));
        self
    }
}

impl<P: BasePolicy> Planner for RuleBased<P> {
    fn name(&self) -> &'static str {
        "rule-based"
    }

    fn reset(&mut self) {}

    fn plan(&mut self, input: &PlanInput<'_>, model: &mut dyn RolloutModel) -> Result<&PlanOutput, PlanError> {
        let mut watch = Stopwatch::start(input.clock);
        let dims = model.dims();
        let horizon = check_input(input, dims, self.zones, self.horizon)?;
        let (zones, bounds) = (self.zones, input.bounds);
        let action = 2 * zones;
        for (t, row) in self.sequence[..horizon * action].chunks_exact_mut(action).enumerate() {
            for (zone, soon) in self.occupied_soon.iter_mut().enumerate() {
                let ahead = (t..=t + self.lead).take_while(|&k| k < horizon);
                *soon = ahead.into_iter().any(|k| input.occupied[k * zones + zone]);
            }
            self.policy.write_action(&self.occupied_soon, &bounds, row);
        }
        let out = &mut self.output;
        out.cost = None;
        out.samples = 0;
        out.invalid_samples = 0;
        out.model_version = 0;
        if let Some((cost, batch)) = &mut self.evaluation {
            cost.check(dims, zones).map_err(PlanError::Cost)?;
            let problem = Problem::new(input, dims.environment, zones, horizon, 1);
            let sequence = &self.sequence[..horizon * action];
            let evaluation = batch.evaluate(model, &**cost, &problem, 0, &mut watch, |_, out, _| {
                for (o, &s) in out.iter_mut().zip(sequence) {
                    *o = s as f32;
                }
            })?;
            out.cost = Some(evaluation.cost);
            out.samples = 1;
            out.model_version = evaluation.stats.model_version;
        }
        out.set_sequence(&self.sequence, horizon, zones);
        bounds.validate(&out.setpoints, zones)?;
        out.step = input.step;
        out.iterations = 0;
        out.effective_sample_size = 0.0;
        out.noise_seed = 0;
        out.timing = watch.finish();
        Ok(&self.output)
    }
}
