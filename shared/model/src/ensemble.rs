//! The ensemble of environment-conditioned networks: one-step predictions and batched rollouts.
//!
//! Member i maps the normalised input [s, a, e] to a normalised Δstate f_i; the ensemble predicts
//! s' = s + Σ_i W_i · (σ ⊙ f_i + μ) = s + σ ⊙ (Σ_i W_i f_i) + μ · Σ_i W_i, with (μ, σ) the Δstate
//! statistics of the training data. In a rollout every member steps from the same, combined
//! state, as in the paper.
//!
//! On request a rollout also reports how much the members disagree about each step: the
//! W-weighted variance of their normalised predictions f_i (before de-normalisation, so every
//! variable counts in units of its own Δ standard deviation), averaged over all state variables.
//! All of them, not only temperature and PMV: the reward charges energy directly, and humidity
//! and temperature errors reach PMV at the next steps; the model does not know which variable
//! the cost reads.

use crate::dataset::{Dataset, LayoutMismatch, Normalisation, VariableNames};
use crate::info::{TrainingInfo, VariableErrors};
use crate::kernel::packed_layers_preferred;
use crate::mlp::{Mlp, MlpShape, PackedMlp, Workspace};
use crate::weighting::{EnsembleMode, ShapeError};

/// Below this many samples per core a rollout runs on the calling thread alone: splitting would
/// cost more in hand-over than it saves.
const MIN_SAMPLES_PER_PART: usize = 32;

fn check_len(what: &'static str, values: &[f32], expected: usize) -> Result<(), ShapeError> {
    if values.len() == expected { Ok(()) } else { Err(ShapeError::Length { what, found: values.len(), expected }) }
}

/// The trained ensemble with the buffers its predictions use.
#[derive(Debug, Clone)]
pub struct Ensemble {
    names: VariableNames,
    shape: MlpShape,
    normalisation: Normalisation,
    members: Vec<Mlp>,
    /// The members packed for the SIMD kernels when inference uses them (empty: `gemm`).
    packed: Vec<PackedMlp>,
    mode: EnsembleMode,
    weights: Vec<f32>,
    info: TrainingInfo,
    engine: RolloutEngine,
}

/// What a prediction needs besides the buffers (shared read-only by the cores).
struct Model<'a> {
    members: &'a [Mlp],
    packed: &'a [PackedMlp],
    normalisation: &'a Normalisation,
    weights: &'a [f32],
    weight_sum: f32,
    s: usize,
    a: usize,
    e: usize,
}

/// The start of a prediction: one state for every sample (rollouts) or a state per sample.
#[derive(Clone, Copy)]
enum Start<'a> {
    Shared(&'a [f32]),
    PerSample(&'a [f32]),
}

/// Buffers of one core's share of the samples.
#[derive(Debug, Clone)]
struct Part {
    capacity: usize,
    input: Vec<f32>,
    state: Vec<f32>,
    /// Σ_i W_i f_i per sample and state variable.
    combined: Vec<f32>,
    /// Σ_i W_i f_i² per sample and state variable (only filled when the disagreement is asked for).
    squares: Vec<f32>,
    workspace: Workspace,
}

impl Part {
    fn new(shape: &MlpShape, states: usize, capacity: usize) -> Self {
        Self {
            capacity,
            input: vec![0.0; capacity * shape.input],
            state: vec![0.0; capacity * states],
            combined: vec![0.0; capacity * states],
            squares: vec![0.0; capacity * states],
            workspace: Workspace::for_inference(shape, capacity),
        }
    }
}

#[derive(Debug, Clone)]
struct RolloutEngine {
    parts: Vec<Part>,
    /// Shares per pool thread of a large batch ([`PARTS_PER_THREAD`] unless a bench sets it).
    parts_per_thread: usize,
}

impl Default for RolloutEngine {
    fn default() -> Self {
        Self { parts: Vec::new(), parts_per_thread: PARTS_PER_THREAD }
    }
}

impl Ensemble {
    /// Assembles an ensemble; every member must have `shape`, which must fit `names`.
    pub fn new(
        names: VariableNames,
        shape: MlpShape,
        normalisation: Normalisation,
        members: Vec<Mlp>,
        mode: EnsembleMode,
        info: TrainingInfo,
    ) -> Result<Self, String> {
        shape.validate()?;
        if shape.input != names.input_dim() || shape.output != names.state_dim() {
            return Err(format!(
                "network {}→{} does not fit {} inputs and {} state variables",
                shape.input,
                shape.output,
                names.input_dim(),
                names.state_dim()
            ));
        }
        if members.is_empty() {
            return Err("an ensemble needs at least one member".into());
        }
        if mode == EnsembleMode::SingleNetwork && members.len() != 1 {
            return Err(format!("the single-network mode has one member, not {}", members.len()));
        }
        if let Some(i) = members.iter().position(|m| m.shape() != &shape) {
            return Err(format!("member {i} has another shape than the ensemble"));
        }
        if let Some(i) = members.iter().position(|m| m.parameters().iter().any(|p| !p.is_finite())) {
            return Err(format!("member {i} has a parameter that is not a finite number"));
        }
        if !normalisation.is_valid(names.input_dim(), names.state_dim()) {
            return Err("normalisation statistics have the wrong length, a non-finite value or a std ≤ 0".into());
        }
        let m = members.len();
        let mut ensemble = Self {
            names,
            shape,
            normalisation,
            members,
            packed: Vec::new(),
            mode,
            weights: vec![1.0 / m as f32; m],
            info,
            engine: RolloutEngine::default(),
        };
        ensemble.set_packed_layers(packed_layers_preferred());
        Ok(ensemble)
    }

    pub fn names(&self) -> &VariableNames {
        &self.names
    }
    pub fn shape(&self) -> &MlpShape {
        &self.shape
    }
    pub fn normalisation(&self) -> &Normalisation {
        &self.normalisation
    }
    pub fn members(&self) -> &[Mlp] {
        &self.members
    }
    pub fn member_count(&self) -> usize {
        self.members.len()
    }
    pub fn mode(&self) -> EnsembleMode {
        self.mode
    }
    pub fn info(&self) -> &TrainingInfo {
        &self.info
    }
    pub fn state_dim(&self) -> usize {
        self.names.state_dim()
    }
    pub fn action_dim(&self) -> usize {
        self.names.action_dim()
    }
    pub fn environment_dim(&self) -> usize {
        self.names.environment_dim()
    }
    /// Δstate standard deviations: the scale of [`crate::EnsembleWeighter::record_prediction`].
    pub fn delta_std(&self) -> &[f32] {
        &self.normalisation.delta_std
    }

    /// The member weights W in use (sum 1; uniform until set).
    pub fn member_weights(&self) -> &[f32] {
        &self.weights
    }

    /// Sets W (e.g. from [`crate::EnsembleWeighter::weights`]); rescaled to sum 1. Members with
    /// weight 0 are skipped in predictions.
    pub fn set_member_weights(&mut self, weights: &[f64]) -> Result<(), ShapeError> {
        if weights.len() != self.members.len() {
            return Err(ShapeError::Weights(format!("{} weights for {} members", weights.len(), self.members.len())));
        }
        if let Some(i) = weights.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(ShapeError::Weights(format!("weight {i} is {}, not a finite number ≥ 0", weights[i])));
        }
        let total: f64 = weights.iter().sum();
        if total <= 0.0 {
            return Err(ShapeError::Weights("the weights sum to 0".into()));
        }
        for (w, &v) in self.weights.iter_mut().zip(weights) {
            *w = (v / total) as f32;
        }
        Ok(())
    }

    /// Whether predictions run through the packed kernels (`kernel`) rather than `gemm`: by
    /// default where [`packed_layers_preferred`] says so. `on` elsewhere still computes the same
    /// function (the portable loop without SIMD); benches switch it to compare the two paths.
    pub fn set_packed_layers(&mut self, on: bool) {
        let shared = self.environment_dim();
        self.packed = if on { self.members.iter().map(|m| m.packed(shared)).collect() } else { Vec::new() };
    }

    /// Whether predictions use the packed layers (see [`Self::set_packed_layers`]).
    pub fn packed_layers(&self) -> bool {
        !self.packed.is_empty()
    }

    /// How many contiguous shares a rollout of `samples` is cut into on the current rayon pool.
    pub fn rollout_parts(&self, samples: usize) -> usize {
        parts_for(samples, self.engine.parts_per_thread)
    }

    /// The prepared rollout buffers: (shares, samples each share holds). A rollout of `k` samples
    /// runs without allocating when `rollout_parts(k)` shares of `k.div_ceil(parts) + 1` fit.
    pub fn rollout_buffers(&self) -> (usize, usize) {
        (self.engine.parts.len(), self.engine.parts.iter().map(|p| p.capacity).min().unwrap_or(0))
    }

    /// Sets the shares per pool thread of a large rollout (at least 1; [`PARTS_PER_THREAD`] by
    /// default): `benches/rollout_split.rs` compares one with four. The results do not change,
    /// only how the work balances when a core is slowed.
    pub fn set_rollout_parts_per_thread(&mut self, parts_per_thread: usize) {
        self.engine.parts_per_thread = parts_per_thread.max(1);
    }

    /// Allocates the rollout buffers for up to `max_samples` samples per call, split across the
    /// threads of the current rayon pool. Called by [`Self::rollout_into`] when needed; call it
    /// up front so that the first decision does not pay for it.
    pub fn prepare_rollouts(&mut self, max_samples: usize) {
        // Sized for every batch up to `max_samples`: a smaller batch may be cut into fewer,
        // larger shares (each at least MIN_SAMPLES_PER_SHARE), and must not allocate.
        let per_thread = self.engine.parts_per_thread;
        let parts = (1..=max_samples.max(1)).map(|k| parts_for(k, per_thread)).max().unwrap_or(1);
        let capacity = (1..=max_samples.max(1)).map(|k| k.div_ceil(parts_for(k, per_thread))).max().unwrap_or(1) + 1;
        let fits = self.engine.parts.len() == parts && self.engine.parts.iter().all(|p| p.capacity >= capacity);
        if !fits {
            let s = self.state_dim();
            self.engine.parts = (0..parts).map(|_| Part::new(&self.shape, s, capacity)).collect();
        }
    }

    /// Batched rollouts: from `initial_state` (S), with the environment of `horizon` steps
    /// (`horizon × E`) and `samples` action sequences (`samples × horizon × A`, sample-major),
    /// writes the predicted states (`samples × horizon × S`, sample-major: `out[k][h]` is the state
    /// after applying action h of sample k) into `out`.
    ///
    /// The samples are split into contiguous shares per thread of the rayon pool (see
    /// [`PARTS_PER_THREAD`]), each run single-threaded through every member. No allocation once
    /// the buffers are prepared. A sample's result does not depend on the split or the pool.
    pub fn rollout_into(
        &mut self,
        initial_state: &[f32],
        environment: &[f32],
        actions: &[f32],
        samples: usize,
        horizon: usize,
        out: &mut [f32],
    ) -> Result<(), ShapeError> {
        self.check_rollout(initial_state, environment, actions, samples, horizon, out)?;
        self.run(Start::Shared(initial_state), environment, actions, samples, horizon, out, None);
        Ok(())
    }

    /// [`Self::rollout_into`] that also writes the members' disagreement about every step into
    /// `disagreement` (`samples × horizon`, sample-major: `disagreement[k * horizon + h]` is about
    /// `out[k][h]`): the mean over the state variables of Σ_i W_i f_i² / ΣW − (Σ_i W_i f_i / ΣW)²,
    /// the W-weighted variance of the members' normalised Δstate predictions (see the module
    /// docs), accumulated in the same pass. A member with weight 0 counts for nothing (W = (1, 0)
    /// gives 0). The predicted states are bit for bit those of [`Self::rollout_into`].
    #[allow(clippy::too_many_arguments)]
    pub fn rollout_with_disagreement_into(
        &mut self,
        initial_state: &[f32],
        environment: &[f32],
        actions: &[f32],
        samples: usize,
        horizon: usize,
        out: &mut [f32],
        disagreement: &mut [f32],
    ) -> Result<(), ShapeError> {
        self.check_rollout(initial_state, environment, actions, samples, horizon, out)?;
        check_len("disagreement (samples × horizon)", disagreement, samples * horizon)?;
        let d = Some(disagreement);
        self.run(Start::Shared(initial_state), environment, actions, samples, horizon, out, d);
        Ok(())
    }

    fn check_rollout(
        &self,
        initial_state: &[f32],
        environment: &[f32],
        actions: &[f32],
        samples: usize,
        horizon: usize,
        out: &[f32],
    ) -> Result<(), ShapeError> {
        let (s, a, e) = (self.state_dim(), self.action_dim(), self.environment_dim());
        check_len("initial state", initial_state, s)?;
        check_len("environment (horizon × E)", environment, horizon * e)?;
        check_len("actions (samples × horizon × A)", actions, samples * horizon * a)?;
        check_len("output (samples × horizon × S)", out, samples * horizon * s)
    }

    /// One step for a batch: state `states[k]` (K × S) with action `actions[k]` (K × A) under
    /// the environment `environment` (E) → `out[k]` (K × S). Exactly the computation of one
    /// rollout step.
    pub fn predict_batch_into(
        &mut self,
        states: &[f32],
        actions: &[f32],
        environment: &[f32],
        samples: usize,
        out: &mut [f32],
    ) -> Result<(), ShapeError> {
        let (s, a, e) = (self.state_dim(), self.action_dim(), self.environment_dim());
        check_len("states (samples × S)", states, samples * s)?;
        check_len("actions (samples × A)", actions, samples * a)?;
        check_len("environment", environment, e)?;
        check_len("output (samples × S)", out, samples * s)?;
        self.run(Start::PerSample(states), environment, actions, samples, 1, out, None);
        Ok(())
    }

    /// The ensemble's one-step prediction of the next state (S) with the current weights.
    pub fn predict_into(
        &mut self,
        state: &[f32],
        action: &[f32],
        environment: &[f32],
        out: &mut [f32],
    ) -> Result<(), ShapeError> {
        self.predict_batch_into(state, action, environment, 1, out)
    }

    /// Every member's one-step prediction of the next state, member-major (M × S), into `out`.
    pub fn predict_members_into(
        &mut self,
        state: &[f32],
        action: &[f32],
        environment: &[f32],
        out: &mut [f32],
    ) -> Result<(), ShapeError> {
        let (s, a, e) = (self.state_dim(), self.action_dim(), self.environment_dim());
        check_len("state", state, s)?;
        check_len("action", action, a)?;
        check_len("environment", environment, e)?;
        check_len("output (members × S)", out, self.members.len() * s)?;
        if self.engine.parts.is_empty() {
            self.prepare_rollouts(1);
        }
        let part = &mut self.engine.parts[0];
        let norm = &self.normalisation;
        write_input_row(norm, state, action, environment, s, a, &mut part.input[..self.shape.input]);
        for (i, prediction) in out.chunks_exact_mut(s).enumerate() {
            let f = forward_member(&self.members, &self.packed, i, &part.input, 1, &mut part.workspace);
            for (j, (p, &v)) in prediction.iter_mut().zip(f).enumerate() {
                *p = state[j] + norm.denormalise_delta(j, v);
            }
        }
        Ok(())
    }

    /// [`Self::predict_members_into`] into a new vector.
    pub fn predict_members(
        &mut self,
        state: &[f32],
        action: &[f32],
        environment: &[f32],
    ) -> Result<Vec<f32>, ShapeError> {
        let mut out = vec![0.0; self.members.len() * self.state_dim()];
        self.predict_members_into(state, action, environment, &mut out)?;
        Ok(out)
    }

    /// One-step errors of the combined prediction (current weights) on every row of `data`,
    /// e.g. held-out recent data to decide whether a new model is at least as accurate.
    pub fn evaluate(&mut self, data: &Dataset) -> Result<VariableErrors, LayoutMismatch> {
        data.names().check_matches(&self.names)?;
        let s = self.state_dim();
        let mut next = vec![0.0f32; s];
        let mut sums = vec![0.0f64; s];
        for row in 0..data.len() {
            // Each row has its own environment, so rows are predicted one at a time.
            self.predict_into(data.state(row), data.action(row), data.environment(row), &mut next)
                .expect("the dataset's widths were checked against the model's layout");
            for ((sum, &p), &y) in sums.iter_mut().zip(&next).zip(data.next_state(row)) {
                let e = (p - y) as f64;
                *sum += e * e;
            }
        }
        let rows = data.len().max(1) as f64;
        let mse: Vec<f64> = sums.iter().map(|v| v / rows).collect();
        let normalised_mse =
            mse.iter().zip(&self.normalisation.delta_std).map(|(m, &sd)| m / (sd as f64 * sd as f64)).collect();
        Ok(VariableErrors { normalised_mse, mse })
    }

    /// `disagreement`: `samples × horizon` values, or `None` when not wanted (not computed).
    #[allow(clippy::too_many_arguments)]
    fn run(
        &mut self,
        start: Start<'_>,
        environment: &[f32],
        actions: &[f32],
        samples: usize,
        horizon: usize,
        out: &mut [f32],
        disagreement: Option<&mut [f32]>,
    ) {
        if samples == 0 || horizon == 0 {
            return;
        }
        let needed = parts_for(samples, self.engine.parts_per_thread);
        let per_part = samples.div_ceil(needed) + 1;
        if self.engine.parts.len() < needed || self.engine.parts[..needed].iter().any(|p| p.capacity < per_part) {
            tracing::debug!(samples, "allocating rollout buffers");
            self.prepare_rollouts(samples);
        }
        let model = Model {
            members: &self.members,
            packed: &self.packed,
            normalisation: &self.normalisation,
            weights: &self.weights,
            weight_sum: self.weights.iter().sum(),
            s: self.names.state_dim(),
            a: self.names.action_dim(),
            e: self.names.environment_dim(),
        };
        let parts = &mut self.engine.parts[..needed];
        run_parts(&model, parts, start, environment, actions, samples, horizon, out, disagreement);
    }
}

/// Contiguous shares per pool thread of a large batch. More than one lets an idle thread take a
/// slowed core's waiting shares. In a real month (`scripts/tail-latency.sh`, the `plan` topic of
/// the main job's January, AMD EPYC Zen 3 VM, interleaved runs) four per thread cut the decisions'
/// p99 from 140.9 / 143.1 ms to 96.7 / 100.5 ms at the same p50 (62.4 / 67.6 against 63.2 /
/// 77.8 ms): the host slows the vCPUs unevenly for seconds at a time. In isolation
/// (`benches/rollout_split.rs`, under load) four cost 0.5–2.6 % more CPU time at the median.
/// Results do not depend on the split (`tests/ensemble.rs`).
pub const PARTS_PER_THREAD: usize = 4;

/// A second share per thread only when every share keeps this many samples: the matrix products
/// of small shares waste their tiles. Measured (`benches/rollout_split.rs -- --samples 200`, AMD
/// EPYC Zen 3, 2 threads, under load): a batch of 200 (one iteration of the five-iteration
/// planners) took 11.7 % longer at the median in six shares of 34 than in two of 100; batches of
/// 1000 still get four shares of 125 per thread.
const MIN_SAMPLES_PER_SHARE: usize = 100;

/// How many contiguous shares a batch of `samples` is cut into: one per thread (or fewer) for
/// small batches, then a multiple of the thread count up to `per_thread` per thread, each share
/// at least [`MIN_SAMPLES_PER_SHARE`] samples.
fn parts_for(samples: usize, per_thread: usize) -> usize {
    let threads = rayon::current_num_threads().max(1);
    let parts = samples / MIN_SAMPLES_PER_PART;
    if threads == 1 || parts <= threads {
        return parts.clamp(1, threads);
    }
    threads * (samples / (threads * MIN_SAMPLES_PER_SHARE)).clamp(1, per_thread)
}

#[allow(clippy::too_many_arguments)]
fn run_parts(
    model: &Model<'_>,
    parts: &mut [Part],
    start: Start<'_>,
    environment: &[f32],
    actions: &[f32],
    samples: usize,
    horizon: usize,
    out: &mut [f32],
    disagreement: Option<&mut [f32]>,
) {
    if parts.len() == 1 {
        rollout_part(model, &mut parts[0], start, environment, actions, samples, horizon, out, disagreement);
        return;
    }
    // Recursive halving with rayon::join: no allocation; an idle thread steals waiting halves.
    let half = parts.len() / 2;
    let first = samples * half / parts.len();
    let (parts_a, parts_b) = parts.split_at_mut(half);
    let (actions_a, actions_b) = actions.split_at(first * horizon * model.a);
    let (out_a, out_b) = out.split_at_mut(first * horizon * model.s);
    let (d_a, d_b) = match disagreement {
        Some(d) => {
            let (x, y) = d.split_at_mut(first * horizon);
            (Some(x), Some(y))
        }
        None => (None, None),
    };
    let (start_a, start_b) = match start {
        Start::Shared(s) => (Start::Shared(s), Start::Shared(s)),
        Start::PerSample(s) => {
            let (x, y) = s.split_at(first * model.s);
            (Start::PerSample(x), Start::PerSample(y))
        }
    };
    rayon::join(
        || run_parts(model, parts_a, start_a, environment, actions_a, first, horizon, out_a, d_a),
        || run_parts(model, parts_b, start_b, environment, actions_b, samples - first, horizon, out_b, d_b),
    );
}

/// Member `i`'s forward pass: through its packed layers when there are any, else through `gemm`.
fn forward_member<'w>(
    members: &[Mlp],
    packed: &[PackedMlp],
    i: usize,
    input: &[f32],
    batch: usize,
    ws: &'w mut Workspace,
) -> &'w [f32] {
    match packed.get(i) {
        Some(p) => p.forward(input, batch, ws),
        None => members[i].forward(input, batch, ws),
    }
}

fn write_input_row(
    norm: &Normalisation,
    state: &[f32],
    action: &[f32],
    environment: &[f32],
    s: usize,
    a: usize,
    row: &mut [f32],
) {
    let (so, rest) = row.split_at_mut(s);
    let (ao, eo) = rest.split_at_mut(a);
    norm.normalise_input_part(state, 0, so);
    norm.normalise_input_part(action, s, ao);
    norm.normalise_input_part(environment, s + a, eo);
}

/// One core's share: `samples` rows through `horizon` steps, single-threaded; the members'
/// disagreement about each step into `disagreement` (`samples × horizon`) when it is given.
#[allow(clippy::too_many_arguments)]
fn rollout_part(
    model: &Model<'_>,
    part: &mut Part,
    start: Start<'_>,
    environment: &[f32],
    actions: &[f32],
    samples: usize,
    horizon: usize,
    out: &mut [f32],
    mut disagreement: Option<&mut [f32]>,
) {
    let Model { members, packed, normalisation: norm, weights, weight_sum, s, a, e } = *model;
    let input_width = s + a + e;
    let state = &mut part.state[..samples * s];
    match start {
        Start::Shared(initial) => state.chunks_exact_mut(s).for_each(|row| row.copy_from_slice(initial)),
        Start::PerSample(states) => state.copy_from_slice(states),
    }
    for h in 0..horizon {
        let env = &environment[h * e..(h + 1) * e];
        // The environment part of the input is the same for every sample: normalise it once.
        let (first_row, other_rows) = part.input[..samples * input_width].split_at_mut(input_width);
        norm.normalise_input_part(env, s + a, &mut first_row[s + a..]);
        for row in other_rows.chunks_exact_mut(input_width) {
            row[s + a..].copy_from_slice(&first_row[s + a..]);
        }
        for (k, (row, st)) in part.input.chunks_exact_mut(input_width).zip(state.chunks_exact(s)).enumerate() {
            let action = &actions[(k * horizon + h) * a..(k * horizon + h + 1) * a];
            norm.normalise_input_part(st, 0, &mut row[..s]);
            norm.normalise_input_part(action, s, &mut row[s..s + a]);
        }
        let combined = &mut part.combined[..samples * s];
        combined.fill(0.0);
        // The squares only when the disagreement is wanted: otherwise exactly the loop without it.
        let mut squares = if disagreement.is_some() { Some(&mut part.squares[..samples * s]) } else { None };
        if let Some(q) = squares.as_deref_mut() {
            q.fill(0.0);
        }
        for (i, &w) in weights.iter().enumerate() {
            if w == 0.0 {
                continue;
            }
            let f = forward_member(members, packed, i, &part.input, samples, &mut part.workspace);
            match squares.as_deref_mut() {
                None => {
                    for (c, &v) in combined.iter_mut().zip(f) {
                        *c += w * v;
                    }
                }
                Some(q) => {
                    for ((c, q), &v) in combined.iter_mut().zip(q.iter_mut()).zip(f) {
                        let wv = w * v;
                        *c += wv;
                        *q += wv * v;
                    }
                }
            }
        }
        if let (Some(d), Some(q)) = (disagreement.as_deref_mut(), squares) {
            for (k, (c, q)) in combined.chunks_exact(s).zip(q.chunks_exact(s)).enumerate() {
                d[k * horizon + h] = mean_variance(c, q, weight_sum);
            }
        }
        for (k, (st, c)) in state.chunks_exact_mut(s).zip(combined.chunks_exact(s)).enumerate() {
            let o = &mut out[(k * horizon + h) * s..(k * horizon + h + 1) * s];
            for ((((x, o), &c), &sd), &mean) in st.iter_mut().zip(o).zip(c).zip(&norm.delta_std).zip(&norm.delta_mean) {
                *x += c * sd + mean * weight_sum;
                *o = *x;
            }
        }
    }
}

/// The mean over the variables of Σw f² / W − (Σw f / W)², from the sums Σw f and Σw f² and
/// W = Σw > 0 (the weights are validated to sum to 1). Clamped at 0: rounding can leave a
/// variance of agreeing members a hair below it.
fn mean_variance(sums: &[f32], squares: &[f32], weight_sum: f32) -> f32 {
    let mut total = 0.0f32;
    for (&m1, &m2) in sums.iter().zip(squares) {
        let mean = m1 / weight_sum;
        total += (m2 / weight_sum - mean * mean).max(0.0);
    }
    total / sums.len().max(1) as f32
}
