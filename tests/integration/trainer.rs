//! The trainer end to end: it learns, it is deterministic, it resumes exactly, it validates
//! commands, it carries the tail of each window, and it fails clearly on bad data.

use pgae::env::{
    self, Action, Env, EnvError, EnvSnapshot, EnvSpec, Parallelism, Transition, VecEnv,
};
use pgae::ppo::{PpoConfig, PpoOverrides};
use pgae::trainer::{
    Command, CommandSender, Event, EventQueue, IterationMetrics, RunConfig, Status, TrainError,
    Trainer,
};
use std::time::Duration;

fn run_to_end(t: &mut Trainer) -> Vec<Event> {
    let events = t.events();
    let mut all = vec![];
    loop {
        let s = t
            .step_for(Duration::from_millis(50))
            .expect("training runs");
        all.extend(events.drain());
        if s == Status::Finished {
            return all;
        }
    }
}

/// The iteration metrics among `events`.
fn metrics(events: &[Event]) -> Vec<IterationMetrics> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Iteration(m) => Some(m.as_ref().clone()),
            _ => None,
        })
        .collect()
}

/// The metrics without the wall-clock fields.
fn deterministic_part(h: &[IterationMetrics]) -> Vec<IterationMetrics> {
    h.iter()
        .map(|m| IterationMetrics {
            wall_s: 0.0,
            sps: 0.0,
            env_s: 0.0,
            inference_s: 0.0,
            gae_s: 0.0,
            update_s: 0.0,
            ..m.clone()
        })
        .collect()
}

fn cartpole(seed: u64, total: usize) -> RunConfig {
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.seed = seed;
    cfg.total_steps = total;
    RunConfig::new("CartPole-v1", cfg)
}

#[test]
fn cartpole_default_hyperparameters_solve_it_within_100k_steps() {
    // Three fixed seeds; the best mean return of the last 20 episodes must reach the
    // threshold (475) before 100k steps. Seeds 1–8 were measured: first ≥ 475 at 24k–40k steps.
    let handles: Vec<_> = [1u64, 2, 3]
        .into_iter()
        .map(|seed| {
            std::thread::spawn(move || {
                let mut t = Trainer::new(cartpole(seed, 100_000)).unwrap();
                let history = metrics(&run_to_end(&mut t));
                let first = history
                    .iter()
                    .find(|m| m.mean_return_last20.is_some_and(|r| r >= 475.0))
                    .map(|m| m.global_step);
                (seed, first, t.mean_return_last(20))
            })
        })
        .collect();
    for h in handles {
        let (seed, first, last) = h.join().unwrap();
        assert!(
            first.is_some_and(|s| s <= 100_000),
            "seed {seed}: never reached 475 (final {last:?})"
        );
    }
}

#[test]
fn same_seed_same_metrics() {
    let a = {
        let mut t = Trainer::new(cartpole(7, 6_000)).unwrap();
        deterministic_part(&metrics(&run_to_end(&mut t)))
    };
    let mut t = Trainer::new(cartpole(7, 6_000)).unwrap();
    assert_eq!(a, deterministic_part(&metrics(&run_to_end(&mut t))));
    assert!(a.len() > 10);
    let mut t = Trainer::new(cartpole(8, 6_000)).unwrap();
    assert_ne!(
        a,
        deterministic_part(&metrics(&run_to_end(&mut t))),
        "another seed gives other numbers"
    );
}

fn resume_matches(run: RunConfig, stop_after: u64) {
    let mut full = Trainer::new(run.clone()).unwrap();
    let want = metrics(&run_to_end(&mut full));
    let mut first = Trainer::new(run).unwrap();
    let mut got = vec![];
    while first.iteration() < stop_after {
        first.step_for(Duration::from_millis(5)).unwrap();
        got.extend(first.events().drain());
    }
    first.finish_pending_update().unwrap();
    got.extend(first.events().drain());
    let bytes = first.checkpoint_bytes().unwrap();
    drop(first);
    let mut resumed =
        Trainer::from_checkpoint(&bytes, CommandSender::default(), EventQueue::new(1 << 16))
            .unwrap();
    got.extend(run_to_end(&mut resumed));
    // Every iteration, its bias report (the tracker is restored) and ε included.
    assert_eq!(
        deterministic_part(&want),
        deterministic_part(&metrics(&got))
    );
    assert_eq!(full.global_step(), resumed.global_step());
    let timeless = |t: &Trainer| {
        let mut s = t.state().clone();
        s.wall_s = 0.0;
        s.cpu_s = 0.0;
        s.timings = Default::default();
        s
    };
    assert!(
        timeless(&full) == timeless(&resumed),
        "the whole saved state"
    );
}

#[test]
fn resume_reproduces_an_uninterrupted_run() {
    resume_matches(cartpole(3, 5_000), 7);
    // Partial GAE (carried samples in the buffer), observation and reward normalization,
    // a Gaussian policy with NoisyLinear layers.
    let mut cfg = PpoConfig::for_env("Pendulum-v1");
    cfg.horizon = 64;
    cfg.partial = 24.into();
    cfg.num_envs = 2;
    cfg.noisy = true;
    cfg.total_steps = 1_500;
    cfg.num_minibatches = 4;
    resume_matches(RunConfig::new("Pendulum-v1", cfg), 5);
}

#[test]
fn auto_partial_moves_and_a_resumed_auto_run_equals_an_uninterrupted_one() {
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.horizon = 64;
    cfg.partial = pgae::gae::PartialRule::Auto;
    cfg.total_steps = 8_000;
    let run = RunConfig::new("CartPole-v1", cfg);
    let mut t = Trainer::new(run.clone()).unwrap();
    let m = metrics(&run_to_end(&mut t));
    // Plain PPO until the bias is measured, then ε follows the rule (and is reported).
    assert_eq!(m[0].partial, 64);
    assert!(
        m.iter().any(|x| x.next_partial < 64),
        "auto never lowered ε: {:?}",
        m.iter().map(|x| x.next_partial).collect::<Vec<_>>()
    );
    assert!(
        m.iter()
            .all(|x| x.bias.auto.is_some() && x.auto_threshold.is_some())
    );
    for w in m.windows(2) {
        assert_eq!(
            w[1].partial, w[0].next_partial,
            "the chosen ε is the next window's"
        );
        let (a, b) = (w[0].next_partial, w[1].next_partial);
        assert!(
            b * 2 >= a && b <= a * 2,
            "ε moved by more than a factor 2: {a} → {b}"
        );
    }
    resume_matches(run, 9);
}

#[test]
fn corrupt_checkpoints_are_refused_with_a_reason() {
    let mut t = Trainer::new(cartpole(1, 600)).unwrap();
    run_to_end(&mut t);
    let bytes = t.checkpoint_bytes().unwrap();
    let load = |b: &[u8]| {
        Trainer::from_checkpoint(b, CommandSender::default(), EventQueue::new(8))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let mut flipped = bytes.clone();
    let k = flipped.len() / 2;
    flipped[k] ^= 0x40;
    assert!(
        load(&flipped).contains("checksum mismatch"),
        "{}",
        load(&flipped)
    );
    assert!(load(&bytes[..bytes.len() - 10]).contains("checksum mismatch"));
    assert!(load(b"hello").contains("not a pgae checkpoint"));
    let mut v2 = bytes.clone();
    v2[8] = 9;
    assert!(load(&v2).contains("version 9"));
    assert!(Trainer::from_checkpoint(&bytes, CommandSender::default(), EventQueue::new(8)).is_ok());
}

#[test]
fn commands_are_validated_acknowledged_and_applied_at_the_next_boundary() {
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.total_steps = 50_000;
    let mut t = Trainer::new(RunConfig::new("CartPole-v1", cfg)).unwrap();
    let (cmd, events) = (t.commands(), t.events());
    let bad = cmd.send(Command::Set(PpoOverrides {
        partial: Some(33.into()),
        ..Default::default()
    })); // T = 32
    let good = cmd.send(Command::Set(PpoOverrides {
        horizon: Some(48),
        partial: Some(16.into()),
        ..Default::default()
    }));
    let gamma = cmd.send(Command::Set(PpoOverrides {
        gamma: Some(1.5),
        ..Default::default()
    }));
    // Run past the first boundary and one full iteration.
    while t.iteration() < 2 {
        t.step_for(Duration::from_millis(5)).unwrap();
    }
    let evs = events.drain();
    let acks: Vec<_> = evs
        .iter()
        .filter_map(|e| {
            if let Event::Ack(a) = e {
                Some(a.clone())
            } else {
                None
            }
        })
        .collect();
    let find = |id| acks.iter().find(|a| a.id == id).expect("acknowledged");
    let e = find(bad).result.clone().unwrap_err();
    assert!(e.contains("partial = 33 with T = 32"), "{e}");
    assert_eq!(find(good).result, Ok(()));
    assert_eq!(find(good).iteration, 0);
    assert!(find(gamma).result.clone().unwrap_err().contains("gamma"));
    assert_eq!((t.config().horizon, t.config().partial), (48, 16.into()));
    assert_eq!(t.config().gamma, 0.98, "a refused command changes nothing");
    let rollouts: Vec<_> = evs
        .iter()
        .filter_map(|e| {
            if let Event::Rollout(r) = e {
                Some(r.clone())
            } else {
                None
            }
        })
        .collect();
    assert!(rollouts.iter().all(|r| r.horizon == 48 && r.partial == 16));
    // Pause stops at the next boundary; SingleStep runs one iteration.
    cmd.send(Command::Pause);
    let mut s = Status::Running;
    for _ in 0..10_000 {
        s = t.step_for(Duration::from_millis(5)).unwrap();
        if s == Status::Paused {
            break;
        }
    }
    assert_eq!(s, Status::Paused);
    let it = t.iteration();
    let step = t.global_step();
    assert_eq!(
        t.step_for(Duration::from_millis(20)).unwrap(),
        Status::Paused
    );
    assert_eq!(t.global_step(), step, "paused: no steps");
    cmd.send(Command::SingleStep);
    while t.step_for(Duration::from_millis(5)).unwrap() != Status::Paused {}
    assert_eq!(t.iteration(), it + 1);
}

#[test]
fn partial_windows_carry_their_tail_into_the_next_rollout() {
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.horizon = 40;
    cfg.partial = 10.into();
    cfg.num_envs = 3;
    cfg.total_steps = 3_000;
    let mut t = Trainer::new(RunConfig::new("CartPole-v1", cfg)).unwrap();
    let events = run_to_end(&mut t);
    let history = metrics(&events);
    let rollouts: Vec<_> = events
        .into_iter()
        .filter_map(|e| {
            if let Event::Rollout(r) = e {
                Some(r)
            } else {
                None
            }
        })
        .collect();
    assert!(rollouts.len() > 5);
    let n = 3;
    for w in rollouts.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        for e in 0..n {
            let used = a.used[e];
            // Used: at least ε; all steps up to the last episode end in the window.
            let last_end = (0..40)
                .rev()
                .find(|&t| a.terminated[t * n + e] || a.truncated[t * n + e]);
            assert_eq!(used, 10usize.max(last_end.map_or(0, |j| j + 1)));
            // The next window starts with the carried samples, in order, then new steps.
            for k in 0..40 - used {
                assert_eq!(b.step_index[k * n + e], a.step_index[(used + k) * n + e]);
                assert_eq!(b.raw_reward[k * n + e], a.raw_reward[(used + k) * n + e]);
            }
            for k in 1..40 {
                assert!(b.step_index[k * n + e] > b.step_index[(k - 1) * n + e]);
            }
        }
    }
    // Every collected step is trained on exactly once (the final window's carried tail aside).
    let trained: usize = history.iter().map(|m| m.used_samples).sum();
    let carried = history.last().unwrap().carried_samples;
    assert_eq!(trained + carried, t.global_step() as usize);
}

/// An env whose reward becomes NaN after a few steps.
struct NanEnv {
    spec: EnvSpec,
    t: usize,
}

impl Env for NanEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn reset(&mut self, _: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.t = 0;
        obs[0] = 0.0;
        Ok(())
    }
    fn step(&mut self, _: Action, obs: &mut [f32]) -> Result<Transition, EnvError> {
        self.t += 1;
        obs[0] = self.t as f32 / 100.0;
        Ok(Transition {
            reward: if self.t > 20 { f64::NAN } else { 1.0 },
            terminated: false,
            truncated: false,
        })
    }
    fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            state: vec![],
            extra: vec![self.t as i64],
            rng: [0; 4],
        }
    }
    fn restore(&mut self, s: &EnvSnapshot) -> Result<(), EnvError> {
        self.t = s.extra[0] as usize;
        Ok(())
    }
}

#[test]
fn nan_rewards_stop_training_with_a_clear_error() {
    let spec = env::make("CartPole-v1").unwrap().spec().clone();
    let spec = EnvSpec {
        id: "Nan-v0".into(),
        observation_space: env::Space::Box {
            low: vec![0.0],
            high: vec![1.0],
        },
        ..spec
    };
    let envs: Vec<Box<dyn Env>> = (0..2)
        .map(|_| {
            Box::new(NanEnv {
                spec: spec.clone(),
                t: 0,
            }) as Box<dyn Env>
        })
        .collect();
    let envs = VecEnv::from_envs(envs, Parallelism::Sequential).unwrap();
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.num_envs = 2;
    let mut t = Trainer::with_vec_env(
        RunConfig::new("Nan-v0", cfg),
        envs,
        CommandSender::default(),
        EventQueue::new(64),
    )
    .unwrap();
    let err = loop {
        match t.step_for(Duration::from_millis(10)) {
            Ok(_) => continue,
            Err(e) => break e,
        }
    };
    assert!(matches!(err, TrainError::NonFinite(_)), "{err}");
    assert!(
        err.to_string().contains("reward") && err.to_string().contains("non-finite"),
        "{err}"
    );
    assert!(
        t.events()
            .drain()
            .iter()
            .any(|e| matches!(e, Event::Failed(_)))
    );
    // Stepping again returns the same error instead of panicking.
    assert!(t.step_for(Duration::from_millis(1)).is_err());
}

#[test]
fn bad_configuration_is_an_error() {
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.partial = 64.into();
    let e = Trainer::new(RunConfig::new("CartPole-v1", cfg))
        .err()
        .unwrap();
    assert!(e.to_string().contains("partial = 64 with T = 32"), "{e}");
    let e = Trainer::new(RunConfig::new("Nope-v0", PpoConfig::default()))
        .err()
        .unwrap();
    assert!(e.to_string().contains("unknown environment"), "{e}");
}

#[test]
fn evaluation_runs_the_deterministic_policy() {
    let mut t = Trainer::new(cartpole(1, 2_000)).unwrap();
    run_to_end(&mut t);
    let a = t.evaluate(3, 5).unwrap();
    let b = t.evaluate(3, 5).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.len(), 3);
    assert!(a.iter().all(|(r, l)| *r == *l as f64 && *l >= 1));
}

#[test]
fn a_run_warm_started_from_a_trained_policy_acts_as_that_policy_and_trains_on() {
    let mut src = Trainer::new(cartpole(1, 40_000)).unwrap();
    run_to_end(&mut src);
    let bytes = src.checkpoint_bytes().unwrap();
    let trained = src.evaluate(5, 11).unwrap();
    let mean = |eps: &[(f64, usize)]| eps.iter().map(|e| e.0).sum::<f64>() / eps.len() as f64;

    let mut t = Trainer::new(cartpole(2, 4_000)).unwrap();
    let fresh = t.evaluate(5, 11).unwrap();
    assert!(
        mean(&trained) > 3.0 * mean(&fresh),
        "the source run learned ({} vs {})",
        mean(&trained),
        mean(&fresh)
    );
    t.warm_start(&bytes, "runs/src").unwrap();
    // The same deterministic policy: the same evaluation episodes, step for step.
    assert_eq!(t.evaluate(5, 11).unwrap(), trained);
    let from = t.run_config().init_from.clone().unwrap();
    assert_eq!(
        (from.source.as_str(), from.env_id.as_str(), from.global_step),
        ("runs/src", "CartPole-v1", src.global_step())
    );
    assert_eq!(
        (t.global_step(), t.iteration()),
        (0, 0),
        "the new run's own counters"
    );
    // It trains on from there: its first episodes already score like the trained policy.
    let history = metrics(&run_to_end(&mut t));
    let first = history
        .iter()
        .find_map(|m| m.mean_return_last20)
        .expect("episodes ended");
    assert!(first > 3.0 * mean(&fresh), "first episodes {first}");
    let lr = t.config().learning_rate;
    assert!(
        history[0].learning_rate > 0.9 * lr,
        "its own schedule starts again at {lr}"
    );
    let e = t.warm_start(&bytes, "runs/src").unwrap_err().to_string();
    assert!(e.contains("before its first step"), "{e}");

    // What does not fit is refused with what differs.
    let mut p = PpoConfig::for_env("Pendulum-v1");
    p.num_envs = 1;
    let mut t = Trainer::new(RunConfig::new("Pendulum-v1", p)).unwrap();
    let e = t.warm_start(&bytes, "runs/src").unwrap_err().to_string();
    assert!(
        e.contains("policy for CartPole-v1") && e.contains("observation size 4 vs 3"),
        "{e}"
    );
    let mut small = cartpole(3, 1_000);
    small.ppo.hidden = 32;
    let mut t = Trainer::new(small).unwrap();
    let e = t.warm_start(&bytes, "runs/src").unwrap_err().to_string();
    assert!(e.contains("hidden 64 vs 32"), "{e}");
    let mut t = Trainer::new(cartpole(3, 1_000)).unwrap();
    let e = t.warm_start(&bytes[..100], "x").unwrap_err().to_string();
    assert!(e.contains("truncated"), "{e}");
}
