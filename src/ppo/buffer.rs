//! The rollout buffer with the carried tail (Algorithm 1).
//!
//! Each env owns a ring of T slots (stored time-major, `[slot][env]`). Its window starts at
//! `head[env]` and holds `len[env]` steps. After an update the env's first `used` steps are
//! dropped by moving `head` forward: the carried samples stay where they are, and only
//! `used` new steps are collected into the freed slots before the next update.

use crate::gae::{Columns, Steps};
use serde::{Deserialize, Serialize};

/// The batch one update trains on (flat, sample-major).
#[derive(Debug, Clone, Default)]
pub struct TrainBatch {
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub old_logprob: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    pub old_values: Vec<f32>,
    /// Action masks (1 valid, 0 not), `mask_dim` bytes per sample; empty without masks.
    pub masks: Vec<u8>,
}

impl TrainBatch {
    pub fn len(&self) -> usize {
        self.old_logprob.len()
    }
    pub fn is_empty(&self) -> bool {
        self.old_logprob.is_empty()
    }
}

/// The scalars of the full windows in logical, time-major order: what GAE reads.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RolloutWindow {
    pub num_envs: usize,
    pub horizon: usize,
    /// Rewards (as trained), values, next values and flags.
    pub cols: Columns,
    pub raw_reward: Vec<f64>,
    pub step_index: Vec<u64>,
}

impl RolloutWindow {
    pub fn steps(&self) -> Steps<'_> {
        self.cols.steps()
    }

    /// Episode-end flags of env `env`'s window, in order.
    pub fn done(
        &self,
        env: usize,
    ) -> impl DoubleEndedIterator<Item = bool> + ExactSizeIterator + '_ {
        let n = self.num_envs;
        let c = &self.cols;
        (0..self.horizon).map(move |t| c.terminated[t * n + env] || c.truncated[t * n + env])
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutBuffer {
    pub horizon: usize,
    pub num_envs: usize,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub logprob: Vec<f32>,
    /// The (possibly normalized) reward used for training.
    pub reward: Vec<f32>,
    /// The environment's own reward (for statistics and bias telemetry).
    pub raw_reward: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// The observation before the auto-reset, valid at episode ends (bootstrap of truncations).
    pub final_obs: Vec<f32>,
    /// Global step at which each sample was collected (for telemetry).
    pub step_index: Vec<u64>,
    pub head: Vec<usize>,
    pub len: Vec<usize>,
    /// Action-mask bytes per sample (0: the policy takes no masks) and the masks the actions
    /// were sampled under (the update's log-probabilities need them again).
    #[serde(default)]
    pub mask_dim: usize,
    #[serde(default)]
    pub masks: Vec<u8>,
}

/// One step of one env, as pushed into the buffer.
pub struct Sample<'a> {
    pub obs: &'a [f32],
    pub action: &'a [f32],
    pub logprob: f32,
    pub reward: f32,
    pub raw_reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub final_obs: &'a [f32],
    pub step_index: u64,
    /// `mask_dim` bytes (empty when the buffer keeps no masks).
    pub mask: &'a [u8],
}

impl RolloutBuffer {
    pub fn new(horizon: usize, num_envs: usize, obs_dim: usize, act_dim: usize) -> Self {
        let cells = horizon * num_envs;
        Self {
            horizon,
            num_envs,
            obs_dim,
            act_dim,
            obs: vec![0.0; cells * obs_dim],
            actions: vec![0.0; cells * act_dim],
            logprob: vec![0.0; cells],
            reward: vec![0.0; cells],
            raw_reward: vec![0.0; cells],
            terminated: vec![false; cells],
            truncated: vec![false; cells],
            final_obs: vec![0.0; cells * obs_dim],
            step_index: vec![0; cells],
            head: vec![0; num_envs],
            len: vec![0; num_envs],
            mask_dim: 0,
            masks: vec![],
        }
    }

    /// The buffer's shape and window positions (`head`, `len`: so [`Self::carried`] still
    /// counts) without its samples: what a checkpoint keeps of it for envs whose games cannot
    /// be restored, where a resume drops every carried sample anyway.
    pub fn without_samples(&self) -> Self {
        Self {
            obs: vec![],
            actions: vec![],
            logprob: vec![],
            reward: vec![],
            raw_reward: vec![],
            terminated: vec![],
            truncated: vec![],
            final_obs: vec![],
            step_index: vec![],
            masks: vec![],
            head: self.head.clone(),
            len: self.len.clone(),
            ..*self
        }
    }

    /// Appends an environment's action mask (Gymnasium's integers, nonzero = allowed) as the
    /// bytes the buffer and the policy take (1 = allowed).
    pub fn push_mask(out: &mut Vec<u8>, mask: &[i32]) {
        out.extend(mask.iter().map(|x| (*x != 0) as u8));
    }

    /// The same buffer keeping `mask_dim` action-mask bytes per sample.
    pub fn with_masks(mut self, mask_dim: usize) -> Self {
        self.mask_dim = mask_dim;
        self.masks = vec![0; self.horizon * self.num_envs * mask_dim];
        self
    }

    /// Flat index `[slot][env]` of env `env`'s logical step `t`.
    #[inline]
    pub fn cell(&self, env: usize, t: usize) -> usize {
        ((self.head[env] + t) % self.horizon) * self.num_envs + env
    }

    pub fn is_full(&self, env: usize) -> bool {
        self.len[env] == self.horizon
    }

    pub fn all_full(&self) -> bool {
        (0..self.num_envs).all(|e| self.is_full(e))
    }

    /// Which envs still need steps.
    pub fn needs_steps(&self) -> Vec<bool> {
        (0..self.num_envs).map(|e| !self.is_full(e)).collect()
    }

    pub fn push(&mut self, env: usize, s: Sample) {
        assert!(!self.is_full(env), "env {env}'s window is full");
        let c = self.cell(env, self.len[env]);
        let (d, a) = (self.obs_dim, self.act_dim);
        self.obs[c * d..(c + 1) * d].copy_from_slice(s.obs);
        self.actions[c * a..(c + 1) * a].copy_from_slice(s.action);
        self.logprob[c] = s.logprob;
        self.reward[c] = s.reward;
        self.raw_reward[c] = s.raw_reward;
        self.terminated[c] = s.terminated;
        self.truncated[c] = s.truncated;
        if s.terminated || s.truncated {
            self.final_obs[c * d..(c + 1) * d].copy_from_slice(s.final_obs);
        }
        self.step_index[c] = s.step_index;
        let m = self.mask_dim;
        if m > 0 {
            self.masks[c * m..(c + 1) * m].copy_from_slice(s.mask);
        }
        self.len[env] += 1;
    }

    /// Drops env `env`'s first `used` steps; the rest stay in place as the next window's start.
    pub fn consume(&mut self, env: usize, used: usize) {
        assert!(used <= self.len[env]);
        self.head[env] = (self.head[env] + used) % self.horizon;
        self.len[env] -= used;
    }

    /// Number of carried steps (over all envs).
    pub fn carried(&self) -> usize {
        self.len.iter().sum()
    }

    /// The final observations of every truncated sample (the states a time limit cut off,
    /// whose value the truncation bootstraps from), with their cells.
    pub fn final_observations(&self) -> (Vec<usize>, Vec<f32>) {
        let d = self.obs_dim;
        let cells: Vec<usize> = (0..self.truncated.len())
            .filter(|&c| self.truncated[c])
            .collect();
        let mut obs = Vec::with_capacity(cells.len() * d);
        for &c in &cells {
            obs.extend_from_slice(&self.final_obs[c * d..(c + 1) * d]);
        }
        (cells, obs)
    }

    /// The full windows in logical, time-major order (`[t][env]`, t from each env's window
    /// start), with V(s_{t+1}) chosen per step: the final observation's value at a truncation,
    /// the next sample's value inside the window, the current observation's after its end.
    /// `value` and `final_value` are per cell (as `obs` is stored), `bootstrap` per env.
    pub fn window(&self, value: &[f32], final_value: &[f32], bootstrap: &[f32]) -> RolloutWindow {
        let (n, horizon) = (self.num_envs, self.horizon);
        let len = n * horizon;
        let mut w = RolloutWindow {
            num_envs: n,
            horizon,
            cols: Columns::zeros(len),
            raw_reward: vec![0.0; len],
            step_index: vec![0; len],
        };
        for e in 0..n {
            for t in 0..horizon {
                let c = self.cell(e, t);
                let k = t * n + e;
                w.cols.reward[k] = self.reward[c];
                w.raw_reward[k] = self.raw_reward[c];
                w.cols.value[k] = value[c];
                w.cols.terminated[k] = self.terminated[c];
                w.cols.truncated[k] = self.truncated[c];
                w.step_index[k] = self.step_index[c];
                w.cols.next_value[k] = if self.truncated[c] {
                    final_value[c]
                } else if t + 1 < horizon {
                    value[self.cell(e, t + 1)]
                } else {
                    bootstrap[e]
                };
            }
        }
        w
    }

    /// The samples an update trains on: env by env, its first `used[env]` steps, with their
    /// advantages `adv` and values `value` (both time-major, as [`RolloutBuffer::window`]).
    pub fn train_batch(&self, used: &[usize], adv: &[f32], value: &[f32]) -> TrainBatch {
        let (n, d, a) = (self.num_envs, self.obs_dim, self.act_dim);
        let total: usize = used.iter().sum();
        let mut b = TrainBatch {
            obs: Vec::with_capacity(total * d),
            actions: Vec::with_capacity(total * a),
            old_logprob: Vec::with_capacity(total),
            advantages: Vec::with_capacity(total),
            returns: Vec::with_capacity(total),
            old_values: Vec::with_capacity(total),
            masks: Vec::with_capacity(total * self.mask_dim),
        };
        let m = self.mask_dim;
        for (e, &u) in used.iter().enumerate() {
            for t in 0..u {
                let c = self.cell(e, t);
                let k = t * n + e;
                b.obs.extend_from_slice(&self.obs[c * d..(c + 1) * d]);
                b.actions
                    .extend_from_slice(&self.actions[c * a..(c + 1) * a]);
                b.old_logprob.push(self.logprob[c]);
                b.advantages.push(adv[k]);
                b.returns.push(adv[k] + value[k]);
                b.old_values.push(value[k]);
                b.masks.extend_from_slice(&self.masks[c * m..(c + 1) * m]);
            }
        }
        b
    }

    /// A buffer of another horizon holding the newest `min(len, new_horizon)` steps of each
    /// env in the same order. Returns it and the number of carried steps that did not fit.
    pub fn resized(&self, new_horizon: usize) -> (Self, usize) {
        let mut out = Self::new(new_horizon, self.num_envs, self.obs_dim, self.act_dim)
            .with_masks(self.mask_dim);
        let mut dropped = 0;
        for e in 0..self.num_envs {
            let keep = self.len[e].min(new_horizon);
            dropped += self.len[e] - keep;
            for t in self.len[e] - keep..self.len[e] {
                let c = self.cell(e, t);
                let (d, a, m) = (self.obs_dim, self.act_dim, self.mask_dim);
                out.push(
                    e,
                    Sample {
                        obs: &self.obs[c * d..(c + 1) * d],
                        action: &self.actions[c * a..(c + 1) * a],
                        logprob: self.logprob[c],
                        reward: self.reward[c],
                        raw_reward: self.raw_reward[c],
                        terminated: self.terminated[c],
                        truncated: self.truncated[c],
                        final_obs: &self.final_obs[c * d..(c + 1) * d],
                        step_index: self.step_index[c],
                        mask: &self.masks[c * m..(c + 1) * m],
                    },
                );
            }
        }
        (out, dropped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn push_n(b: &mut RolloutBuffer, env: usize, from: u64, n: usize) {
        for k in 0..n {
            let i = from + k as u64;
            let x = [i as f32];
            b.push(
                env,
                Sample {
                    obs: &x,
                    action: &x,
                    logprob: 0.0,
                    reward: i as f32,
                    raw_reward: i as f64,
                    terminated: false,
                    truncated: false,
                    final_obs: &x,
                    step_index: i,
                    mask: &[],
                },
            );
        }
    }

    fn window(b: &RolloutBuffer, env: usize) -> Vec<u64> {
        (0..b.len[env])
            .map(|t| b.step_index[b.cell(env, t)])
            .collect()
    }

    #[test]
    fn carried_tail_stays_in_place_and_new_steps_follow_it() {
        let mut b = RolloutBuffer::new(4, 2, 1, 1);
        push_n(&mut b, 0, 0, 4);
        push_n(&mut b, 1, 100, 4);
        assert!(b.all_full());
        let slot_of_step2 = b.cell(0, 2);
        // Env 0 trains on 2 steps, env 1 on 3 (an episode ended at its relative index 2).
        b.consume(0, 2);
        b.consume(1, 3);
        assert_eq!(window(&b, 0), [2, 3]);
        assert_eq!(window(&b, 1), [103]);
        assert_eq!(
            b.cell(0, 0),
            slot_of_step2,
            "the carried sample was not moved"
        );
        assert_eq!(b.needs_steps(), [true, true]);
        push_n(&mut b, 0, 4, 2);
        push_n(&mut b, 1, 104, 3);
        assert_eq!(window(&b, 0), [2, 3, 4, 5]);
        assert_eq!(window(&b, 1), [103, 104, 105, 106]);
        // Wrapping around the ring more than once keeps the order.
        for round in 0..5u64 {
            b.consume(0, 3);
            push_n(&mut b, 0, 6 + round * 3, 3);
        }
        assert_eq!(window(&b, 0), [17, 18, 19, 20]);
    }

    #[test]
    fn resizing_keeps_the_newest_steps_in_order() {
        let mut b = RolloutBuffer::new(4, 1, 1, 1);
        push_n(&mut b, 0, 0, 4);
        b.consume(0, 1);
        let (small, dropped) = b.resized(2);
        assert_eq!((window(&small, 0), dropped), (vec![2, 3], 1));
        let (big, dropped) = b.resized(8);
        assert_eq!((window(&big, 0), dropped), (vec![1, 2, 3], 0));
        assert_eq!(big.needs_steps(), [true]);
    }
}
