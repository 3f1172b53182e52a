//! The estimators against independent reference computations: naive O(T²) sums written
//! straight from the paper's equations (in f64), identities from the paper, and small cases
//! worked out by hand.

// Reference code indexes like the equations do.
#![allow(clippy::needless_range_loop)]

use crate::common::{Seq, close, naive_gae, naive_windows};
use pgae::gae::{self, Bootstrap, GaeParams, Steps};
use proptest::prelude::*;

// ---------------------------------------------------------------------------------------
// Strategies
// ---------------------------------------------------------------------------------------

/// Random sequences: episode ends (terminations and truncations) at any position, including
/// the first and the last step, with a configurable density.
fn seq_strategy(max_len: usize) -> impl Strategy<Value = Seq> {
    (1..=max_len, 0u32..=4).prop_flat_map(|(n, density)| {
        let flag = move || prop::collection::vec((0u32..10).prop_map(move |x| x < density), n);
        (
            prop::collection::vec(-10.0f32..10.0, n),
            prop::collection::vec(-10.0f32..10.0, n),
            prop::collection::vec(-10.0f32..10.0, n),
            flag(),
            flag(),
        )
            .prop_map(|(reward, value, next_value, terminated, truncated)| Seq {
                reward,
                value,
                next_value,
                terminated,
                truncated,
            })
    })
}

fn params_strategy() -> impl Strategy<Value = GaeParams> {
    (
        prop_oneof![Just(0.0f32), Just(1.0f32), 0.0f32..=1.0],
        prop_oneof![Just(0.0f32), Just(1.0f32), 0.0f32..=1.0],
        prop_oneof![Just(Bootstrap::Value), Just(Bootstrap::Zero)],
    )
        .prop_map(|(gamma, gae_lambda, bootstrap)| GaeParams {
            gamma,
            gae_lambda,
            bootstrap,
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    /// The truncated GAE of one window equals Eq. 13 summed naively.
    #[test]
    fn truncated_gae_matches_eq13(s in seq_strategy(60), p in params_strategy()) {
        let adv = gae::truncated_gae(&p, &s.steps()).unwrap();
        for (t, a) in adv.iter().enumerate() {
            let want = naive_gae(&s, t, Some(s.len()), &p).unwrap();
            prop_assert!(close(*a as f64, want), "t={t}: {a} vs {want}");
        }
    }

    /// The full-episode GAE equals Eq. 16 summed naively, and is undefined exactly for the
    /// trailing unfinished episode.
    #[test]
    fn full_gae_matches_eq16(s in seq_strategy(80), p in params_strategy()) {
        let full = gae::full_gae(&p, &s.steps()).unwrap();
        for (t, a) in full.iter().enumerate() {
            let want = naive_gae(&s, t, None, &p);
            prop_assert_eq!(a.is_some(), want.is_some(), "t={}", t);
            if let (Some(a), Some(w)) = (a, want) {
                prop_assert!(close(*a as f64, w), "t={t}: {a} vs {w}");
            }
        }
    }

    /// Partial GAE over a long sequence: windows, used steps, advantages and biases, against
    /// the simulated Algorithm 1 and the naive sums. Covers T = 1, ε = 1 and ε = T.
    #[test]
    fn analyze_matches_algorithm1(
        s in seq_strategy(150),
        p in params_strategy(),
        (horizon, partial) in (1usize..=24).prop_flat_map(|t| (Just(t), prop_oneof![Just(1), Just(t), 1..=t])),
    ) {
        let reports = gae::analyze(&p, &s.steps(), horizon, partial).unwrap();
        let windows = naive_windows(&s, horizon, partial);
        let got: Vec<(usize, usize)> = gae::partial_windows(&s.terminated, &s.truncated, horizon, partial)
            .unwrap().iter().map(|w| (w.start, w.used)).collect();
        prop_assert_eq!(&got, &windows);
        let mut used_by = vec![None; s.len()];
        for &(start, used) in &windows {
            for k in 0..used { used_by[start + k] = Some(start); }
        }
        for r in &reports {
            prop_assert_eq!(r.window_start, used_by[r.t]);
            prop_assert_eq!(r.used, used_by[r.t].is_some());
            match used_by[r.t] {
                Some(start) => {
                    let want = naive_gae(&s, r.t, Some(start + horizon), &p).unwrap();
                    let a = r.truncated_advantage.unwrap() as f64;
                    prop_assert!(close(a, want), "t={}: {} vs {}", r.t, a, want);
                    prop_assert!(close(r.ret.unwrap() as f64, want + s.value[r.t] as f64));
                    let full = naive_gae(&s, r.t, None, &p);
                    prop_assert_eq!(r.bias.is_some(), full.is_some());
                    if let Some(f) = full {
                        prop_assert!(close(r.bias.unwrap() as f64, f - want));
                    }
                }
                None => {
                    prop_assert!(r.truncated_advantage.is_none() && r.bias.is_none() && r.ret.is_none());
                }
            }
        }
    }

    /// Every step before the last window's end is used exactly once, in order.
    #[test]
    fn windows_tile_the_sequence(s in seq_strategy(150), (horizon, partial) in (1usize..=24).prop_flat_map(|t| (Just(t), 1..=t))) {
        let ws = gae::partial_windows(&s.terminated, &s.truncated, horizon, partial).unwrap();
        let mut next = 0;
        for w in &ws {
            prop_assert_eq!(w.start, next);
            prop_assert!(w.used >= partial && w.used <= horizon);
            next += w.used;
        }
        prop_assert!(next + horizon > s.len(), "a complete window was left out");
    }

    /// The batched (time-major, N envs) kernel equals the naive sum per env.
    #[test]
    fn batch_matches_per_env(
        n_envs in 1usize..6,
        rows in 1usize..30,
        p in params_strategy(),
        seed in any::<u64>(),
    ) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let len = rows * n_envs;
        let mut draw = |_: usize| rng.random_range(-5.0f32..5.0);
        let reward: Vec<f32> = (0..len).map(&mut draw).collect();
        let value: Vec<f32> = (0..len).map(&mut draw).collect();
        let next_value: Vec<f32> = (0..len).map(&mut draw).collect();
        let terminated: Vec<bool> = reward.iter().map(|r| *r > 4.0).collect();
        let truncated: Vec<bool> = value.iter().map(|v| *v > 4.0).collect();
        let batch = Steps { reward: &reward, value: &value, next_value: &next_value, terminated: &terminated, truncated: &truncated };
        let adv = gae::truncated_gae_batch(&p, n_envs, &batch).unwrap();
        for e in 0..n_envs {
            let col = |xs: &[f32]| (0..rows).map(|t| xs[t * n_envs + e]).collect::<Vec<_>>();
            let colb = |xs: &[bool]| (0..rows).map(|t| xs[t * n_envs + e]).collect::<Vec<_>>();
            let s = Seq { reward: col(&reward), value: col(&value), next_value: col(&next_value), terminated: colb(&terminated), truncated: colb(&truncated) };
            for t in 0..rows {
                let want = naive_gae(&s, t, Some(rows), &p).unwrap();
                prop_assert!(close(adv[t * n_envs + e] as f64, want));
            }
        }
    }

    /// Eq. 19: with no episode end between t and the window's last step, the bias decays
    /// geometrically: B_t = (γλ)^{(T−1)−t} · B_{T−1} (0-based), in both bootstrap modes.
    #[test]
    fn bias_decays_geometrically(
        horizon in 2usize..30,
        extra in 1usize..30,
        gamma in 0.5f32..1.0,
        gae_lambda in 0.5f32..1.0,
        zero in any::<bool>(),
        seed in any::<u64>(),
    ) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let n = horizon + extra;
        let mut s = Seq {
            reward: (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect(),
            value: (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect(),
            next_value: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
        };
        for t in 0..n - 1 { s.next_value[t] = s.value[t + 1]; }
        s.terminated[n - 1] = true; // the episode ends after the window
        let p = GaeParams { gamma, gae_lambda, bootstrap: if zero { Bootstrap::Zero } else { Bootstrap::Value } };
        let r = gae::analyze(&p, &s.steps(), horizon, horizon).unwrap();
        let b_last = r[horizon - 1].bias.unwrap() as f64;
        let c = (gamma * gae_lambda) as f64;
        for t in 0..horizon {
            let want = c.powi((horizon - 1 - t) as i32) * b_last;
            let got = r[t].bias.unwrap() as f64;
            prop_assert!((got - want).abs() <= 1e-4 * (1.0 + want.abs()), "t={t}: {got} vs {want}");
        }
    }

    /// Eq. 15: the truncated GAE is the λ-weighted average of the k-step advantages
    /// Â^(k)_t = −V(s_t) + Σ_{l<k} γ^l r_{t+l} + γ^k V(s_{t+k}) (Eq. 14). With K = T − t
    /// estimators available in the window the finite form is
    /// (1−λ) Σ_{k=1}^{K−1} λ^{k−1} Â^(k)_t + λ^{K−1} Â^(K)_t: the longest estimator takes the
    /// remaining weight (the paper prints the infinite-horizon weights (1−λ)λ^{k−1} for all k).
    #[test]
    fn gae_is_lambda_average_of_k_step(horizon in 1usize..25, gamma in 0.0f32..=1.0, gae_lambda in 0.0f32..=1.0, seed in any::<u64>()) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let reward: Vec<f32> = (0..horizon).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        // V(s_0) .. V(s_T): value[t] = vs[t], next_value[t] = vs[t + 1].
        let vs: Vec<f32> = (0..=horizon).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        let s = Seq {
            reward: reward.clone(),
            value: vs[..horizon].to_vec(),
            next_value: vs[1..].to_vec(),
            terminated: vec![false; horizon],
            truncated: vec![false; horizon],
        };
        let p = GaeParams { gamma, gae_lambda, bootstrap: Bootstrap::Value };
        let adv = gae::truncated_gae(&p, &s.steps()).unwrap();
        let (g, l) = (gamma as f64, gae_lambda as f64);
        for t in 0..horizon {
            let k_step = |k: usize| -> f64 {
                let disc: f64 = (0..k).map(|j| g.powi(j as i32) * reward[t + j] as f64).sum();
                -(vs[t] as f64) + disc + g.powi(k as i32) * vs[t + k] as f64
            };
            let kk = horizon - t;
            let mut want: f64 = (1..kk).map(|k| (1.0 - l) * l.powi(k as i32 - 1) * k_step(k)).sum();
            want += l.powi(kk as i32 - 1) * k_step(kk);
            prop_assert!(close(adv[t] as f64, want), "t={t}: {} vs {want}", adv[t]);
        }
    }
}

// ---------------------------------------------------------------------------------------
// Hand-worked cases (γ = 0.5, λ = 0.5 so that γλ = 0.25 and every number is exact in binary)
// ---------------------------------------------------------------------------------------

fn hand_seq() -> Seq {
    // t:          0     1     2     3     4     5
    // reward:     1     0     2     1     0     4
    // value:      0     1     0     2     0     1
    // next_value: 1     0     2     0     1     0
    // terminated:                         (t=5)
    // truncated:              (t=2)
    Seq {
        reward: vec![1.0, 0.0, 2.0, 1.0, 0.0, 4.0],
        value: vec![0.0, 1.0, 0.0, 2.0, 0.0, 1.0],
        next_value: vec![1.0, 0.0, 2.0, 0.0, 1.0, 0.0],
        terminated: vec![false, false, false, false, false, true],
        truncated: vec![false, false, true, false, false, false],
    }
}

#[test]
fn hand_worked_full_gae() {
    let s = hand_seq();
    let p = GaeParams {
        gamma: 0.5,
        gae_lambda: 0.5,
        bootstrap: Bootstrap::Value,
    };
    // δ_t = r + γ(1−term)·nv − v:
    // δ0 = 1 + 0.5·1 − 0 = 1.5
    // δ1 = 0 + 0.5·0 − 1 = −1
    // δ2 = 2 + 0.5·2 − 0 = 3       (truncated: still bootstraps)
    // δ3 = 1 + 0.5·0 − 2 = −1
    // δ4 = 0 + 0.5·1 − 0 = 0.5
    // δ5 = 4 + 0      − 1 = 3       (terminated)
    // Episode 1 = steps 0..=2, episode 2 = steps 3..=5; γλ = 0.25:
    // Â2 = 3;  Â1 = −1 + 0.25·3 = −0.25;  Â0 = 1.5 + 0.25·(−0.25) = 1.4375
    // Â5 = 3;  Â4 = 0.5 + 0.25·3 = 1.25;  Â3 = −1 + 0.25·1.25 = −0.6875
    let full = gae::full_gae(&p, &s.steps()).unwrap();
    let want = [1.4375, -0.25, 3.0, -0.6875, 1.25, 3.0];
    for (t, w) in want.iter().enumerate() {
        assert_eq!(full[t], Some(*w), "t={t}");
    }
}

#[test]
fn hand_worked_partial_windows_and_bias() {
    let s = hand_seq();
    // T = 2, ε = 1, zero bootstrap at the cut.
    let p = GaeParams {
        gamma: 0.5,
        gae_lambda: 0.5,
        bootstrap: Bootstrap::Zero,
    };
    // Window [0,2): no episode end → use step 0, carry step 1. At the cut (t=1, not done)
    //   δ1' = r − v = 0 − 1 = −1, so Â0 = 1.5 + 0.25·(−1) = 1.25.
    //   Full Â0 = 1.4375 ⇒ B0 = 0.1875.
    // Window [1,3): step 2 is an episode end (truncated) at relative index 1 ⇒ use both.
    //   Â2 = δ2 = 3 (truncation bootstraps in both modes), Â1 = −1 + 0.25·3 = −0.25, B = 0.
    // Window [3,5): no end → use step 3. Cut at t=4: δ4' = 0 − 0 = 0 ⇒ Â3 = −1, B3 = 0.3125.
    // Window [4,6): end at relative 1 ⇒ use both: Â4 = 0.5 + 0.25·3 = 1.25, Â5 = 3.
    let r = gae::analyze(&p, &s.steps(), 2, 1).unwrap();
    let starts: Vec<_> = r.iter().map(|x| x.window_start).collect();
    assert_eq!(
        starts,
        [Some(0), Some(1), Some(1), Some(3), Some(4), Some(4)]
    );
    let adv: Vec<_> = r.iter().map(|x| x.truncated_advantage.unwrap()).collect();
    assert_eq!(adv, [1.25, -0.25, 3.0, -1.0, 1.25, 3.0]);
    let bias: Vec<_> = r.iter().map(|x| x.bias.unwrap()).collect();
    assert_eq!(bias, [0.1875, 0.0, 0.0, 0.3125, 0.0, 0.0]);
    // Returns = Â + V.
    let ret: Vec<_> = r.iter().map(|x| x.ret.unwrap()).collect();
    assert_eq!(ret, [1.25, 0.75, 3.0, 1.0, 1.25, 4.0]);
}

#[test]
fn hand_worked_plain_ppo_leaves_tail_unused() {
    let s = hand_seq();
    let p = GaeParams {
        gamma: 0.5,
        gae_lambda: 0.5,
        bootstrap: Bootstrap::Value,
    };
    // T = ε = 4: one window [0,4) (the next would need steps 4..8), so steps 4 and 5 are in
    // no window. Cut at t=3 with value bootstrap: δ3 = −1 as in the full GAE, and the episode
    // ending at t=2 cuts the recursion, so Â0..Â2 match the full GAE: B = 0 there.
    // Â3 = δ3 = −1 vs full −0.6875 ⇒ B3 = 0.3125 = (γλ)^0 · (0.25 · Â4) = 0.25 · 1.25.
    let r = gae::analyze(&p, &s.steps(), 4, 4).unwrap();
    assert_eq!(r.iter().filter(|x| x.used).count(), 4);
    assert!(!r[4].used && !r[5].used);
    assert_eq!(r[3].bias, Some(0.3125));
    assert_eq!(r[0].bias, Some(0.0));
}

#[test]
fn errors_are_typed_and_name_the_fix() {
    let s = hand_seq();
    let p = GaeParams::default();
    let e = gae::analyze(&p, &s.steps(), 4, 5).unwrap_err();
    assert!(matches!(
        e,
        gae::GaeError::Partial {
            partial: 5,
            horizon: 4
        }
    ));
    let mut bad = s.clone();
    bad.value[3] = f32::INFINITY;
    let e = gae::analyze(&p, &bad.steps(), 2, 2).unwrap_err();
    assert!(matches!(
        e,
        gae::GaeError::NonFinite {
            name: "value",
            index: 3,
            ..
        }
    ));
}
