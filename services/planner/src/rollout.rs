//! The rollout interface every planner calls, and the in-process implementation of it.
//!
//! # Shape: two phases, no copy
//! A planner asks for `samples` action sequences of `horizon` steps to be rolled out from one
//! initial state under one environment forecast, and reads back the predicted state after every
//! step of every sequence. The same planner must run over
//! - the learned ensemble served by the predictor process through shared memory,
//! - an ensemble (or any [`BatchDynamics`]) in the planner's own process,
//! - cloned embedded-simulator states (the "ground-truth model").
//!
//! For the shared-memory case the planner must be able to write its samples straight into a
//! loaned request payload and read the predictions straight out of the received response, so the
//! call is split in two:
//! 1. [`RolloutModel::actions_mut`]`(samples, horizon)` hands out the buffer the actions go into
//!    (`samples × horizon × action`, sample-major). A shared-memory client loans the request here
//!    (and may carve the actions out of a larger payload that also carries the state and the
//!    forecast); the in-process implementation returns a slice of a `Vec` it owns.
//! 2. [`RolloutModel::run`]`(initial_state, environment)` sends the request (or computes it) and
//!    returns a [`RolloutOutput`] whose `predicted` slice (`samples × horizon × state`,
//!    sample-major) borrows the response buffer: a shared-memory client keeps the received
//!    response alive inside itself until the next `actions_mut`.
//!
//! The borrow checker enforces the protocol: the action slice must be dropped before `run`, and
//! the predicted view before the next request. After `run` the action buffer is gone (a sent
//! request belongs to the server), so planners keep their own copy of what they sampled.
//!
//! `predicted[k][t]` is the state *after* applying action `t` of sequence `k`, i.e. ŝ_{t+1}.

use rayon::prelude::*;

use mb2c_msgs::Layout;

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

/// What a model reports about one rollout call besides the predictions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RolloutStats {
    /// Version of the model that produced the predictions (0 when the model is not versioned).
    pub model_version: u64,
    /// Time on the bus inside this call (request sent → received by the server, response sent →
    /// received back), in nanoseconds, when the implementation measures it; `None` in-process.
    pub bus_ns: Option<u64>,
}

/// The predictions of one rollout call, borrowed from the model's response buffer.
#[derive(Debug)]
pub struct RolloutOutput<'a> {
    /// `samples × horizon × state`, sample-major.
    pub predicted: &'a [f32],
    pub stats: RolloutStats,
}

/// Why a rollout could not be produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RolloutError {
    #[error("rollout {what}: expected {expected} values, got {got}")]
    Length { what: &'static str, expected: usize, got: usize },
    #[error("rollout requested with {samples} samples and a horizon of {horizon}: both must be at least 1")]
    Empty { samples: usize, horizon: usize },
    #[error("rollout of {samples} samples × {horizon} steps exceeds the model's capacity of {max_samples} × {max_horizon}")]
    Capacity { samples: usize, horizon: usize, max_samples: usize, max_horizon: usize },
    #[error("run() was called without a pending request: call actions_mut() first")]
    NoPendingRequest,
    /// The model itself failed (predictor unreachable, timed out, rejected the request, …).
    #[error("rollout model failed: {0}")]
    Model(String),
}

/// A model that rolls out batches of action sequences (see the module docs for the protocol).
pub trait RolloutModel {
    fn dims(&self) -> RolloutDims;

    /// Phase 1: the buffer for `samples × horizon × action` values, sample-major. Its contents
    /// are unspecified; the caller overwrites every value. A second call replaces the pending
    /// request.
    fn actions_mut(&mut self, samples: usize, horizon: usize) -> Result<&mut [f32], RolloutError>;

    /// Phase 2: rolls out the pending actions from `initial_state` (`state` values) under
    /// `environment` (`horizon × environment` values, one row per step) and returns the predicted
    /// states, `samples × horizon × state`, borrowed until the next call.
    fn run(&mut self, initial_state: &[f32], environment: &[f32]) -> Result<RolloutOutput<'_>, RolloutError>;

    /// One-shot convenience over the two phases for callers that hold their own buffers: copies
    /// `actions` in and the predictions out. Planners use the two phases instead.
    fn rollout(
        &mut self,
        initial_state: &[f32],
        environment: &[f32],
        actions: &[f32],
        samples: usize,
        horizon: usize,
        predicted: &mut [f32],
    ) -> Result<RolloutStats, RolloutError> {
        let dims = self.dims();
        check_len("actions", samples * horizon * dims.action, actions.len())?;
        check_len("predicted buffer", samples * horizon * dims.state, predicted.len())?;
        let buffer = self.actions_mut(samples, horizon)?;
        check_len("action buffer from the model", actions.len(), buffer.len())?;
        buffer.copy_from_slice(actions);
        let output = self.run(initial_state, environment)?;
        check_len("predicted states from the model", predicted.len(), output.predicted.len())?;
        predicted.copy_from_slice(output.predicted);
        Ok(output.stats)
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

/// A [`RolloutModel`] over in-process [`BatchDynamics`]: owns the action and prediction buffers
/// (grown to the largest request seen, then reused, so steady-state calls allocate nothing).
#[derive(Debug)]
pub struct DynamicsRollout<D> {
    dynamics: D,
    actions: Vec<f32>,
    predicted: Vec<f32>,
    pending: Option<(usize, usize)>,
}

impl<D: BatchDynamics> DynamicsRollout<D> {
    pub fn new(dynamics: D) -> Self {
        Self { dynamics, actions: Vec::new(), predicted: Vec::new(), pending: None }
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

    fn actions_mut(&mut self, samples: usize, horizon: usize) -> Result<&mut [f32], RolloutError> {
        if samples == 0 || horizon == 0 {
            return Err(RolloutError::Empty { samples, horizon });
        }
        let dims = self.dynamics.dims();
        let n_actions = samples * horizon * dims.action;
        let n_states = samples * horizon * dims.state;
        if self.actions.len() < n_actions {
            self.actions.resize(n_actions, 0.0);
        }
        if self.predicted.len() < n_states {
            self.predicted.resize(n_states, 0.0);
        }
        self.pending = Some((samples, horizon));
        Ok(&mut self.actions[..n_actions])
    }

    fn run(&mut self, initial_state: &[f32], environment: &[f32]) -> Result<RolloutOutput<'_>, RolloutError> {
        let (samples, horizon) = self.pending.take().ok_or(RolloutError::NoPendingRequest)?;
        let dims = self.dynamics.dims();
        check_len("initial state", dims.state, initial_state.len())?;
        check_len("environment (horizon × environment)", horizon * dims.environment, environment.len())?;
        let actions = &self.actions[..samples * horizon * dims.action];
        let trajectories = &mut self.predicted[..samples * horizon * dims.state];
        self.dynamics.begin(samples, horizon)?;
        for (step, env) in environment.chunks_exact(dims.environment).enumerate() {
            let mut view = StepView {
                step,
                samples,
                horizon,
                dims,
                initial_state,
                actions,
                environment: env,
                trajectories: &mut *trajectories,
            };
            self.dynamics.step(&mut view)?;
        }
        Ok(RolloutOutput {
            predicted: &self.predicted[..samples * horizon * dims.state],
            stats: RolloutStats { model_version: self.dynamics.version(), bus_ns: None },
        })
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
    fn actions_mut(&mut self, _samples: usize, _horizon: usize) -> Result<&mut [f32], RolloutError> {
        Err(RolloutError::Model("no dynamics model is configured for this controller".into()))
    }
    fn run(&mut self, _initial_state: &[f32], _environment: &[f32]) -> Result<RolloutOutput<'_>, RolloutError> {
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

    #[test]
    fn two_phase_rollout_writes_every_step_of_every_sample() {
        let mut model = DynamicsRollout::new(Accumulate);
        let actions = model.actions_mut(2, 3).unwrap();
        assert_eq!(actions.len(), 6);
        actions.copy_from_slice(&[1.0, 2.0, 3.0, 10.0, 20.0, 30.0]);
        let out = model.run(&[0.0, 5.0], &[0.5, 0.0, 0.0]).unwrap();
        assert_eq!(out.stats.model_version, 7);
        assert_eq!(
            out.predicted,
            &[1.5, 6.0, 3.5, 7.0, 6.5, 8.0, 10.5, 6.0, 30.5, 7.0, 60.5, 8.0]
        );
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
        DynamicsRollout::new(Accumulate).rollout(&[1.0, 2.0], &env, &actions, 100, 3, &mut a).unwrap();
        DynamicsRollout::new(Par).rollout(&[1.0, 2.0], &env, &actions, 100, 3, &mut b).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn protocol_and_size_errors_are_named() {
        let mut model = DynamicsRollout::new(Accumulate);
        assert_eq!(model.run(&[0.0, 0.0], &[0.0]).unwrap_err(), RolloutError::NoPendingRequest);
        assert_eq!(model.actions_mut(0, 3).unwrap_err(), RolloutError::Empty { samples: 0, horizon: 3 });
        model.actions_mut(1, 2).unwrap();
        assert_eq!(
            model.run(&[0.0], &[0.0, 0.0]).unwrap_err(),
            RolloutError::Length { what: "initial state", expected: 2, got: 1 }
        );
        model.actions_mut(1, 2).unwrap();
        assert!(matches!(
            model.run(&[0.0, 0.0], &[0.0]).unwrap_err(),
            RolloutError::Length { expected: 2, got: 1, .. }
        ));
        let mut predicted = [0.0; 3];
        assert!(matches!(
            model.rollout(&[0.0, 0.0], &[0.0, 0.0], &[0.0, 0.0], 1, 2, &mut predicted).unwrap_err(),
            RolloutError::Length { what: "predicted buffer", expected: 4, got: 3 }
        ));
    }
}
