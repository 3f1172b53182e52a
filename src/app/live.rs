//! What the notebook shows, folded from the trainer's events: the latest rollout, bias
//! statistics, learning curves (bounded, older points thinned), acknowledgements.

use crate::events::{Ack, BiasReport, Event, IterationMetrics, RolloutEvent};
use crate::gae::BiasSummary;
use std::collections::{BTreeMap, VecDeque};

/// A time series that keeps at most `cap` points: when full, every other point of the older
/// half is dropped, so the whole run stays visible at a coarser resolution.
#[derive(Debug, Clone)]
pub struct Series {
    pub points: Vec<[f64; 2]>,
    cap: usize,
}

impl Series {
    pub fn new(cap: usize) -> Self {
        Self {
            points: Vec::new(),
            cap: cap.max(8),
        }
    }

    pub fn push(&mut self, x: f64, y: f64) {
        if !y.is_finite() {
            return;
        }
        if self.points.len() >= self.cap {
            let half = self.points.len() / 2;
            let old: Vec<[f64; 2]> = self.points[..half].iter().step_by(2).copied().collect();
            let recent = self.points.split_off(half);
            self.points = old;
            self.points.extend(recent);
        }
        self.points.push([x, y]);
    }

    pub fn last(&self) -> Option<f64> {
        self.points.last().map(|p| p[1])
    }
}

/// Learning curves by name, over the global step.
pub const CURVES: [&str; 8] = [
    "episode return",
    "policy loss",
    "value loss",
    "entropy",
    "approx KL",
    "clip fraction",
    "explained variance",
    "steps/s",
];

pub struct LiveState {
    pub latest: Option<Box<RolloutEvent>>,
    /// Full-episode GAE of env 0's steps (by global step index), filled in as episodes end.
    pub full_by_step: BTreeMap<u64, f32>,
    /// The run's bias over its recent windows (the trainer's tracker), once measured.
    pub bias: Option<BiasSummary>,
    /// The whole last bias report (latest window, recent windows, the `auto` rule's choice).
    pub bias_report: Option<BiasReport>,
    pub curves: BTreeMap<&'static str, Series>,
    pub last_metrics: Option<Box<IterationMetrics>>,
    pub acks: BTreeMap<u64, Ack>,
    pub last_frame: Option<crate::env::RenderState>,
    pub warnings: VecDeque<String>,
    pub failed: Option<String>,
    pub finished: bool,
    pub episodes: u64,
    pub global_step: u64,
    pub recent_returns: VecDeque<f64>,
}

impl Default for LiveState {
    fn default() -> Self {
        Self::new()
    }
}

impl LiveState {
    pub fn new() -> Self {
        Self {
            latest: None,
            full_by_step: BTreeMap::new(),
            bias: None,
            bias_report: None,
            curves: CURVES.iter().map(|c| (*c, Series::new(2000))).collect(),
            last_metrics: None,
            acks: BTreeMap::new(),
            last_frame: None,
            warnings: VecDeque::new(),
            failed: None,
            finished: false,
            episodes: 0,
            global_step: 0,
            recent_returns: VecDeque::new(),
        }
    }

    /// Mean return of the last 20 episodes.
    pub fn mean_return_last20(&self) -> Option<f64> {
        (!self.recent_returns.is_empty())
            .then(|| self.recent_returns.iter().sum::<f64>() / self.recent_returns.len() as f64)
    }

    pub fn apply(&mut self, events: Vec<Event>) {
        for e in events {
            self.apply_one(e);
        }
    }

    fn apply_one(&mut self, e: Event) {
        match e {
            Event::Rollout(r) => {
                for s in &r.env0_bias {
                    self.full_by_step.insert(s.step, s.full_advantage);
                }
                // Keep the full estimates of the last few windows only.
                let keep_from = r
                    .step_index
                    .first()
                    .copied()
                    .unwrap_or(0)
                    .saturating_sub(4 * (r.horizon * r.num_envs) as u64);
                self.full_by_step = self.full_by_step.split_off(&keep_from);
                self.global_step = self.global_step.max(r.global_step);
                self.latest = Some(r);
            }
            Event::Iteration(m) => {
                let x = m.global_step as f64;
                let c = &mut self.curves;
                let mut put = |k: &str, y: f64| {
                    if let Some(s) = c.get_mut(k) {
                        s.push(x, y);
                    }
                };
                put("policy loss", m.policy_loss as f64);
                put("value loss", m.value_loss as f64);
                put("entropy", m.entropy as f64);
                put("approx KL", m.approx_kl as f64);
                put("clip fraction", m.clip_fraction as f64);
                put("explained variance", m.explained_variance as f64);
                put("steps/s", m.sps);
                if m.bias.recent.count > 0 {
                    self.bias = Some(m.bias.recent.clone());
                }
                self.bias_report = Some(m.bias.clone());
                self.global_step = self.global_step.max(m.global_step);
                self.last_metrics = Some(m);
            }
            Event::Episode(ep) => {
                self.episodes += 1;
                self.recent_returns.push_back(ep.episode_return);
                while self.recent_returns.len() > 20 {
                    self.recent_returns.pop_front();
                }
                if let Some(s) = self.curves.get_mut("episode return") {
                    s.push(ep.global_step as f64, ep.episode_return);
                }
            }
            Event::Ack(a) => {
                self.acks.insert(a.id, a);
                while self.acks.len() > 200 {
                    self.acks.pop_first();
                }
            }
            Event::Frame { state, .. } => self.last_frame = Some(state),
            Event::Warning(w) => {
                self.warnings.push_back(w);
                while self.warnings.len() > 5 {
                    self.warnings.pop_front();
                }
            }
            Event::Failed(f) => self.failed = Some(f),
            Event::Finished => self.finished = true,
            Event::Checkpoint { path, .. } => {
                let msg = match path {
                    Some(p) => format!("checkpoint written to {p}"),
                    None => "checkpoint ready".to_string(),
                };
                self.warnings.push_back(msg);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Series;

    #[test]
    fn series_stays_bounded_and_keeps_the_latest_points() {
        let mut s = Series::new(100);
        for i in 0..10_000 {
            s.push(i as f64, i as f64);
        }
        assert!(s.points.len() <= 100);
        assert_eq!(s.last(), Some(9999.0));
        assert_eq!(s.points[0][0], 0.0);
        assert!(s.points.windows(2).all(|w| w[0][0] < w[1][0]));
        s.push(1.0, f64::NAN);
        assert_eq!(s.last(), Some(9999.0));
    }
}
