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
    /// The first slot of each env (its seats are the next `seats()` slots), then the total.
    first_slot: Vec<usize>,
    spec: EnvSpec,
    obs_dim: usize,
    act_dim: usize,
    parallelism: Parallelism,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    /// Reward terms per slot (`max(terms, 1)` slots each, so the chunks are never empty).
    terms: Vec<f64>,
    term_names: &'static [&'static str],
}

/// What stepping one env gave: nothing (inactive), or one transition per seat.
enum Stepped {
    Idle,
    One(Transition),
    Seats(Vec<Transition>),
}

/// One slot's action values as the env's [`Action`]; a Discrete index must be a whole number.
fn to_action<'b>(
    act: &'b [f32],
    discrete: bool,
    multi: bool,
    spec: &EnvSpec,
) -> Result<Action<'b>, EnvError> {
    Ok(if discrete {
        let x = act[0];
        if !(x >= 0.0 && x.fract() == 0.0) {
            return Err(EnvError::BadAction {
                env: spec.id.clone(),
                expected: spec.action_space.to_string(),
                got: format!("action {x}"),
            });
        }
        Action::Discrete(x as usize)
    } else if multi {
        Action::MultiDiscrete(act)
    } else {
        Action::Continuous(act)
    })
}

/// `data` cut into one chunk per env: `width × seats` values each.
fn split_by<'a, T>(mut data: &'a mut [T], seats: &[usize], width: usize) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(seats.len());
    for &s in seats {
        let (head, rest) = data.split_at_mut(s * width);
        out.push(head);
        data = rest;
    }
    out
}

impl VecEnv {
    /// `n` slots of `gymnasium.make(id)`: n copies, or n / 2 games of a two-seat (self-play)
    /// env.
    pub fn make(id: &str, n: usize, parallelism: Parallelism) -> Result<Self, EnvError> {
        Self::make_with(id, n, parallelism, &super::EnvArgs::new())
    }

    /// `n` slots of `gymnasium.make(id, **args)` (copy i built with index i): copies are made
    /// until their seats fill the `n` slots.
    pub fn make_with(
        id: &str,
        n: usize,
        parallelism: Parallelism,
        args: &super::EnvArgs,
    ) -> Result<Self, EnvError> {
        let mut envs = Vec::new();
        let mut seats = 0;
        while seats < n {
            let env = super::make_with(id, args, envs.len())?;
            seats += env.seats();
            envs.push(env);
        }
        if seats != n {
            return Err(EnvError::Backend {
                env: id.to_string(),
                reason: format!(
                    "{n} envs do not fill whole games: the last game seats {} agents \
                     (self-play games seat two); give num_envs = {seats} or {}",
                    envs.last().map_or(1, |e| e.seats()),
                    seats - envs.last().map_or(1, |e| e.seats())
                ),
            });
        }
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
        let mut first_slot = Vec::with_capacity(envs.len() + 1);
        let mut n = 0;
        for e in &envs {
            first_slot.push(n);
            n += e.seats();
        }
        first_slot.push(n);
        let obs_dim = spec.observation_space.flat_dim();
        let act_dim = spec.action_space.flat_dim();
        let term_names = envs[0].reward_term_names();
        Ok(Self {
            envs,
            first_slot,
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
    /// Slots: the agents stepped together (one per env, two per self-play game).
    pub fn num_envs(&self) -> usize {
        self.first_slot[self.envs.len()]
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
    /// Slot `i`'s mask of valid action values now ([`Env::seat_action_mask`]; `None` for
    /// unmasked spaces). After an auto-reset it is the new episode's.
    pub fn action_mask(&self, i: usize) -> Option<&[i32]> {
        let (j, seat) = self.slot(i);
        self.envs[j].seat_action_mask(seat)
    }
    /// Slot `i`'s env and seat in it.
    pub fn slot(&self, i: usize) -> (usize, usize) {
        assert!(i < self.num_envs(), "slot {i} of {}", self.num_envs());
        let j = self.first_slot.partition_point(|&s| s <= i) - 1;
        (j, i - self.first_slot[j])
    }
    /// The environments (fewer than the slots where a game seats several agents).
    pub fn envs(&self) -> &[Box<dyn Env>] {
        &self.envs
    }
    pub fn envs_mut(&mut self) -> &mut [Box<dyn Env>] {
        &mut self.envs
    }

    fn seats(&self) -> Vec<usize> {
        self.first_slot.windows(2).map(|w| w[1] - w[0]).collect()
    }

    /// Resets every copy; with `Some(seed)` copy i is seeded with `seed + i` (Gymnasium's
    /// vector envs do the same).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<&[f32], EnvError> {
        let seats = self.seats();
        let chunks = split_by(&mut self.obs, &seats, self.obs_dim);
        for (i, (env, obs)) in self.envs.iter_mut().zip(chunks).enumerate() {
            env.reset(seed.map(|s| s.wrapping_add(i as u64)), obs)?;
        }
        Ok(&self.obs)
    }

    /// Steps every slot whose `active` flag is set (all when `None`) with its action from
    /// `actions` (`num_envs × act_dim` values; a Discrete action is its index as f32).
    /// Inactive slots keep their state, observation and flags of the last step. The seats
    /// of one game are stepped together: all active or none.
    pub fn step(
        &mut self,
        actions: &[f32],
        active: Option<&[bool]>,
    ) -> Result<VecStep<'_>, EnvError> {
        let n = self.num_envs();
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
        let first_slot = &self.first_slot;
        let one = |j: usize,
                   env: &mut Box<dyn Env>,
                   obs: &mut [f32],
                   fin: &mut [f32],
                   terms: &mut [f64]|
         -> Result<Stepped, EnvError> {
            let (s0, s1) = (first_slot[j], first_slot[j + 1]);
            if let Some(m) = active {
                let on = m[s0..s1].iter().filter(|x| **x).count();
                if on == 0 {
                    return Ok(Stepped::Idle);
                }
                if on != s1 - s0 {
                    return Err(EnvError::Backend {
                        env: env.spec().id.clone(),
                        reason: format!(
                            "slots {s0}..{s1} are the seats of one game: step them together"
                        ),
                    });
                }
            }
            let action = |i: usize, spec: &EnvSpec| {
                to_action(&actions[i * a..(i + 1) * a], discrete, multi, spec)
            };
            if s1 - s0 == 1 {
                let act = action(s0, env.spec())?;
                let t = env.step(act, obs)?;
                if k > 0
                    && let Some(x) = env.reward_terms()
                {
                    terms[..k].copy_from_slice(&x[..k]);
                }
                if t.done() {
                    fin.copy_from_slice(obs);
                    env.reset(None, obs)?;
                }
                return Ok(Stepped::One(t));
            }
            let acts = (s0..s1)
                .map(|i| action(i, env.spec()))
                .collect::<Result<Vec<_>, _>>()?;
            let mut out = Vec::with_capacity(s1 - s0);
            env.step_seats(&acts, obs, &mut out)?;
            if k > 0 {
                for (seat, t) in terms.chunks_mut(k).enumerate() {
                    if let Some(x) = env.seat_reward_terms(seat) {
                        t.copy_from_slice(&x[..k]);
                    }
                }
            }
            let done = out.iter().filter(|t| t.done()).count();
            if done == out.len() {
                fin.copy_from_slice(obs);
                env.reset(None, obs)?;
            } else if done > 0 {
                return Err(EnvError::Backend {
                    env: env.spec().id.clone(),
                    reason: "one seat's episode ended without the others'".into(),
                });
            }
            Ok(Stepped::Seats(out))
        };
        let kw = k.max(1);
        // Each env's rows of the observation, final-observation and reward-term buffers (one
        // row per seat; one seat per env but in self-play).
        let seats = self.seats();
        let obs = split_by(&mut self.obs, &seats, d);
        let fin = split_by(&mut self.final_obs, &seats, d);
        let terms = split_by(&mut self.terms, &seats, kw);
        let step_one = |(j, (((env, obs), fin), terms))| one(j, env, obs, fin, terms);
        let results: Vec<Result<Stepped, EnvError>> = match self.parallelism {
            #[cfg(not(target_arch = "wasm32"))]
            Parallelism::Threads => {
                use rayon::prelude::*;
                (self.envs.par_iter_mut().zip(obs).zip(fin).zip(terms))
                    .enumerate()
                    .map(step_one)
                    .collect()
            }
            _ => (self.envs.iter_mut().zip(obs).zip(fin).zip(terms))
                .enumerate()
                .map(step_one)
                .collect(),
        };
        for (j, r) in results.into_iter().enumerate() {
            let base = self.first_slot[j];
            let mut put = |i: usize, t: &Transition| {
                self.reward[i] = t.reward;
                self.terminated[i] = t.terminated;
                self.truncated[i] = t.truncated;
            };
            match r? {
                Stepped::Idle => {}
                Stepped::One(t) => put(base, &t),
                Stepped::Seats(ts) => {
                    for (s, t) in ts.iter().enumerate() {
                        put(base + s, t);
                    }
                }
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
