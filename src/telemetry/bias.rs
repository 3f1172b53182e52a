//! Measuring B_t while training.
//!
//! The trainer reports, per rollout, the truncated advantage of every step at the moment it
//! is used. [`BiasTracker`] keeps, per env, the used steps of every unfinished episode (reward,
//! value as recorded, next value, flags, and Â^T). When an episode ends it computes the
//! episode's full GAE with [`crate::gae::full_gae`] over those same recorded numbers and yields
//! B_t = Â^D_t − Â^T_t for each of its steps, with the step's position in its window.
//!
//! Memory is bounded: an episode longer than `cap` steps is dropped from the statistics (and
//! counted). A gap in the rollouts (a dropped event) drops the episodes in flight (counted
//! when they end).

use crate::gae::{self, Bootstrap, GaeParams, Steps};
use crate::trainer::RolloutEvent;
use serde::{Deserialize, Serialize};

/// One used step whose episode has ended: its bias is known.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BiasSample {
    pub env: usize,
    /// Global step index at which the sample was collected.
    pub step: u64,
    /// Position in its window (t − window start), 0-based.
    pub position: usize,
    /// T of the window it was used in; T − 1 − position steps lay ahead of it in the window.
    pub horizon: usize,
    /// Whether its episode ended inside its window (then Â^T saw the whole rest of the
    /// episode and B_t = 0 up to rounding).
    pub ended_in_window: bool,
    pub truncated_advantage: f32,
    pub full_advantage: f32,
    pub bias: f32,
}

#[derive(Debug, Clone, Default)]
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

/// Follows the rollouts of a run and yields bias samples as episodes end.
#[derive(Debug, Clone)]
pub struct BiasTracker {
    cap: usize,
    envs: Vec<EpisodeRecord>,
    last_iteration: Option<u64>,
    /// Episodes dropped from the statistics (too long, or cut by a gap in the events).
    pub dropped_episodes: u64,
}

impl BiasTracker {
    /// `cap`: the longest episode (in steps) whose bias is computed.
    pub fn new(cap: usize) -> Self {
        Self {
            cap: cap.max(1),
            envs: vec![],
            last_iteration: None,
            dropped_episodes: 0,
        }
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
            lambda: r.lambda,
            bootstrap: Bootstrap::Value,
        };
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

/// Per-iteration aggregate of the bias samples.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BiasSummary {
    pub count: usize,
    pub mean_abs_bias: f64,
    pub mean_bias: f64,
    /// Mean B_t by position in the window (0..T); `None` where no sample fell.
    pub mean_by_position: Vec<Option<f64>>,
    /// Mean |B_t| by position, over samples whose episode went on past their window.
    pub mean_abs_by_position: Vec<Option<f64>>,
    /// (γλ)^{T−1−p} · mean B at the last position: Eq. 19's curve.
    pub theory_by_position: Vec<Option<f64>>,
    /// The per-step decay of |B_t| towards the window's start fitted by least squares on
    /// log mean |B_t| (Eq. 19 predicts γλ).
    pub fitted_decay: Option<f64>,
    pub gamma_lambda: f64,
}

/// Aggregates samples of windows of length `horizon`.
pub fn summarize(samples: &[BiasSample], horizon: usize, gamma_lambda: f64) -> BiasSummary {
    let mut s = BiasSummary {
        gamma_lambda,
        ..Default::default()
    };
    let same: Vec<&BiasSample> = samples.iter().filter(|x| x.horizon == horizon).collect();
    s.count = samples.len();
    if samples.is_empty() {
        s.mean_by_position = vec![None; horizon];
        s.mean_abs_by_position = vec![None; horizon];
        s.theory_by_position = vec![None; horizon];
        return s;
    }
    s.mean_abs_bias =
        samples.iter().map(|x| x.bias.abs() as f64).sum::<f64>() / samples.len() as f64;
    s.mean_bias = samples.iter().map(|x| x.bias as f64).sum::<f64>() / samples.len() as f64;
    let mut sum = vec![0.0; horizon];
    let mut cnt = vec![0usize; horizon];
    let mut abs_sum = vec![0.0; horizon];
    let mut abs_cnt = vec![0usize; horizon];
    for x in &same {
        sum[x.position] += x.bias as f64;
        cnt[x.position] += 1;
        if !x.ended_in_window {
            abs_sum[x.position] += x.bias.abs() as f64;
            abs_cnt[x.position] += 1;
        }
    }
    let mean = |s: f64, c: usize| (c > 0).then(|| s / c as f64);
    s.mean_by_position = (0..horizon).map(|p| mean(sum[p], cnt[p])).collect();
    s.mean_abs_by_position = (0..horizon).map(|p| mean(abs_sum[p], abs_cnt[p])).collect();
    let last = s.mean_by_position.last().copied().flatten();
    s.theory_by_position = (0..horizon)
        .map(|p| last.map(|b| gamma_lambda.powi((horizon - 1 - p) as i32) * b))
        .collect();
    // log |B_p| = (T−1−p)·log ρ + c  ⇒  slope in p is −log ρ.
    let pts: Vec<(f64, f64)> = s
        .mean_abs_by_position
        .iter()
        .enumerate()
        .filter_map(|(p, m)| m.filter(|v| *v > 1e-12).map(|v| (p as f64, v.ln())))
        .collect();
    if pts.len() >= 2 {
        let n = pts.len() as f64;
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
        let sxx = pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        let sxy = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>();
        if sxx > 0.0 {
            s.fitted_decay = Some((-(sxy / sxx)).exp());
        }
    }
    s
}
