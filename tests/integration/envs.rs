//! The env API: time limits, vectorized auto-reset with final observations, errors,
//! snapshots, and the SparseChain task's documented scale.

use pgae::env::{self, Action, EnvError, Parallelism, VecEnv};

#[test]
fn registry_has_the_gymnasium_names() {
    let ids: Vec<&str> = env::registry().iter().map(|e| e.id).collect();
    for id in [
        "CartPole-v1",
        "Pendulum-v1",
        "MountainCarContinuous-v0",
        "SparseChain-v0",
    ] {
        assert!(ids.contains(&id), "{id} missing from {ids:?}");
        let e = env::make(id).unwrap();
        assert_eq!(e.spec().id, id);
    }
    let err = env::make("CartPole-v9").err().unwrap();
    assert_eq!(err, EnvError::Unknown("CartPole-v9".into()));
    assert!(err.to_string().contains("pgae envs"));
}

#[test]
fn time_limit_truncates_at_max_episode_steps() {
    // Pendulum never terminates: exactly 200 steps, the last one truncated.
    let mut e = env::make("Pendulum-v1").unwrap();
    let mut obs = [0.0f32; 3];
    e.reset(Some(1), &mut obs).unwrap();
    for t in 1..=200 {
        let tr = e.step(Action::Continuous(&[0.0]), &mut obs).unwrap();
        assert!(!tr.terminated);
        assert_eq!(tr.truncated, t == 200, "t={t}");
    }
    // reset() restarts the counter.
    e.reset(None, &mut obs).unwrap();
    assert!(
        !e.step(Action::Continuous(&[0.0]), &mut obs)
            .unwrap()
            .truncated
    );
}

#[test]
fn bad_actions_are_errors_not_panics() {
    let mut e = env::make("Pendulum-v1").unwrap();
    let mut obs = [0.0f32; 3];
    assert!(matches!(
        e.step(Action::Continuous(&[0.0]), &mut obs),
        Err(EnvError::NotReset { .. })
    ));
    e.reset(Some(0), &mut obs).unwrap();
    let err = e
        .step(Action::Continuous(&[0.0, 1.0]), &mut obs)
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("expected Box(-2, 2, (1,)), got an action of length 2"),
        "{err}"
    );
    let err = e
        .step(Action::Continuous(&[f32::NAN]), &mut obs)
        .unwrap_err();
    assert!(
        matches!(err, EnvError::NonFiniteAction { index: 0, .. }),
        "{err}"
    );
    assert!(e.step(Action::Discrete(0), &mut obs).is_err());
    let mut c = env::make("CartPole-v1").unwrap();
    let mut obs = [0.0f32; 4];
    c.reset(Some(0), &mut obs).unwrap();
    assert!(c.step(Action::Discrete(2), &mut obs).is_err());
}

#[test]
fn vec_env_auto_resets_and_keeps_final_obs() {
    for par in [Parallelism::Sequential, Parallelism::Threads] {
        let mut v = VecEnv::make("CartPole-v1", 4, par).unwrap();
        v.reset(Some(10)).unwrap();
        // A reference copy of env 2, stepped by hand.
        let mut single = env::make("CartPole-v1").unwrap();
        let mut obs = [0.0f32; 4];
        single.reset(Some(12), &mut obs).unwrap();
        assert_eq!(&v.obs()[8..12], &obs);
        let mut ended = 0;
        for _ in 0..200 {
            let actions = [1.0f32; 4]; // always push right: episodes end fast
            let want = single.step(Action::Discrete(1), &mut obs).unwrap();
            let s = v.step(&actions, None).unwrap();
            assert_eq!(s.terminated[2], want.terminated);
            if want.done() {
                ended += 1;
                assert_eq!(&s.final_obs[8..12], &obs, "final obs of the ended episode");
                single.reset(None, &mut obs).unwrap();
                assert_eq!(&s.obs[8..12], &obs, "obs is the next episode's first");
            } else {
                assert_eq!(&s.obs[8..12], &obs);
            }
        }
        assert!(ended >= 5);
    }
}

#[test]
fn vec_env_steps_only_active_copies() {
    let mut v = VecEnv::make("Pendulum-v1", 3, Parallelism::Sequential).unwrap();
    v.reset(Some(0)).unwrap();
    let before = v.obs().to_vec();
    v.step(&[1.0, 1.0, 1.0], Some(&[true, false, true]))
        .unwrap();
    assert_eq!(&v.obs()[3..6], &before[3..6]);
    assert_ne!(&v.obs()[0..3], &before[0..3]);
    assert!(
        v.step(&[1.0, 1.0], None).is_err(),
        "wrong number of actions"
    );
}

#[test]
fn snapshot_restore_continues_identically() {
    for id in [
        "CartPole-v1",
        "Pendulum-v1",
        "MountainCarContinuous-v0",
        "SparseChain-v0",
    ] {
        let mut a = env::make(id).unwrap();
        let dim = a.spec().observation_space.flat_dim();
        let discrete = matches!(a.spec().action_space, env::Space::Discrete(_));
        let act = |t: usize| {
            if discrete {
                (t % 2) as f32
            } else {
                ((t as f32) * 0.37).sin()
            }
        };
        let step = |e: &mut Box<dyn env::Env>, t: usize, obs: &mut Vec<f32>| {
            let x = [act(t)];
            let action = if discrete {
                Action::Discrete(x[0] as usize)
            } else {
                Action::Continuous(&x)
            };
            let tr = e.step(action, obs).unwrap();
            if tr.done() {
                e.reset(None, obs).unwrap();
            }
            (obs.clone(), tr)
        };
        let mut obs = vec![0.0; dim];
        a.reset(Some(3), &mut obs).unwrap();
        for t in 0..57 {
            step(&mut a, t, &mut obs);
        }
        let snap = a.snapshot();
        let mut b = env::make(id).unwrap();
        b.restore(&snap).unwrap();
        let mut obs_b = obs.clone();
        for t in 57..400 {
            assert_eq!(
                step(&mut a, t, &mut obs),
                step(&mut b, t, &mut obs_b),
                "{id} t={t}"
            );
        }
        let mut bad = snap.clone();
        bad.extra.clear();
        assert!(b.restore(&bad).is_err());
    }
}

#[test]
fn sparse_chain_is_long_and_sparse() {
    let mut e = env::make("SparseChain-v0").unwrap();
    let mut obs = [0.0f32];
    // Always right: about 39 / 0.25 = 156 steps, one reward of 1 at the end.
    let mut lens = vec![];
    e.reset(Some(0), &mut obs).unwrap();
    for _ in 0..20 {
        let (mut n, mut ret) = (0, 0.0);
        loop {
            let tr = e.step(Action::Discrete(1), &mut obs).unwrap();
            n += 1;
            ret += tr.reward;
            if tr.done() {
                assert!(tr.terminated && ret == 1.0);
                break;
            }
            assert_eq!(tr.reward, 0.0);
        }
        lens.push(n);
        e.reset(None, &mut obs).unwrap();
    }
    let mean = lens.iter().sum::<usize>() as f64 / lens.len() as f64;
    assert!((110.0..210.0).contains(&mean), "mean optimal length {mean}");
    // A random policy needs thousands of steps.
    let mut rng = pgae::env::np_random::Pcg64::from_seed(9);
    let mut total = 0;
    for ep in 0..5 {
        e.reset(Some(100 + ep), &mut obs).unwrap();
        loop {
            total += 1;
            let a = (rng.random() < 0.5) as usize;
            if e.step(Action::Discrete(a), &mut obs).unwrap().done() {
                break;
            }
        }
    }
    assert!(total / 5 > 2000, "random policy mean length {}", total / 5);
}
