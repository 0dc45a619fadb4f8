//! The rollout interface every planner calls, and the in-process implementation of it.
//!
//! # Shape: one call, the buffers lent both ways, no copy
//! A planner asks for `samples` action sequences of `horizon` steps to be rolled out from one
//! initial state under one environment forecast, and reads back the predicted state after every
//! step of every sequence. The same planner must run over
//! - the learned ensemble served by the predictor process through shared memory,
//! - an ensemble (or any [`BatchDynamics`]) in the planner's own process,
//! - cloned embedded-simulator states (the "ground-truth model").
//!
//! For shared memory the actions must be written straight into a loaned request payload and the
//! predictions read straight out of the received response. Those buffers live only inside the
//! model's call (a bus loan borrows the client port; a received response is dropped to release
//! the memory), so the model *lends them to the planner* for the time of one call:
//!
//! [`RolloutModel::rollout`]`(request, io)` calls
//! 1. `io.write_actions(actions)` once, with the buffer the actions go into (`samples × horizon ×
//!    action`, sample-major): a shared-memory client passes the action part of its loaned request
//!    (after writing the state and forecast into the rest); the in-process implementation passes a
//!    `Vec` it owns;
//! 2. then, on success, `io.read_predictions(predicted)` once, with `samples × horizon × state`
//!    values, sample-major, read in place from the response (or the in-process `Vec`).
//!
//! Nothing is stored between calls and no buffer outlives its loan, so this works with borrowed
//! loans (as `mb2c-bus`'s `RequestLoan<'_>` is) without self-referential types. The planner keeps
//! its own copy of what it sampled, since the request buffer is gone once sent.
//!
//! `predicted[k][t]` is the state *after* applying action `t` of sequence `k`, i.e. ŝ_{t+1}.
//!
//! # The ensemble's disagreement
//! A planner that penalises it says so with [`RolloutIo::wants_disagreement`]; a model with
//! members to disagree (the learned ensemble, in process or served) then returns it with the
//! predictions through [`RolloutIo::read_rollout`]: `samples × horizon` values, `[k][t]` about
//! `predicted[k][t]` (see `mb2c_model::Ensemble::rollout_with_disagreement_into`). A model
//! without members (the ground truth, any [`BatchDynamics`]) has none and calls
//! `read_predictions`, which the planner reads as no disagreement (zero).

use rayon::prelude::*;

use mb2c_msgs::{Layout, Observation};

/// Vector sizes of a rollout model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutDims {
    /// Values in one state vector (S).
    pub state: usize,
    /// Values in one action vector (A).
    pub action: usize,
    /// Values in one environment row, occupancy flags included (E).
    pub environment: usize,
}

impl RolloutDims {
    /// The dimensions of the project's flat layout for `zones` zones.
    pub const fn for_layout(layout: Layout) -> Self {
        Self { state: layout.state_dim(), action: layout.action_dim(), environment: layout.environment_dim() }
    }
}

/// What to roll out (the actions themselves come through [`RolloutIo::write_actions`]).
#[derive(Debug, Clone, Copy)]
pub struct RolloutRequest<'a> {
    /// `state` values.
    pub initial_state: &'a [f32],
    /// `horizon × environment` values, one row per step.
    pub environment: &'a [f32],
    pub samples: usize,
    pub horizon: usize,
    /// Control step and iteration within it, for request headers and logs.
    pub step: u64,
    pub iteration: u32,
}

impl RolloutRequest<'_> {
    /// Checks the request against the model's dimensions.
    pub fn check(&self, dims: RolloutDims) -> Result<(), RolloutError> {
        if self.samples == 0 || self.horizon == 0 {
            return Err(RolloutError::Empty { samples: self.samples, horizon: self.horizon });
        }
        check_len("initial state", dims.state, self.initial_state.len())?;
        check_len("environment (horizon × environment)", self.horizon * dims.environment, self.environment.len())
    }
    pub fn action_len(&self, dims: RolloutDims) -> usize {
        self.samples * self.horizon * dims.action
    }
    pub fn predicted_len(&self, dims: RolloutDims) -> usize {
        self.samples * self.horizon * dims.state
    }
}

/// The planner's side of a rollout call: fills the lent request buffer, reads the lent response.
pub trait RolloutIo {
    /// Writes every one of the `samples × horizon × action` values.
    fn write_actions(&mut self, actions: &mut [f32]);
    /// Reads the `samples × horizon × state` predictions (only valid during the call).
    fn read_predictions(&mut self, predicted: &[f32]);
    /// Whether the planner also wants the members' disagreement (see the module docs). Off by
    /// default: computing it costs the model a little on every call.
    fn wants_disagreement(&self) -> bool {
        false
    }
    /// The predictions with the members' disagreement (`samples × horizon`), called instead of
    /// [`Self::read_predictions`] by a model that has one.
    fn read_rollout(&mut self, predicted: &[f32], disagreement: Option<&[f32]>) {
        let _ = disagreement;
        self.read_predictions(predicted);
    }
}

/// What a model reports about one rollout call besides the predictions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RolloutStats {
    /// Version of the model that produced the predictions (0 when the model is not versioned).
    pub model_version: u64,
    /// Time on the bus inside this call (request sent → received by the server, response sent →
    /// received back), in nanoseconds, when the implementation measures it; `None` in-process.
    pub bus_ns: Option<u64>,
}

/// Why a rollout could not be produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RolloutError {
    #[error("rollout {what}: expected {expected} values, got {got}")]
    Length { what: &'static str, expected: usize, got: usize },
    #[error("rollout requested with {samples} samples and a horizon of {horizon}: both must be at least 1")]
    Empty { samples: usize, horizon: usize },
    #[error(
        "rollout of {samples} samples × {horizon} steps exceeds the model's capacity of {max_samples} × {max_horizon}"
    )]
    Capacity { samples: usize, horizon: usize, max_samples: usize, max_horizon: usize },
    /// The model broke the call protocol (did not write the actions or return the predictions).
    #[error("rollout model broke the protocol: {0}")]
    Protocol(String),
    /// The model itself failed (predictor unreachable, timed out, rejected the request, …).
    #[error("rollout model failed: {0}")]
    Model(String),
}

/// A model that rolls out batches of action sequences (see the module docs for the protocol).
pub trait RolloutModel {
    fn dims(&self) -> RolloutDims;

    /// Called with every observation the planner receives, in step order, before it plans from
    /// one: a model that tracks the true system (the ground-truth twin) advances with it and
    /// checks it. A model that needs none of this ignores it (the default).
    fn observe(&mut self, _obs: &Observation) -> Result<(), RolloutError> {
        Ok(())
    }

    /// Rolls out `request.samples` sequences: calls `io.write_actions` once with the action
    /// buffer, then (unless it fails) `io.read_predictions` once with the predictions.
    fn rollout(&mut self, request: &RolloutRequest<'_>, io: &mut dyn RolloutIo) -> Result<RolloutStats, RolloutError>;

    /// Convenience for callers that hold their own buffers: copies `actions` in and the
    /// predictions out. Planners lend buffers through [`rollout`](Self::rollout) instead.
    fn rollout_copy(
        &mut self,
        request: &RolloutRequest<'_>,
        actions: &[f32],
        predicted: &mut [f32],
    ) -> Result<RolloutStats, RolloutError> {
        let dims = self.dims();
        check_len("actions", request.action_len(dims), actions.len())?;
        check_len("predicted buffer", request.predicted_len(dims), predicted.len())?;
        let mut io = CopyIo { actions, predicted, wrote: false, read: None };
        let stats = self.rollout(request, &mut io)?;
        if !io.wrote {
            return Err(RolloutError::Protocol("the actions were never requested".into()));
        }
        match io.read {
            Some(got) => check_len("predicted states from the model", io.predicted.len(), got)?,
            None => return Err(RolloutError::Protocol("no predictions were returned".into())),
        }
        Ok(stats)
    }
}

struct CopyIo<'a> {
    actions: &'a [f32],
    predicted: &'a mut [f32],
    wrote: bool,
    read: Option<usize>,
}

impl RolloutIo for CopyIo<'_> {
    fn write_actions(&mut self, actions: &mut [f32]) {
        self.wrote = true;
        let n = actions.len().min(self.actions.len());
        actions[..n].copy_from_slice(&self.actions[..n]);
    }
    fn read_predictions(&mut self, predicted: &[f32]) {
        self.read = Some(predicted.len());
        if predicted.len() == self.predicted.len() {
            self.predicted.copy_from_slice(predicted);
        }
    }
}

pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), RolloutError> {
    if expected == got { Ok(()) } else { Err(RolloutError::Length { what, expected, got }) }
}

/// One horizon step of a batch, as a [`BatchDynamics`] sees it: the current state and the action
/// of every sample, the step's environment, and where each sample's next state goes.
///
/// The next states are written straight into the trajectory buffer the planner reads (no
/// intermediate copy); the current state of step `t > 0` is read from the same buffer.
pub struct StepView<'a> {
    step: usize,
    samples: usize,
    horizon: usize,
    dims: RolloutDims,
    initial_state: &'a [f32],
    actions: &'a [f32],
    environment: &'a [f32],
    trajectories: &'a mut [f32],
}

impl<'a> StepView<'a> {
    /// The horizon step being computed (0-based).
    pub fn step(&self) -> usize {
        self.step
    }
    pub fn samples(&self) -> usize {
        self.samples
    }
    pub fn dims(&self) -> RolloutDims {
        self.dims
    }
    /// Environment row of this step (`environment` values).
    pub fn environment(&self) -> &[f32] {
        self.environment
    }
    /// Action of sample `k` at this step.
    pub fn action(&self, k: usize) -> &[f32] {
        let a = self.dims.action;
        let start = (k * self.horizon + self.step) * a;
        &self.actions[start..start + a]
    }
    /// State of sample `k` before this step.
    pub fn state(&self, k: usize) -> &[f32] {
        if self.step == 0 {
            self.initial_state
        } else {
            let s = self.dims.state;
            let start = (k * self.horizon + self.step - 1) * s;
            &self.trajectories[start..start + s]
        }
    }
    /// Where the state of sample `k` after this step goes.
    pub fn next_mut(&mut self, k: usize) -> &mut [f32] {
        let s = self.dims.state;
        let start = (k * self.horizon + self.step) * s;
        &mut self.trajectories[start..start + s]
    }

    /// Calls `f(k, state, action, environment, next)` for every sample, in order.
    pub fn for_each_sample(&mut self, mut f: impl FnMut(usize, &[f32], &[f32], &[f32], &mut [f32])) {
        let (step, horizon, dims) = (self.step, self.horizon, self.dims);
        let (initial, actions, env) = (self.initial_state, self.actions, self.environment);
        for (k, trajectory) in self.trajectories.chunks_exact_mut(horizon * dims.state).enumerate() {
            let (state, next) = split_step(trajectory, initial, step, dims.state);
            let action = &actions[(k * horizon + step) * dims.action..][..dims.action];
            f(k, state, action, env, next);
        }
    }

    /// Like [`for_each_sample`](Self::for_each_sample), spread over the rayon pool. Each sample
    /// is computed independently, so the result does not depend on the number of threads.
    pub fn par_for_each_sample(&mut self, f: impl Fn(usize, &[f32], &[f32], &[f32], &mut [f32]) + Sync + Send) {
        let (step, horizon, dims) = (self.step, self.horizon, self.dims);
        let (initial, actions, env) = (self.initial_state, self.actions, self.environment);
        self.trajectories.par_chunks_exact_mut(horizon * dims.state).enumerate().for_each(|(k, trajectory)| {
            let (state, next) = split_step(trajectory, initial, step, dims.state);
            let action = &actions[(k * horizon + step) * dims.action..][..dims.action];
            f(k, state, action, env, next);
        });
    }
}

/// Splits one sample's trajectory into (state before `step`, slot of the state after it).
fn split_step<'t>(trajectory: &'t mut [f32], initial: &'t [f32], step: usize, s: usize) -> (&'t [f32], &'t mut [f32]) {
    if step == 0 {
        (initial, &mut trajectory[..s])
    } else {
        let (before, rest) = trajectory.split_at_mut(step * s);
        (&before[(step - 1) * s..], &mut rest[..s])
    }
}

/// Dynamics that advance a whole batch of samples by one step; [`DynamicsRollout`] turns them
/// into a [`RolloutModel`]. Batched so that an ensemble can run each step as matrix products.
pub trait BatchDynamics {
    fn dims(&self) -> RolloutDims;
    /// Called once per rollout before step 0 (e.g. to reset cloned simulator states).
    fn begin(&mut self, _samples: usize, _horizon: usize) -> Result<(), RolloutError> {
        Ok(())
    }
    /// Writes every sample's next state into `view.next_mut(k)`.
    fn step(&mut self, view: &mut StepView<'_>) -> Result<(), RolloutError>;
    /// Version reported in [`RolloutStats::model_version`].
    fn version(&self) -> u64 {
        0
    }
}

/// The two buffers an in-process rollout model lends out: its copy of the requested actions and
/// the trajectories it predicts (grown to the largest request seen, then reused, so steady-state
/// calls allocate nothing).
#[derive(Debug, Clone, Default)]
pub(crate) struct RolloutBuffers {
    actions: Vec<f32>,
    predicted: Vec<f32>,
}

impl RolloutBuffers {
    /// Allocated for `steps` (samples × horizon) now, so the first request does not pay for it.
    pub fn for_steps(steps: usize, dims: RolloutDims) -> Self {
        Self { actions: vec![0.0; steps * dims.action], predicted: vec![0.0; steps * dims.state] }
    }

    /// Action values it holds now (the largest request so far, or the preallocation).
    pub fn action_values(&self) -> usize {
        self.actions.len()
    }

    /// Sized for a checked `request`, with its actions copied in from `io`: (actions, the
    /// trajectories to fill in).
    pub fn prepare(
        &mut self,
        request: &RolloutRequest<'_>,
        dims: RolloutDims,
        io: &mut dyn RolloutIo,
    ) -> (&[f32], &mut [f32]) {
        let (n_actions, n_states) = (request.action_len(dims), request.predicted_len(dims));
        if self.actions.len() < n_actions {
            self.actions.resize(n_actions, 0.0);
        }
        if self.predicted.len() < n_states {
            self.predicted.resize(n_states, 0.0);
        }
        io.write_actions(&mut self.actions[..n_actions]);
        (&self.actions[..n_actions], &mut self.predicted[..n_states])
    }
}

/// A [`RolloutModel`] over in-process [`BatchDynamics`].
#[derive(Debug)]
pub struct DynamicsRollout<D> {
    dynamics: D,
    buffers: RolloutBuffers,
}

impl<D: BatchDynamics> DynamicsRollout<D> {
    pub fn new(dynamics: D) -> Self {
        Self { dynamics, buffers: RolloutBuffers::default() }
    }
    pub fn dynamics(&self) -> &D {
        &self.dynamics
    }
    pub fn dynamics_mut(&mut self) -> &mut D {
        &mut self.dynamics
    }
    pub fn into_inner(self) -> D {
        self.dynamics
    }
}

impl<D: BatchDynamics> RolloutModel for DynamicsRollout<D> {
    fn dims(&self) -> RolloutDims {
        self.dynamics.dims()
    }

    fn rollout(&mut self, request: &RolloutRequest<'_>, io: &mut dyn RolloutIo) -> Result<RolloutStats, RolloutError> {
        let dims = self.dynamics.dims();
        request.check(dims)?;
        let (samples, horizon) = (request.samples, request.horizon);
        let (actions, trajectories) = self.buffers.prepare(request, dims, io);
        self.dynamics.begin(samples, horizon)?;
        for (step, env) in request.environment.chunks_exact(dims.environment).enumerate() {
            let mut view = StepView {
                step,
                samples,
                horizon,
                dims,
                initial_state: request.initial_state,
                actions,
                environment: env,
                trajectories: &mut *trajectories,
            };
            self.dynamics.step(&mut view)?;
        }
        io.read_predictions(trajectories);
        Ok(RolloutStats { model_version: self.dynamics.version(), bus_ns: None })
    }
}

/// A model that cannot roll anything out: for controllers that need none (the rule-based one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoModel {
    pub dims: RolloutDims,
}

impl NoModel {
    pub const fn for_layout(layout: Layout) -> Self {
        Self { dims: RolloutDims::for_layout(layout) }
    }
}

impl RolloutModel for NoModel {
    fn dims(&self) -> RolloutDims {
        self.dims
    }
    fn rollout(
        &mut self,
        _request: &RolloutRequest<'_>,
        _io: &mut dyn RolloutIo,
    ) -> Result<RolloutStats, RolloutError> {
        Err(RolloutError::Model("no dynamics model is configured for this controller".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x' = x + Σ a + e[0]: easy to check by hand.
    struct Accumulate;
    impl BatchDynamics for Accumulate {
        fn dims(&self) -> RolloutDims {
            RolloutDims { state: 2, action: 1, environment: 1 }
        }
        fn step(&mut self, view: &mut StepView<'_>) -> Result<(), RolloutError> {
            view.for_each_sample(|_, state, action, env, next| {
                next[0] = state[0] + action[0] + env[0];
                next[1] = state[1] + 1.0;
            });
            Ok(())
        }
        fn version(&self) -> u64 {
            7
        }
    }

    fn request<'a>(state: &'a [f32], env: &'a [f32], samples: usize, horizon: usize) -> RolloutRequest<'a> {
        RolloutRequest { initial_state: state, environment: env, samples, horizon, step: 0, iteration: 0 }
    }

    #[test]
    fn rollout_writes_every_step_of_every_sample() {
        let mut model = DynamicsRollout::new(Accumulate);
        let mut predicted = [0.0; 12];
        let stats = model
            .rollout_copy(
                &request(&[0.0, 5.0], &[0.5, 0.0, 0.0], 2, 3),
                &[1.0, 2.0, 3.0, 10.0, 20.0, 30.0],
                &mut predicted,
            )
            .unwrap();
        assert_eq!(stats.model_version, 7);
        assert_eq!(predicted, [1.5, 6.0, 3.5, 7.0, 6.5, 8.0, 10.5, 6.0, 30.5, 7.0, 60.5, 8.0]);
    }

    #[test]
    fn buffers_are_lent_in_order_with_the_requested_sizes() {
        struct Probe(Vec<&'static str>);
        impl RolloutIo for Probe {
            fn write_actions(&mut self, actions: &mut [f32]) {
                assert_eq!(actions.len(), 4 * 3);
                actions.fill(1.0);
                self.0.push("write");
            }
            fn read_predictions(&mut self, predicted: &[f32]) {
                assert_eq!(predicted.len(), 4 * 3 * 2);
                assert_eq!(predicted[predicted.len() - 2], 3.0);
                self.0.push("read");
            }
        }
        let mut probe = Probe(Vec::new());
        DynamicsRollout::new(Accumulate).rollout(&request(&[0.0, 0.0], &[0.0; 3], 4, 3), &mut probe).unwrap();
        assert_eq!(probe.0, ["write", "read"]);
    }

    #[test]
    fn parallel_and_sequential_steps_agree() {
        struct Par;
        impl BatchDynamics for Par {
            fn dims(&self) -> RolloutDims {
                Accumulate.dims()
            }
            fn step(&mut self, view: &mut StepView<'_>) -> Result<(), RolloutError> {
                view.par_for_each_sample(|_, state, action, env, next| {
                    next[0] = state[0] + action[0] + env[0];
                    next[1] = state[1] + 1.0;
                });
                Ok(())
            }
        }
        let actions: Vec<f32> = (0..300).map(|i| (i as f32 * 0.37).sin()).collect();
        let env = [0.1, 0.2, 0.3];
        let mut a = vec![0.0; 100 * 3 * 2];
        let mut b = a.clone();
        DynamicsRollout::new(Accumulate).rollout_copy(&request(&[1.0, 2.0], &env, 100, 3), &actions, &mut a).unwrap();
        DynamicsRollout::new(Par).rollout_copy(&request(&[1.0, 2.0], &env, 100, 3), &actions, &mut b).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn size_errors_are_named() {
        let mut model = DynamicsRollout::new(Accumulate);
        let mut predicted = [0.0; 4];
        assert_eq!(
            model.rollout_copy(&request(&[0.0, 0.0], &[], 0, 0), &[], &mut []).unwrap_err(),
            RolloutError::Empty { samples: 0, horizon: 0 }
        );
        assert_eq!(
            model.rollout_copy(&request(&[0.0], &[0.0, 0.0], 1, 2), &[0.0, 0.0], &mut predicted).unwrap_err(),
            RolloutError::Length { what: "initial state", expected: 2, got: 1 }
        );
        assert!(matches!(
            model.rollout_copy(&request(&[0.0, 0.0], &[0.0], 1, 2), &[0.0, 0.0], &mut predicted).unwrap_err(),
            RolloutError::Length { expected: 2, got: 1, .. }
        ));
        assert!(matches!(
            model.rollout_copy(&request(&[0.0, 0.0], &[0.0, 0.0], 1, 2), &[0.0, 0.0], &mut predicted[..3]).unwrap_err(),
            RolloutError::Length { what: "predicted buffer", expected: 4, got: 3 }
        ));
    }
}
