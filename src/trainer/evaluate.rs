//! The trained policy on fresh environments (`pgae eval`).

use super::{TrainError, Trainer};
use crate::env::{Action, EnvArgs, Space};
use crate::events::Outcome;
use crate::ppo::RolloutBuffer;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One evaluation episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalEpisode {
    pub episode_return: f64,
    pub length: usize,
    /// Won, tied or lost, for envs with a `win_loss` reward term (microRTS).
    pub outcome: Option<Outcome>,
}

impl Trainer {
    /// Runs the deterministic policy (argmax / mean action, observation statistics frozen)
    /// for `episodes` episodes on a fresh copy of the environment seeded with `seed`, `seed+1`, …
    /// Returns (return, length) per episode.
    pub fn evaluate(&self, episodes: usize, seed: u64) -> Result<Vec<(f64, usize)>, TrainError> {
        let run = self.run_config();
        Ok(self
            .evaluate_on(&run.env_id, &run.env_args, episodes, seed, true)?
            .into_iter()
            .map(|e| (e.episode_return, e.length))
            .collect())
    }

    /// The policy on `episodes` episodes of `env_id` (built with `env_args`; it must have
    /// this run's spaces, e.g. another microRTS opponent on the same map), seeded `seed`,
    /// `seed+1`, …; `deterministic` takes the mode of every action distribution, otherwise
    /// actions are sampled (with a generator seeded from `seed`).
    pub fn evaluate_on(
        &self,
        env_id: &str,
        env_args: &EnvArgs,
        episodes: usize,
        seed: u64,
        deterministic: bool,
    ) -> Result<Vec<EvalEpisode>, TrainError> {
        let mut env = crate::env::make_with(env_id, env_args, 0)?;
        if env.seats() > 1 {
            return Err(TrainError::Config(format!(
                "{env_id} seats {} agents (self-play): evaluate the policy against bots \
                 instead (microRTS: `pgae eval --run R --vs WorkerRush,CoacAI`)",
                env.seats()
            )));
        }
        let (ours, theirs) = (self.envs.spec(), env.spec());
        if ours.observation_space.flat_dim() != theirs.observation_space.flat_dim()
            || ours.action_space != theirs.action_space
        {
            return Err(TrainError::Config(format!(
                "{env_id} has other spaces than {} (the run's): the policy cannot play it",
                ours.id
            )));
        }
        let d = self.envs.obs_dim();
        let win_loss = crate::env::win_loss_term(env.reward_term_names());
        let mut raw = vec![0.0f32; d];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(episodes);
        for k in 0..episodes {
            env.reset(Some(seed + k as u64), &mut raw)?;
            let (mut ret, mut len, mut wl) = (0.0, 0, 0.0);
            loop {
                let mut obs = raw.clone();
                self.state.obs_norm.apply(&mut obs);
                let mask: Option<Vec<u8>> = env.action_mask().map(|m| {
                    let mut out = Vec::with_capacity(m.len());
                    RolloutBuffer::push_mask(&mut out, m);
                    out
                });
                let (action, _) = self
                    .agent
                    .act(&obs, mask.as_deref(), &mut rng, deterministic);
                let action = self.action_for_env(&action);
                let a = match self.envs.spec().action_space {
                    Space::Discrete(_) => Action::Discrete(action[0] as usize),
                    Space::MultiDiscrete(_) => Action::MultiDiscrete(&action),
                    Space::Box { .. } => Action::Continuous(&action),
                };
                let tr = env.step(a, &mut raw)?;
                if let (Some(j), Some(t)) = (win_loss, env.reward_terms()) {
                    wl += t[j];
                }
                ret += tr.reward;
                len += 1;
                if tr.done() {
                    break;
                }
            }
            out.push(EvalEpisode {
                episode_return: ret,
                length: len,
                outcome: win_loss.map(|_| Outcome::from_win_loss(wl)),
            });
        }
        Ok(out)
    }
}
