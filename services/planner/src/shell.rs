//! The planner service: the bus shell around a [`Planner`].
//!
//! Waits for the simulator's `building`, then for each step's `forecast` (always published right
//! after that step's `obs`), plans, and publishes `action` and `plan`. Exits when the episode
//! ends, or cleanly on SIGINT/SIGTERM.

use crate::controllers::{self, ControlCore};
use crate::ground_truth::GroundTruthRollouts;
use crate::plan::PlanOutput;
use crate::remote::RemoteRollouts;
use crate::rollout::{RolloutDims, RolloutModel};
use anyhow::{Context, bail};
use mb2c_bus::{Bus, Wake};
use mb2c_msgs::{Action, BuildingInfo, EpisodeEvent, EpisodeEventKind, Forecast, Layout, Observation};
use mb2c_scenario::{RolloutSource, Scenario, ServiceArgs};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

pub const SERVICE: &str = "planner";

pub fn run(args: &ServiceArgs) -> anyhow::Result<()> {
    let scenario = args.load_scenario()?;
    let span = tracing::info_span!("service", name = SERVICE, run = %args.run_id);
    let _guard = span.enter();

    let bus = Bus::new(&args.domain, SERVICE)?;
    let building_sub = bus.subscriber::<BuildingInfo>()?;
    let obs_sub = bus.subscriber::<Observation>()?;
    let forecast_sub = bus.subscriber::<Forecast>()?;
    let episode_sub = bus.subscriber::<EpisodeEvent>()?;
    let mut action_pub = bus.publisher::<Action>()?;
    let mut plan_pub = bus.publisher::<mb2c_msgs::Plan>()?;
    // Before the ready line: the simulator starts after it, and the first step's deadline must
    // not be spent warming the twin up.
    let local = controllers::local_rollouts(&scenario, &args.run_id)?;
    mb2c_scenario::announce_ready(SERVICE);

    let startup = Duration::from_millis(scenario.run.startup_timeout_ms);
    let info = match building_sub.receive_timeout(startup) {
        Ok(Some(info)) => info,
        Ok(None) => bail!("no `building` message from the simulator within {} ms", startup.as_millis()),
        Err(e) if e.is_termination() => return Ok(()),
        Err(e) => return Err(e.into()),
    };
    let model = rollout_model(&scenario, &bus, &info, startup, local)?;
    let mut core = ControlCore::new(&scenario, &info, model).context("cannot build the controller")?;
    tracing::info!(controller = core.name(), zones = info.zones.len(), "planning");

    let clock_origin = Instant::now();
    let clock = move || clock_origin.elapsed().as_nanos() as u64;
    let mut recent = RecentObservations::default();
    let waiter = bus.waiter()?;
    let mut set = waiter.attach(&[&forecast_sub, &episode_sub, &obs_sub])?;
    loop {
        match set.wait(Duration::from_secs(1))? {
            Wake::TerminationRequested => return Ok(()),
            Wake::Timeout => continue,
            Wake::Ready(_) => {}
        }
        while let Some(obs) = obs_sub.try_receive()? {
            recent.push(&mut core, obs);
        }
        // Only the newest forecast is worth planning: the simulator has moved past the others
        // (their deadlines are over), which are recorded as fallback steps.
        let mut newest: Option<Forecast> = None;
        while let Some(forecast) = forecast_sub.try_receive()? {
            if let Some(skipped) = newest.replace(forecast) {
                let reason = format!("the planner fell behind: step {} was already waiting", skipped.stamp.step + 1);
                publish_fallback(&mut plan_pub, core.name(), skipped.stamp, reason, 0.0)?;
            }
        }
        if let Some(forecast) = newest {
            let step_span = tracing::debug_span!("step", step = forecast.stamp.step);
            let _g = step_span.enter();
            decide_step(&mut core, &obs_sub, &mut recent, &forecast, &clock, &mut action_pub, &mut plan_pub)?;
        }
        while let Some(event) = episode_sub.try_receive()? {
            if matches!(event.kind, EpisodeEventKind::End | EpisodeEventKind::Aborted) {
                tracing::info!(kind = ?event.kind, "episode over");
                return Ok(());
            }
        }
    }
}

/// How long the planner waits for the observation of a step whose forecast it has (published
/// just before the forecast, on another topic).
const OBSERVATION_WAIT: Duration = Duration::from_secs(2);

/// Plans the step of `forecast` and publishes `action` and `plan`; a planning failure (an error,
/// a rollout past its deadline, a non-finite plan) or a missing observation publishes only a
/// `plan` saying why: the simulator applies its fallback, and the planner goes on with the next
/// step. Only a failing bus is an error of the service.
#[allow(clippy::too_many_arguments)]
fn decide_step(
    core: &mut ControlCore,
    obs_sub: &mb2c_bus::Subscriber<Observation>,
    recent: &mut RecentObservations,
    forecast: &Forecast,
    clock: &dyn Fn() -> u64,
    action_pub: &mut mb2c_bus::Publisher<Action>,
    plan_pub: &mut mb2c_bus::Publisher<mb2c_msgs::Plan>,
) -> anyhow::Result<()> {
    let step = forecast.stamp.step;
    let started = Instant::now();
    let until = started + OBSERVATION_WAIT;
    while recent.newest_step().is_none_or(|s| s < step) {
        match obs_sub.receive_timeout(until.saturating_duration_since(Instant::now())) {
            Ok(Some(obs)) => recent.push(core, obs),
            Ok(None) => break,
            Err(e) if e.is_termination() => return Ok(()),
            Err(e) => return Err(e.into()),
        }
    }
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    let Some(obs) = recent.get(step) else {
        let reason = format!("no observation of step {step} came with its forecast");
        tracing::warn!(step, "{reason}: fallback");
        return publish_fallback(plan_pub, core.name(), forecast.stamp.clone(), reason, ms(started));
    };
    match core.decide(obs, forecast, Some(clock)) {
        Ok((action, output)) => {
            action_pub.publish(&action)?;
            plan_pub.publish(&output.to_plan(forecast.stamp.clone()))?;
        }
        Err(e) => {
            let reason = format!("{e:#}");
            tracing::warn!(step, error = %reason, "no plan for this step: the simulator applies its fallback");
            publish_fallback(plan_pub, core.name(), forecast.stamp.clone(), reason, ms(started))?;
        }
    }
    Ok(())
}

fn publish_fallback(
    plan_pub: &mut mb2c_bus::Publisher<mb2c_msgs::Plan>,
    planner: &str,
    stamp: mb2c_msgs::Stamp,
    reason: String,
    total_ms: f64,
) -> anyhow::Result<()> {
    plan_pub.publish(&PlanOutput::fallback_plan(planner, stamp, reason, total_ms))?;
    Ok(())
}

/// The last few observations, by step: a forecast is planned with the observation of its own
/// step, even when newer observations already arrived (a planner that fell behind).
#[derive(Default)]
struct RecentObservations(VecDeque<Observation>);

impl RecentObservations {
    const KEEP: usize = 8;

    /// Shows `obs` to the rollout model (every one, in order) and keeps it.
    fn push(&mut self, core: &mut ControlCore, obs: Observation) {
        if let Err(e) = core.observe(&obs) {
            // The decision of this step then fails too, and falls back.
            tracing::warn!(step = obs.stamp.step, error = %format!("{e:#}"), "observation refused by the rollout model");
        }
        if self.0.len() == Self::KEEP {
            self.0.pop_front();
        }
        self.0.push_back(obs);
    }

    fn newest_step(&self) -> Option<u64> {
        self.0.back().map(|o| o.stamp.step)
    }

    fn get(&self, step: u64) -> Option<&Observation> {
        self.0.iter().rev().find(|o| o.stamp.step == step)
    }
}

/// The rollouts a model-based controller plans over: the predictor's, through the bus (it must be
/// serving within `startup`), or the ground-truth twin built before the run (`local`, checked
/// against the simulator's `info`); `None` for controllers that need no model.
fn rollout_model(
    scenario: &Scenario,
    bus: &Bus,
    info: &BuildingInfo,
    startup: Duration,
    local: Option<GroundTruthRollouts>,
) -> anyhow::Result<Option<Box<dyn RolloutModel>>> {
    if !scenario.controller.kind.needs_model() {
        return Ok(None);
    }
    match scenario.controller.rollouts {
        RolloutSource::Learned => {
            let dims = RolloutDims::for_layout(Layout::new(info.zones.len()));
            // A rollout answered after the simulator's action deadline is of no use.
            let timeout = Duration::from_millis(scenario.simulator.action_deadline_ms);
            let batch = scenario.controller.rollout_batch();
            let remote = RemoteRollouts::connect(bus, dims, batch.samples, batch.horizon, timeout)?;
            if !remote.wait_for_server(startup)? {
                bail!(
                    "no predictor serves rollouts within {} ms (start `mb2c service predictor` first)",
                    startup.as_millis()
                );
            }
            Ok(Some(Box::new(remote)))
        }
        RolloutSource::GroundTruth => {
            let Some(ground_truth) = local else {
                bail!("ground-truth rollouts were not built before the run (controllers::local_rollouts)")
            };
            ground_truth.check_building(info)?;
            Ok(Some(Box::new(ground_truth)))
        }
    }
}
