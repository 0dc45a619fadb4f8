//! What the planner benchmarks share: a model cheap enough to leave the planner's own time, and
//! the MPPI configuration they time.

use mb2c_planner::{BatchDynamics, MppiConfig, RolloutDims, RolloutError, StepView};

/// x' = 0.9 x + 0.01 a (per index): as cheap as a model can be while still depending on its inputs.
pub struct Cheap(pub RolloutDims);

impl BatchDynamics for Cheap {
    fn dims(&self) -> RolloutDims {
        self.0
    }
    fn step(&mut self, view: &mut StepView<'_>) -> Result<(), RolloutError> {
        view.for_each_sample(|_, state, action, _env, next| {
            for (i, (n, &s)) in next.iter_mut().zip(state).enumerate() {
                *n = 0.9 * s + 0.01 * action[i % action.len()];
            }
        });
        Ok(())
    }
}

/// One iteration of K × H with uncorrelated σ = 1 °C noise and λ = 1.
pub fn mppi_config(samples: usize, horizon: usize) -> MppiConfig {
    MppiConfig { samples, horizon, temperature: 1.0, noise_correlation: 0.0, seed: 1, ..MppiConfig::default() }
}
