//! MountainCarContinuous-v0, ported from Gymnasium 1.4.0 `continuous_mountain_car.py`.
//!
//! The Python code mixes Python floats, `np.float64` (the state right after `reset`) and
//! `np.float32` (the state after any step, and the action). NumPy 2 (NEP 50) computes
//! `np.float32 ⊕ python float` in float32, `np.float32 ⊕ np.float64` in float64. [`Num`]
//! tracks those three kinds so that the port rounds exactly where the original does.

use super::{Seeding, not_reset};
use crate::env::{
    Action, Env, EnvError, EnvSnapshot, EnvSpec, RenderState, Space, Transition, check_action,
    snapshot_len_check,
};

const MIN_ACTION: f64 = -1.0;
const MAX_ACTION: f64 = 1.0;
const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;
const GOAL_POSITION: f64 = 0.45;
const GOAL_VELOCITY: f64 = 0.0;
const POWER: f64 = 0.0015;

/// A number as Python/NumPy sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Num {
    /// A Python float (weakly typed).
    Py(f64),
    F32(f32),
    F64(f64),
}

impl Num {
    fn v(self) -> f64 {
        match self {
            Num::Py(x) | Num::F64(x) => x,
            Num::F32(x) => x as f64,
        }
    }

    /// Applies a binary operation with NumPy 2's promotion.
    fn op(self, o: Num, f64op: fn(f64, f64) -> f64, f32op: fn(f32, f32) -> f32) -> Num {
        use Num::*;
        match (self, o) {
            (Py(a), Py(b)) => Py(f64op(a, b)),
            (F32(a), F32(b)) => F32(f32op(a, b)),
            (F32(a), Py(b)) => F32(f32op(a, b as f32)),
            (Py(a), F32(b)) => F32(f32op(a as f32, b)),
            (a, b) => F64(f64op(a.v(), b.v())),
        }
    }
    fn add(self, o: Num) -> Num {
        self.op(o, |a, b| a + b, |a, b| a + b)
    }
    fn sub(self, o: Num) -> Num {
        self.op(o, |a, b| a - b, |a, b| a - b)
    }
    fn mul(self, o: Num) -> Num {
        self.op(o, |a, b| a * b, |a, b| a * b)
    }
    /// Comparison operands promote the same way.
    fn cmp_vals(self, o: Num) -> (f64, f64) {
        use Num::*;
        match (self, o) {
            (F32(a), Py(b)) => (a as f64, b as f32 as f64),
            (Py(a), F32(b)) => (a as f32 as f64, b as f64),
            (a, b) => (a.v(), b.v()),
        }
    }
    fn gt(self, o: Num) -> bool {
        let (a, b) = self.cmp_vals(o);
        a > b
    }
    fn lt(self, o: Num) -> bool {
        let (a, b) = self.cmp_vals(o);
        a < b
    }
    fn ge(self, o: Num) -> bool {
        let (a, b) = self.cmp_vals(o);
        a >= b
    }
    fn eq(self, o: Num) -> bool {
        let (a, b) = self.cmp_vals(o);
        a == b
    }
}

pub struct MountainCarContinuous {
    spec: EnvSpec,
    /// Position and velocity: float64 right after reset, float32 after a step.
    state: Option<[Num; 2]>,
    seeding: Seeding,
}

impl Default for MountainCarContinuous {
    fn default() -> Self {
        Self::new()
    }
}

impl MountainCarContinuous {
    pub fn new() -> Self {
        Self {
            spec: EnvSpec {
                id: "MountainCarContinuous-v0".into(),
                observation_space: Space::Box {
                    low: vec![MIN_POSITION as f32, -MAX_SPEED as f32],
                    high: vec![MAX_POSITION as f32, MAX_SPEED as f32],
                },
                action_space: Space::Box {
                    low: vec![MIN_ACTION as f32],
                    high: vec![MAX_ACTION as f32],
                },
                dt: 1.0,
                max_episode_steps: Some(999),
                reward_threshold: Some(90.0),
                grid: None,
            },
            state: None,
            seeding: Seeding::default(),
        }
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let s = self.state.expect("state set");
        obs[0] = s[0].v() as f32;
        obs[1] = s[1].v() as f32;
    }
}

impl Env for MountainCarContinuous {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.seeding.reseed(seed);
        let x = self.seeding.rng.uniform(-0.6, -0.4);
        // np.array([uniform, 0]) is a float64 array.
        self.state = Some([Num::F64(x), Num::F64(0.0)]);
        self.write_obs(obs);
        Ok(())
    }

    fn step(&mut self, action: Action, obs: &mut [f32]) -> Result<Transition, EnvError> {
        use Num::Py;
        check_action(&self.spec, &action)?;
        let [mut position, mut velocity] = self.state.ok_or_else(|| not_reset(&self.spec.id))?;
        let Action::Continuous(a) = action else {
            unreachable!("checked")
        };
        let a0 = Num::F32(a[0]);
        // force = min(max(action[0], min_action), max_action): Python's min/max keep the
        // first argument on ties, so the result is the float32 action or a Python float.
        let mx = if Py(MIN_ACTION).gt(a0) {
            Py(MIN_ACTION)
        } else {
            a0
        };
        let force = if Py(MAX_ACTION).lt(mx) {
            Py(MAX_ACTION)
        } else {
            mx
        };
        // velocity += force * power - 0.0025 * math.cos(3 * position)
        // `3 * position` keeps position's dtype; math.cos returns a Python float.
        let three_position = match position {
            Num::F32(p) => (3.0f32 * p) as f64,
            other => 3.0 * other.v(),
        };
        let cos = Py(three_position.cos());
        velocity = velocity.add(force.mul(Py(POWER)).sub(Py(0.0025).mul(cos)));
        if velocity.gt(Py(MAX_SPEED)) {
            velocity = Py(MAX_SPEED);
        }
        if velocity.lt(Py(-MAX_SPEED)) {
            velocity = Py(-MAX_SPEED);
        }
        position = position.add(velocity);
        if position.gt(Py(MAX_POSITION)) {
            position = Py(MAX_POSITION);
        }
        if position.lt(Py(MIN_POSITION)) {
            position = Py(MIN_POSITION);
        }
        if position.eq(Py(MIN_POSITION)) && velocity.lt(Py(0.0)) {
            velocity = Py(0.0);
        }
        let terminated = position.ge(Py(GOAL_POSITION)) && velocity.ge(Py(GOAL_VELOCITY));
        let mut reward = if terminated { 100.0 } else { 0.0 };
        reward -= (a[0] as f64).powi(2) * 0.1;
        // self.state = np.array([position, velocity], dtype=np.float32)
        self.state = Some([Num::F32(position.v() as f32), Num::F32(velocity.v() as f32)]);
        self.write_obs(obs);
        Ok(Transition {
            reward,
            terminated,
            truncated: false,
        })
    }

    fn render_state(&self) -> Option<RenderState> {
        self.state.map(|s| RenderState::MountainCar {
            position: s[0].v(),
            min: MIN_POSITION,
            max: MAX_POSITION,
            goal: GOAL_POSITION,
        })
    }

    fn snapshot(&self) -> EnvSnapshot {
        let (state, extra) = match self.state {
            None => (vec![], vec![]),
            Some(s) => (
                vec![s[0].v(), s[1].v()],
                vec![matches!(s[0], Num::F32(_)) as i64],
            ),
        };
        EnvSnapshot {
            state,
            extra,
            rng: self.seeding.rng.to_words(),
        }
    }

    fn restore(&mut self, s: &EnvSnapshot) -> Result<(), EnvError> {
        if s.state.is_empty() {
            self.state = None;
        } else {
            snapshot_len_check(&self.spec, s, 2, 1)?;
            let wrap = |x: f64| {
                if s.extra[0] == 1 {
                    Num::F32(x as f32)
                } else {
                    Num::F64(x)
                }
            };
            self.state = Some([wrap(s.state[0]), wrap(s.state[1])]);
        }
        self.seeding.rng = crate::env::np_random::Pcg64::from_words(s.rng);
        Ok(())
    }
}
