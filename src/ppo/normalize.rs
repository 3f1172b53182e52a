//! Running statistics for observation and reward normalization (Gymnasium's
//! `NormalizeObservation` / `NormalizeReward`, as CleanRL uses them), saved in checkpoints.

use serde::{Deserialize, Serialize};

/// Running mean and variance with Chan et al.'s parallel update (Gymnasium's `RunningMeanStd`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Adds a batch of `rows` rows of `dim` values.
    pub fn update(&mut self, batch: &[f32], rows: usize) {
        let dim = self.mean.len();
        if rows == 0 {
            return;
        }
        for d in 0..dim {
            let col = (0..rows).map(|r| batch[r * dim + d] as f64);
            let bmean = col.clone().sum::<f64>() / rows as f64;
            let bvar = col.map(|x| (x - bmean) * (x - bmean)).sum::<f64>() / rows as f64;
            let delta = bmean - self.mean[d];
            let tot = self.count + rows as f64;
            let m_a = self.var[d] * self.count;
            let m_b = bvar * rows as f64;
            let m2 = m_a + m_b + delta * delta * self.count * rows as f64 / tot;
            self.mean[d] += delta * rows as f64 / tot;
            self.var[d] = m2 / tot;
        }
        self.count += rows as f64;
    }
}

/// `clip((obs − mean) / √(var + 1e-8), −clip, clip)`, statistics updated with every batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObsNormalizer {
    pub stats: RunningMeanStd,
    pub clip: f32,
    pub enabled: bool,
}

impl ObsNormalizer {
    pub fn new(dim: usize, enabled: bool) -> Self {
        Self {
            stats: RunningMeanStd::new(dim),
            clip: 10.0,
            enabled,
        }
    }

    /// Normalizes `obs` (rows × dim) in place, without updating the statistics.
    pub fn apply(&self, obs: &mut [f32]) {
        if !self.enabled {
            return;
        }
        let dim = self.stats.mean.len();
        for (i, x) in obs.iter_mut().enumerate() {
            let d = i % dim;
            let z = (*x as f64 - self.stats.mean[d]) / (self.stats.var[d] + 1e-8).sqrt();
            *x = (z as f32).clamp(-self.clip, self.clip);
        }
    }

    pub fn update(&mut self, obs: &[f32]) {
        if self.enabled {
            let rows = obs.len() / self.stats.mean.len();
            self.stats.update(obs, rows);
        }
    }
}

/// Scales rewards by the running std of each env's discounted return (Gymnasium's
/// `NormalizeReward`: the return is reset at episode ends).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardNormalizer {
    pub stats: RunningMeanStd,
    pub returns: Vec<f64>,
    pub gamma: f64,
    pub clip: f32,
    pub enabled: bool,
}

impl RewardNormalizer {
    pub fn new(num_envs: usize, gamma: f64, enabled: bool) -> Self {
        Self {
            stats: RunningMeanStd::new(1),
            returns: vec![0.0; num_envs],
            gamma,
            clip: 10.0,
            enabled,
        }
    }

    /// Normalizes the rewards of the envs marked `active` (one step each).
    pub fn step(&mut self, reward: &[f64], done: &[bool], active: &[bool]) -> Vec<f32> {
        if !self.enabled {
            return reward.iter().map(|r| *r as f32).collect();
        }
        let mut batch = Vec::new();
        for i in 0..reward.len() {
            if active[i] {
                self.returns[i] = self.returns[i] * self.gamma + reward[i];
                batch.push(self.returns[i] as f32);
            }
        }
        self.stats.update(&batch, batch.len());
        let std = (self.stats.var[0] + 1e-8).sqrt();
        let out = reward
            .iter()
            .map(|r| ((*r / std) as f32).clamp(-self.clip, self.clip))
            .collect();
        for i in 0..reward.len() {
            if active[i] && done[i] {
                self.returns[i] = 0.0;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_stats_match_a_direct_computation() {
        let xs: Vec<f32> = (0..100).map(|i| ((i * 37) % 11) as f32 - 3.0).collect();
        let mut rms = RunningMeanStd::new(1);
        for chunk in xs.chunks(7) {
            rms.update(chunk, chunk.len());
        }
        let n = xs.len() as f64;
        let mean = xs.iter().map(|x| *x as f64).sum::<f64>() / n;
        let var = xs.iter().map(|x| (*x as f64 - mean).powi(2)).sum::<f64>() / n;
        // The 1e-4 prior count (mean 0, var 1) shifts the result by about 1e-6.
        assert!(
            (rms.mean[0] - mean).abs() < 1e-5,
            "{} vs {mean}",
            rms.mean[0]
        );
        assert!((rms.var[0] - var).abs() < 1e-4, "{} vs {var}", rms.var[0]);
    }
}
