//! The multi-step (rollout) training loss.
//!
//! The planner rolls a member out for H = 20 steps, feeding its own predicted state back in, but
//! the paper's loss only scores one step from a true state, so nothing in training punishes an
//! error that grows along a rollout. Here every training row i starts a rollout of up to L steps
//! through the rows that follow it (as long as they continue it and are training rows):
//!
//! z_0 = 0, x_h = [norm(s_{i+h} + σ ⊙ z_h), a_{i+h}, e_{i+h}], z_{h+1} = z_h + f(x_h) − y_{i+h}
//!
//! with y the normalised Δstate target and σ the Δstate standard deviations, so z_h is the state
//! error after h steps in Δstate standard deviations and z_1 is exactly the one-step error. The
//! loss is ½‖z_{h+1}‖² averaged over every (row, step) scored, and its gradient is taken through
//! the whole rollout (backpropagation through time: the error of step h+1 also flows back into
//! the state the network read at step h).

use crate::dataset::{Dataset, Normalisation};
use crate::mlp::{Mlp, MlpShape, Workspace};

/// No row: the rollout of this batch position has ended.
const ENDED: usize = usize::MAX;

/// Every row of a dataset normalised once, with which rows continue which.
pub(crate) struct Sequences {
    input_width: usize,
    states: usize,
    /// Normalised network input of every dataset row (`rows × input`).
    x: Vec<f32>,
    /// Normalised Δstate target of every dataset row (`rows × states`).
    y: Vec<f32>,
    /// Row r + 1 continues row r (the next step of the same run, s'_r = s_{r+1}) and is a
    /// training row.
    continues: Vec<bool>,
    /// σ_Δ / σ_input per state variable: a state error of z Δstate standard deviations moves the
    /// normalised input by z · scale.
    scale: Vec<f32>,
}

impl Sequences {
    pub fn new(data: &Dataset, norm: &Normalisation, train_rows: &[usize]) -> Self {
        let names = data.names();
        let (input_width, states) = (names.input_dim(), names.state_dim());
        let rows = data.len();
        let mut x = vec![0.0f32; rows * input_width];
        let mut y = vec![0.0f32; rows * states];
        for (r, (xr, yr)) in x.chunks_exact_mut(input_width).zip(y.chunks_exact_mut(states)).enumerate() {
            data.write_input(r, norm, xr);
            data.write_target(r, norm, yr);
        }
        let mut training = vec![false; rows];
        for &r in train_rows {
            training[r] = true;
        }
        let continues = (0..rows)
            .map(|r| {
                r + 1 < rows
                    && training[r + 1]
                    && data.step(r + 1) == data.step(r) + 1
                    && data.next_state(r) == data.state(r + 1)
            })
            .collect();
        let scale = (0..states).map(|j| norm.delta_std[j] / norm.input_std[j]).collect();
        Self { input_width, states, x, y, continues, scale }
    }
}

/// The buffers of one member's rollout loss for batches of up to `max_batch` start rows.
pub(crate) struct RolloutLoss {
    steps: usize,
    workspaces: Vec<Workspace>,
    /// Network input of every step (`batch × input` each).
    inputs: Vec<Vec<f32>>,
    /// z_{h+1} of every step (`batch × states` each; 0 where the rollout has ended).
    errors: Vec<Vec<f32>>,
    /// The dataset row each batch position reads at every step (ENDED once it has ended).
    rows: Vec<Vec<usize>>,
    /// dε/dz flowing back through the rollout (`batch × states`).
    back: Vec<f32>,
    input_delta: Vec<f32>,
    gradient: Vec<f32>,
}

impl RolloutLoss {
    pub fn new(shape: &MlpShape, steps: usize, max_batch: usize) -> Self {
        let (iw, s) = (shape.input, shape.output);
        Self {
            steps,
            workspaces: (0..steps).map(|_| Workspace::for_training(shape, max_batch)).collect(),
            inputs: vec![vec![0.0; max_batch * iw]; steps],
            errors: vec![vec![0.0; max_batch * s]; steps],
            rows: vec![vec![ENDED; max_batch]; steps],
            back: vec![0.0; max_batch * s],
            input_delta: vec![0.0; max_batch * iw],
            gradient: vec![0.0; shape.parameter_count()],
        }
    }

    /// dε/dθ of the last [`Self::loss_and_gradient`].
    pub fn gradient(&self) -> &[f32] {
        &self.gradient
    }

    /// The loss of rollouts from the dataset rows `starts` (mean ½‖z‖² per scored row and step),
    /// with its gradient left in [`Self::gradient`]. Allocates nothing.
    pub fn loss_and_gradient(&mut self, mlp: &Mlp, seq: &Sequences, starts: &[usize]) -> f64 {
        let (iw, s, b) = (seq.input_width, seq.states, starts.len());
        self.rows[0][..b].copy_from_slice(starts);
        let (mut loss, mut scored) = (0.0f64, 0usize);
        for h in 0..self.steps {
            let (done, rest) = self.errors.split_at_mut(h);
            let previous = done.last();
            let input = &mut self.inputs[h][..b * iw];
            for (k, row) in input.chunks_exact_mut(iw).enumerate() {
                let r = self.rows[h][k];
                if r == ENDED {
                    row.fill(0.0);
                    continue;
                }
                row.copy_from_slice(&seq.x[r * iw..(r + 1) * iw]);
                if let Some(z) = previous {
                    for ((x, &z), &c) in row[..s].iter_mut().zip(&z[k * s..(k + 1) * s]).zip(&seq.scale) {
                        *x += z * c;
                    }
                }
            }
            let out = mlp.forward(input, b, &mut self.workspaces[h]);
            let z_next = &mut rest[0][..b * s];
            for k in 0..b {
                let r = self.rows[h][k];
                let zk = &mut z_next[k * s..(k + 1) * s];
                if r == ENDED {
                    zk.fill(0.0);
                    continue;
                }
                let before = previous.map(|z| &z[k * s..(k + 1) * s]);
                for j in 0..s {
                    let z = before.map_or(0.0, |z| z[j]) + out[k * s + j] - seq.y[r * s + j];
                    zk[j] = z;
                    loss += 0.5 * (z as f64) * (z as f64);
                }
                scored += 1;
            }
            if h + 1 < self.steps {
                let (now, later) = self.rows.split_at_mut(h + 1);
                for (next, &r) in later[0][..b].iter_mut().zip(&now[h][..b]) {
                    *next = if r != ENDED && seq.continues[r] { r + 1 } else { ENDED };
                }
            }
        }
        let weight = 1.0 / scored.max(1) as f32;
        let back = &mut self.back[..b * s];
        back.fill(0.0);
        for h in (0..self.steps).rev() {
            // dε/dz_{h+1}: its own loss term plus what flowed back from later steps.
            for (g, &z) in back.iter_mut().zip(&self.errors[h][..b * s]) {
                *g += weight * z;
            }
            mlp.output_delta_mut(b, &mut self.workspaces[h]).copy_from_slice(back);
            let input_delta = (h > 0).then_some(&mut self.input_delta[..b * iw]);
            mlp.backward_delta(&self.inputs[h][..b * iw], b, &mut self.workspaces[h], input_delta);
            let step_gradient = self.workspaces[h].gradient();
            if h + 1 == self.steps {
                self.gradient.copy_from_slice(step_gradient);
            } else {
                for (t, &g) in self.gradient.iter_mut().zip(step_gradient) {
                    *t += g;
                }
            }
            if h > 0 {
                // z_h reaches step h's output directly (z_{h+1} = z_h + …) and through the input.
                for k in 0..b {
                    if self.rows[h][k] == ENDED {
                        continue;
                    }
                    let delta = &self.input_delta[k * iw..k * iw + s];
                    for ((g, &d), &c) in back[k * s..(k + 1) * s].iter_mut().zip(delta).zip(&seq.scale) {
                        *g += d * c;
                    }
                }
            }
        }
        loss / scored.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::VariableNames;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Two zones, a run of 12 steps with a gap after row 5 (row 6 does not continue row 5).
    fn data() -> (Dataset, Normalisation, Vec<usize>) {
        let names = VariableNames::for_zones(&["A".to_string(), "B".to_string()]);
        let (s, a, e) = (names.state_dim(), names.action_dim(), names.environment_dim());
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut d = Dataset::new(names);
        let mut state: Vec<f32> = (0..s).map(|_| rng.random_range(0.0..2.0)).collect();
        for r in 0..12u64 {
            let action: Vec<f32> = (0..a).map(|_| rng.random_range(-1.0..1.0)).collect();
            let env: Vec<f32> = (0..e).map(|_| rng.random_range(-1.0..1.0)).collect();
            let next: Vec<f32> = state.iter().map(|x| 0.8 * x + rng.random_range(-0.3..0.3)).collect();
            let step = if r >= 6 { r + 10 } else { r };
            d.push(step, 900 * step, &state, &action, &env, &next).unwrap();
            state = next;
        }
        let rows: Vec<usize> = (0..12).collect();
        let norm = Normalisation::from_rows(&d, &rows);
        (d, norm, rows)
    }

    #[test]
    fn rollouts_follow_the_rows_and_stop_at_gaps_and_held_out_rows() {
        let (d, norm, mut rows) = data();
        rows.retain(|&r| r != 9);
        let seq = Sequences::new(&d, &norm, &rows);
        let ends: Vec<usize> = (0..12).filter(|&r| !seq.continues[r]).collect();
        // Row 5 is followed by a gap, row 8 by the held-out row 9 (which starts no rollout), row 11
        // is the last.
        assert_eq!(ends, vec![5, 8, 11]);
    }

    #[test]
    fn one_step_rollout_loss_is_the_one_step_loss() {
        let (d, norm, rows) = data();
        let seq = Sequences::new(&d, &norm, &rows);
        let shape = MlpShape::new(d.names().input_dim(), vec![16], d.names().state_dim());
        let mlp = Mlp::xavier(shape.clone(), &mut ChaCha8Rng::seed_from_u64(1));
        let starts = [0usize, 3, 7];
        let mut one = RolloutLoss::new(&shape, 1, 4);
        let loss = one.loss_and_gradient(&mlp, &seq, &starts);
        let (iw, s) = (shape.input, shape.output);
        let x: Vec<f32> = starts.iter().flat_map(|&r| seq.x[r * iw..(r + 1) * iw].to_vec()).collect();
        let y: Vec<f32> = starts.iter().flat_map(|&r| seq.y[r * s..(r + 1) * s].to_vec()).collect();
        let mut ws = Workspace::for_training(&shape, 4);
        let reference = mlp.forward_backward(&x, &y, 3, &mut ws);
        assert!((loss - reference).abs() < 1e-6 * reference.max(1.0), "{loss} vs {reference}");
        for (a, b) in one.gradient().iter().zip(ws.gradient()) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }

    /// The gradient through a 4-step rollout (with a gap ending one rollout early) matches central
    /// finite differences of the loss.
    #[test]
    fn rollout_gradient_matches_finite_differences() {
        let (d, norm, rows) = data();
        let seq = Sequences::new(&d, &norm, &rows);
        let shape = MlpShape::new(d.names().input_dim(), vec![12], d.names().state_dim());
        let mut mlp = Mlp::xavier(shape.clone(), &mut ChaCha8Rng::seed_from_u64(2));
        let starts = [0usize, 4, 6];
        let mut loss = RolloutLoss::new(&shape, 4, 3);
        loss.loss_and_gradient(&mlp, &seq, &starts);
        let analytic = loss.gradient().to_vec();
        let h = 5e-3f32; // small enough that no ReLU of these rows changes side within ±h
        let mut checked = 0;
        for i in (0..analytic.len()).step_by(7) {
            let p = mlp.parameters()[i];
            mlp.parameters_mut()[i] = p + h;
            let plus = loss.loss_and_gradient(&mlp, &seq, &starts);
            mlp.parameters_mut()[i] = p - h;
            let minus = loss.loss_and_gradient(&mlp, &seq, &starts);
            mlp.parameters_mut()[i] = p;
            let numeric = (plus - minus) / (2.0 * h as f64);
            let a = analytic[i] as f64;
            let err = (numeric - a).abs() / (1e-2 + numeric.abs().max(a.abs()));
            assert!(err < 2e-2, "parameter {i}: analytic {a} vs numeric {numeric}");
            checked += 1;
        }
        assert!(checked > 50);
    }
}
