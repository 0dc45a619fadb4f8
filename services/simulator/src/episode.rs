//! One episode of closed-loop control around a [`Backend`]: the part of the simulator service
//! that does not depend on the bus, so that the service and an in-process run share it exactly.
//!
//! Per step: the caller reads [`EpisodeRunner::observation`] and [`EpisodeRunner::forecast`],
//! obtains setpoints from a controller (or none, if the controller missed its deadline), and calls
//! [`EpisodeRunner::advance`]. Missing or invalid setpoints are replaced by the rule-based
//! fallback, and the next observation says so.

use crate::{Backend, SimError};
use mb2c_control::kpi::KpiAccumulator;
use mb2c_control::kpi::PMV_LIMIT;
use mb2c_control::reward::Reward;
use mb2c_control::rule_based::RuleBased;
use mb2c_msgs::{EpisodeKpis, Forecast, Observation, Setpoints};
use mb2c_scenario::Scenario;

/// Why the fallback was applied on a step.
#[derive(Debug, Clone, PartialEq)]
pub enum FallbackReason {
    /// No action arrived before the deadline.
    NoAction,
    /// The action was rejected (bounds, deadband, zone count); the message says why.
    Rejected(String),
}

pub struct EpisodeRunner {
    backend: Box<dyn Backend>,
    forecast: Forecast,
    forecast_steps: usize,
    fallback_policy: RuleBased,
    fallback_setpoints: Setpoints,
    kpis: KpiAccumulator,
}

impl EpisodeRunner {
    /// KPIs use the paper's reward with the default normaliser and the paper's |PMV| limit; the
    /// fallback is the paper's rule-based policy.
    pub fn new(backend: Box<dyn Backend>, forecast_steps: usize) -> Result<Self, SimError> {
        Self::with_objective(backend, forecast_steps, Reward::PAPER, PMV_LIMIT, RuleBased::default())
    }

    /// The scenario's: KPIs score its `[reward]`, the fallback is its `[baseline]` (checked against
    /// the building's setpoint bounds), forecasts are `simulator.forecast_steps` long.
    pub fn for_scenario(backend: Box<dyn Backend>, scenario: &Scenario) -> Result<Self, SimError> {
        let reward =
            Reward::from_scenario(&scenario.reward).map_err(|e| SimError::Backend(format!("[reward]: {e}")))?;
        let fallback = RuleBased::from_scenario(&scenario.baseline);
        fallback
            .check(&backend.info().bounds)
            .map_err(|e| SimError::Backend(format!("[baseline] outside the building's setpoint bounds: {e}")))?;
        let forecast_steps = scenario.simulator.forecast_steps;
        Self::with_objective(backend, forecast_steps, reward, scenario.reward.pmv_limit, fallback)
    }

    fn with_objective(
        backend: Box<dyn Backend>,
        forecast_steps: usize,
        reward: Reward,
        pmv_limit: f64,
        fallback_policy: RuleBased,
    ) -> Result<Self, SimError> {
        let info = backend.info();
        let zones = info.zones.len();
        let kpis = KpiAccumulator::new(zones, info.step_seconds, reward, pmv_limit)
            .map_err(|e| SimError::Backend(format!("KPIs: {e}")))?;
        let mut forecast = Forecast { stamp: backend.observation().stamp.clone(), steps: Vec::new() };
        backend.forecast_into(forecast_steps.max(1), &mut forecast);
        Ok(Self {
            kpis,
            backend,
            forecast,
            forecast_steps: forecast_steps.max(1),
            fallback_policy,
            fallback_setpoints: Setpoints::uniform(zones, 0.0, 0.0),
        })
    }

    pub fn backend(&self) -> &dyn Backend {
        self.backend.as_ref()
    }
    pub fn observation(&self) -> &Observation {
        self.backend.observation()
    }
    /// Ground-truth environment for the next steps, from the current step on.
    pub fn forecast(&self) -> &Forecast {
        &self.forecast
    }
    pub fn is_done(&self) -> bool {
        self.backend.is_done()
    }
    pub fn step(&self) -> u64 {
        self.backend.steps_taken()
    }

    /// The setpoints the rule-based fallback would apply now (from the coming steps' occupancy).
    pub fn fallback_setpoints(&mut self) -> &Setpoints {
        // The forecast is empty only once the episode is over; the last occupancy is as good then.
        if self.fallback_policy.decide_from_forecast(&self.forecast, &mut self.fallback_setpoints).is_err() {
            let occupied = &self.backend.observation().environment.occupied;
            self.fallback_policy.decide(occupied, &mut self.fallback_setpoints);
        }
        &self.fallback_setpoints
    }

    /// Applies `action` (or the fallback) for one step and advances. Returns why the fallback was
    /// used, if it was.
    pub fn advance(&mut self, action: Option<&Setpoints>) -> Result<Option<FallbackReason>, SimError> {
        let zones = self.backend.info().zones.len();
        let bounds = self.backend.info().bounds;
        let reason = match action {
            None => Some(FallbackReason::NoAction),
            Some(sp) => bounds.validate(sp, zones).err().map(|e| FallbackReason::Rejected(e.to_string())),
        };
        match (&reason, action) {
            (None, Some(sp)) => {
                self.backend.step(sp, false)?;
            }
            _ => {
                self.fallback_setpoints();
                let sp = self.fallback_setpoints.clone();
                self.backend.step(&sp, true)?;
            }
        }
        self.kpis.push(self.backend.observation()).map_err(|e| SimError::Backend(format!("KPIs: {e}")))?;
        let mut forecast =
            std::mem::replace(&mut self.forecast, Forecast { stamp: Default::default(), steps: Vec::new() });
        forecast.stamp = self.backend.observation().stamp.clone();
        self.backend.forecast_into(self.forecast_steps, &mut forecast);
        self.forecast = forecast;
        Ok(reason)
    }

    /// KPIs of the steps taken so far.
    pub fn kpis(&self) -> EpisodeKpis {
        self.kpis.finish()
    }
}
