//! Gymnasium's `TimeLimit`: `truncated = True` once `max_episode_steps` steps were taken
//! (also on the step that terminates, as Gymnasium does).

use super::{Action, Env, EnvError, EnvSnapshot, EnvSpec, RenderState, Transition};

pub struct TimeLimit {
    inner: Box<dyn Env>,
    max_episode_steps: usize,
    elapsed: usize,
}

impl TimeLimit {
    pub fn new(inner: Box<dyn Env>, max_episode_steps: usize) -> Self {
        Self {
            inner,
            max_episode_steps,
            elapsed: 0,
        }
    }

    /// Steps taken in the current episode.
    pub fn elapsed(&self) -> usize {
        self.elapsed
    }
}

impl Env for TimeLimit {
    fn spec(&self) -> &EnvSpec {
        self.inner.spec()
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.elapsed = 0;
        self.inner.reset(seed, obs)
    }

    fn step(&mut self, action: Action, obs: &mut [f32]) -> Result<Transition, EnvError> {
        let mut t = self.inner.step(action, obs)?;
        self.elapsed += 1;
        if self.elapsed >= self.max_episode_steps {
            t.truncated = true;
        }
        Ok(t)
    }

    fn render_state(&self) -> Option<RenderState> {
        self.inner.render_state()
    }

    fn action_mask(&self) -> Option<&[i32]> {
        self.inner.action_mask()
    }

    fn reward_terms(&self) -> Option<&[f64]> {
        self.inner.reward_terms()
    }

    fn reward_term_names(&self) -> &'static [&'static str] {
        self.inner.reward_term_names()
    }

    fn snapshot(&self) -> EnvSnapshot {
        let mut s = self.inner.snapshot();
        s.extra.push(self.elapsed as i64);
        s
    }

    fn restores_state(&self) -> bool {
        self.inner.restores_state()
    }

    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        let mut s = snapshot.clone();
        let elapsed = s.extra.pop().ok_or_else(|| EnvError::BadSnapshot {
            env: self.spec().id.clone(),
            reason: "missing the time-limit step counter".into(),
        })?;
        self.inner.restore(&s)?;
        self.elapsed = elapsed.max(0) as usize;
        Ok(())
    }
}
