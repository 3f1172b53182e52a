//! The run's bias tracker (one per run, owned by the trainer).
//!
//! The trainer reports, per rollout, the truncated advantage of every step at the moment it
//! is used. [`BiasTracker`] keeps, per env, the used steps of every unfinished episode (reward,
//! value as recorded, next value, flags, and Â^T). When an episode ends it computes the
//! episode's full GAE with [`crate::gae::full_gae`] over those same recorded numbers and yields
//! B_t = Â^D_t − Â^T_t for each of its steps, with the step's position in its window.
//!
//! Memory is bounded: an episode longer than `cap` steps is dropped from the statistics (and
//! counted). A gap in the rollouts drops the episodes in flight (counted when they end).

use crate::events::RolloutEvent;
use crate::gae::{
    self, BiasSample, BiasSummary, Bootstrap, GaeParams, PositionStats, Steps, position_stats,
    summarize_stats,
};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct EpisodeRecord {
    reward: Vec<f32>,
    value: Vec<f32>,
    next_value: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    meta: Vec<(u64, usize, usize, bool, f32)>,
    /// The episode outgrew the cap or has a hole: ignore its steps until it ends.
    skip: bool,
}

impl EpisodeRecord {
    fn clear(&mut self) {
        *self = EpisodeRecord::default();
    }
}

/// Follows the rollouts of a run and yields bias samples as episodes end; keeps the
/// per-position sums of the last [`recent_rollouts_for`] rollouts of the current T.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BiasTracker {
    cap: usize,
    envs: Vec<EpisodeRecord>,
    last_iteration: Option<u64>,
    /// Episodes dropped from the statistics (too long, or cut by a gap in the events).
    pub dropped_episodes: u64,
    recent: VecDeque<Vec<PositionStats>>,
    /// The used advantages of the last observed rollout by position (Eq. 24), added to the
    /// next `record`'s sums.
    #[serde(default)]
    pending_advantages: Vec<PositionStats>,
}

/// Rollouts the recent bias estimate spans with 4 or more envs.
pub const RECENT_ROLLOUTS: usize = 10;

/// Rollouts the recent estimate spans with `num_envs` envs: at least [`RECENT_ROLLOUTS`], and
/// enough that a position can gather twice [`crate::gae::AUTO_MIN_SAMPLES`] samples (one env gives
/// a position at most one sample whose episode went on past its window per rollout): 32 with
/// one env, 16 with two. Without it `--partial auto` stayed at ε = T with one env (its rule
/// waits for 16 samples at some position), as CleanRL's N = 1 runs have.
pub fn recent_rollouts_for(num_envs: usize) -> usize {
    RECENT_ROLLOUTS.max((2 * crate::gae::AUTO_MIN_SAMPLES as usize).div_ceil(num_envs.max(1)))
}

impl BiasTracker {
    /// `cap`: the longest episode (in steps) whose bias is computed.
    pub fn new(cap: usize) -> Self {
        Self {
            cap: cap.max(1),
            envs: vec![],
            last_iteration: None,
            dropped_episodes: 0,
            recent: VecDeque::new(),
            pending_advantages: vec![],
        }
    }

    /// Adds the samples of one rollout of windows of length `horizon` to the recent sums
    /// (a new T starts them afresh) and returns the summary of this rollout and of the
    /// recent ones.
    pub fn record(
        &mut self,
        samples: &[BiasSample],
        horizon: usize,
        gamma_lambda: f64,
    ) -> (BiasSummary, BiasSummary) {
        if self.recent.front().is_some_and(|r| r.len() != horizon) {
            self.recent.clear();
        }
        let mut stats = position_stats(samples, horizon);
        if self.pending_advantages.len() == horizon {
            for (s, a) in stats.iter_mut().zip(self.pending_advantages.drain(..)) {
                s.merge(&a);
            }
        }
        self.pending_advantages.clear();
        let latest = summarize_stats(&stats, samples, gamma_lambda);
        self.recent.push_back(stats);
        while self.recent.len() > recent_rollouts_for(self.envs.len()) {
            self.recent.pop_front();
        }
        (latest, self.recent_summary(horizon, gamma_lambda))
    }

    /// The summary of the recent rollouts of windows of length `horizon` (empty if none).
    pub fn recent_summary(&self, horizon: usize, gamma_lambda: f64) -> BiasSummary {
        let mut sum = vec![PositionStats::default(); horizon];
        for r in self.recent.iter().filter(|r| r.len() == horizon) {
            for (a, b) in sum.iter_mut().zip(r) {
                a.merge(b);
            }
        }
        BiasSummary::from_stats(&sum, gamma_lambda)
    }

    /// Forgets every env's episode in flight (the games restarted: a resumed microRTS run);
    /// the next rollout starts new episodes. The recent sums stay.
    pub fn drop_episodes_in_flight(&mut self) {
        for e in &mut self.envs {
            e.clear();
        }
    }

    /// Rollouts in the recent estimate.
    pub fn recent_rollouts(&self) -> usize {
        self.recent.len()
    }

    /// Consumes one rollout; returns the samples of every episode it completed.
    pub fn observe(&mut self, r: &RolloutEvent) -> Vec<BiasSample> {
        let n = r.num_envs;
        if self.envs.len() != n {
            self.envs = vec![EpisodeRecord::default(); n];
        }
        if let Some(last) = self.last_iteration
            && r.iteration != last + 1
        {
            // A rollout went missing: the episodes in flight have a hole. Skip each env's
            // current episode up to its end (counted there).
            for e in &mut self.envs {
                e.clear();
                e.skip = true;
            }
        }
        self.last_iteration = Some(r.iteration);
        let params = GaeParams {
            gamma: r.gamma,
            gae_lambda: r.gae_lambda,
            bootstrap: Bootstrap::Value,
        };
        let mut adv = vec![PositionStats::default(); r.horizon];
        for env in 0..n {
            for (t, a) in adv.iter_mut().enumerate().take(r.used[env]) {
                a.add_advantage(r.advantage[t * n + env] as f64);
            }
        }
        self.pending_advantages = adv;
        let mut out = vec![];
        for env in 0..n {
            let used = r.used[env];
            // Position of the first episode end at or after each step, inside the window.
            let done = |t: usize| r.terminated[t * n + env] || r.truncated[t * n + env];
            let mut next_end = vec![false; used];
            let mut seen = false;
            for t in (0..r.horizon).rev() {
                seen |= done(t);
                if t < used {
                    next_end[t] = seen;
                }
            }
            for t in 0..used {
                let k = t * n + env;
                let rec = &mut self.envs[env];
                if !rec.skip {
                    rec.reward.push(r.reward[k]);
                    rec.value.push(r.value[k]);
                    rec.next_value.push(r.next_value[k]);
                    rec.terminated.push(r.terminated[k]);
                    rec.truncated.push(r.truncated[k]);
                    rec.meta
                        .push((r.step_index[k], t, r.horizon, next_end[t], r.advantage[k]));
                    if rec.reward.len() > self.cap {
                        rec.clear();
                        rec.skip = true;
                    }
                }
                if done(t) {
                    let rec = std::mem::take(&mut self.envs[env]);
                    if rec.skip {
                        self.dropped_episodes += 1;
                    } else {
                        out.extend(Self::finish(env, &rec, &params));
                    }
                }
            }
        }
        out
    }

    fn finish(env: usize, rec: &EpisodeRecord, params: &GaeParams) -> Vec<BiasSample> {
        let steps = Steps {
            reward: &rec.reward,
            value: &rec.value,
            next_value: &rec.next_value,
            terminated: &rec.terminated,
            truncated: &rec.truncated,
        };
        let Ok(full) = gae::full_gae(params, &steps) else {
            return vec![];
        };
        rec.meta
            .iter()
            .zip(full)
            .filter_map(|(&(step, position, horizon, ended_in_window, adv), full)| {
                full.map(|f| BiasSample {
                    env,
                    step,
                    position,
                    horizon,
                    ended_in_window,
                    truncated_advantage: adv,
                    full_advantage: f,
                    bias: f - adv,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn few_envs_keep_enough_rollouts_for_the_auto_rule() {
        assert_eq!(recent_rollouts_for(1), 32);
        assert_eq!(recent_rollouts_for(2), 16);
        assert_eq!(recent_rollouts_for(3), 11);
        assert_eq!(recent_rollouts_for(8), RECENT_ROLLOUTS);
        assert_eq!(recent_rollouts_for(0), 32);
    }
}
