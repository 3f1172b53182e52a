//! CartPole-v1, ported from Gymnasium 1.4.0 `cartpole.py` (float64 state, float32 observation).

use super::{Seeding, not_reset};
use crate::env::{
    Action, Env, EnvError, EnvSnapshot, EnvSpec, RenderState, Space, Transition, check_action,
    snapshot_len_check,
};

const GRAVITY: f64 = 9.8;
const MASSCART: f64 = 1.0;
const MASSPOLE: f64 = 0.1;
const LENGTH: f64 = 0.5; // half the pole's length
const FORCE_MAG: f64 = 10.0;
const TAU: f64 = 0.02;
const X_THRESHOLD: f64 = 2.4;

pub struct CartPole {
    spec: EnvSpec,
    state: Option<[f64; 4]>,
    steps_beyond_terminated: Option<i64>,
    seeding: Seeding,
    total_mass: f64,
    polemass_length: f64,
    theta_threshold: f64,
}

impl Default for CartPole {
    fn default() -> Self {
        Self::new()
    }
}

impl CartPole {
    pub fn new() -> Self {
        let theta_threshold = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
        let high = [
            (X_THRESHOLD * 2.0) as f32,
            f32::INFINITY,
            (theta_threshold * 2.0) as f32,
            f32::INFINITY,
        ];
        Self {
            spec: EnvSpec {
                id: "CartPole-v1".into(),
                observation_space: Space::Box {
                    low: high.iter().map(|h| -h).collect(),
                    high: high.to_vec(),
                },
                action_space: Space::Discrete(2),
                dt: TAU,
                max_episode_steps: Some(500),
                reward_threshold: Some(475.0),
                grid: None,
            },
            state: None,
            steps_beyond_terminated: None,
            seeding: Seeding::default(),
            total_mass: MASSPOLE + MASSCART,
            polemass_length: MASSPOLE * LENGTH,
            theta_threshold,
        }
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let s = self.state.expect("state set");
        for (o, x) in obs.iter_mut().zip(s) {
            *o = x as f32;
        }
    }
}

impl Env for CartPole {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.seeding.reseed(seed);
        let r = &mut self.seeding.rng;
        self.state = Some([
            r.uniform(-0.05, 0.05),
            r.uniform(-0.05, 0.05),
            r.uniform(-0.05, 0.05),
            r.uniform(-0.05, 0.05),
        ]);
        self.steps_beyond_terminated = None;
        self.write_obs(obs);
        Ok(())
    }

    fn step(&mut self, action: Action, obs: &mut [f32]) -> Result<Transition, EnvError> {
        check_action(&self.spec, &action)?;
        let [x, x_dot, theta, theta_dot] = self.state.ok_or_else(|| not_reset(&self.spec.id))?;
        let force = if action == Action::Discrete(1) {
            FORCE_MAG
        } else {
            -FORCE_MAG
        };
        let costheta = theta.cos();
        let sintheta = theta.sin();
        let temp =
            (force + self.polemass_length * (theta_dot * theta_dot) * sintheta) / self.total_mass;
        let thetaacc = (GRAVITY * sintheta - costheta * temp)
            / (LENGTH * (4.0 / 3.0 - MASSPOLE * (costheta * costheta) / self.total_mass));
        let xacc = temp - self.polemass_length * thetaacc * costheta / self.total_mass;
        // Euler integration (Gymnasium's default `kinematics_integrator`).
        let x = x + TAU * x_dot;
        let x_dot = x_dot + TAU * xacc;
        let theta = theta + TAU * theta_dot;
        let theta_dot = theta_dot + TAU * thetaacc;
        self.state = Some([x, x_dot, theta, theta_dot]);
        // As written in Python (a NaN state does not terminate there either).
        #[allow(clippy::manual_range_contains)]
        let terminated = x < -X_THRESHOLD
            || x > X_THRESHOLD
            || theta < -self.theta_threshold
            || theta > self.theta_threshold;
        let reward = if !terminated {
            1.0
        } else if self.steps_beyond_terminated.is_none() {
            self.steps_beyond_terminated = Some(0);
            1.0
        } else {
            *self.steps_beyond_terminated.as_mut().unwrap() += 1;
            0.0
        };
        self.write_obs(obs);
        Ok(Transition {
            reward,
            terminated,
            truncated: false,
        })
    }

    fn render_state(&self) -> Option<RenderState> {
        self.state.map(|s| RenderState::CartPole {
            x: s[0],
            theta: s[2],
            x_limit: X_THRESHOLD,
        })
    }

    fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            state: self.state.map(|s| s.to_vec()).unwrap_or_default(),
            extra: vec![self.steps_beyond_terminated.unwrap_or(-1)],
            rng: self.seeding.rng.to_words(),
        }
    }

    fn restore(&mut self, s: &EnvSnapshot) -> Result<(), EnvError> {
        if s.state.is_empty() {
            snapshot_len_check(&self.spec, s, 0, 1)?;
            self.state = None;
        } else {
            snapshot_len_check(&self.spec, s, 4, 1)?;
            self.state = Some([s.state[0], s.state[1], s.state[2], s.state[3]]);
        }
        self.steps_beyond_terminated = (s.extra[0] >= 0).then_some(s.extra[0]);
        self.seeding.rng = crate::env::np_random::Pcg64::from_words(s.rng);
        Ok(())
    }
}
