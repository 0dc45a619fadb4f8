//! The predictor service: the bus shell around a [`PredictorCore`].
//!
//! Loads the model from the scenario's `model.path` (or waits for one on `model`), creates the
//! `rollout` batch server sized for the scenario's K × H, announces itself ready, waits for
//! `building` and then, until the episode ends:
//! - `obs` → weights updated, `weights` published (a staged model is swapped in first: a step
//!   boundary);
//! - `forecast` + `action` of the same step → `prediction` published;
//! - `model` → a new model is decoded and checked on a loader thread (never on the serving
//!   path) and staged for its `apply_step`; a refused retraining is only logged. The simulator
//!   publishes the observation of `apply_step` only after the verdict, so the model is here by
//!   then; if it is still loading, that observation waits for the loader;
//! - rollout requests → served in place into the loaned response (no copy, no allocation).
//!
//! Observations, forecasts and actions go through [`StepOrder`] (exactly one `weights` per
//! observation and one `prediction` per action, in step order, gaps counted and reported). The
//! subscriptions are drained before *every* request (one request per turn), and again when a
//! request is for a step whose observation is not in yet (it was published before the planner
//! could ask, but can arrive after the turn's first drain): a request for step t is always
//! served with the weights and model of observation t, whatever the thread timing, and a
//! planner that keeps the server busy cannot hold the observations back. At the episode's end
//! everything already received is handled before the loop stops.

use crate::order::{Output, StepCounts, StepOrder};
use crate::{PredictorCore, PredictorSettings, load_model};
use anyhow::{Context, bail};
use mb2c_bus::{BatchConfig, BatchRequest, BatchServer, Bus, Wake, now_ns, qos};
use mb2c_model::Ensemble;
use mb2c_msgs::{
    Action, BuildingInfo, EnsembleWeights, EpisodeEvent, EpisodeEventKind, Forecast, Layout, ModelUpdate, Observation,
    Prediction, RolloutLayout, rollout_status,
};
use mb2c_scenario::{Scenario, ServiceArgs};
use std::sync::mpsc;
use std::time::Duration;

pub const SERVICE: &str = "predictor";

/// `MB2C_ROLLOUT_PARTS_PER_THREAD=N` cuts each rollout into N shares per thread instead of the
/// library's default, for the A/B of `scripts/tail-latency.sh` (a performance setting: the
/// predictions do not depend on it, so it is not part of the scenario). A value that is not a
/// whole number from 1 to 64 is ignored with a warning (empty = unset).
pub fn rollout_parts_from_env() -> Option<usize> {
    let text = std::env::var("MB2C_ROLLOUT_PARTS_PER_THREAD").ok().filter(|t| !t.trim().is_empty())?;
    match text.trim().parse::<usize>() {
        Ok(parts @ 1..=64) => {
            tracing::info!(parts, "rollout shares per thread from MB2C_ROLLOUT_PARTS_PER_THREAD");
            Some(parts)
        }
        _ => {
            tracing::warn!(value = %text, "MB2C_ROLLOUT_PARTS_PER_THREAD is not a whole number from 1 to 64: ignored");
            None
        }
    }
}

/// The batch server's capacity for a scenario: K × H of the controller for `layout`'s building,
/// with room for the members' disagreement when the planner penalises it.
pub fn batch_config(scenario: &Scenario, layout: Layout) -> BatchConfig {
    let batch = scenario.controller.rollout_batch();
    BatchConfig::for_layout(&RolloutLayout {
        samples: batch.samples,
        horizon: batch.horizon,
        state_dim: layout.state_dim(),
        action_dim: layout.action_dim(),
        env_dim: layout.environment_dim(),
        disagreement: scenario.controller.disagreement_penalty > 0.0,
    })
}

/// A decoded model from the loader thread: version, apply step, the model.
type Loaded = (u64, u64, Result<Ensemble, String>);

/// How long an observation waits for a model still being decoded (a few ms for a 1 MB file).
const LOAD_WAIT: Duration = Duration::from_secs(30);

pub fn run(args: &ServiceArgs) -> anyhow::Result<()> {
    let scenario = args.load_scenario()?;
    let span = tracing::info_span!("service", name = SERVICE, run = %args.run_id);
    let _guard = span.enter();

    let bus = Bus::new(&args.domain, SERVICE)?;
    let building_sub = bus.subscriber::<BuildingInfo>()?;
    let obs_sub = bus.subscriber::<Observation>()?;
    let forecast_sub = bus.subscriber::<Forecast>()?;
    let action_sub = bus.subscriber::<Action>()?;
    let model_sub = bus.subscriber::<ModelUpdate>()?;
    let episode_sub = bus.subscriber::<EpisodeEvent>()?;
    let mut weights_pub = bus.publisher::<EnsembleWeights>()?;
    let mut prediction_pub = bus.publisher::<Prediction>()?;
    let startup = Duration::from_millis(scenario.run.startup_timeout_ms);

    // The first model's variables give the zone count the server is sized for (checked against
    // `building` below).
    let Some((bytes, origin, version)) = first_model(&scenario, &model_sub, startup)? else {
        return Ok(());
    };
    let first = Ensemble::from_bytes(&bytes).with_context(|| format!("cannot load the model {origin}"))?;
    let zones = first.action_dim() / 2;
    let server = bus.batch_server(qos::ROLLOUT_SERVICE, batch_config(&scenario, Layout::new(zones)))?;
    mb2c_scenario::announce_ready(SERVICE);

    let info = match building_sub.receive_timeout(startup) {
        Ok(Some(info)) => info,
        Ok(None) => bail!("no `building` message from the simulator within {} ms", startup.as_millis()),
        Err(e) if e.is_termination() => return Ok(()),
        Err(e) => return Err(e.into()),
    };
    crate::check_model(&first, &origin, version, &info)?;
    let mut settings = PredictorSettings::from_scenario(&scenario);
    settings.rollout_parts_per_thread = rollout_parts_from_env();
    let max_samples = scenario.controller.rollout_batch().samples;
    let mut core = PredictorCore::new(&info, settings, first, version, max_samples)?;
    let layers = if core.model().packed_layers() { mb2c_model::kernel::Kernel::best().name() } else { "gemm" };
    tracing::info!(members = core.member_count(), version, zones = info.zones.len(), layers, "serving rollouts");

    let (mut loads, loader) = start_loader(&info)?;
    let mut order = StepOrder::new();
    let mut publish = |output: Output| -> anyhow::Result<()> {
        match output {
            Output::Weights(weights) => weights_pub.publish(&weights)?,
            Output::Prediction(prediction) => prediction_pub.publish(&prediction)?,
        };
        Ok(())
    };
    let inputs = Inputs { obs: &obs_sub, forecast: &forecast_sub, action: &action_sub, model: &model_sub };
    let waiter = bus.waiter()?;
    let mut set = waiter.attach(&[&obs_sub, &forecast_sub, &action_sub, &model_sub, &episode_sub, &server])?;
    let turn = Turn { episode: &episode_sub, server: &server, inputs: &inputs };
    loop {
        // Poll the loader often while it works (its answers do not wake the waiter).
        let timeout = if !loads.pending.is_empty() { Duration::from_millis(20) } else { Duration::from_secs(1) };
        match set.wait(timeout)? {
            Wake::TerminationRequested => break,
            Wake::Timeout | Wake::Ready(_) => {}
        }
        if turn.take(&mut core, &mut order, &mut loads, &mut publish)? {
            break;
        }
    }
    let Loads { to_loader, .. } = loads;
    drop(to_loader);
    let _ = loader.join();
    Ok(())
}

/// The bytes, origin (for messages) and version of the model to start with: `model.path`, or the
/// first `model` message. `None` when termination was requested while waiting for it.
fn first_model(
    scenario: &Scenario,
    model_sub: &mb2c_bus::Subscriber<ModelUpdate>,
    startup: Duration,
) -> anyhow::Result<Option<(Vec<u8>, String, u64)>> {
    if let Some(path) = &scenario.model.path {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read the model file {}", path.display()))?;
        return Ok(Some((bytes, path.display().to_string(), 1)));
    }
    match model_sub.receive_timeout(startup) {
        Ok(Some(update)) => {
            Ok(Some((update.model_file, format!("`model` message version {}", update.version), update.version)))
        }
        Ok(None) => bail!("no model.path in the scenario and no `model` message within {} ms", startup.as_millis()),
        Err(e) if e.is_termination() => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// Starts the thread that decodes model updates off the serving thread (a large file must not
/// delay a decision), checking each against `info`'s building.
fn start_loader(info: &BuildingInfo) -> anyhow::Result<(Loads, std::thread::JoinHandle<()>)> {
    let (to_loader, loader_in) = mpsc::channel::<ModelUpdate>();
    let (loader_out, from_loader) = mpsc::channel::<Loaded>();
    let loader_info = info.clone();
    let loader = std::thread::Builder::new()
        .name("model-loader".into())
        .spawn(move || {
            for update in loader_in {
                let origin = format!("`model` message version {}", update.version);
                let result =
                    load_model(&update.model_file, &origin, update.version, &loader_info).map_err(|e| e.to_string());
                if loader_out.send((update.version, update.apply_step, result)).is_err() {
                    return;
                }
            }
        })
        .context("cannot start the model loader thread")?;
    Ok((Loads { to_loader, from_loader, pending: Vec::new() }, loader))
}

/// What one turn of the serving loop reads: the episode's events, the rollout requests and the
/// inputs of [`take_inputs`].
struct Turn<'a> {
    episode: &'a mb2c_bus::Subscriber<EpisodeEvent>,
    server: &'a BatchServer,
    inputs: &'a Inputs<'a>,
}

impl Turn<'_> {
    /// Handles what is waiting after a wake-up; true once the episode is over (everything it
    /// still owed a message for handled).
    fn take(
        &self,
        core: &mut PredictorCore,
        order: &mut StepOrder,
        loads: &mut Loads,
        publish: &mut impl FnMut(Output) -> anyhow::Result<()>,
    ) -> anyhow::Result<bool> {
        // The end first: the simulator publishes it after its last observation, and the planner
        // its last action before that observation, so once the end is seen everything the
        // episode still owes a message for is already waiting below and gets handled.
        let mut over = false;
        while let Some(event) = self.episode.try_receive()? {
            if matches!(event.kind, EpisodeEventKind::End | EpisodeEventKind::Aborted) {
                tracing::info!(kind = ?event.kind, "episode over");
                over = true;
            }
        }
        take_inputs(self.inputs, core, order, loads, publish)?;
        if over {
            report(&order.counts());
            return Ok(true);
        }
        // One request per turn, then the subscriptions again: a planner that keeps requesting
        // must not starve the observations (every step's weights must go out), and handling
        // what already arrived takes microseconds against a rollout's milliseconds. More
        // requests waiting make the next wait return at once.
        if let Some(request) = self.server.try_receive()? {
            // The request for step t must be served with the weights (and the model) of
            // observation t, whatever the thread timing: that observation was published before
            // the planner could ask, but may have arrived after the drain above (the simulator
            // stepped while this turn handled the previous action). Take it now.
            let step = request.header().step;
            if order.last_observed().is_none_or(|seen| seen < step) {
                take_inputs(self.inputs, core, order, loads, publish)?;
                if order.last_observed().is_none_or(|seen| seen < step) {
                    tracing::warn!(step, observed = ?order.last_observed(), "rollout request before its step's observation: served with the weights in use");
                }
            }
            serve_one(core, self.server, &request)?;
        }
        Ok(false)
    }
}

/// The subscriptions whose messages go through [`StepOrder`] (and the model updates).
struct Inputs<'a> {
    obs: &'a mb2c_bus::Subscriber<Observation>,
    forecast: &'a mb2c_bus::Subscriber<Forecast>,
    action: &'a mb2c_bus::Subscriber<Action>,
    model: &'a mb2c_bus::Subscriber<ModelUpdate>,
}

/// The model loader thread's channels and the apply steps of the models it is working on.
struct Loads {
    to_loader: mpsc::Sender<ModelUpdate>,
    from_loader: mpsc::Receiver<Loaded>,
    pending: Vec<u64>,
}

/// Handles everything waiting on the inputs, in step order: new models to the loader, staged
/// ones swapped in at their step, then observations, forecasts and actions.
fn take_inputs(
    inputs: &Inputs<'_>,
    core: &mut PredictorCore,
    order: &mut StepOrder,
    loads: &mut Loads,
    publish: &mut impl FnMut(Output) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    receive_models(inputs.model, core, &loads.to_loader, &mut loads.pending)?;
    while let Ok(loaded) = loads.from_loader.try_recv() {
        stage_loaded(core, &mut loads.pending, loaded);
    }
    while let Some(obs) = inputs.obs.try_receive()? {
        // The model for this step was published before this observation, but may have come
        // in after the drain above, or still be on the loader thread: it must serve this step.
        receive_models(inputs.model, core, &loads.to_loader, &mut loads.pending)?;
        while loads.pending.iter().any(|&apply| apply <= obs.stamp.step) {
            match loads.from_loader.recv_timeout(LOAD_WAIT) {
                Ok(loaded) => stage_loaded(core, &mut loads.pending, loaded),
                Err(_) => {
                    tracing::error!(step = obs.stamp.step, "the model for this step did not load in time");
                    loads.pending.retain(|&apply| apply > obs.stamp.step);
                }
            }
        }
        order.observation(obs);
    }
    while let Some(forecast) = inputs.forecast.try_receive()? {
        order.forecast(forecast);
    }
    while let Some(action) = inputs.action.try_receive()? {
        order.action(core, &action, publish)?;
    }
    order.flush(core, publish)
}

/// Hands every new model waiting on `model` to the loader thread (refusals are only logged).
fn receive_models(
    model_sub: &mb2c_bus::Subscriber<ModelUpdate>,
    core: &PredictorCore,
    to_loader: &mpsc::Sender<ModelUpdate>,
    loads_pending: &mut Vec<u64>,
) -> anyhow::Result<()> {
    while let Some(update) = model_sub.try_receive()? {
        if let Some(reason) = &update.rejected {
            tracing::info!(retraining = update.retraining, %reason, "no new model from this retraining");
            continue;
        }
        if update.version == core.model_version() || core.staged_version() == Some(update.version) {
            continue;
        }
        tracing::info!(
            version = update.version,
            apply_step = update.apply_step,
            bytes = update.model_file.len(),
            "model update received"
        );
        loads_pending.push(update.apply_step);
        to_loader.send(update).context("the model loader thread stopped")?;
    }
    Ok(())
}

/// Stages a model from the loader thread for its step (or logs why it cannot be used).
fn stage_loaded(core: &mut PredictorCore, loads_pending: &mut Vec<u64>, (version, apply_step, loaded): Loaded) {
    if let Some(i) = loads_pending.iter().position(|&a| a == apply_step) {
        loads_pending.remove(i);
    }
    let staged = loaded
        .map_err(|e| e.to_string())
        .and_then(|model| core.stage(model, version, apply_step, "`model` message").map_err(|e| e.to_string()));
    match staged {
        Ok(()) => tracing::info!(version, apply_step, "model staged for its step"),
        Err(e) => tracing::error!(version, error = %e, "model update refused; keeping the current model"),
    }
}

/// Logs what went through at the end of the episode; any gap as a warning.
fn report(counts: &StepCounts) {
    if counts.is_complete() {
        tracing::info!(
            observations = counts.observations,
            actions = counts.actions,
            "every step's weights and prediction published"
        );
    } else {
        tracing::warn!(?counts, "steps without weights or prediction (see the warnings above)");
    }
}

/// Answers one request: the rollout written straight into the loaned response, or an error
/// status. Only a failing bus is an error of the service; a bad request is the client's.
pub fn serve_one(core: &mut PredictorCore, server: &BatchServer, request: &BatchRequest<'_>) -> anyhow::Result<()> {
    let received_ns = now_ns();
    let header = *request.header();
    let layout = match core.check_request(&header, request.data().len()) {
        Ok(layout) => layout,
        Err(e) => {
            tracing::warn!(error = %e, "rollout request refused");
            request.respond_error(e.status)?;
            return Ok(());
        }
    };
    let len = layout.response_len();
    let mut loan = match request.loan_response(len) {
        Ok(loan) => loan,
        Err(mb2c_bus::BusError::TooLarge { .. }) => {
            tracing::warn!(
                samples = layout.samples,
                horizon = layout.horizon,
                server = server.name(),
                "rollout exceeds the response buffer"
            );
            request.respond_error(rollout_status::CAPACITY)?;
            return Ok(());
        }
        Err(e) => return Err(e.into()),
    };
    match core.serve(&header, request.data(), loan.payload_mut()) {
        Ok(()) => {
            let h = loan.header_mut();
            h.receive_time_ns = received_ns;
            h.model_version = core.model_version();
            h.status = rollout_status::OK;
            loan.send()?;
        }
        Err(e) => {
            tracing::warn!(error = %e, "rollout failed");
            drop(loan);
            request.respond_error(e.status)?;
        }
    }
    Ok(())
}
