//! SparseChain-v0: pgae's long-horizon, sparse-reward task, small enough for the browser.
//!
//! A chain of 40 cells, the agent starts in cell 0 and the goal is cell 39. Actions:
//! `0` = left, `1` = right. Each step the move succeeds with probability 1/4 (the agent is
//! slow, so even the best policy needs about 156 steps), otherwise the agent stays. Walls
//! at both ends. Reward: 1 on reaching the goal (terminated), 0 otherwise; time limit
//! 10 000 steps. A random policy needs about 6 000 steps on average, so early episodes span
//! dozens of rollout windows and the only reward is thousands of steps away from most
//! samples: the truncated GAE of a window that does not see the goal is pure bootstrap,
//! which is where partial GAE's bias argument (microRTS in the paper) bites.
//!
//! Observation: `[x / 39]` in [0, 1]. Use a long discount (γ = 0.999): the optimal return
//! from the start is then about 0.999^156 ≈ 0.86.

use super::{Seeding, not_reset};
use crate::env::{
    Action, Env, EnvError, EnvSnapshot, EnvSpec, RenderState, Space, Transition, check_action,
    snapshot_len_check,
};

pub const CHAIN_LEN: usize = 40;
pub const MOVE_PROBABILITY: f64 = 0.25;

pub struct SparseChain {
    spec: EnvSpec,
    position: Option<usize>,
    seeding: Seeding,
}

impl Default for SparseChain {
    fn default() -> Self {
        Self::new()
    }
}

impl SparseChain {
    pub fn new() -> Self {
        Self {
            spec: EnvSpec {
                id: "SparseChain-v0".into(),
                observation_space: Space::Box {
                    low: vec![0.0],
                    high: vec![1.0],
                },
                action_space: Space::Discrete(2),
                dt: 1.0,
                max_episode_steps: Some(10_000),
                reward_threshold: Some(1.0),
                grid: None,
            },
            position: None,
            seeding: Seeding::default(),
        }
    }

    fn write_obs(&self, obs: &mut [f32]) {
        obs[0] = self.position.expect("reset") as f32 / (CHAIN_LEN - 1) as f32;
    }
}

impl Env for SparseChain {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.seeding.reseed(seed);
        self.position = Some(0);
        self.write_obs(obs);
        Ok(())
    }

    fn step(&mut self, action: Action, obs: &mut [f32]) -> Result<Transition, EnvError> {
        check_action(&self.spec, &action)?;
        let mut x = self.position.ok_or_else(|| not_reset(&self.spec.id))?;
        if self.seeding.rng.random() < MOVE_PROBABILITY {
            x = match action {
                Action::Discrete(1) => (x + 1).min(CHAIN_LEN - 1),
                _ => x.saturating_sub(1),
            };
        }
        self.position = Some(x);
        let terminated = x == CHAIN_LEN - 1;
        self.write_obs(obs);
        Ok(Transition {
            reward: if terminated { 1.0 } else { 0.0 },
            terminated,
            truncated: false,
        })
    }

    fn render_state(&self) -> Option<RenderState> {
        self.position.map(|position| RenderState::Chain {
            position,
            len: CHAIN_LEN,
        })
    }

    fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            state: vec![],
            extra: vec![self.position.map(|p| p as i64).unwrap_or(-1)],
            rng: self.seeding.rng.to_words(),
        }
    }

    fn restore(&mut self, s: &EnvSnapshot) -> Result<(), EnvError> {
        snapshot_len_check(&self.spec, s, 0, 1)?;
        if s.extra[0] >= CHAIN_LEN as i64 {
            return Err(EnvError::BadSnapshot {
                env: self.spec.id.clone(),
                reason: format!("position {} is off the chain", s.extra[0]),
            });
        }
        self.position = (s.extra[0] >= 0).then_some(s.extra[0] as usize);
        self.seeding.rng = crate::env::np_random::Pcg64::from_words(s.rng);
        Ok(())
    }
}
