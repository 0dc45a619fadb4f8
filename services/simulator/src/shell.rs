//! The simulator service: the bus shell around an [`EpisodeRunner`].
//!
//! Publishes `building` and an `episode` start, then per step `obs` + `forecast`, waits for the
//! planner's `action` for that step until the scenario's deadline, applies it (or the rule-based
//! fallback) and advances. Ends with an `episode` end carrying the KPIs; on SIGINT/SIGTERM it
//! publishes `episode` aborted and exits cleanly.

use crate::episode::{EpisodeRunner, FallbackReason};
use crate::factory;
use anyhow::Context;
use mb2c_bus::{Bus, BusError};
use mb2c_msgs::{Action, BuildingInfo, EpisodeEvent, EpisodeEventKind, Forecast, Observation};
use mb2c_scenario::ServiceArgs;
use std::time::{Duration, Instant};

pub const SERVICE: &str = "simulator";

/// Runs the simulator service until the episode ends or a termination signal arrives.
pub fn run(args: &ServiceArgs) -> anyhow::Result<()> {
    let scenario = args.load_scenario()?;
    let span = tracing::info_span!("service", name = SERVICE, run = %args.run_id);
    let _guard = span.enter();

    let backend = factory::backend(&scenario, &args.run_id).context("cannot build the simulator backend")?;
    let mut runner = EpisodeRunner::new(backend, scenario.simulator.forecast_steps)?;

    let bus = Bus::new(&args.domain, SERVICE)?;
    let mut building_pub = bus.publisher::<BuildingInfo>()?;
    let mut obs_pub = bus.publisher::<Observation>()?;
    let mut forecast_pub = bus.publisher::<Forecast>()?;
    let mut episode_pub = bus.publisher::<EpisodeEvent>()?;
    let action_sub = bus.subscriber::<Action>()?;
    mb2c_scenario::announce_ready(SERVICE);

    let deadline = Duration::from_millis(scenario.simulator.action_deadline_ms);
    let info = runner.backend().info().clone();
    tracing::info!(
        backend = %info.backend,
        weather = %info.weather,
        zones = info.zones.len(),
        steps = info.episode_steps,
        "episode starts"
    );
    building_pub.publish(&info)?;
    episode_pub.publish(&EpisodeEvent {
        stamp: runner.observation().stamp.clone(),
        kind: EpisodeEventKind::Start,
        kpis: None,
        reason: None,
    })?;

    let mut fallbacks = 0u64;
    loop {
        let step = runner.step();
        let step_span = tracing::debug_span!("step", step);
        let _step_guard = step_span.enter();
        obs_pub.publish(runner.observation())?;
        if runner.is_done() {
            break;
        }
        forecast_pub.publish(runner.forecast())?;
        let action = match wait_for_action(&action_sub, step, deadline) {
            Ok(action) => action,
            Err(e) if e.is_termination() => {
                tracing::warn!(step, "termination requested: aborting the episode");
                episode_pub.publish(&EpisodeEvent {
                    stamp: runner.observation().stamp.clone(),
                    kind: EpisodeEventKind::Aborted,
                    kpis: Some(runner.kpis()),
                    reason: Some("termination requested (SIGINT/SIGTERM)".into()),
                })?;
                return Ok(());
            }
            Err(e) => return Err(e.into()),
        };
        match runner.advance(action.as_ref().map(|a| &a.setpoints))? {
            None => {}
            Some(FallbackReason::NoAction) => {
                fallbacks += 1;
                tracing::warn!(step, deadline_ms = deadline.as_millis() as u64, "no action before the deadline: rule-based fallback applied");
            }
            Some(FallbackReason::Rejected(why)) => {
                fallbacks += 1;
                tracing::warn!(step, %why, "action rejected: rule-based fallback applied");
            }
        }
    }
    let kpis = runner.kpis();
    tracing::info!(steps = kpis.steps, fallbacks, "episode ends");
    episode_pub.publish(&EpisodeEvent {
        stamp: runner.observation().stamp.clone(),
        kind: EpisodeEventKind::End,
        kpis: Some(kpis),
        reason: None,
    })?;
    Ok(())
}

/// The action for `step`, or `None` if none arrives within `deadline`. Actions for other steps
/// (late answers to an earlier step) are discarded.
fn wait_for_action(
    sub: &mb2c_bus::Subscriber<Action>,
    step: u64,
    deadline: Duration,
) -> Result<Option<Action>, BusError> {
    let until = Instant::now() + deadline;
    loop {
        let left = until.saturating_duration_since(Instant::now());
        match sub.receive_timeout(left)? {
            Some(action) if action.stamp.step == step => return Ok(Some(action)),
            Some(stale) => {
                tracing::debug!(got = stale.stamp.step, want = step, "discarding an action for another step");
            }
            None => return Ok(None),
        }
        if left.is_zero() {
            return Ok(None);
        }
    }
}
