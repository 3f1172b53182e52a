//! Parity of the MuJoCo ports with Gymnasium 1.4.0 on MuJoCo 3.17.0: replay the episodes that
//! `tests/golden/gen.py mujoco` recorded (seeded reset, then the recorded actions) and require
//! bit-identical float64 observations and rewards, and the same flags.
#![cfg(feature = "mujoco")]

use crate::common::golden::{self, Episode, as_f32};
use pgae::env::mujoco::{MujocoEnv, Task};
use pgae::env::np_random::Pcg64;
use pgae::env::{self, Action, Env, EnvError, GeomKind, RenderState};
use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Deserialize)]
struct Golden {
    gymnasium: String,
    mujoco: String,
    standard_normal2000: BTreeMap<String, Vec<f64>>,
    episodes: BTreeMap<String, Vec<Episode>>,
}

fn golden() -> Golden {
    serde_json::from_str(include_str!("../golden/mujoco.json")).expect("golden file parses")
}

fn first_diff(a: &[f64], b: &[f64]) -> String {
    match a
        .iter()
        .zip(b)
        .position(|(x, y)| x.to_bits() != y.to_bits())
    {
        Some(i) => format!("index {i}: {} vs {}", a[i], b[i]),
        None => format!("lengths {} vs {}", a.len(), b.len()),
    }
}

fn replay(task: Task) {
    let g = golden();
    assert_eq!(
        (g.gymnasium.as_str(), g.mujoco.as_str()),
        ("1.4.0", "3.17.0")
    );
    let steps = golden::replay(
        task.id(),
        &g.episodes[task.id()],
        || Box::new(MujocoEnv::new(task).unwrap()),
        |e: &MujocoEnv, m| {
            assert!(
                e.obs_f64() == m.expected_obs,
                "{}: observation differs at {}",
                m.ctx,
                first_diff(e.obs_f64(), m.expected_obs)
            );
            if let Some((tr, s)) = &m.transition {
                assert_eq!(m.obs, as_f32(&s.obs), "{}: float32 observation", m.ctx);
                assert_eq!(
                    tr.reward.to_bits(),
                    s.reward.to_bits(),
                    "{}: reward {} vs {}",
                    m.ctx,
                    tr.reward,
                    s.reward
                );
                assert_eq!(
                    (tr.terminated, tr.truncated),
                    (s.terminated, s.truncated),
                    "{}: flags",
                    m.ctx
                );
            }
        },
    );
    assert!(steps > 50, "{}: only {steps} steps replayed", task.id());
}

#[test]
fn hopper_v5_matches_gymnasium() {
    replay(Task::Hopper);
}

#[test]
fn walker2d_v5_matches_gymnasium() {
    replay(Task::Walker2d);
}

#[test]
fn half_cheetah_v5_matches_gymnasium() {
    replay(Task::HalfCheetah);
}

#[test]
fn ant_v5_matches_gymnasium() {
    replay(Task::Ant);
}

#[test]
fn standard_normal_matches_numpy() {
    for (seed, want) in golden().standard_normal2000 {
        let mut r = Pcg64::from_seed(seed.parse().unwrap());
        for (i, w) in want.iter().enumerate() {
            let got = r.standard_normal();
            assert_eq!(
                got.to_bits(),
                w.to_bits(),
                "seed {seed} draw {i}: {got} vs {w}"
            );
        }
    }
}

#[test]
fn registered_with_time_limit_and_spaces() {
    for (task, obs, act) in [
        (Task::Hopper, 11, 3),
        (Task::Walker2d, 17, 6),
        (Task::HalfCheetah, 17, 6),
        (Task::Ant, 105, 8),
    ] {
        let mut e = env::make(task.id()).unwrap();
        let spec = e.spec().clone();
        assert_eq!(spec.observation_space.flat_dim(), obs);
        assert_eq!(spec.action_space.flat_dim(), act);
        assert_eq!(spec.max_episode_steps, Some(1000));
        let mut o = vec![0.0; obs];
        e.reset(Some(3), &mut o).unwrap();
        // HalfCheetah never terminates: the time limit truncates it at step 1000.
        if task == Task::HalfCheetah {
            let zero = vec![0.0f32; act];
            for t in 0..1000 {
                let tr = e.step(Action::Continuous(&zero), &mut o).unwrap();
                assert_eq!(tr.truncated, t == 999, "step {t}");
                assert!(!tr.terminated);
            }
        }
    }
}

#[test]
fn snapshot_restore_continues_bit_for_bit() {
    for task in Task::ALL {
        let mut a = MujocoEnv::new(task).unwrap();
        let dim = a.spec().observation_space.flat_dim();
        let adim = a.spec().action_space.flat_dim();
        let mut o = vec![0.0; dim];
        a.reset(Some(5), &mut o).unwrap();
        let act = |t: usize| -> Vec<f32> {
            (0..adim)
                .map(|k| (((t * 7 + k * 3) % 11) as f32 / 5.0 - 1.0) * 0.3)
                .collect()
        };
        for t in 0..10 {
            a.step(Action::Continuous(&act(t)), &mut o).unwrap();
        }
        let snap = a.snapshot();
        let mut b = MujocoEnv::new(task).unwrap();
        b.restore(&snap).unwrap();
        assert_eq!(
            a.obs_f64(),
            b.obs_f64(),
            "{}: observation after restore",
            task.id()
        );
        let mut ob = vec![0.0; dim];
        for t in 10..30 {
            let ra = a.step(Action::Continuous(&act(t)), &mut o).unwrap();
            let rb = b.step(Action::Continuous(&act(t)), &mut ob).unwrap();
            assert_eq!(
                ra.reward.to_bits(),
                rb.reward.to_bits(),
                "{} step {t}",
                task.id()
            );
            assert_eq!(a.obs_f64(), b.obs_f64(), "{} step {t}", task.id());
            if ra.terminated {
                break;
            }
        }
        // A snapshot of another task is refused with a reason.
        let other = if task == Task::Ant {
            Task::Hopper
        } else {
            Task::Ant
        };
        let mut c = MujocoEnv::new(other).unwrap();
        assert!(matches!(
            c.restore(&snap),
            Err(EnvError::BadSnapshot { .. })
        ));
    }
}

#[test]
fn bad_input_gives_typed_errors() {
    let mut e = MujocoEnv::new(Task::Hopper).unwrap();
    let mut o = vec![0.0; 11];
    assert!(matches!(
        e.step(Action::Continuous(&[0.0; 3]), &mut o),
        Err(EnvError::NotReset { .. })
    ));
    e.reset(Some(0), &mut o).unwrap();
    let err = e.step(Action::Continuous(&[0.0; 2]), &mut o).unwrap_err();
    assert!(err.to_string().contains("length 2"), "{err}");
    let err = e
        .step(Action::Continuous(&[0.0, f32::NAN, 0.0]), &mut o)
        .unwrap_err();
    assert!(
        matches!(err, EnvError::NonFiniteAction { index: 1, .. }),
        "{err}"
    );
    assert!(matches!(
        e.step(Action::Discrete(1), &mut o),
        Err(EnvError::BadAction { .. })
    ));

    let dir = std::env::temp_dir().join(format!("pgae-mj-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let missing = dir.join("nope.xml");
    let err = MujocoEnv::from_xml_path(Task::Hopper, &missing)
        .err()
        .unwrap();
    assert!(err.to_string().contains("does not exist"), "{err}");
    let broken = dir.join("broken.xml");
    std::fs::write(
        &broken,
        "<mujoco><worldbody><geom type='capsule'/></worldbody>",
    )
    .unwrap();
    let err = MujocoEnv::from_xml_path(Task::Hopper, &broken)
        .err()
        .unwrap();
    assert!(err.to_string().contains("does not load"), "{err}");
    // A valid model with the wrong joints is refused with the sizes it has.
    let cheetah = dir.join("cheetah.xml");
    std::fs::write(&cheetah, Task::HalfCheetah.xml()).unwrap();
    let err = MujocoEnv::from_xml_path(Task::Hopper, &cheetah)
        .err()
        .unwrap();
    assert!(err.to_string().contains("nq=9"), "{err}");
    // The right file loads and behaves as the built-in model.
    let hopper = dir.join("hopper.xml");
    std::fs::write(&hopper, Task::Hopper.xml()).unwrap();
    let mut f = MujocoEnv::from_xml_path(Task::Hopper, &hopper).unwrap();
    let mut of = vec![0.0; 11];
    f.reset(Some(0), &mut of).unwrap();
    let mut g = MujocoEnv::new(Task::Hopper).unwrap();
    let mut og = vec![0.0; 11];
    g.reset(Some(0), &mut og).unwrap();
    assert_eq!(of, og);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn geoms_expose_world_poses() {
    let mut e = MujocoEnv::new(Task::Hopper).unwrap();
    let mut o = vec![0.0; 11];
    e.reset(Some(1), &mut o).unwrap();
    let geoms = e.geoms();
    // floor, torso, thigh, leg, foot
    assert_eq!(geoms.len(), 5);
    assert_eq!(geoms[0].kind, GeomKind::Plane);
    assert!(geoms[1..].iter().all(|g| g.kind == GeomKind::Capsule));
    let torso = &geoms[1];
    assert_eq!(torso.name, "torso_geom");
    // The torso capsule sits at z ≈ 1.25 m, its quaternion is a unit one.
    assert!((torso.pos[2] - 1.25).abs() < 0.02, "{:?}", torso.pos);
    let n: f64 = torso.quat.iter().map(|x| x * x).sum();
    assert!((n - 1.0).abs() < 1e-12);
    assert!(matches!(e.render_state(), Some(RenderState::Bodies(g)) if g.len() == 5));
}
