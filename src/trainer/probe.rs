//! The bias probe: the run's bias measurement for a PPO that is not pgae's (CleanRL's loop,
//! Stable-Baselines3, one's own), fed one rollout at a time as time-major arrays.
//!
//! It is the trainer's own machinery, not a copy: each rollout becomes the [`RolloutEvent`]
//! the trainer would have sent, [`BiasTracker`] turns finished episodes into B_t samples
//! (full-episode GAE over the recorded numbers against the advantages the caller's PPO used),
//! and the same [`BiasReport`] reaches the Rerun sink. Beside it the probe keeps what the
//! tracker does not: the per-position sums over every rollout, and the variance of Â_t by
//! position in the window over all used steps (paper Eq. 24: it grows with T − t).

use super::bias::BiasTracker;
use crate::events::{BiasReport, RolloutEvent};
use crate::gae::{
    self, BiasSummary, Bootstrap, GaeError, PositionStats, position_stats, summarize_stats,
};

/// The longest episode (steps) whose bias the probe computes; longer ones are counted in
/// `dropped_episodes`.
pub const PROBE_EPISODE_CAP: usize = 100_000;

/// One rollout in the trainer's layout: `T × N` time-major (`[t * N + env]`).
#[derive(Debug, Clone, Copy)]
pub struct ProbeRollout<'a> {
    pub num_envs: usize,
    pub reward: &'a [f32],
    pub value: &'a [f32],
    /// V(s_{t+1}) of each step's next state (at a time-limit truncation: of the final
    /// observation); ignored where the step terminated.
    pub next_value: &'a [f32],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
    /// Â_t as the caller's PPO computed and used it.
    pub advantage: &'a [f32],
    /// Steps of each env's window that were trained on (the rest carried into the next
    /// rollout, Algorithm 1); `None`: by pgae's rule for the probe's ε
    /// ([`gae::used_len`]: max(ε, last episode end + 1)).
    pub used: Option<&'a [usize]>,
}

/// What the probe measured so far.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeSummary {
    pub rollouts: u64,
    /// Used steps seen.
    pub steps: u64,
    /// B_t samples (used steps whose episode has ended).
    pub samples: u64,
    pub dropped_episodes: u64,
    /// Every rollout so far.
    pub overall: BiasSummary,
    /// The recent rollouts ([`super::recent_rollouts_for`]: what `pgae train` shows and `auto` reads).
    pub recent: BiasSummary,
    /// Var(Â_t) by position in the window, over every used step (Eq. 24).
    pub advantage_variance_by_position: Vec<Option<f64>>,
    pub advantage_mean_by_position: Vec<Option<f64>>,
    pub advantage_count_by_position: Vec<u64>,
}

/// Follows a foreign PPO's rollouts of fixed T and ε.
#[derive(Debug, Clone)]
pub struct BiasProbe {
    pub gamma: f32,
    pub gae_lambda: f32,
    pub horizon: usize,
    pub partial: usize,
    tracker: BiasTracker,
    iteration: u64,
    global_step: u64,
    samples: u64,
    steps: u64,
    all: Vec<PositionStats>,
    all_count: usize,
    all_abs: f64,
    all_sum: f64,
    /// Â_t by position over every used step (only the advantage sums are used).
    advantage: Vec<PositionStats>,
    num_envs: Option<usize>,
}

impl BiasProbe {
    /// `partial`: ε (1 ≤ ε ≤ T); ε = T is plain PPO.
    pub fn new(
        gamma: f32,
        gae_lambda: f32,
        horizon: usize,
        partial: usize,
    ) -> Result<Self, GaeError> {
        gae::GaeParams::new(gamma, gae_lambda, Bootstrap::Value)?;
        gae::validate_partial(horizon, partial)?;
        Ok(Self {
            gamma,
            gae_lambda,
            horizon,
            partial,
            tracker: BiasTracker::new(PROBE_EPISODE_CAP),
            iteration: 0,
            global_step: 0,
            samples: 0,
            steps: 0,
            all: vec![PositionStats::default(); horizon],
            all_count: 0,
            all_abs: 0.0,
            all_sum: 0.0,
            advantage: vec![PositionStats::default(); horizon],
            num_envs: None,
        })
    }

    fn gamma_lambda(&self) -> f64 {
        (self.gamma * self.gae_lambda) as f64
    }

    /// Consumes one rollout: checks it (lengths, finiteness, `used`), feeds the tracker and
    /// returns the trainer's events for it (what a Rerun sink logs).
    pub fn observe(&mut self, r: &ProbeRollout) -> Result<(RolloutEvent, BiasReport), GaeError> {
        let (t, n) = (self.horizon, r.num_envs);
        if n == 0 {
            return Err(GaeError::Envs(n));
        }
        let len = t * n;
        for (name, got) in [("reward", r.reward.len()), ("advantage", r.advantage.len())] {
            if got != len {
                return Err(GaeError::Length {
                    name,
                    got,
                    expected: len,
                });
            }
        }
        // The other columns' lengths and the finiteness of the numbers: the estimators' check.
        gae::Steps {
            reward: r.reward,
            value: r.value,
            next_value: r.next_value,
            terminated: r.terminated,
            truncated: r.truncated,
        }
        .validate()?;
        if let Some(index) = r.advantage.iter().position(|x| !x.is_finite()) {
            return Err(GaeError::NonFinite {
                name: "advantage",
                index,
                value: r.advantage[index],
            });
        }
        if let Some(prev) = self.num_envs
            && prev != n
        {
            return Err(GaeError::Length {
                name: "num_envs (columns)",
                got: n,
                expected: prev,
            });
        }
        self.num_envs = Some(n);
        let done = |k: usize| r.terminated[k] || r.truncated[k];
        let used: Vec<usize> = match r.used {
            Some(u) => {
                if u.len() != n {
                    return Err(GaeError::Length {
                        name: "used",
                        got: u.len(),
                        expected: n,
                    });
                }
                if let Some(&bad) = u.iter().find(|&&x| x > t) {
                    return Err(GaeError::Partial {
                        partial: bad,
                        horizon: t,
                    });
                }
                u.to_vec()
            }
            None => (0..n)
                .map(|e| gae::used_len((0..t).map(|s| done(s * n + e)), self.partial))
                .collect(),
        };
        self.iteration += 1;
        let base = self.global_step;
        let step_index: Vec<u64> = (0..len).map(|k| base + k as u64).collect();
        let mut ev = RolloutEvent {
            iteration: self.iteration,
            global_step: base,
            num_envs: n,
            horizon: t,
            partial: self.partial,
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            bootstrap: Bootstrap::Value,
            raw_reward: r.reward.iter().map(|&x| x as f64).collect(),
            reward: r.reward.to_vec(),
            value: r.value.to_vec(),
            next_value: r.next_value.to_vec(),
            terminated: r.terminated.to_vec(),
            truncated: r.truncated.to_vec(),
            advantage: r.advantage.to_vec(),
            used: used.clone(),
            step_index,
            env0_bias: vec![],
        };
        for (e, &u) in used.iter().enumerate() {
            for (p, m) in self.advantage.iter_mut().enumerate().take(u) {
                m.add_advantage(r.advantage[p * n + e] as f64);
            }
        }
        let used_steps: usize = used.iter().sum();
        self.steps += used_steps as u64;
        self.global_step += used_steps as u64;
        let samples = self.tracker.observe(&ev);
        self.samples += samples.len() as u64;
        for (a, b) in self.all.iter_mut().zip(position_stats(&samples, t)) {
            a.merge(&b);
        }
        self.all_count += samples.len();
        self.all_abs += samples.iter().map(|s| s.bias.abs() as f64).sum::<f64>();
        self.all_sum += samples.iter().map(|s| s.bias as f64).sum::<f64>();
        let (latest, recent) = self.tracker.record(&samples, t, self.gamma_lambda());
        ev.env0_bias = samples.into_iter().filter(|s| s.env == 0).collect();
        let report = BiasReport {
            latest,
            recent,
            recent_rollouts: self.tracker.recent_rollouts(),
            dropped_episodes: self.tracker.dropped_episodes,
            auto: None,
        };
        Ok((ev, report))
    }

    pub fn summary(&self) -> ProbeSummary {
        let mut overall = summarize_stats(&self.all, &[], self.gamma_lambda());
        overall.count = self.all_count;
        if self.all_count > 0 {
            overall.mean_abs_bias = self.all_abs / self.all_count as f64;
            overall.mean_bias = self.all_sum / self.all_count as f64;
        }
        ProbeSummary {
            rollouts: self.iteration,
            steps: self.steps,
            samples: self.samples,
            dropped_episodes: self.tracker.dropped_episodes,
            overall,
            recent: self
                .tracker
                .recent_summary(self.horizon, self.gamma_lambda()),
            advantage_variance_by_position: self
                .advantage
                .iter()
                .map(PositionStats::advantage_variance)
                .collect(),
            advantage_mean_by_position: self
                .advantage
                .iter()
                .map(|m| (m.adv_n > 0).then(|| m.adv_sum / m.adv_n as f64))
                .collect(),
            advantage_count_by_position: self.advantage.iter().map(|m| m.adv_n).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One env, reward 1 per step, V = 0, episodes of 5 steps, T = 4: a naive full-episode
    /// GAE by hand against the probe's B_t.
    #[test]
    fn bias_against_a_naive_full_episode_gae() {
        let (g, l) = (0.9f32, 0.8f32);
        let mut p = BiasProbe::new(g, l, 4, 4).unwrap();
        // Steps 0..8: episode ends at step 4 (terminated), the next at step 9 (after data).
        let term: Vec<bool> = (0..8).map(|i| i == 4).collect();
        let r = [1.0f32; 8];
        let z = [0.0f32; 8];
        // The caller's truncated GAE per window of 4 (V = 0: Â_t = Σ (γλ)^k r over the window
        // up to the episode end).
        let trunc = |s: usize| -> Vec<f32> {
            (s..s + 4)
                .map(|t| {
                    let mut a = 0.0;
                    let mut c = 1.0;
                    for k in t..s + 4 {
                        a += c * 1.0;
                        if term[k] {
                            break;
                        }
                        c *= g * l;
                    }
                    a
                })
                .collect()
        };
        let f = [false; 4];
        for s in [0usize, 4] {
            let adv = trunc(s);
            p.observe(&ProbeRollout {
                num_envs: 1,
                reward: &r[s..s + 4],
                value: &z[s..s + 4],
                next_value: &z[s..s + 4],
                terminated: &term[s..s + 4],
                truncated: &f,
                advantage: &adv,
                used: None,
            })
            .unwrap();
        }
        // Episode 0..=4: full GAE at t is Σ_{k=t}^{4} (γλ)^{k−t}.
        let full =
            |t: usize| -> f64 { (t..=4).map(|k| ((g * l) as f64).powi((k - t) as i32)).sum() };
        let s = p.summary();
        assert_eq!(s.samples, 5);
        // Position 0 holds steps 0 and 4: B = 0 at step 4 (its own end), and at step 0 the
        // window 0..4 missed step 4.
        let b0 = full(0) - trunc(0)[0] as f64;
        let mean0 = s.overall.mean_by_position[0].unwrap();
        assert!((mean0 - b0 / 2.0).abs() < 1e-5, "{mean0} vs {}", b0 / 2.0);
        let b3 = full(3) - trunc(0)[3] as f64;
        assert!((s.overall.mean_by_position[3].unwrap() - b3).abs() < 1e-5);
        // Var(Â) at position 0 over the two windows' first steps.
        let (a, b) = (trunc(0)[0] as f64, trunc(4)[0] as f64);
        let m = (a + b) / 2.0;
        let var = (a - m).powi(2) + (b - m).powi(2);
        assert!((s.advantage_variance_by_position[0].unwrap() - var).abs() < 1e-9);
        // The tracker's own sums (what `pgae train` logs and writes in bias.json) agree.
        let tracked = s.recent.advantage_var_by_position[0].unwrap();
        assert!((tracked - var).abs() < 1e-9, "{tracked} vs {var}");
        assert_eq!(s.recent.advantage_var_by_position.len(), 4);
    }

    #[test]
    fn bad_rollouts_are_refused_with_their_name() {
        let mut p = BiasProbe::new(0.99, 0.95, 2, 2).unwrap();
        let x = [0.0f32, f32::NAN];
        let f = [false; 2];
        let e = p
            .observe(&ProbeRollout {
                num_envs: 1,
                reward: &[0.0; 2],
                value: &x,
                next_value: &[0.0; 2],
                terminated: &f,
                truncated: &f,
                advantage: &[0.0; 2],
                used: None,
            })
            .unwrap_err();
        assert!(e.to_string().contains("`value` at step 1"), "{e}");
        assert!(BiasProbe::new(0.99, 0.95, 4, 5).is_err());
        assert!(BiasProbe::new(1.5, 0.95, 4, 4).is_err());
    }
}
