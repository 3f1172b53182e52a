//! The contract every registered environment keeps, walked over `env::registry()` (as egui's
//! demo snapshot test walks its registry): a new environment is covered by registering it.
//!
//! For each: the spec matches its id and its spaces are well formed; `reset(seed)` is
//! reproducible; random in-space actions step without error and give finite observations and
//! rewards inside the observation space's bounds; a snapshot restored into a fresh copy
//! continues bit for bit; the render state is present; the tuned hyperparameters validate.

use pgae::env::{self, Action, Space};
use pgae::ppo::PpoConfig;
use rand::{Rng, SeedableRng};

fn random_action(space: &Space, rng: &mut rand::rngs::StdRng, buf: &mut Vec<f32>) -> usize {
    match space {
        Space::Discrete(n) => rng.random_range(0..*n),
        Space::MultiDiscrete(_) => panic!("no registered env has MultiDiscrete actions"),
        Space::Box { low, high } => {
            buf.clear();
            for (l, h) in low.iter().zip(high) {
                buf.push(rng.random_range(*l..=*h));
            }
            0
        }
    }
}

fn step(
    e: &mut dyn env::Env,
    space: &Space,
    a: usize,
    buf: &[f32],
    obs: &mut [f32],
) -> env::Transition {
    let action = match space {
        Space::Discrete(_) | Space::MultiDiscrete(_) => Action::Discrete(a),
        Space::Box { .. } => Action::Continuous(buf),
    };
    e.step(action, obs).expect("an in-space action steps")
}

#[test]
fn every_registered_environment_keeps_the_contract() {
    let registry = env::registry();
    assert!(registry.len() >= 4);
    for entry in registry {
        let id = entry.id;
        let mut e = env::make(id).unwrap();
        let spec = e.spec().clone();
        assert_eq!(spec.id, id);
        assert!(!entry.summary.is_empty(), "{id}: a summary for `pgae envs`");
        let d = spec.observation_space.flat_dim();
        assert!(d > 0, "{id}: empty observation");
        if let Space::Box { low, high } = &spec.action_space {
            assert_eq!(low.len(), high.len());
            assert!(
                low.iter()
                    .zip(high)
                    .all(|(l, h)| l < h && l.is_finite() && h.is_finite())
            );
        }
        PpoConfig::for_env(id)
            .validate()
            .unwrap_or_else(|err| panic!("{id}: configs/{id}.toml: {err}"));

        // reset(seed) is reproducible.
        let (mut o1, mut o2) = (vec![0.0f32; d], vec![0.0f32; d]);
        e.reset(Some(11), &mut o1).unwrap();
        let mut twin = env::make(id).unwrap();
        twin.reset(Some(11), &mut o2).unwrap();
        assert_eq!(o1, o2, "{id}: reset(seed) differs between copies");

        // Random actions for a while; snapshot midway and continue a fresh copy from it.
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut buf = vec![];
        let mut obs = o1.clone();
        let mut restored = env::make(id).unwrap();
        let mut robs = vec![0.0f32; d];
        let mut snapshot_taken = false;
        let mut episodes = 0;
        for t in 0..400 {
            if t == 150 {
                let s = e.snapshot();
                restored.reset(Some(99), &mut robs).unwrap();
                restored.restore(&s).unwrap();
                robs.copy_from_slice(&obs);
                snapshot_taken = true;
            }
            let a = random_action(&spec.action_space, &mut rng, &mut buf);
            let tr = step(e.as_mut(), &spec.action_space, a, &buf, &mut obs);
            assert!(tr.reward.is_finite(), "{id}: reward {}", tr.reward);
            assert!(
                obs.iter().all(|x| x.is_finite()),
                "{id}: observation {obs:?}"
            );
            if let Space::Box { low, high } = &spec.observation_space {
                for (k, x) in obs.iter().enumerate() {
                    assert!(
                        *x >= low[k] && *x <= high[k],
                        "{id}: observation[{k}] = {x} outside [{}, {}]",
                        low[k],
                        high[k]
                    );
                }
            }
            if snapshot_taken {
                let tr2 = step(restored.as_mut(), &spec.action_space, a, &buf, &mut robs);
                assert_eq!(tr, tr2, "{id}: the restored copy diverged at step {t}");
                assert_eq!(obs, robs, "{id}: the restored copy diverged at step {t}");
            }
            assert!(e.render_state().is_some(), "{id}: no render state");
            if tr.done() {
                episodes += 1;
                e.reset(None, &mut obs).unwrap();
                if snapshot_taken {
                    restored.reset(None, &mut robs).unwrap();
                    assert_eq!(obs, robs, "{id}: the restored copy reset differently");
                }
            }
        }
        let _ = episodes;
        // A snapshot of another environment is refused, not applied.
        let other = if id == "CartPole-v1" {
            "Pendulum-v1"
        } else {
            "CartPole-v1"
        };
        let mut foreign_env = env::make(other).unwrap();
        let mut fobs = vec![0.0f32; foreign_env.spec().observation_space.flat_dim()];
        foreign_env.reset(Some(0), &mut fobs).unwrap();
        let foreign = foreign_env.snapshot();
        let mut fresh = env::make(id).unwrap();
        fresh.reset(Some(0), &mut obs).unwrap();
        if foreign.state.len() != e.snapshot().state.len()
            || foreign.extra.len() != e.snapshot().extra.len()
        {
            assert!(
                fresh.restore(&foreign).is_err(),
                "{id}: took {other}'s snapshot"
            );
        }
    }
}
