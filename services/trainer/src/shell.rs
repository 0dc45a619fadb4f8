//! The trainer service: the bus shell around an [`InSituTrainer`].
//!
//! Subscribes to `building`, `obs` and `episode`; keeps draining them while a retraining runs in
//! a background thread (so the simulator is never back-pressured by this process and no control
//! step waits for it); publishes every retraining's verdict on `model` (a new model, or why the
//! one in use stays), which the simulator waits for at the verdict's `apply_step`. Exits on the
//! episode's end (a retraining still running then applies after the end and is abandoned) or on
//! SIGINT/SIGTERM. In a run with a learned model in the loop, the retraining's threads run in the
//! idle scheduling class ([`crate::priority`]).

use crate::dataset::variable_names;
use crate::insitu::{InSituConfig, InSituTrainer, RetrainOutcome, run_job};
use anyhow::Context;
use mb2c_bus::{Bus, Wake};
use mb2c_model::Ensemble;
use mb2c_msgs::{BuildingInfo, EpisodeEvent, EpisodeEventKind, ModelUpdate, Observation};
use mb2c_scenario::ServiceArgs;
use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::time::Duration;

pub const SERVICE: &str = "trainer";

/// How often the loop looks at the background job when no message arrives.
const POLL: Duration = Duration::from_millis(50);

/// Runs the trainer service until the episode ends or a termination signal arrives.
pub fn run(args: &ServiceArgs) -> anyhow::Result<()> {
    let scenario = args.load_scenario()?;
    let span = tracing::info_span!("service", name = SERVICE, run = %args.run_id);
    let _guard = span.enter();
    // Decisions to protect, and a simulator that holds each verdict's step: the retraining can
    // wait for idle cores. (Without a learned model in the loop nothing waits for a verdict, and
    // nothing needs the cores more than the retraining does.)
    // MB2C_TRAINER_PRIORITY=normal turns it off, for the A/B measurement of scripts/tail-latency.sh.
    let yield_to_decisions =
        scenario.retrains_in_situ() && std::env::var("MB2C_TRAINER_PRIORITY").map_or(true, |v| v != "normal");
    if yield_to_decisions {
        crate::priority::idle_pool();
    }

    let bus = Bus::new(&args.domain, SERVICE)?;
    let building_sub = bus.subscriber::<BuildingInfo>()?;
    let obs_sub = bus.subscriber::<Observation>()?;
    let episode_sub = bus.subscriber::<EpisodeEvent>()?;
    let mut model_pub = bus.publisher::<ModelUpdate>()?;
    mb2c_scenario::announce_ready(SERVICE);
    tracing::info!(
        every_days = scenario.trainer.retrain_every_days,
        window_days = scenario.trainer.window_days,
        "in-situ trainer waiting for the building"
    );

    let waiter = bus.waiter()?;
    let mut set = waiter.attach(&[&building_sub, &obs_sub, &episode_sub])?;
    let mut trainer: Option<InSituTrainer> = None;
    // Observations that arrive before the building message (they should not, but the bus does
    // not order topics) wait here.
    let mut early: Vec<Observation> = Vec::new();
    let mut job: Option<Receiver<RetrainOutcome>> = None;
    loop {
        let wake = set.wait(POLL)?;
        while let Some(info) = building_sub.try_receive()? {
            if trainer.is_none() {
                let model = load_model_in_use(&scenario, &info)?;
                let config = InSituConfig::from_scenario(&scenario, &info);
                let history = load_history(&scenario, &info, config.window_steps)?;
                let mut t = InSituTrainer::new(config, info, model);
                t.prefill(history);
                for obs in early.drain(..) {
                    t.push_observation(obs);
                }
                trainer = Some(t);
            }
        }
        while let Some(obs) = obs_sub.try_receive()? {
            match trainer.as_mut() {
                Some(t) => t.push_observation(obs),
                None => early.push(obs),
            }
        }
        if let Some(t) = trainer.as_mut() {
            for verdict in t.take_verdicts() {
                publish_verdict(&verdict, &mut model_pub)?;
            }
        }
        let mut over = false;
        while let Some(event) = episode_sub.try_receive()? {
            over |= matches!(event.kind, EpisodeEventKind::End | EpisodeEventKind::Aborted);
        }
        if let (Some(t), Some(rx)) = (trainer.as_mut(), job.as_ref()) {
            match rx.try_recv() {
                Ok(outcome) => {
                    job = None;
                    publish_decision(t, outcome, &mut model_pub)?;
                }
                Err(TryRecvError::Empty) => {}
                Err(TryRecvError::Disconnected) => anyhow::bail!("the retraining thread died without a result"),
            }
        }
        if over {
            if job.is_some() {
                tracing::info!(
                    "episode over during a retraining (it would apply after the end): its result is discarded"
                );
            }
            tracing::info!(published = trainer.as_ref().map_or(0, |t| t.published()), "episode over: trainer stops");
            return Ok(());
        }
        if wake == Wake::TerminationRequested {
            tracing::warn!("termination requested: trainer stops");
            return Ok(());
        }
        if job.is_none()
            && let Some(next) = trainer.as_mut().and_then(|t| t.start_next())
        {
            let (tx, rx) = channel();
            tracing::info!(index = next.index, rows = next.training.len(), "retraining in the background");
            std::thread::Builder::new()
                .name(format!("retrain-{}", next.index))
                .spawn(move || {
                    if yield_to_decisions {
                        let applied = crate::priority::yield_to_decisions();
                        tracing::debug!(priority = applied, "retraining thread");
                    }
                    let _ = tx.send(run_job(next));
                })
                .context("cannot start the retraining thread")?;
            job = Some(rx);
        }
    }
}

fn publish_decision(
    trainer: &mut InSituTrainer,
    outcome: RetrainOutcome,
    model_pub: &mut mb2c_bus::Publisher<ModelUpdate>,
) -> anyhow::Result<()> {
    let (candidate_error, in_use_error) = (outcome.candidate_error, outcome.in_use_error);
    let verdict = trainer.finish(outcome);
    if verdict.is_new_model() {
        tracing::info!(
            index = verdict.retraining,
            version = verdict.version,
            parent = verdict.parent_version,
            apply_step = verdict.apply_step,
            candidate_error,
            ?in_use_error,
            bytes = verdict.model_file.len(),
            "publishing the retrained model"
        );
    }
    publish_verdict(&verdict, model_pub)
}

/// Publishes one verdict (a refusal is logged here).
fn publish_verdict(verdict: &ModelUpdate, model_pub: &mut mb2c_bus::Publisher<ModelUpdate>) -> anyhow::Result<()> {
    if let Some(reason) = &verdict.rejected {
        tracing::info!(index = verdict.retraining, apply_step = verdict.apply_step, %reason, "retrained model not published");
    }
    model_pub.publish(verdict).context("cannot publish the retraining's verdict")?;
    Ok(())
}

/// The newest `keep` observations of `trainer.history`, checked to be of this building.
fn load_history(
    scenario: &mb2c_scenario::Scenario,
    info: &BuildingInfo,
    keep: usize,
) -> anyhow::Result<Vec<Observation>> {
    let paths = &scenario.trainer.history;
    if paths.is_empty() {
        return Ok(Vec::new());
    }
    let (building, mut observations, _) =
        crate::dataset::read_observations(paths).context("cannot read the recordings of trainer.history")?;
    if let Some(why) = crate::dataset::history_mismatch(&building, info) {
        anyhow::bail!("trainer.history cannot seed this run's window: {why}");
    }
    let total = observations.len();
    observations.drain(..total.saturating_sub(keep));
    tracing::info!(
        files = paths.len(),
        observations = observations.len(),
        of = total,
        "training window seeded with the history"
    );
    Ok(observations)
}

/// The scenario's `model.path`, checked against the building's layout.
fn load_model_in_use(scenario: &mb2c_scenario::Scenario, info: &BuildingInfo) -> anyhow::Result<Option<Ensemble>> {
    let Some(path) = &scenario.model.path else { return Ok(None) };
    let bytes = std::fs::read(path).with_context(|| format!("cannot read model.path {}", path.display()))?;
    let model = Ensemble::from_bytes_for(&bytes, &variable_names(info))
        .with_context(|| format!("model.path {}", path.display()))?;
    Ok(Some(model))
}
