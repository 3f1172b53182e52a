//! Parity with Gymnasium 1.4.0: replay the episodes recorded by `tests/golden/gen.py`
//! (same seed, same actions) and require identical observations, rewards and flags.

use crate::common::golden::{self, Episode, as_f32};
use pgae::env::{self, np_random::Pcg64};
use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Deserialize)]
struct Golden {
    gymnasium: String,
    default_rng_random3: BTreeMap<String, Vec<f64>>,
    episodes: BTreeMap<String, Vec<Episode>>,
}

fn golden() -> Golden {
    let text = include_str!("../golden/classic.json");
    serde_json::from_str(text).expect("golden file parses")
}

fn replay(id: &str) {
    let g = golden();
    assert_eq!(g.gymnasium, "1.4.0");
    golden::replay(
        id,
        &g.episodes[id],
        || env::make(id).unwrap(),
        |_, m| {
            assert_eq!(m.obs, as_f32(m.expected_obs), "{}: observation", m.ctx);
            if let Some((tr, s)) = &m.transition {
                assert_eq!(tr.reward, s.reward, "{}: reward", m.ctx);
                assert_eq!(
                    (tr.terminated, tr.truncated),
                    (s.terminated, s.truncated),
                    "{}: flags",
                    m.ctx
                );
            }
        },
    );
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
