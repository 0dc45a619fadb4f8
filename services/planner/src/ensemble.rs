//! The learned ensemble as an in-process [`RolloutModel`] (the predictor process serves the same
//! ensemble over shared memory; this is for in-process runs, tests and latency benchmarks).

use mb2c_model::{Ensemble, ShapeError};

use crate::rollout::{
    RolloutBuffers, RolloutDims, RolloutError, RolloutIo, RolloutModel, RolloutRequest, RolloutStats,
};

/// An [`Ensemble`] with the two buffers a rollout call lends out, and the members' disagreement
/// when the planner wants it (grown to the largest request seen, then reused).
#[derive(Debug)]
pub struct EnsembleRollout {
    ensemble: Ensemble,
    version: u64,
    buffers: RolloutBuffers,
    /// `samples × horizon`.
    disagreement: Vec<f32>,
}

impl EnsembleRollout {
    /// `version` is reported with every rollout; the buffers (the ensemble's and ours) are
    /// allocated for `max_samples` now, so that the first decision does not pay for them.
    pub fn new(mut ensemble: Ensemble, version: u64, max_samples: usize, max_horizon: usize) -> Self {
        ensemble.prepare_rollouts(max_samples);
        let dims = dims_of(&ensemble);
        let steps = max_samples * max_horizon;
        Self { buffers: RolloutBuffers::for_steps(steps, dims), disagreement: vec![0.0; steps], ensemble, version }
    }
    pub fn ensemble(&self) -> &Ensemble {
        &self.ensemble
    }
    /// For weight updates (`Ensemble::set_member_weights`).
    pub fn ensemble_mut(&mut self) -> &mut Ensemble {
        &mut self.ensemble
    }
    pub fn version(&self) -> u64 {
        self.version
    }
    /// Swaps in a newly trained model.
    pub fn replace(&mut self, ensemble: Ensemble, version: u64) {
        let samples = self.buffers.action_values() / self.ensemble.action_dim().max(1);
        self.ensemble = ensemble;
        self.ensemble.prepare_rollouts(samples);
        self.version = version;
    }
}

fn dims_of(ensemble: &Ensemble) -> RolloutDims {
    RolloutDims { state: ensemble.state_dim(), action: ensemble.action_dim(), environment: ensemble.environment_dim() }
}

fn shape_error(e: ShapeError) -> RolloutError {
    match e {
        ShapeError::Length { what, found, expected } => RolloutError::Length { what, expected, got: found },
        other => RolloutError::Model(other.to_string()),
    }
}

impl RolloutModel for EnsembleRollout {
    fn dims(&self) -> RolloutDims {
        dims_of(&self.ensemble)
    }

    fn rollout(&mut self, request: &RolloutRequest<'_>, io: &mut dyn RolloutIo) -> Result<RolloutStats, RolloutError> {
        let dims = self.dims();
        request.check(dims)?;
        let (samples, horizon) = (request.samples, request.horizon);
        let (state, env) = (request.initial_state, request.environment);
        let (actions, predicted) = self.buffers.prepare(request, dims, io);
        if io.wants_disagreement() {
            if self.disagreement.len() < samples * horizon {
                self.disagreement.resize(samples * horizon, 0.0);
            }
            let disagreement = &mut self.disagreement[..samples * horizon];
            self.ensemble
                .rollout_with_disagreement_into(state, env, actions, samples, horizon, predicted, disagreement)
                .map_err(shape_error)?;
            io.read_rollout(predicted, Some(disagreement));
        } else {
            self.ensemble.rollout_into(state, env, actions, samples, horizon, predicted).map_err(shape_error)?;
            io.read_predictions(predicted);
        }
        Ok(RolloutStats { model_version: self.version, bus_ns: None })
    }
}

#[cfg(test)]
mod tests {
    use mb2c_model::{EnsembleMode, Mlp, MlpShape, Normalisation, TrainingInfo, VariableNames};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn ensemble(zones: usize) -> Ensemble {
        let names = VariableNames::for_zones(&(0..zones).map(|z| format!("Z{z}")).collect::<Vec<_>>());
        let (inputs, states) = (names.input_dim(), names.state_dim());
        let shape = MlpShape::new(inputs, vec![16], states);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let members = (0..3).map(|_| Mlp::xavier(shape.clone(), &mut rng)).collect();
        let normalisation = Normalisation {
            input_mean: vec![0.0; inputs],
            input_std: vec![1.0; inputs],
            delta_mean: vec![0.0; states],
            delta_std: vec![1.0; states],
        };
        let info = TrainingInfo::untrained();
        Ensemble::new(names, shape, normalisation, members, EnsembleMode::Uniform, info).unwrap()
    }

    #[test]
    fn lends_the_ensembles_own_rollouts() {
        let (zones, samples, horizon) = (2, 5, 3);
        let mut direct = ensemble(zones);
        let mut model = EnsembleRollout::new(ensemble(zones), 9, samples, horizon);
        let dims = model.dims();
        assert_eq!(dims, RolloutDims::for_layout(mb2c_msgs::Layout::new(zones)));
        let state: Vec<f32> = (0..dims.state).map(|i| i as f32 * 0.1).collect();
        let env: Vec<f32> = (0..horizon * dims.environment).map(|i| (i % 7) as f32).collect();
        let actions: Vec<f32> = (0..samples * horizon * dims.action).map(|i| 20.0 + (i % 5) as f32).collect();
        let request =
            RolloutRequest { initial_state: &state, environment: &env, samples, horizon, step: 0, iteration: 0 };
        let mut got = vec![0.0; samples * horizon * dims.state];
        let stats = model.rollout_copy(&request, &actions, &mut got).unwrap();
        assert_eq!(stats.model_version, 9);
        let mut expected = vec![0.0; got.len()];
        direct.rollout_into(&state, &env, &actions, samples, horizon, &mut expected).unwrap();
        assert_eq!(got, expected);
        let short = RolloutRequest { initial_state: &state[..3], ..request };
        assert!(matches!(model.rollout_copy(&short, &actions, &mut got), Err(RolloutError::Length { .. })));
    }
}
