//! Ground-truth rollouts: the planners' samples rolled out through cloned states of the embedded
//! simulator, the paper's "ground-truth model" experiment (the same planners, perfect prediction).
//!
//! # The twin
//! The planner keeps a *twin* of the simulator: an [`EmbeddedSimulator`] built from the same
//! scenario by the same factory (same building, weather, period, seed and late-stay draws), that
//! [`GroundTruthRollouts::observe`] advances in lockstep with the observations. The observation of
//! step t + 1 carries in `applied` the setpoints the simulator applied during step t (the
//! planner's action, or the rule-based fallback's), so the twin applies exactly those and must
//! then reproduce the observation. Both run the same deterministic code on the same inputs, so
//! any difference means the twin is not the simulator (another backend or scenario, a missed
//! observation): that is an error naming the step and zone, since rollouts from another state
//! would silently be no ground truth at all.
//!
//! # A rollout
//! Samples are split into contiguous blocks, one per rayon thread; each block has its own
//! pre-built clone of the twin (a worker), which for each sample restores the twin's snapshot,
//! applies the sample's H actions and writes the state after each step in the layout's order.
//! Every sample starts from the same snapshot, so results do not depend on the number of threads.
//! The request's initial state must be the twin's (checked); its environment is not used: the
//! simulator has its own weather and occupancy, the ones the forecast was made from.
//!
//! Workers, snapshot and buffers are built once (workers for the largest thread pool seen,
//! buffers for the largest request), so steady-state rollouts allocate nothing.

use anyhow::{Context, bail};
use rayon::prelude::*;

use crate::rollout::{
    RolloutBuffers, RolloutDims, RolloutError, RolloutIo, RolloutModel, RolloutRequest, RolloutStats,
};
use mb2c_building::{EmbeddedSimulator, Snapshot};
use mb2c_msgs::layout::{ZONE_STATE_VARIABLES, zone_state_values};
use mb2c_msgs::{BuildingInfo, Layout, Observation, Setpoints};
use mb2c_scenario::{BackendKind, Scenario};

/// Relative tolerance of the twin's check (both sides run the same code: they agree exactly, but
/// a tolerance keeps the check meaningful should the observation ever be rounded on the way).
const TWIN_TOLERANCE: f64 = 1e-6;

/// A [`RolloutModel`] over cloned states of the embedded simulator (see the module docs).
pub struct GroundTruthRollouts {
    twin: EmbeddedSimulator,
    /// The twin's state, refreshed after each advance; every sample starts from it.
    snapshot: Snapshot,
    workers: Vec<Worker>,
    layout: Layout,
    dims: RolloutDims,
    /// The twin's state vector as the planner sees it (f32), to check requests against.
    state: Vec<f32>,
    buffers: RolloutBuffers,
}

/// One rayon thread's simulator and setpoint buffer.
struct Worker {
    sim: EmbeddedSimulator,
    setpoints: Setpoints,
}

impl GroundTruthRollouts {
    /// Rolls out from `twin`'s current state; `twin` must be at the state of the simulator the
    /// observations will come from.
    pub fn new(twin: EmbeddedSimulator) -> Self {
        let layout = Layout::new(twin.info().zones.len());
        let mut model = Self {
            snapshot: twin.snapshot(),
            workers: Vec::new(),
            layout,
            dims: RolloutDims::for_layout(layout),
            state: Vec::with_capacity(layout.state_dim()),
            buffers: RolloutBuffers::default(),
            twin,
        };
        model.refresh_state();
        model.ensure_workers(rayon::current_num_threads());
        model
    }

    /// The twin of the simulator `scenario` describes, stamped with `run_id` (the simulator's).
    /// Errors unless the scenario's simulator is the embedded one: the twin must be the simulator.
    pub fn for_scenario(scenario: &Scenario, run_id: &str) -> anyhow::Result<Self> {
        if scenario.simulator.backend != BackendKind::Embedded {
            bail!(
                "controller.rollouts = \"ground-truth\" needs simulator.backend = \"embedded\" (the planner rolls out \
                 clones of the embedded simulator); this scenario's backend is {:?}",
                scenario.simulator.backend
            );
        }
        let twin = mb2c_building::from_scenario(scenario, run_id)
            .context("cannot build the embedded simulator twin for ground-truth rollouts")?;
        Ok(Self::new(twin))
    }

    /// Errors unless `info` (the simulator's `building` message) describes the twin's building
    /// and episode.
    pub fn check_building(&self, info: &BuildingInfo) -> anyhow::Result<()> {
        let twin = self.twin.info();
        if info != twin {
            let describe = |i: &BuildingInfo| {
                format!(
                    "backend {}, building {}, weather {}, {} zones, {} steps from {}-{:02}-{:02}, run {}",
                    i.backend,
                    i.building,
                    i.weather,
                    i.zones.len(),
                    i.episode_steps,
                    i.start_year,
                    i.start_month,
                    i.start_day,
                    i.stamp.run_id
                )
            };
            bail!(
                "ground-truth rollouts need the simulator to be the planner's embedded twin: the simulator announced \
                 ({}), the twin is ({})",
                describe(info),
                describe(twin)
            );
        }
        Ok(())
    }

    /// The twin (at the step of the last observation).
    pub fn twin(&self) -> &EmbeddedSimulator {
        &self.twin
    }

    /// Advances the twin to `obs` (applying `obs.applied` if `obs` is the next step's) and checks
    /// that it reproduces the observed zone states. An observation of the twin's current step is
    /// only checked, so calling this twice with the same observation is harmless.
    pub fn observe(&mut self, obs: &Observation) -> Result<(), RolloutError> {
        let at = self.twin.steps_taken();
        if obs.stamp.step == at + 1 {
            self.twin.step(&obs.applied, obs.fallback).map_err(|e| {
                RolloutError::Model(format!("the ground-truth twin cannot apply the setpoints of step {at}: {e}"))
            })?;
            self.twin.snapshot_into(&mut self.snapshot).map_err(|e| RolloutError::Model(e.to_string()))?;
            self.refresh_state();
        } else if obs.stamp.step != at {
            return Err(RolloutError::Model(format!(
                "the ground-truth twin is at step {at} and received the observation of step {}: every observation \
                 must be observed in order",
                obs.stamp.step
            )));
        }
        self.check(obs)
    }

    fn check(&self, obs: &Observation) -> Result<(), RolloutError> {
        let twin = self.twin.observation();
        if obs.zones.len() != twin.zones.len() {
            return Err(RolloutError::Model(format!(
                "the observation of step {} has {} zones, the ground-truth twin {}",
                obs.stamp.step,
                obs.zones.len(),
                twin.zones.len()
            )));
        }
        for (z, (t, o)) in twin.zones.iter().zip(&obs.zones).enumerate() {
            let (t, o) = (zone_state_values(t), zone_state_values(o));
            for (v, (&t, &o)) in t.iter().zip(&o).enumerate() {
                if (t - o).abs() > TWIN_TOLERANCE * t.abs().max(o.abs()).max(1.0) || t.is_nan() != o.is_nan() {
                    let zone = &self.twin.info().zones[z].name;
                    let var = ZONE_STATE_VARIABLES[v];
                    return Err(RolloutError::Model(format!(
                        "ground-truth rollouts need the embedded backend of this scenario; the twin diverged at step \
                         {} zone {z} ({zone}) {var}: twin {t}, observed {o}",
                        obs.stamp.step
                    )));
                }
            }
        }
        Ok(())
    }

    /// The twin's state vector in the layout's order, as the planner's input buffers hold it.
    fn refresh_state(&mut self) {
        self.state.clear();
        self.state.resize(self.layout.state_dim(), 0.0);
        self.layout.write_state(&self.twin.observation().zones, &mut self.state);
    }

    fn ensure_workers(&mut self, n: usize) {
        let zones = self.layout.zones;
        while self.workers.len() < n {
            self.workers.push(Worker { sim: self.twin.clone(), setpoints: Setpoints::uniform(zones, 0.0, 0.0) });
        }
    }
}

/// What every block of one rollout shares: the start, the vectors' layout and the horizon.
#[derive(Clone, Copy)]
struct Block<'a> {
    snapshot: &'a Snapshot,
    layout: Layout,
    dims: RolloutDims,
    horizon: usize,
}

impl Worker {
    /// Rolls out a block of samples (`first` is the first one's index, for errors).
    fn roll(
        &mut self,
        block: Block<'_>,
        first: usize,
        actions: &[f32],
        predicted: &mut [f32],
    ) -> Result<(), RolloutError> {
        let Block { snapshot, layout, dims, horizon } = block;
        let samples = actions.chunks_exact(horizon * dims.action).zip(predicted.chunks_exact_mut(horizon * dims.state));
        for (i, (sequence, trajectory)) in samples.enumerate() {
            self.sim.restore(snapshot).map_err(|e| RolloutError::Model(e.to_string()))?;
            let steps = sequence.chunks_exact(dims.action).zip(trajectory.chunks_exact_mut(dims.state));
            for (t, (action, state)) in steps.enumerate() {
                layout.read_action_into(action, &mut self.setpoints);
                let obs = self.sim.step(&self.setpoints, false).map_err(|e| {
                    RolloutError::Model(format!("ground-truth rollout of sample {}, horizon step {t}: {e}", first + i))
                })?;
                layout.write_state(&obs.zones, state);
            }
        }
        Ok(())
    }
}

impl RolloutModel for GroundTruthRollouts {
    fn dims(&self) -> RolloutDims {
        self.dims
    }

    fn observe(&mut self, obs: &Observation) -> Result<(), RolloutError> {
        GroundTruthRollouts::observe(self, obs)
    }

    fn rollout(&mut self, request: &RolloutRequest<'_>, io: &mut dyn RolloutIo) -> Result<RolloutStats, RolloutError> {
        let dims = self.dims;
        request.check(dims)?;
        let at = self.twin.steps_taken();
        if request.step != at {
            return Err(RolloutError::Model(format!(
                "ground-truth rollout requested for step {} but the twin is at step {at} (observe every observation \
                 before planning)",
                request.step
            )));
        }
        if request.initial_state != self.state.as_slice() {
            return Err(RolloutError::Model(format!(
                "ground-truth rollout of step {at} requested from a state that is not the twin's (plan from the \
                 observation the twin observed last)"
            )));
        }
        let left = self.twin.info().episode_steps.saturating_sub(at);
        if request.horizon as u64 > left {
            return Err(RolloutError::Model(format!(
                "ground-truth rollout of {} steps from step {at} runs past the episode's end ({left} steps left)",
                request.horizon
            )));
        }
        let (samples, horizon) = (request.samples, request.horizon);
        self.ensure_workers(rayon::current_num_threads());
        let (actions, predicted) = self.buffers.prepare(request, dims, io);
        let per_worker = samples.div_ceil(self.workers.len().min(samples));
        let block = Block { snapshot: &self.snapshot, layout: self.layout, dims, horizon };
        self.workers
            .par_iter_mut()
            .zip(actions.par_chunks(per_worker * horizon * dims.action))
            .zip(predicted.par_chunks_mut(per_worker * horizon * dims.state))
            .enumerate()
            .try_for_each(|(w, ((worker, actions), predicted))| {
                worker.roll(block, w * per_worker, actions, predicted)
            })?;
        io.read_predictions(predicted);
        Ok(RolloutStats::default())
    }
}
