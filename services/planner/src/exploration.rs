//! Seeded exploration around the rule-based policy (`mb2c_control::Exploration`) behind the
//! [`Planner`] interface, so that training data is collected through the same services, messages
//! and recordings as every other controller (`mb2c run --controller exploration`).

use crate::plan::{PlanError, PlanInput, PlanOutput, Planner, Stopwatch, check_input, check_sizes};
use crate::rollout::RolloutModel;
use mb2c_control::Exploration as Explorer;
use mb2c_msgs::Setpoints;

/// Plans the exploration policy's setpoints for every step of the horizon (the perturbations are
/// a pure function of seed, zone and step, so the planned sequence is exactly what later steps
/// will apply). Never calls the model.
pub struct Exploration {
    zones: usize,
    horizon: usize,
    explorer: Explorer,
    step_setpoints: Setpoints,
    sequence: Vec<f64>,
    output: PlanOutput,
}

impl Exploration {
    pub fn new(zones: usize, horizon: usize, explorer: Explorer) -> Result<Self, PlanError> {
        check_sizes(zones, ("exploration.horizon", horizon), None)?;
        Ok(Self {
            zones,
            horizon,
            explorer,
            step_setpoints: Setpoints { heating_c: vec![0.0; zones], cooling_c: vec![0.0; zones] },
            sequence: vec![0.0; horizon * 2 * zones],
            output: PlanOutput { planner: Explorer::CONTROLLER_NAME, ..PlanOutput::default() },
        })
    }
}

impl Planner for Exploration {
    fn name(&self) -> &'static str {
        Explorer::CONTROLLER_NAME
    }

    fn reset(&mut self) {}

    fn plan(&mut self, input: &PlanInput<'_>, model: &mut dyn RolloutModel) -> Result<&PlanOutput, PlanError> {
        let watch = Stopwatch::start(input.clock);
        let horizon = check_input(input, model.dims(), self.zones, self.horizon)?;
        let zones = self.zones;
        for (t, row) in self.sequence[..horizon * 2 * zones].chunks_exact_mut(2 * zones).enumerate() {
            self.explorer.decide(
                input.step + t as u64,
                &input.occupied[t * zones..(t + 1) * zones],
                &mut self.step_setpoints,
            );
            for (pair, (&h, &c)) in
                row.chunks_exact_mut(2).zip(self.step_setpoints.heating_c.iter().zip(&self.step_setpoints.cooling_c))
            {
                pair[0] = h;
                pair[1] = c;
            }
        }
        let out = &mut self.output;
        out.set_sequence(&self.sequence, horizon, zones);
        input.bounds.validate(&out.setpoints, zones)?;
        out.step = input.step;
        out.cost = None;
        out.samples = 0;
        out.invalid_samples = 0;
        out.model_version = 0;
        out.iterations = 0;
        out.effective_sample_size = 0.0;
        out.noise_seed = 0;
        out.timing = watch.finish();
        Ok(&self.output)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::NoModel;
    use mb2c_control::{ExplorationConfig, RuleBased};
    use mb2c_msgs::{Layout, SetpointBounds};

    #[test]
    fn plans_the_exploration_policy_for_every_step_of_the_horizon() {
        let (zones, horizon) = (5, 8);
        let bounds = SetpointBounds::default();
        let config = ExplorationConfig { seed: 11, probability: 0.9, ..ExplorationConfig::default() };
        let explorer = Explorer::new(config, RuleBased::default(), bounds).unwrap();
        let mut planner = Exploration::new(zones, horizon, explorer.clone()).unwrap();
        let mut model = NoModel::for_layout(Layout::new(zones));
        let state = vec![21.0f32; Layout::new(zones).state_dim()];
        let env = vec![0.0f32; horizon * Layout::new(zones).environment_dim()];
        let mut perturbed = 0;
        let mut expected = Setpoints::default();
        for step in 0..200u64 {
            let occupied: Vec<bool> = (0..horizon * zones).map(|i| (step as usize + i / zones) % 96 >= 32).collect();
            let input =
                PlanInput { step, state: &state, forecast_env: &env, occupied: &occupied, bounds, zones, clock: None };
            let out = planner.plan(&input, &mut model).unwrap();
            for t in 0..horizon {
                explorer.decide(step + t as u64, &occupied[t * zones..(t + 1) * zones], &mut expected);
                for z in 0..zones {
                    assert_eq!(out.sequence[t * 2 * zones + 2 * z], expected.heating_c[z]);
                    assert_eq!(out.sequence[t * 2 * zones + 2 * z + 1], expected.cooling_c[z]);
                }
            }
            assert!(bounds.validate(&out.setpoints, zones).is_ok());
            let mut rule = Setpoints::default();
            RuleBased::default().decide(&occupied[..zones], &mut rule);
            perturbed += usize::from(out.setpoints != rule);
        }
        assert!(perturbed > 20, "exploration must perturb some steps ({perturbed} of 200)");
    }
}
