//! [`MicroRtsGame`]: one game (one seat, or two for self-play) as an [`Env`].

use super::*;
use crate::env::{Action, Env, EnvError, EnvSnapshot, EnvSpec, RenderState, Transition};

/// One microRTS game as an [`Env`] (what `env::make("MicroRTS-<map>-vs-<Bot>")` builds), so
/// [`crate::env::VecEnv`] can step games one at a time, as Algorithm 1 needs when the windows
/// of the envs drift apart. Each game has its own engine client and shared buffers.
///
/// Differences from the other envs, all from the engine: the seed is ignored (games are
/// deterministic given the bots; RandomBiasedAI draws from Java's own generator); a finished
/// game is restarted by the engine inside the step, so the observation after a done step is
/// the next game's first and the reset that follows restarts it once more (same position);
/// a game cannot be saved or restored ([`Env::restore`] is refused, [`Env::restores_state`] is
/// false: a resumed run starts fresh games and drops the ones in progress).
pub struct MicroRtsGame {
    inner: MicroRtsVecEnv,
    spec: EnvSpec,
    actions: Vec<i32>,
}

impl MicroRtsGame {
    /// `config` with exactly one opponent: one game against a bot, or one self-play game
    /// ([`Bot::SelfPlay`]: two seats, player 0 and player 1).
    pub fn new(config: MicroRtsConfig) -> Result<Self, EnvError> {
        if config.opponents.len() != 1 {
            return Err(EnvError::Backend {
                env: config.id(),
                reason: format!(
                    "a MicroRtsGame is one game (one opponent), got {}",
                    config.opponents.len()
                ),
            });
        }
        let max_steps = config.max_steps;
        let inner = MicroRtsVecEnv::new(config)?;
        let (observation_space, action_space) = spaces(inner.height(), inner.width());
        let spec = EnvSpec {
            id: inner.id().to_string(),
            observation_space,
            action_space,
            dt: 1.0,
            max_episode_steps: Some(max_steps),
            reward_threshold: None,
            grid: Some([inner.height(), inner.width(), OBS_CHANNELS]),
        };
        let actions =
            vec![0; inner.num_envs() * inner.height() * inner.width() * ACTION_COMPONENTS.len()];
        Ok(MicroRtsGame {
            inner,
            spec,
            actions,
        })
    }

    /// The engine side (raw rewards of the last step, source cells, map size).
    pub fn game(&self) -> &MicroRtsVecEnv {
        &self.inner
    }

    /// The 6 raw rewards of the last step ([`REWARD_NAMES`]).
    pub fn raw_reward(&self) -> [f64; 6] {
        self.inner.raw_reward[0]
    }
}

impl MicroRtsGame {
    /// `obs`/`actions` of one seat's share of the engine's buffers.
    fn seat_len(&self) -> usize {
        self.inner.height() * self.inner.width()
    }

    fn transition(&self, seat: usize) -> Transition {
        Transition {
            reward: self.inner.reward[seat],
            terminated: self.inner.terminated[seat],
            truncated: self.inner.truncated[seat],
        }
    }

    /// Seat `seat`'s action into the engine's action buffer.
    fn put_action(&mut self, seat: usize, action: &Action) -> Result<(), EnvError> {
        let Action::MultiDiscrete(a) = *action else {
            return Err(EnvError::BadAction {
                env: self.spec.id.clone(),
                expected: self.spec.action_space.to_string(),
                got: format!("{action:?}").chars().take(60).collect(),
            });
        };
        crate::env::check_action(&self.spec, action)?;
        let k = self.seat_len() * ACTION_COMPONENTS.len();
        for (d, x) in self.actions[seat * k..(seat + 1) * k].iter_mut().zip(a) {
            *d = *x as i32;
        }
        Ok(())
    }
}

impl Env for MicroRtsGame {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Every seat's first observation (self-play: player 0's, then player 1's).
    fn reset(&mut self, _seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        obs.copy_from_slice(self.inner.reset()?);
        Ok(())
    }

    fn step(&mut self, action: Action, obs: &mut [f32]) -> Result<Transition, EnvError> {
        if self.seats() > 1 {
            return Err(EnvError::Backend {
                env: self.spec.id.clone(),
                reason: "a self-play game steps both players at once (Env::step_seats)".into(),
            });
        }
        self.put_action(0, &action)?;
        let s = self.inner.step(&self.actions)?;
        obs.copy_from_slice(s.obs);
        Ok(self.transition(0))
    }

    fn seats(&self) -> usize {
        self.inner.num_envs()
    }

    fn step_seats(
        &mut self,
        actions: &[Action],
        obs: &mut [f32],
        out: &mut Vec<Transition>,
    ) -> Result<(), EnvError> {
        let seats = self.seats();
        if actions.len() != seats {
            return Err(EnvError::BadAction {
                env: self.spec.id.clone(),
                expected: format!("one action per seat ({seats})"),
                got: format!("{} actions", actions.len()),
            });
        }
        for (seat, a) in actions.iter().enumerate() {
            self.put_action(seat, a)?;
        }
        let s = self.inner.step(&self.actions)?;
        obs.copy_from_slice(s.obs);
        out.clear();
        out.extend((0..seats).map(|seat| self.transition(seat)));
        Ok(())
    }

    fn action_mask(&self) -> Option<&[i32]> {
        self.seat_action_mask(0)
    }

    fn seat_action_mask(&self, seat: usize) -> Option<&[i32]> {
        let k = self.seat_len() * MASK_DIM;
        self.inner.mask().get(seat * k..(seat + 1) * k)
    }

    fn reward_terms(&self) -> Option<&[f64]> {
        self.seat_reward_terms(0)
    }

    fn seat_reward_terms(&self, seat: usize) -> Option<&[f64]> {
        self.inner.raw_reward.get(seat).map(|r| &r[..])
    }

    fn render_state(&self) -> Option<RenderState> {
        Some(board(
            self.inner.obs(),
            self.inner.width(),
            self.inner.height(),
        ))
    }

    fn reward_term_names(&self) -> &'static [&'static str] {
        &REWARD_NAMES
    }

    fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            state: Vec::new(),
            extra: Vec::new(),
            rng: [0; 4],
        }
    }

    fn restores_state(&self) -> bool {
        false
    }

    fn restore(&mut self, _snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        Err(EnvError::BadSnapshot {
            env: self.spec.id.clone(),
            reason: "a microRTS game cannot be restored (the Java engine exports no game \
                     state): a resumed run starts fresh games"
                .into(),
        })
    }
}
