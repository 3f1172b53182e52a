//! Parity with Gymnasium 1.4.0: replay the episodes recorded by `tests/golden/gen.py`
//! (same seed, same actions) and require identical observations, rewards and flags.

use pgae::env::{self, Action, np_random::Pcg64};
use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Deserialize)]
struct Golden {
    gymnasium: String,
    default_rng_random3: BTreeMap<String, Vec<f64>>,
    episodes: BTreeMap<String, Vec<Episode>>,
}

#[derive(Deserialize)]
struct Episode {
    seed: u64,
    reset_obs: Vec<f64>,
    steps: Vec<Step>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum GoldenAction {
    Discrete(usize),
    Continuous(Vec<f32>),
}

#[derive(Deserialize)]
struct Step {
    action: GoldenAction,
    obs: Vec<f64>,
    reward: f64,
    terminated: bool,
    truncated: bool,
}

fn golden() -> Golden {
    let text = include_str!("golden/classic.json");
    serde_json::from_str(text).expect("golden file parses")
}

fn as_f32(v: &[f64]) -> Vec<f32> {
    v.iter().map(|x| *x as f32).collect()
}

fn replay(id: &str) {
    let g = golden();
    assert_eq!(g.gymnasium, "1.4.0");
    let episodes = &g.episodes[id];
    assert!(!episodes.is_empty());
    for ep in episodes {
        let mut e = env::make(id).unwrap();
        let dim = e.spec().observation_space.flat_dim();
        let mut obs = vec![0.0f32; dim];
        e.reset(Some(ep.seed), &mut obs).unwrap();
        assert_eq!(
            obs,
            as_f32(&ep.reset_obs),
            "{id} seed {}: reset observation",
            ep.seed
        );
        for (t, s) in ep.steps.iter().enumerate() {
            let action = match &s.action {
                GoldenAction::Discrete(a) => Action::Discrete(*a),
                GoldenAction::Continuous(v) => Action::Continuous(v),
            };
            let tr = e.step(action, &mut obs).unwrap();
            let ctx = format!("{id} seed {} step {t}", ep.seed);
            assert_eq!(obs, as_f32(&s.obs), "{ctx}: observation");
            assert_eq!(tr.reward, s.reward, "{ctx}: reward");
            assert_eq!(
                (tr.terminated, tr.truncated),
                (s.terminated, s.truncated),
                "{ctx}: flags"
            );
        }
    }
}

#[test]
fn cartpole_v1_matches_gymnasium() {
    replay("CartPole-v1");
}

#[test]
fn pendulum_v1_matches_gymnasium() {
    replay("Pendulum-v1");
}

#[test]
fn mountain_car_continuous_v0_matches_gymnasium() {
    replay("MountainCarContinuous-v0");
}

#[test]
fn numpy_generator_matches() {
    for (seed, want) in golden().default_rng_random3 {
        let mut r = Pcg64::from_seed(seed.parse().unwrap());
        let got: Vec<f64> = (0..3).map(|_| r.random()).collect();
        assert_eq!(got, want, "seed {seed}");
    }
}
