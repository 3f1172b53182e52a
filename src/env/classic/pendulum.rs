//! Pendulum-v1, ported from Gymnasium 1.4.0 `pendulum.py`. The torque `u` is float32 (it comes
//! from a float32 action array), so under NumPy 2's promotion rules `0.001 * u**2` and
//! `3.0 * u` are float32 products that join the float64 state afterwards; the port does the same.

use super::{Seeding, not_reset};
use crate::env::{
    Action, Env, EnvError, EnvSnapshot, EnvSpec, RenderState, Space, Transition, check_action,
    snapshot_len_check,
};
use std::f64::consts::PI;

const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f32 = 2.0;
const DT: f64 = 0.05;
const G: f64 = 10.0;
const M: f64 = 1.0;
const L: f64 = 1.0;

pub struct Pendulum {
    spec: EnvSpec,
    state: Option<[f64; 2]>,
    last_u: Option<f32>,
    seeding: Seeding,
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

/// `((x + π) % (2π)) − π` with NumPy's (Python's) floor-style remainder.
fn angle_normalize(x: f64) -> f64 {
    let b = 2.0 * PI;
    let mut m = (x + PI) % b;
    if m != 0.0 {
        if m < 0.0 {
            m += b;
        }
    } else {
        m = 0.0;
    }
    m - PI
}

impl Pendulum {
    pub fn new() -> Self {
        Self {
            spec: EnvSpec {
                id: "Pendulum-v1".into(),
                observation_space: Space::Box {
                    low: vec![-1.0, -1.0, -MAX_SPEED as f32],
                    high: vec![1.0, 1.0, MAX_SPEED as f32],
                },
                action_space: Space::Box {
                    low: vec![-MAX_TORQUE],
                    high: vec![MAX_TORQUE],
                },
                dt: DT,
                max_episode_steps: Some(200),
                reward_threshold: None,
                grid: None,
            },
            state: None,
            last_u: None,
            seeding: Seeding::default(),
        }
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let [th, thdot] = self.state.expect("state set");
        obs[0] = th.cos() as f32;
        obs[1] = th.sin() as f32;
        obs[2] = thdot as f32;
    }
}

impl Env for Pendulum {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.seeding.reseed(seed);
        let r = &mut self.seeding.rng;
        let th = r.uniform(-PI, PI);
        let thdot = r.uniform(-1.0, 1.0);
        self.state = Some([th, thdot]);
        self.last_u = None;
        self.write_obs(obs);
        Ok(())
    }

    fn step(&mut self, action: Action, obs: &mut [f32]) -> Result<Transition, EnvError> {
        check_action(&self.spec, &action)?;
        let [th, thdot] = self.state.ok_or_else(|| not_reset(&self.spec.id))?;
        let Action::Continuous(a) = action else {
            unreachable!("checked")
        };
        let u: f32 = a[0].clamp(-MAX_TORQUE, MAX_TORQUE);
        self.last_u = Some(u);
        let an = angle_normalize(th);
        let costs = an * an + 0.1 * (thdot * thdot) + (0.001f32 * (u * u)) as f64;
        let newthdot =
            thdot + (3.0 * G / (2.0 * L) * th.sin() + ((3.0 / (M * L * L)) as f32 * u) as f64) * DT;
        let newthdot = newthdot.clamp(-MAX_SPEED, MAX_SPEED);
        let newth = th + newthdot * DT;
        self.state = Some([newth, newthdot]);
        self.write_obs(obs);
        Ok(Transition {
            reward: -costs,
            terminated: false,
            truncated: false,
        })
    }

    fn render_state(&self) -> Option<RenderState> {
        self.state.map(|s| RenderState::Pendulum {
            theta: s[0],
            torque: self.last_u.map(f64::from),
        })
    }

    fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            state: self.state.map(|s| s.to_vec()).unwrap_or_default(),
            extra: vec![],
            rng: self.seeding.rng.to_words(),
        }
    }

    fn restore(&mut self, s: &EnvSnapshot) -> Result<(), EnvError> {
        if s.state.is_empty() {
            self.state = None;
        } else {
            snapshot_len_check(&self.spec, s, 2, 0)?;
            self.state = Some([s.state[0], s.state[1]]);
        }
        self.seeding.rng = crate::env::np_random::Pcg64::from_words(s.rng);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn angle_normalize_is_floor_mod() {
        use super::angle_normalize;
        use std::f64::consts::PI;
        assert!((angle_normalize(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((angle_normalize(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert_eq!(angle_normalize(0.0), 0.0);
    }
}
