//! The episode tracker behind the bias telemetry, against naive sums: episodes spanning
//! several windows, truncation vs termination, the episode cap, gaps, and Eq. 19's decay.

use crate::common::{Seq, close, naive_gae};
use pgae::events::RolloutEvent;
use pgae::gae::{BiasSummary, PositionStats, summarize};
use pgae::gae::{Bootstrap, GaeParams};
use pgae::trainer::BiasTracker;
use rand::{Rng, SeedableRng};

/// Replays Algorithm 1 over one sequence per env (env e's windows advance independently) and
/// returns the rollouts as the trainer would emit them, with naive truncated advantages.
fn rollouts(seqs: &[Seq], horizon: usize, partial: usize, p: &GaeParams) -> Vec<RolloutEvent> {
    let n = seqs.len();
    let mut start = vec![0usize; n];
    let mut out = vec![];
    for it in 0.. {
        if (0..n).any(|e| start[e] + horizon > seqs[e].len()) {
            break;
        }
        let len = n * horizon;
        let mut r = RolloutEvent {
            iteration: it,
            global_step: 0,
            num_envs: n,
            horizon,
            partial,
            gamma: p.gamma,
            gae_lambda: p.gae_lambda,
            bootstrap: p.bootstrap,
            raw_reward: vec![0.0; len],
            reward: vec![0.0; len],
            value: vec![0.0; len],
            next_value: vec![0.0; len],
            terminated: vec![false; len],
            truncated: vec![false; len],
            advantage: vec![0.0; len],
            used: vec![0; n],
            step_index: vec![0; len],
            env0_bias: vec![],
        };
        for e in 0..n {
            let s = &seqs[e];
            let mut last_end = None;
            for t in 0..horizon {
                let i = start[e] + t;
                let k = t * n + e;
                r.reward[k] = s.reward[i];
                r.value[k] = s.value[i];
                r.next_value[k] = s.next_value[i];
                r.terminated[k] = s.terminated[i];
                r.truncated[k] = s.truncated[i];
                r.step_index[k] = (e * 1_000_000 + i) as u64;
                r.advantage[k] = naive_gae(s, i, Some(start[e] + horizon), p).unwrap() as f32;
                if s.done(i) {
                    last_end = Some(t);
                }
            }
            r.used[e] = partial.max(last_end.map_or(0, |j| j + 1));
            start[e] += r.used[e];
        }
        out.push(r);
    }
    out
}

fn random_seq(rng: &mut impl Rng, len: usize, ends: &[(usize, bool)]) -> Seq {
    let mut s = Seq {
        reward: (0..len).map(|_| rng.random_range(-1.0f32..1.0)).collect(),
        value: (0..len).map(|_| rng.random_range(-1.0f32..1.0)).collect(),
        next_value: (0..len).map(|_| rng.random_range(-1.0f32..1.0)).collect(),
        terminated: vec![false; len],
        truncated: vec![false; len],
    };
    for &(i, term) in ends {
        if term {
            s.terminated[i] = true;
        } else {
            s.truncated[i] = true;
        }
    }
    s
}

#[test]
fn episodes_spanning_several_windows_match_the_naive_bias() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let p = GaeParams {
        gamma: 0.9,
        gae_lambda: 0.8,
        bootstrap: Bootstrap::Zero,
    };
    // Env 0: a terminated episode of 23 steps (spans ~6 windows of T = 8, ε = 4), then a
    // truncated one. Env 1: a truncation first, then a termination.
    let seqs = vec![
        random_seq(&mut rng, 80, &[(22, true), (40, false)]),
        random_seq(&mut rng, 80, &[(9, false), (33, true)]),
    ];
    let mut tracker = BiasTracker::new(1000);
    let samples: Vec<_> = rollouts(&seqs, 8, 4, &p)
        .iter()
        .flat_map(|r| tracker.observe(r))
        .collect();
    // Every step of the four complete episodes, once each.
    let mut steps: Vec<u64> = samples.iter().map(|s| s.step).collect();
    steps.sort();
    let mut want: Vec<u64> = (0..=40)
        .map(|i| i as u64)
        .chain((0..=33).map(|i| 1_000_000 + i as u64))
        .collect();
    want.sort();
    assert_eq!(steps, want);
    let mut biased = 0;
    for s in &samples {
        let seq = &seqs[s.env];
        let i = (s.step % 1_000_000) as usize;
        let full = naive_gae(seq, i, None, &p).unwrap();
        assert!(
            close(s.full_advantage as f64, full),
            "full at {}: {} vs {full}",
            s.step,
            s.full_advantage
        );
        assert!(close(s.bias as f64, full - s.truncated_advantage as f64));
        if s.ended_in_window {
            assert!(
                s.bias.abs() < 1e-5,
                "its window saw the episode's end: no bias"
            );
        } else {
            biased += 1;
        }
    }
    assert!(biased > 10);
    assert_eq!(tracker.dropped_episodes, 0);
}

#[test]
fn truncation_bootstraps_and_termination_does_not() {
    // Same numbers, one episode ending by termination, the other by truncation at the same
    // step: the last step's full GAE differs by exactly γ·next_value.
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let base = random_seq(&mut rng, 16, &[]);
    let p = GaeParams {
        gamma: 0.95,
        gae_lambda: 0.9,
        bootstrap: Bootstrap::Value,
    };
    let mut term = base.clone();
    term.terminated[11] = true;
    let mut trunc = base.clone();
    trunc.truncated[11] = true;
    let run = |s: &Seq| {
        let mut t = BiasTracker::new(100);
        rollouts(std::slice::from_ref(s), 4, 2, &p)
            .iter()
            .flat_map(|r| t.observe(r))
            .collect::<Vec<_>>()
    };
    let (a, b) = (run(&term), run(&trunc));
    let last =
        |v: &[pgae::gae::BiasSample]| v.iter().find(|s| s.step == 11).unwrap().full_advantage;
    let diff = last(&b) - last(&a);
    assert!((diff - 0.95 * base.next_value[11]).abs() < 1e-5, "{diff}");
}

#[test]
fn long_episodes_are_dropped_and_counted() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let p = GaeParams::default();
    // Episode 1: 30 steps (over the cap of 20), episode 2: 10 steps.
    let s = random_seq(&mut rng, 60, &[(29, true), (39, true)]);
    let mut t = BiasTracker::new(20);
    let samples: Vec<_> = rollouts(&[s], 5, 5, &p)
        .iter()
        .flat_map(|r| t.observe(r))
        .collect();
    assert_eq!(t.dropped_episodes, 1);
    let steps: Vec<u64> = samples.iter().map(|x| x.step).collect();
    assert_eq!(steps, (30..40).collect::<Vec<u64>>());
}

#[test]
fn a_missing_rollout_drops_the_episodes_in_flight() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(2);
    let p = GaeParams::default();
    let s = random_seq(&mut rng, 60, &[(12, true), (30, true)]);
    let rs = rollouts(&[s], 4, 4, &p);
    let mut t = BiasTracker::new(1000);
    let mut got = vec![];
    for (k, r) in rs.iter().enumerate() {
        if k == 5 {
            continue; // steps 20..24 never arrive
        }
        got.extend(t.observe(r));
    }
    assert_eq!(t.dropped_episodes, 1);
    assert!(
        got.iter().all(|x| x.step <= 12),
        "the episode with the hole yields nothing"
    );
    assert_eq!(got.len(), 13);
}

#[test]
fn bias_decays_like_gamma_lambda_towards_the_window_start() {
    // One long episode per env, no ends inside windows: |B_t| = (γλ)^{T−1−t} |B_{T−1}| for
    // every sample, so the fit recovers γλ.
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let p = GaeParams {
        gamma: 0.97,
        gae_lambda: 0.9,
        bootstrap: Bootstrap::Value,
    };
    let seqs: Vec<Seq> = (0..4)
        .map(|_| random_seq(&mut rng, 400, &[(399, true)]))
        .collect();
    let mut t = BiasTracker::new(10_000);
    let samples: Vec<_> = rollouts(&seqs, 16, 16, &p)
        .iter()
        .flat_map(|r| t.observe(r))
        .collect();
    let s = summarize(&samples, 16, (0.97 * 0.9f32) as f64);
    let d = s.fitted_decay.unwrap();
    assert!((d - 0.873).abs() < 1e-3, "fitted {d}");
    assert_eq!(s.mean_by_position.len(), 16);
    // The theory curve agrees with the measured one at every position.
    assert_eq!(s.theory_anchor, Some(15));
    for p in 0..16 {
        let (m, th) = (
            s.mean_abs_by_position[p].unwrap(),
            s.theory_by_position[p].unwrap(),
        );
        assert!(
            (m - th).abs() <= 1e-4 * (1.0 + m.abs()),
            "position {p}: {m} vs {th}"
        );
    }
}

#[test]
fn eq19_is_anchored_at_the_last_well_measured_position_and_extrapolated_past_it() {
    // ε = 8 of T = 16: only positions 0..8 are trained on, so only they are measured, with
    // |B_p| = c·g^{15−p} exactly (Eq. 19). Position 9 has 3 samples, too few to anchor on.
    let (t, g, c) = (16usize, 0.9f64, 2.0f64);
    let mut stats = vec![PositionStats::default(); t];
    for (p, st) in stats.iter_mut().enumerate().take(10) {
        let n = if p < 8 {
            20
        } else if p == 9 {
            3
        } else {
            0
        };
        for _ in 0..n {
            let b = c * g.powi((t - 1 - p) as i32);
            st.n += 1;
            st.sum += b;
            st.open_n += 1;
            st.open_abs_sum += b;
            st.open_sq_sum += b * b;
        }
    }
    let s = BiasSummary::from_stats(&stats, g);
    assert_eq!(s.theory_anchor, Some(7));
    for p in 0..t {
        // The naive formula: the curve the complete windows would have had.
        let want = c * g.powi((t - 1 - p) as i32);
        let got = s.theory_by_position[p].unwrap();
        assert!(
            (got - want).abs() < 1e-9 * want,
            "position {p}: {got} vs {want}"
        );
    }
    // No samples at all: no curve.
    let empty = BiasSummary::from_stats(&vec![PositionStats::default(); t], g);
    assert_eq!(empty.theory_anchor, None);
    assert!(empty.theory_by_position.iter().all(|x| x.is_none()));
}
