//! Builds the controller a scenario asks for, and [`ControlCore`]: one decision from an
//! observation and a forecast, shared by the planner service and in-process runs.

use crate::plan::{Clock, PlanInputBuffers, PlanOutput, Planner};
use crate::rollout::{NoModel, RolloutModel};
use crate::rule_based::RuleBased;
use mb2c_msgs::{Action, BuildingInfo, Forecast, Layout, Observation, SetpointBounds};
use mb2c_scenario::{ControllerKind, Scenario};

/// The scenario's controller for this building.
pub fn build(scenario: &Scenario, info: &BuildingInfo) -> anyhow::Result<Box<dyn Planner + Send>> {
    let zones = info.zones.len();
    let horizon = scenario.controller.horizon;
    Ok(match scenario.controller.kind {
        ControllerKind::RuleBased => Box::new(RuleBased::new(zones, horizon)?),
        other => anyhow::bail!("controller `{}` is not available in the planner service yet", other.name()),
    })
}

/// A planner, its rollout model and its input buffers: observation + forecast in, action out.
pub struct ControlCore {
    planner: Box<dyn Planner + Send>,
    model: Box<dyn RolloutModel + Send>,
    buffers: PlanInputBuffers,
    layout: Layout,
    bounds: SetpointBounds,
    horizon: usize,
}

impl ControlCore {
    /// The scenario's controller; model-based ones get `model`, the others [`NoModel`].
    pub fn new(scenario: &Scenario, info: &BuildingInfo, model: Option<Box<dyn RolloutModel + Send>>) -> anyhow::Result<Self> {
        let layout = Layout::new(info.zones.len());
        Ok(Self {
            planner: build(scenario, info)?,
            model: model.unwrap_or_else(|| Box::new(NoModel::for_layout(layout))),
            buffers: PlanInputBuffers::default(),
            layout,
            bounds: info.bounds,
            horizon: scenario.controller.horizon,
        })
    }

    pub fn name(&self) -> &'static str {
        self.planner.name()
    }

    /// Plans the step of `forecast` (whose observation is `obs`) and returns the action to send
    /// and the planner's output (for the `plan` message).
    pub fn decide(&mut self, obs: &Observation, forecast: &Forecast, clock: Option<Clock<'_>>) -> anyhow::Result<(Action, &PlanOutput)> {
        anyhow::ensure!(
            obs.stamp.step == forecast.stamp.step,
            "observation of step {} paired with the forecast of step {}",
            obs.stamp.step,
            forecast.stamp.step
        );
        self.buffers.fill(self.layout, obs, forecast, self.horizon)?;
        let mut input = self.buffers.input(forecast.stamp.step, self.bounds, self.layout.zones);
        input.clock = clock;
        let output = self.planner.plan(&input, self.model.as_mut())?;
        let action = Action {
            stamp: forecast.stamp.clone(),
            setpoints: output.setpoints.clone(),
            controller: self.planner.name().to_string(),
        };
        Ok((action, output))
    }
}
