//! N copies of an environment stepped together, with same-step auto-reset (CleanRL/SB3
//! style): when a copy's episode ends, its final observation is kept in `final_obs` and
//! `obs` holds the first observation of its next episode.

use super::{Action, Env, EnvError, EnvSpec, Space, Transition};

/// How a [`VecEnv`] steps its copies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Parallelism {
    /// One after the other on the calling thread (always the case in the browser).
    #[default]
    Sequential,
    /// On rayon's thread pool, in chunks (natively; worth it when a step costs microseconds).
    Threads,
}

/// The result of one vectorized step; all slices have one entry (or `obs_dim` values) per env.
pub struct VecStep<'a> {
    pub obs: &'a [f32],
    /// The observation each env reached before its auto-reset (valid where `done`).
    pub final_obs: &'a [f32],
    pub reward: &'a [f64],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
    /// The raw reward terms of each env's step ([`Env::reward_terms`]): `terms` numbers per
    /// env, read before an auto-reset; empty for envs without terms.
    pub reward_terms: &'a [f64],
}

pub struct VecEnv {
    envs: Vec<Box<dyn Env>>,
    spec: EnvSpec,
    obs_dim: usize,
    act_dim: usize,
    parallelism: Parallelism,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    /// Reward terms per env (`max(terms, 1)` slots each, so the chunks are never empty).
    terms: Vec<f64>,
    term_names: &'static [&'static str],
}

impl VecEnv {
    /// `n` copies of `gymnasium.make(id)`.
    pub fn make(id: &str, n: usize, parallelism: Parallelism) -> Result<Self, EnvError> {
        Self::make_with(id, n, parallelism, &super::EnvArgs::new())
    }

    /// `n` copies of `gymnasium.make(id, **args)` (copy i built with index i).
    pub fn make_with(
        id: &str,
        n: usize,
        parallelism: Parallelism,
        args: &super::EnvArgs,
    ) -> Result<Self, EnvError> {
        let envs = (0..n)
            .map(|i| super::make_with(id, args, i))
            .collect::<Result<Vec<_>, _>>()?;
        Self::from_envs(envs, parallelism)
    }

    pub fn from_envs(envs: Vec<Box<dyn Env>>, parallelism: Parallelism) -> Result<Self, EnvError> {
        let spec = envs
            .first()
            .ok_or_else(|| EnvError::Backend {
                env: "VecEnv".into(),
                reason: "needs at least one environment".into(),
            })?
            .spec()
            .clone();
        let n = envs.len();
        let obs_dim = spec.observation_space.flat_dim();
        let act_dim = spec.action_space.flat_dim();
        let term_names = envs[0].reward_term_names();
        Ok(Self {
            envs,
            spec,
            obs_dim,
            act_dim,
            parallelism,
            obs: vec![0.0; n * obs_dim],
            final_obs: vec![0.0; n * obs_dim],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            terms: vec![0.0; n * term_names.len().max(1)],
            term_names,
        })
    }

    /// The names of the reward terms each step reports ([`Env::reward_term_names`]).
    pub fn reward_term_names(&self) -> &'static [&'static str] {
        self.term_names
    }

    /// Changes how the copies are stepped (results do not depend on it).
    pub fn set_parallelism(&mut self, p: Parallelism) {
        self.parallelism = p;
    }

    pub fn parallelism(&self) -> Parallelism {
        self.parallelism
    }

    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }
    /// Env `i`'s mask of valid action values now ([`Env::action_mask`]; `None` for unmasked
    /// spaces). After an auto-reset it is the new episode's.
    pub fn action_mask(&self, i: usize) -> Option<&[i32]> {
        self.envs[i].action_mask()
    }
    pub fn envs(&self) -> &[Box<dyn Env>] {
        &self.envs
    }
    pub fn envs_mut(&mut self) -> &mut [Box<dyn Env>] {
        &mut self.envs
    }

    /// Resets every copy; with `Some(seed)` copy i is seeded with `seed + i` (Gymnasium's
    /// vector envs do the same).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<&[f32], EnvError> {
        let d = self.obs_dim;
        for (i, (env, obs)) in self.envs.iter_mut().zip(self.obs.chunks_mut(d)).enumerate() {
            env.reset(seed.map(|s| s.wrapping_add(i as u64)), obs)?;
        }
        Ok(&self.obs)
    }

    /// Steps every copy whose `active` flag is set (all when `None`) with its action from
    /// `actions` (`num_envs × act_dim` values; a Discrete action is its index as f32).
    /// Inactive copies keep their state, observation and flags of the last step.
    pub fn step(
        &mut self,
        actions: &[f32],
        active: Option<&[bool]>,
    ) -> Result<VecStep<'_>, EnvError> {
        let n = self.envs.len();
        if actions.len() != n * self.act_dim {
            return Err(EnvError::BadAction {
                env: self.spec.id.clone(),
                expected: format!("{} actions of {} values", n, self.act_dim),
                got: format!("{} values", actions.len()),
            });
        }
        let (d, a) = (self.obs_dim, self.act_dim);
        let discrete = matches!(self.spec.action_space, Space::Discrete(_));
        let multi = matches!(self.spec.action_space, Space::MultiDiscrete(_));
        let k = self.term_names.len();
        let one = |i: usize,
                   env: &mut Box<dyn Env>,
                   obs: &mut [f32],
                   fin: &mut [f32],
                   terms: &mut [f64]|
         -> Result<Option<Transition>, EnvError> {
            if active.is_some_and(|m| !m[i]) {
                return Ok(None);
            }
            let act = &actions[i * a..(i + 1) * a];
            let action = if discrete {
                let x = act[0];
                if !(x >= 0.0 && x.fract() == 0.0) {
                    return Err(EnvError::BadAction {
                        env: env.spec().id.clone(),
                        expected: env.spec().action_space.to_string(),
                        got: format!("action {x}"),
                    });
                }
                Action::Discrete(x as usize)
            } else if multi {
                Action::MultiDiscrete(act)
            } else {
                Action::Continuous(act)
            };
            let t = env.step(action, obs)?;
            if k > 0
                && let Some(x) = env.reward_terms()
            {
                terms[..k].copy_from_slice(&x[..k]);
            }
            if t.done() {
                fin.copy_from_slice(obs);
                env.reset(None, obs)?;
            }
            Ok(Some(t))
        };
        let results: Vec<Result<Option<Transition>, EnvError>> = match self.parallelism {
            #[cfg(not(target_arch = "wasm32"))]
            Parallelism::Threads => {
                use rayon::prelude::*;
                self.envs
                    .par_iter_mut()
                    .zip(self.obs.par_chunks_mut(d))
                    .zip(self.final_obs.par_chunks_mut(d))
                    .zip(self.terms.par_chunks_mut(k.max(1)))
                    .enumerate()
                    .map(|(i, (((env, obs), fin), terms))| one(i, env, obs, fin, terms))
                    .collect()
            }
            _ => self
                .envs
                .iter_mut()
                .zip(self.obs.chunks_mut(d))
                .zip(self.final_obs.chunks_mut(d))
                .zip(self.terms.chunks_mut(k.max(1)))
                .enumerate()
                .map(|(i, (((env, obs), fin), terms))| one(i, env, obs, fin, terms))
                .collect(),
        };
        for (i, r) in results.into_iter().enumerate() {
            if let Some(t) = r? {
                self.reward[i] = t.reward;
                self.terminated[i] = t.terminated;
                self.truncated[i] = t.truncated;
            }
        }
        Ok(VecStep {
            obs: &self.obs,
            final_obs: &self.final_obs,
            reward: &self.reward,
            terminated: &self.terminated,
            truncated: &self.truncated,
            reward_terms: if k > 0 { &self.terms } else { &[] },
        })
    }
}
