//! The live controls under stress: a second thread sends thousands of random commands (every
//! `Command::Set` field with values inside and outside their ranges, the fields a run is
//! built from, pause / step / resume / reset / save) while the trainer runs. Every command
//! gets exactly one answer, applied at a stated iteration or refused with a reason; the
//! iterations it reports stay consistent with what was applied; nothing panics; a run that
//! the values make diverge stops with a message that says so, and Reset starts it over.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use pgae::events::{Command, Event};
use pgae::gae::{Bootstrap, PartialRule};
use pgae::ppo::{PpoConfig, PpoOverrides};
use pgae::trainer::{RunConfig, Trainer};

/// The commands, reproducible from the seed printed with the counts.
struct Rng(crate::common::SplitMix);

impl Rng {
    fn u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    fn below(&mut self, n: u64) -> u64 {
        self.u64() % n
    }
    fn chance(&mut self, p: f64) -> bool {
        (self.u64() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
    /// One of `inside` (a value a user would set) or `outside` (a typo, out of range).
    fn pick<T: Clone>(&mut self, inside: &[T], outside: &[T]) -> T {
        if outside.is_empty() || self.chance(0.7) {
            inside[self.below(inside.len() as u64) as usize].clone()
        } else {
            outside[self.below(outside.len() as u64) as usize].clone()
        }
    }
}

fn random_set(r: &mut Rng) -> PpoOverrides {
    let mut o = PpoOverrides::default();
    // One to three fields at a time.
    for _ in 0..1 + r.below(3) {
        match r.below(16) {
            0 => o.horizon = Some(r.pick(&[8, 16, 32, 64, 200], &[0, 1 << 21, usize::MAX])),
            1 => {
                o.partial = Some(r.pick(
                    &[
                        PartialRule::Fixed(4),
                        PartialRule::Fixed(16),
                        PartialRule::Full,
                        PartialRule::Auto,
                    ],
                    &[PartialRule::Fixed(0), PartialRule::Fixed(100_000)],
                ))
            }
            2 => o.gamma = Some(r.pick(&[0.9, 0.99, 1.0], &[-0.5, 1.5, f32::NAN])),
            3 => o.gae_lambda = Some(r.pick(&[0.0, 0.8, 0.95], &[2.0, f32::INFINITY])),
            // 1e30: a value the run takes but diverges with.
            4 => o.learning_rate = Some(r.pick(&[1e-4, 3e-4, 1e-3, 1e30], &[-1.0, f32::NAN])),
            5 => o.clip_coef = Some(r.pick(&[0.1, 0.2], &[-0.2])),
            6 => o.ent_coef = Some(r.pick(&[0.0, 0.01], &[f32::NEG_INFINITY])),
            7 => o.update_epochs = Some(r.pick(&[1, 2, 4], &[0, 10_001])),
            8 => o.num_minibatches = Some(r.pick(&[1, 2, 4], &[0, 1 << 30])),
            9 => o.auto_tau = Some(r.pick(&[0.05, 0.2], &[-1.0, f32::NAN])),
            10 => o.bootstrap = Some(r.pick(&[Bootstrap::Zero, Bootstrap::Value], &[])),
            11 => o.total_steps = Some(r.pick(&[50_000, 2_000_000], &[0])),
            12 => o.max_grad_norm = Some(r.pick(&[0.5, 5.0], &[-0.5])),
            // Fields the run is built from: always refused.
            13 => o.num_envs = Some(r.pick(&[2, 8], &[0])),
            14 => o.hidden = Some(r.pick(&[32, 128], &[1 << 20])),
            _ => o.seed = Some(r.below(100)),
        }
    }
    o
}

fn random_command(r: &mut Rng) -> Command {
    match r.below(20) {
        0..=13 => Command::Set(random_set(r)),
        14 => Command::Pause,
        15 | 16 => Command::Resume,
        17 => Command::SingleStep,
        18 => Command::Reset,
        _ => Command::Save,
    }
}

/// What the storm's answers and iterations showed.
#[derive(Default)]
struct Stats {
    answers: BTreeMap<u64, Result<(), String>>,
    reasons: BTreeMap<String, usize>,
    iterations: usize,
    failures: usize,
    nonfinite: usize,
    warned_nonfinite: bool,
    /// T as last applied: what the next iteration must report.
    horizon: usize,
    /// (iteration, global step) of the last iteration since the last reset.
    last: Option<(u64, u64)>,
}

impl Stats {
    fn check(&mut self, e: Event) {
        match e {
            Event::Ack(a) => {
                if let Err(why) = &a.result {
                    assert!(!why.trim().is_empty(), "a refusal without a reason: {a:?}");
                    let key: String = why
                        .split([':', '('])
                        .next()
                        .unwrap_or("")
                        .chars()
                        .take(60)
                        .collect();
                    *self.reasons.entry(key).or_default() += 1;
                } else {
                    match &a.command {
                        Command::Set(o) => {
                            if let Some(h) = o.horizon {
                                self.horizon = h;
                            }
                        }
                        Command::Reset => self.last = None,
                        _ => {}
                    }
                }
                assert!(
                    self.answers.insert(a.id, a.result).is_none(),
                    "command {} answered twice",
                    a.id
                );
            }
            Event::Iteration(m) => {
                self.iterations += 1;
                assert_eq!(
                    m.horizon, self.horizon,
                    "iteration {} ran with T {}",
                    m.iteration, m.horizon
                );
                assert!(
                    m.partial >= 1 && m.partial <= m.horizon,
                    "ε {} outside [1, T]",
                    m.partial
                );
                if let Some((it, step)) = self.last {
                    assert_eq!(m.iteration, it + 1, "iterations count up by one");
                    // Equal after a smaller T: a window already full of carried samples
                    // trains on them before any new step.
                    assert!(
                        m.global_step >= step,
                        "steps never go back: {} after {step}",
                        m.global_step
                    );
                }
                self.last = Some((m.iteration, m.global_step));
                let values = [m.policy_loss, m.value_loss, m.entropy, m.approx_kl];
                if values.iter().any(|v| !v.is_finite()) {
                    self.nonfinite += 1;
                }
            }
            Event::Warning(w) if w.contains("non-finite") => self.warned_nonfinite = true,
            Event::Failed(why) => {
                self.failures += 1;
                assert!(
                    why.contains("non-finite") || why.contains("diverged"),
                    "a failure that does not say why: {why}"
                );
            }
            _ => {}
        }
    }

    fn refused_of(&self, sent: &BTreeMap<u64, Command>) -> usize {
        sent.keys().filter(|id| self.answers[id].is_err()).count()
    }
}

#[test]
fn thousands_of_random_commands_while_training_are_each_answered() {
    const SEED: u64 = 0xC0_FFEE;
    const COMMANDS: u64 = 3000;
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.num_envs = 2;
    cfg.horizon = 16;
    cfg.partial = 8.into();
    cfg.update_epochs = 2;
    cfg.num_minibatches = 2;
    cfg.total_steps = 2_000_000;
    let mut t = Trainer::new(RunConfig::new("CartPole-v1", cfg)).unwrap();
    let tx = t.commands();
    let events = t.events();
    let mut sender = Some(std::thread::spawn(move || {
        let mut r = Rng(crate::common::SplitMix(SEED));
        let mut sent = BTreeMap::new();
        for _ in 0..COMMANDS {
            let c = random_command(&mut r);
            sent.insert(tx.send(c.clone()), c);
            // About 2 s in all: the commands fall between and inside many iterations.
            std::thread::sleep(Duration::from_micros(r.below(1500)));
        }
        (sent, tx)
    }));

    let mut st = Stats {
        horizon: 16,
        ..Default::default()
    };
    let t0 = Instant::now();
    let mut done_sending = None;
    loop {
        // An error stops training until a Reset: the commands are answered all the same.
        let _ = t.step_for(Duration::from_millis(3));
        for e in events.drain() {
            st.check(e);
        }
        if sender.as_ref().is_some_and(|s| s.is_finished()) {
            done_sending = Some(sender.take().unwrap().join().unwrap());
        }
        if let Some((sent, _)) = &done_sending
            && st.answers.len() == sent.len()
        {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "commands unanswered after 10 min: {} of {COMMANDS}",
            st.answers.len()
        );
    }
    let (sent, tx) = done_sending.unwrap();
    let storm = t0.elapsed();
    assert_eq!(
        st.answers.keys().collect::<Vec<_>>(),
        sent.keys().collect::<Vec<_>>(),
        "every command answered once"
    );
    // The built-from fields are always refused; a Set with a NaN always too.
    for (id, c) in &sent {
        if let Command::Set(o) = c {
            let built = o.num_envs.is_some() || o.hidden.is_some() || o.seed.is_some();
            let nan = o.gamma.is_some_and(f32::is_nan) || o.learning_rate.is_some_and(f32::is_nan);
            if built || nan {
                assert!(st.answers[id].is_err(), "command {id} {c:?} was applied");
            }
        }
    }
    if st.nonfinite > 0 {
        assert!(
            st.warned_nonfinite || st.failures > 0,
            "non-finite losses without a message"
        );
    }
    // Still trains after all that: started over (a run the storm made diverge is stopped
    // until a Reset), sane settings set, resumed.
    tx.send(Command::Reset);
    tx.send(Command::Set(PpoOverrides {
        learning_rate: Some(3e-4),
        horizon: Some(16),
        partial: Some(8.into()),
        update_epochs: Some(2),
        num_minibatches: Some(2),
        total_steps: Some(2_000_000),
        ..Default::default()
    }));
    tx.send(Command::Resume);
    let before = st.iterations;
    let t1 = Instant::now();
    while st.iterations < before + 3 {
        assert!(
            t1.elapsed() < Duration::from_secs(120),
            "no training after the storm"
        );
        let _ = t.step_for(Duration::from_millis(5));
        for e in events.drain() {
            st.check(e);
        }
    }
    assert!(t.failure().is_none());
    let refused = st.refused_of(&sent);
    println!(
        "control stress (seed {SEED:#x}, {storm:.1?}): {} commands, {} applied, {refused} refused with a \
         reason, {} iterations checked, {} with non-finite losses, {} runs stopped by divergence \
         and reset; refusals by reason: {:?}",
        sent.len(),
        sent.len() - refused,
        st.iterations,
        st.nonfinite,
        st.failures,
        st.reasons
    );
    assert!(
        refused > 0 && refused < sent.len(),
        "a storm both applies and refuses"
    );
    assert!(
        st.iterations > 20,
        "the run trained during the storm: {} iterations",
        st.iterations
    );
}

#[test]
fn a_live_window_that_cannot_fit_this_machine_is_refused_before_allocating() {
    // A live T is bounded by this machine's memory as a new run's settings are: 16 384 envs ×
    // T = 2²⁰ (each within its own bound) needs terabytes for the rollout buffer. Before the
    // check (docs/reliability.md, "A live Set …"), the trainer resized its buffer to it and the
    // process died allocating (seen: this test aborted with "memory allocation … failed").
    let mut cfg = PpoConfig::for_env("CartPole-v1");
    cfg.num_envs = 16_384;
    cfg.horizon = 8;
    cfg.partial = PartialRule::Full;
    cfg.total_steps = 1 << 30;
    let mut t = Trainer::new(RunConfig::new("CartPole-v1", cfg)).unwrap();
    let tx = t.commands();
    let events = t.events();
    let id = tx.send(Command::Set(PpoOverrides {
        horizon: Some(1 << 20),
        ..Default::default()
    }));
    let t0 = Instant::now();
    loop {
        t.step_for(Duration::from_millis(20)).unwrap();
        for e in events.drain() {
            if let Event::Ack(a) = e
                && a.id == id
            {
                let why = a.result.expect_err("T = 2^20 with 16 384 envs was applied");
                assert!(why.contains("this machine has"), "{why}");
                assert_eq!(t.config().horizon, 8, "the window stayed as it was");
                return;
            }
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the Set was not answered"
        );
    }
}
