//! The simulator service: the bus shell around an [`EpisodeRunner`].
//!
//! Publishes `building` and an `episode` start, then per step `obs` + `forecast`, waits for the
//! planner's `action` for that step until the scenario's deadline, applies it (or the rule-based
//! fallback) and advances. Ends with an `episode` end carrying the KPIs; on SIGINT/SIGTERM it
//! publishes `episode` aborted and exits cleanly.
//!
//! With an in-situ trainer in the run, the observation of each retraining's `apply_step` is held
//! back until the trainer's verdict on it is out (`model`), so the predictor swaps models at the
//! same steps in every run of the scenario, however long the training took on the machine.

use crate::episode::{EpisodeRunner, FallbackReason};
use crate::factory;
use anyhow::Context;
use mb2c_bus::{Bus, BusError};
use mb2c_msgs::{Action, BuildingInfo, EpisodeEvent, EpisodeEventKind, Forecast, ModelUpdate, Observation};
use mb2c_scenario::ServiceArgs;
use std::time::{Duration, Instant};

pub const SERVICE: &str = "simulator";

/// Runs the simulator service until the episode ends or a termination signal arrives.
pub fn run(args: &ServiceArgs) -> anyhow::Result<()> {
    let scenario = args.load_scenario()?;
    let span = tracing::info_span!("service", name = SERVICE, run = %args.run_id);
    let _guard = span.enter();

    let backend = factory::backend(&scenario, &args.run_id).context("cannot build the simulator backend")?;
    let mut runner = EpisodeRunner::for_scenario(backend, &scenario)?;

    let bus = Bus::new(&args.domain, SERVICE)?;
    let mut building_pub = bus.publisher::<BuildingInfo>()?;
    let mut obs_pub = bus.publisher::<Observation>()?;
    let mut forecast_pub = bus.publisher::<Forecast>()?;
    let mut episode_pub = bus.publisher::<EpisodeEvent>()?;
    let action_sub = bus.subscriber::<Action>()?;
    let mut verdicts = scenario.retrains_in_situ().then(|| bus.subscriber::<ModelUpdate>()).transpose()?;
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
    // The next retraining whose verdict the simulator waits for (1-based).
    let mut retraining = 1u64;
    let steps_per_day = info.steps_per_day();
    let verdict_deadline = Duration::from_millis(scenario.trainer.verdict_deadline_ms);
    loop {
        let step = runner.step();
        let step_span = tracing::debug_span!("step", step);
        let _step_guard = step_span.enter();
        if let Some(sub) = verdicts.as_mut()
            && step == scenario.trainer.apply_step(retraining, steps_per_day)
        {
            match wait_for_verdict(sub, retraining, verdict_deadline) {
                Ok(true) => {}
                Ok(false) => tracing::warn!(
                    step,
                    retraining,
                    deadline_ms = verdict_deadline.as_millis() as u64,
                    "no verdict from the trainer before the deadline: going on (models may now change at other steps than in another run)"
                ),
                Err(e) if e.is_termination() => {
                    return abort(&mut episode_pub, &runner, step);
                }
                Err(e) => return Err(e.into()),
            }
            retraining += 1;
        }
        obs_pub.publish(runner.observation())?;
        if runner.is_done() {
            break;
        }
        forecast_pub.publish(runner.forecast())?;
        let action = match wait_for_action(&action_sub, step, deadline) {
            Ok(action) => action,
            Err(e) if e.is_termination() => {
                return abort(&mut episode_pub, &runner, step);
            }
            Err(e) => return Err(e.into()),
        };
        match runner.advance(action.as_ref().map(|a| &a.setpoints))? {
            None => {}
            Some(FallbackReason::NoAction) => {
                fallbacks += 1;
                tracing::warn!(
                    step,
                    deadline_ms = deadline.as_millis() as u64,
                    "no action before the deadline: rule-based fallback applied"
                );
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

/// Publishes `episode` aborted after a termination request.
fn abort(episode_pub: &mut mb2c_bus::Publisher<EpisodeEvent>, runner: &EpisodeRunner, step: u64) -> anyhow::Result<()> {
    tracing::warn!(step, "termination requested: aborting the episode");
    episode_pub.publish(&EpisodeEvent {
        stamp: runner.observation().stamp.clone(),
        kind: EpisodeEventKind::Aborted,
        kpis: Some(runner.kpis()),
        reason: Some("termination requested (SIGINT/SIGTERM)".into()),
    })?;
    Ok(())
}

/// Waits for the trainer's verdict on retraining `index` (earlier ones are passed over); `false`
/// if it does not come within `deadline`.
fn wait_for_verdict(
    sub: &mut mb2c_bus::Subscriber<ModelUpdate>,
    index: u64,
    deadline: Duration,
) -> Result<bool, BusError> {
    let until = Instant::now() + deadline;
    let started = Instant::now();
    loop {
        let left = until.saturating_duration_since(Instant::now());
        match sub.receive_timeout(left)? {
            Some(verdict) if verdict.retraining >= index => {
                if verdict.retraining > index {
                    tracing::warn!(want = index, got = verdict.retraining, "a retraining's verdict was missed");
                }
                tracing::debug!(retraining = index, waited_ms = started.elapsed().as_millis() as u64, "verdict in");
                return Ok(true);
            }
            Some(_) => {}
            None => return Ok(false),
        }
        if left.is_zero() {
            return Ok(false);
        }
    }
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
