//! A PPO policy (`mb2c-ppo`) behind the [`Planner`] interface: the Gaussian's mean action for the
//! observation built from the plan input, no rollouts. The policy file is checked against the
//! building (zone names, bounds, observation layout) when the controller is built.

use crate::plan::{PlanError, PlanInput, PlanOutput, Planner, Stopwatch};
use crate::rollout::RolloutModel;
use mb2c_msgs::BuildingInfo;
use mb2c_ppo::{PolicyController, PolicyFile, PolicyLayout};
use std::path::Path;

pub struct PpoPlanner {
    controller: PolicyController,
    zones: usize,
    sequence: Vec<f64>,
    output: PlanOutput,
}

impl PpoPlanner {
    /// The policy in `path`, refused unless it was trained for `info`'s building.
    pub fn load(path: &Path, info: &BuildingInfo, horizon: usize) -> Result<Self, PlanError> {
        let layout = PolicyLayout::new(info.zones.iter().map(|z| z.name.clone()).collect(), info.bounds);
        let policy = PolicyFile::load_for(path, &layout)
            .map_err(|e| PlanError::Config { field: "controller.policy", message: e.to_string() })?;
        Self::new(policy, horizon)
    }

    pub fn new(policy: PolicyFile, horizon: usize) -> Result<Self, PlanError> {
        let needed = policy.layout.features.forecast_steps();
        if horizon < needed {
            return Err(PlanError::Config {
                field: "controller.horizon",
                message: format!("is {horizon}; the policy reads the forecast {needed} steps ahead"),
            });
        }
        let zones = policy.layout.zone_names.len();
        Ok(Self {
            controller: policy.controller(),
            zones,
            sequence: vec![0.0; 2 * zones],
            output: PlanOutput { planner: "ppo", ..PlanOutput::default() },
        })
    }
}

impl Planner for PpoPlanner {
    fn name(&self) -> &'static str {
        "ppo"
    }

    fn reset(&mut self) {}

    fn plan(&mut self, input: &PlanInput<'_>, _model: &mut dyn RolloutModel) -> Result<&PlanOutput, PlanError> {
        let watch = Stopwatch::start(input.clock);
        if input.zones != self.zones {
            return Err(PlanError::input(
                "zones",
                format!("{} zones, the policy was trained for {}", input.zones, self.zones),
            ));
        }
        if let Some(i) = input.state.iter().position(|v| !v.is_finite()) {
            return Err(PlanError::input("state", format!("value {i} is {}", input.state[i])));
        }
        self.controller
            .decide(input.state, input.forecast_env, &mut self.sequence)
            .map_err(|message| PlanError::input("state/forecast_env", message))?;
        let out = &mut self.output;
        out.set_sequence(&self.sequence, 1, self.zones);
        input.bounds.validate(&out.setpoints, self.zones)?;
        out.step = input.step;
        out.samples = 0;
        out.iterations = 0;
        out.cost = None;
        out.effective_sample_size = 0.0;
        out.invalid_samples = 0;
        out.model_version = 0;
        out.noise_seed = 0;
        out.timing = watch.finish();
        Ok(&self.output)
    }
}
