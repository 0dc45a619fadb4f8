//! Running normalisation of observations and rewards, as Stable-Baselines3's `RunningMeanStd` and
//! `VecNormalize`: statistics merged batch by batch (Chan et al.'s parallel variance), in f64.

use serde::{Deserialize, Serialize};

/// ε added to the variance before dividing (SB3's `VecNormalize.epsilon`).
const EPSILON: f64 = 1e-8;

/// Per-dimension running mean and (population) variance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    /// Mean 0, variance 1, count 1e-4 (SB3's start, so the first batch dominates at once).
    pub fn new(dim: usize) -> Self {
        Self { mean: vec![0.0; dim], var: vec![1.0; dim], count: 1e-4 }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Merges a batch of rows (row-major, `dim` values each), in row order.
    pub fn update(&mut self, rows: &[f32]) {
        let dim = self.dim();
        let n = rows.len() / dim;
        if n == 0 {
            return;
        }
        for j in 0..dim {
            let mut mean = 0.0f64;
            for r in 0..n {
                mean += rows[r * dim + j] as f64;
            }
            mean /= n as f64;
            let mut var = 0.0f64;
            for r in 0..n {
                let d = rows[r * dim + j] as f64 - mean;
                var += d * d;
            }
            var /= n as f64;
            self.merge(j, mean, var, n as f64);
        }
        self.count += n as f64;
    }

    /// Merges one batch's moments into dimension `j` (the count is advanced by the caller).
    fn merge(&mut self, j: usize, batch_mean: f64, batch_var: f64, batch_count: f64) {
        let delta = batch_mean - self.mean[j];
        let total = self.count + batch_count;
        self.mean[j] += delta * batch_count / total;
        let m2 = self.var[j] * self.count + batch_var * batch_count + delta * delta * self.count * batch_count / total;
        self.var[j] = m2 / total;
    }

    /// (x − mean) / √(var + ε), clipped to ±`clip`, into `out`.
    pub fn normalise(&self, x: &[f32], clip: f32, out: &mut [f32]) {
        let dim = self.dim();
        for (row_in, row_out) in x.chunks_exact(dim).zip(out.chunks_exact_mut(dim)) {
            for j in 0..dim {
                let z = (row_in[j] as f64 - self.mean[j]) / (self.var[j] + EPSILON).sqrt();
                row_out[j] = (z as f32).clamp(-clip, clip);
            }
        }
    }
}

/// Rewards divided by the running standard deviation of each environment's discounted return
/// (SB3's reward normalisation: the return, not the reward, sets the scale), then clipped.
#[derive(Debug, Clone, PartialEq)]
pub struct ReturnScaler {
    returns: Vec<f64>,
    stats: RunningMeanStd,
    gamma: f64,
    clip: f64,
    batch: Vec<f32>,
}

impl ReturnScaler {
    pub fn new(envs: usize, gamma: f64, clip: f32) -> Self {
        Self {
            returns: vec![0.0; envs],
            stats: RunningMeanStd::new(1),
            gamma,
            clip: clip as f64,
            batch: vec![0.0; envs],
        }
    }

    /// Scales one step's rewards of every environment in place; `ended[i]` restarts env i's return.
    pub fn scale(&mut self, rewards: &mut [f64], ended: &[bool]) {
        for ((ret, &r), b) in self.returns.iter_mut().zip(rewards.iter()).zip(&mut self.batch) {
            *ret = *ret * self.gamma + r;
            *b = *ret as f32;
        }
        self.stats.update(&self.batch);
        let std = (self.stats.var[0] + EPSILON).sqrt();
        for r in rewards.iter_mut() {
            *r = (*r / std).clamp(-self.clip, self.clip);
        }
        for (ret, &e) in self.returns.iter_mut().zip(ended) {
            if e {
                *ret = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batched_updates_equal_the_moments_of_all_rows() {
        let rows: Vec<f32> = (0..40).map(|i| ((i * 37) % 11) as f32 * 0.5 - 2.0).collect();
        let mut rms = RunningMeanStd::new(2);
        for chunk in rows.chunks(6) {
            rms.update(chunk);
        }
        for j in 0..2 {
            let col: Vec<f64> = rows.iter().skip(j).step_by(2).map(|&v| v as f64).collect();
            let mean = col.iter().sum::<f64>() / col.len() as f64;
            let var = col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / col.len() as f64;
            // The 1e-4 pseudo-count of the start (mean 0, variance 1) shifts the moments by < 1e-4.
            assert!((rms.mean[j] - mean).abs() < 1e-4 && (rms.var[j] - var).abs() < 1e-4, "{rms:?}");
        }
        let mut out = [0.0f32; 2];
        rms.normalise(&[1e9, -1e9], 10.0, &mut out);
        assert_eq!(out, [10.0, -10.0]);
    }
}
