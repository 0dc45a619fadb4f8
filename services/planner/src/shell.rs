//! The planner service: the bus shell around a [`Planner`].
//!
//! Waits for the simulator's `building`, then for each step's `forecast` (always published right
//! after that step's `obs`), plans, and publishes `action` and `plan`. Exits when the episode
//! ends, or cleanly on SIGINT/SIGTERM.

use crate::controllers::{self, ControlCore};
use crate::ground_truth::GroundTruthRollouts;
use crate::remote::RemoteRollouts;
use crate::rollout::{RolloutDims, RolloutModel};
use anyhow::{Context, bail};
use mb2c_bus::{Bus, Wake};
use mb2c_msgs::{Action, BuildingInfo, EpisodeEvent, EpisodeEventKind, Forecast, Layout, Observation};
use mb2c_scenario::{RolloutSource, Scenario, ServiceArgs};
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
    let mut latest_obs: Option<Observation> = None;
    let waiter = bus.waiter()?;
    let mut set = waiter.attach(&[&forecast_sub, &episode_sub, &obs_sub])?;
    loop {
        match set.wait(Duration::from_secs(1))? {
            Wake::TerminationRequested => return Ok(()),
            Wake::Timeout => continue,
            Wake::Ready(_) => {}
        }
        while let Some(obs) = obs_sub.try_receive()? {
            core.observe(&obs)?;
            latest_obs = Some(obs);
        }
        while let Some(forecast) = forecast_sub.try_receive()? {
            // The forecast of step t follows the observation of step t on the same publisher.
            while latest_obs.as_ref().is_none_or(|o| o.stamp.step < forecast.stamp.step) {
                match obs_sub.receive_timeout(Duration::from_secs(5))? {
                    Some(obs) => {
                        core.observe(&obs)?;
                        latest_obs = Some(obs);
                    }
                    None => bail!("no observation for step {} after its forecast", forecast.stamp.step),
                }
            }
            let obs = latest_obs.as_ref().expect("just received");
            let step_span = tracing::debug_span!("step", step = forecast.stamp.step);
            let _g = step_span.enter();
            let (action, output) = core.decide(obs, &forecast, Some(&clock))?;
            action_pub.publish(&action)?;
            plan_pub.publish(&output.to_plan(forecast.stamp.clone()))?;
        }
        while let Some(event) = episode_sub.try_receive()? {
            if matches!(event.kind, EpisodeEventKind::End | EpisodeEventKind::Aborted) {
                tracing::info!(kind = ?event.kind, "episode over");
                return Ok(());
            }
        }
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
            let c = &scenario.controller;
            let remote = RemoteRollouts::connect(bus, dims, c.samples, c.horizon, timeout)?;
            if !remote.wait_for_server(startup)? {
                bail!("no predictor serves rollouts within {} ms (start `mb2c service predictor` first)", startup.as_millis());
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
