//! The deterministic policy on fresh environments (`pgae eval`).

use super::{TrainError, Trainer};
use crate::env::{Action, Space};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

impl Trainer {
    /// Runs the deterministic policy (argmax / mean action, observation statistics frozen)
    /// for `episodes` episodes on a fresh copy of the environment seeded with `seed`, `seed+1`, …
    /// Returns (return, length) per episode.
    pub fn evaluate(&self, episodes: usize, seed: u64) -> Result<Vec<(f64, usize)>, TrainError> {
        let mut env = crate::env::make(&self.run_config().env_id)?;
        let d = self.envs.obs_dim();
        let mut raw = vec![0.0f32; d];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(episodes);
        for k in 0..episodes {
            env.reset(Some(seed + k as u64), &mut raw)?;
            let (mut ret, mut len) = (0.0, 0);
            loop {
                let mut obs = raw.clone();
                self.state.obs_norm.apply(&mut obs);
                let (action, _) = self.agent.act(&obs, &mut rng, true);
                let action = self.action_for_env(&action);
                let a = match self.envs.spec().action_space {
                    Space::Discrete(_) | Space::MultiDiscrete(_) => {
                        Action::Discrete(action[0] as usize)
                    }
                    Space::Box { .. } => Action::Continuous(&action),
                };
                let tr = env.step(a, &mut raw)?;
                ret += tr.reward;
                len += 1;
                if tr.done() {
                    break;
                }
            }
            out.push((ret, len));
        }
        Ok(out)
    }
}
