//! The golden-episode schema that `tests/golden/gen.py` writes (classic and MuJoCo alike) and
//! the one replay loop both parity suites run: seeded reset, then the recorded actions, each
//! step compared by the suite's own `check`.

use pgae::env::{Action, Env, Transition};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
pub struct Episode {
    pub seed: u64,
    pub reset_obs: Vec<f64>,
    pub steps: Vec<Step>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum GoldenAction {
    Discrete(usize),
    Continuous(Vec<f32>),
}

impl GoldenAction {
    pub fn action(&self) -> Action<'_> {
        match self {
            GoldenAction::Discrete(a) => Action::Discrete(*a),
            GoldenAction::Continuous(v) => Action::Continuous(v),
        }
    }
}

#[derive(Debug, Deserialize)]
pub struct Step {
    pub action: GoldenAction,
    pub obs: Vec<f64>,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// What `check` compares: after the reset (`transition` is `None`, `expected` the reset
/// observation) and after every step.
pub struct Moment<'a> {
    /// `"<label> seed S"` or `"<label> seed S step t"`.
    pub ctx: String,
    pub obs: &'a [f32],
    pub transition: Option<(Transition, &'a Step)>,
    pub expected_obs: &'a [f64],
}

/// Replays `episodes` on fresh environments from `make`; returns the number of steps replayed.
pub fn replay<E: Env + ?Sized>(
    label: &str,
    episodes: &[Episode],
    mut make: impl FnMut() -> Box<E>,
    mut check: impl FnMut(&E, &Moment),
) -> usize {
    assert!(!episodes.is_empty(), "{label}: no golden episodes");
    let mut steps = 0;
    for ep in episodes {
        let mut e = make();
        let dim = e.spec().observation_space.flat_dim();
        assert_eq!(dim, ep.reset_obs.len(), "{label}: observation size");
        let mut obs = vec![0.0f32; dim];
        e.reset(Some(ep.seed), &mut obs).unwrap();
        check(
            &e,
            &Moment {
                ctx: format!("{label} seed {}", ep.seed),
                obs: &obs,
                transition: None,
                expected_obs: &ep.reset_obs,
            },
        );
        for (t, s) in ep.steps.iter().enumerate() {
            let tr = e.step(s.action.action(), &mut obs).unwrap();
            check(
                &e,
                &Moment {
                    ctx: format!("{label} seed {} step {t}", ep.seed),
                    obs: &obs,
                    transition: Some((tr, s)),
                    expected_obs: &s.obs,
                },
            );
            steps += 1;
        }
    }
    steps
}

/// The f64 values as the f32 an observation buffer holds.
pub fn as_f32(v: &[f64]) -> Vec<f32> {
    v.iter().map(|x| *x as f32).collect()
}
