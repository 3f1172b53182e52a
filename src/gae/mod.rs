//! Advantage math over plain slices: no burn, no environments.
//!
//! Notation follows the paper ("Partial Advantage Estimator for PPO") and Gymnasium:
//!
//! * `reward[t]`, `value[t]` = V(s_t), `next_value[t]` = V(s_{t+1}); for a step that
//!   ended by time limit (`truncated`) `next_value` is the value of the *final*
//!   observation before the auto-reset.
//! * δ_t = r_t + γ·(1 − terminated_t)·next_value_t − value_t.
//! * Full-episode GAE (Eq. 16): Â^D_t = δ_t + γλ·(1 − done_t)·Â^D_{t+1}, done = terminated ∨ truncated.
//! * Truncated GAE over a window of T steps (Eq. 13): the same recursion, also cut at the
//!   window's last step, where δ uses `next_value` ([`Bootstrap::Value`], CleanRL/SB3) or
//!   is r − V ([`Bootstrap::Zero`], Eq. 12). If the window's last step is itself an episode
//!   end, the episode-end rule applies in both modes.
//! * Bias (Eq. 18): B_t = Â^D_t − Â^T_t.
//! * Partial windows (Algorithm 1): see [`partial_windows`].
//!
//! Batched data is *time-major*: element `(t, env)` of a block with `n_envs` columns sits at
//! `t * n_envs + env`, as in CleanRL's `(num_steps, num_envs)` buffers. A single environment's
//! sequence is the special case `n_envs = 1`.

use serde::{Deserialize, Serialize};

mod bias;
mod partial;

pub use bias::{
    BiasSample, BiasSummary, PositionStats, position_stats, summarize, summarize_stats,
};
pub use partial::{
    AUTO_MIN_SAMPLES, AutoChoice, PartialRule, PartialSchedule, StepReport, WindowSpan, analyze,
    auto_choice, partial_min, partial_windows, partial_windows_with, used_len,
};

/// What the last step of a rollout window bootstraps from when the episode goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Bootstrap {
    /// δ_{T} = r_T + γ·V(s_{T+1}) − V(s_T) (CleanRL, Stable-Baselines3).
    #[default]
    Value,
    /// δ_{T} = r_T − V(s_T) (paper Eq. 12 and the authors' code).
    Zero,
}

impl std::str::FromStr for Bootstrap {
    type Err = GaeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "value" => Ok(Bootstrap::Value),
            "zero" => Ok(Bootstrap::Zero),
            _ => Err(GaeError::Bootstrap(s.to_string())),
        }
    }
}

impl std::fmt::Display for Bootstrap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Bootstrap::Value => "value",
            Bootstrap::Zero => "zero",
        })
    }
}

/// Everything that can be wrong with the input of an estimator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GaeError {
    #[error("gamma must be in [0, 1], got {0}")]
    Gamma(f32),
    #[error("gae_lambda (λ) must be in [0, 1], got {0}")]
    Lambda(f32),
    #[error("horizon T must be at least 1, got {0}")]
    Horizon(usize),
    #[error(
        "ε: partial must satisfy 1 <= partial <= T, got partial = {partial} with T = {horizon}; lower --partial or raise --horizon (or give --partial T)"
    )]
    Partial { partial: usize, horizon: usize },
    #[error("number of environments must be at least 1, got {0}")]
    Envs(usize),
    #[error(
        "`{name}` has {got} elements, expected {expected} (all inputs must have the same length)"
    )]
    Length {
        name: &'static str,
        got: usize,
        expected: usize,
    },
    #[error(
        "`{name}` at step {index} is not a finite number ({value}); check the rewards and values for NaN or infinity"
    )]
    NonFinite {
        name: &'static str,
        index: usize,
        value: f32,
    },
    #[error("bootstrap mode must be `value` or `zero`, got `{0}`")]
    Bootstrap(String),
}

/// Discount, GAE λ and the rollout-end bootstrap mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaeParams {
    pub gamma: f32,
    #[serde(alias = "lambda")]
    pub gae_lambda: f32,
    pub bootstrap: Bootstrap,
}

impl Default for GaeParams {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            gae_lambda: 0.95,
            bootstrap: Bootstrap::Value,
        }
    }
}

impl GaeParams {
    pub fn new(gamma: f32, gae_lambda: f32, bootstrap: Bootstrap) -> Result<Self, GaeError> {
        let p = Self {
            gamma,
            gae_lambda,
            bootstrap,
        };
        p.validate()?;
        Ok(p)
    }

    pub fn validate(&self) -> Result<(), GaeError> {
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(GaeError::Gamma(self.gamma));
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return Err(GaeError::Lambda(self.gae_lambda));
        }
        Ok(())
    }
}

/// Checks 1 ≤ ε ≤ T.
pub fn validate_partial(horizon: usize, partial: usize) -> Result<(), GaeError> {
    if horizon == 0 {
        return Err(GaeError::Horizon(horizon));
    }
    if partial == 0 || partial > horizon {
        return Err(GaeError::Partial { partial, horizon });
    }
    Ok(())
}

/// Borrowed per-step data. For batched (time-major) data every slice has `steps * n_envs`
/// elements.
#[derive(Debug, Clone, Copy)]
pub struct Steps<'a> {
    pub reward: &'a [f32],
    pub value: &'a [f32],
    pub next_value: &'a [f32],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
}

/// Owned per-step data (what a [`Steps`] borrows): one environment's sequence, or a
/// time-major block.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Columns {
    pub reward: Vec<f32>,
    pub value: Vec<f32>,
    pub next_value: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
}

impl Columns {
    /// `len` steps of zeros and no episode ends.
    pub fn zeros(len: usize) -> Self {
        Self {
            reward: vec![0.0; len],
            value: vec![0.0; len],
            next_value: vec![0.0; len],
            terminated: vec![false; len],
            truncated: vec![false; len],
        }
    }

    pub fn steps(&self) -> Steps<'_> {
        Steps {
            reward: &self.reward,
            value: &self.value,
            next_value: &self.next_value,
            terminated: &self.terminated,
            truncated: &self.truncated,
        }
    }
}

impl<'a> Steps<'a> {
    pub fn len(&self) -> usize {
        self.reward.len()
    }

    pub fn is_empty(&self) -> bool {
        self.reward.is_empty()
    }

    /// Equal lengths and finite numbers; the error names the first offender.
    pub fn validate(&self) -> Result<(), GaeError> {
        self.validate_lengths()?;
        for (name, xs) in [
            ("reward", self.reward),
            ("value", self.value),
            ("next_value", self.next_value),
        ] {
            if let Some((index, &value)) = xs.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(GaeError::NonFinite { name, index, value });
            }
        }
        Ok(())
    }

    /// Equal lengths only.
    pub fn validate_lengths(&self) -> Result<(), GaeError> {
        let n = self.reward.len();
        for (name, got) in [
            ("value", self.value.len()),
            ("next_value", self.next_value.len()),
            ("terminated", self.terminated.len()),
            ("truncated", self.truncated.len()),
        ] {
            if got != n {
                return Err(GaeError::Length {
                    name,
                    got,
                    expected: n,
                });
            }
        }
        Ok(())
    }

    /// The sub-range `[start, end)` (of a single-env sequence, or rows × n_envs of a batch).
    pub fn slice(&self, start: usize, end: usize) -> Steps<'a> {
        Steps {
            reward: &self.reward[start..end],
            value: &self.value[start..end],
            next_value: &self.next_value[start..end],
            terminated: &self.terminated[start..end],
            truncated: &self.truncated[start..end],
        }
    }

    fn done(&self, i: usize) -> bool {
        self.terminated[i] || self.truncated[i]
    }
}

/// The unchecked kernel: the GAE recursion over a time-major block of `rows = len / n_envs`
/// steps, cut after the last row with the bootstrap rule of `bootstrap`. Returns whether every
/// output is finite (a NaN or infinity in any input shows up in its own step's output).
///
/// This is the fast path. With several envs the inner loop runs over environments, which do
/// not depend on each other, so it vectorizes; a single env is a plain scalar recursion.
fn gae_block(
    gamma: f32,
    gae_lambda: f32,
    bootstrap: Bootstrap,
    n_envs: usize,
    s: &Steps,
    out: &mut [f32],
) -> bool {
    let len = s.len();
    debug_assert_eq!(len % n_envs, 0);
    debug_assert_eq!(out.len(), len);
    let rows = len / n_envs;
    if rows == 0 {
        return true;
    }
    let c = gamma * gae_lambda;
    let boot = |te: bool, tr: bool| -> f32 {
        let b = match bootstrap {
            Bootstrap::Value => !te,
            // A time-limit truncation still bootstraps: it is an episode end, not a cut.
            Bootstrap::Zero => tr && !te,
        };
        b as u8 as f32
    };
    if n_envs == 1 {
        let last = rows - 1;
        let mut next = s.reward[last]
            + gamma * boot(s.terminated[last], s.truncated[last]) * s.next_value[last]
            - s.value[last];
        out[last] = next;
        for t in (0..last).rev() {
            let (te, tr) = (s.terminated[t], s.truncated[t]);
            let not_term = 1.0 - te as u8 as f32;
            let not_done = 1.0 - (te | tr) as u8 as f32;
            next =
                s.reward[t] + gamma * not_term * s.next_value[t] - s.value[t] + c * not_done * next;
            out[t] = next;
        }
        return all_finite(out);
    }
    // Last row: the window cut (or an episode end, whose rule wins).
    let last = (rows - 1) * n_envs;
    for i in 0..n_envs {
        let j = last + i;
        out[j] = s.reward[j] + gamma * boot(s.terminated[j], s.truncated[j]) * s.next_value[j]
            - s.value[j];
    }
    for t in (0..rows - 1).rev() {
        let lo = t * n_envs;
        let hi = lo + n_envs;
        let (head, tail) = out.split_at_mut(hi);
        let row = &mut head[lo..];
        let next = &tail[..n_envs];
        let inputs = s.reward[lo..hi]
            .iter()
            .zip(&s.value[lo..hi])
            .zip(&s.next_value[lo..hi])
            .zip(s.terminated[lo..hi].iter().zip(&s.truncated[lo..hi]));
        for ((o, nx), (((r, v), nv), (te, tr))) in row.iter_mut().zip(next).zip(inputs) {
            let not_term = 1.0 - *te as u8 as f32;
            let not_done = 1.0 - (*te | *tr) as u8 as f32;
            *o = r + gamma * not_term * nv - v + c * not_done * nx;
        }
    }
    all_finite(out)
}

/// Whether every element is finite, in one vectorizable pass (x·0 is 0 unless x is NaN or ±∞).
fn all_finite(xs: &[f32]) -> bool {
    let mut acc = [0.0f32; 8];
    let chunks = xs.chunks_exact(8);
    let rest = chunks.remainder();
    for ch in chunks {
        for k in 0..8 {
            acc[k] += ch[k] * 0.0;
        }
    }
    acc.iter().chain(rest).all(|x| (x * 0.0) == 0.0)
}

/// Truncated GAE (Eq. 13) of one window: all steps of `steps` form the window, so its last
/// step is the cut. Single environment.
pub fn truncated_gae(params: &GaeParams, steps: &Steps) -> Result<Vec<f32>, GaeError> {
    truncated_gae_batch(params, 1, steps)
}

/// Truncated GAE over a time-major block of `steps.len() / n_envs` rows: every env's window
/// is cut after the block's last row.
pub fn truncated_gae_batch(
    params: &GaeParams,
    n_envs: usize,
    steps: &Steps,
) -> Result<Vec<f32>, GaeError> {
    let mut out = vec![0.0; steps.len()];
    truncated_gae_batch_into(params, n_envs, steps, &mut out)?;
    Ok(out)
}

/// As [`truncated_gae_batch`], writing into `out` (no allocation: the trainer's path).
pub fn truncated_gae_batch_into(
    params: &GaeParams,
    n_envs: usize,
    steps: &Steps,
    out: &mut [f32],
) -> Result<(), GaeError> {
    params.validate()?;
    if n_envs == 0 {
        return Err(GaeError::Envs(n_envs));
    }
    steps.validate_lengths()?;
    if !steps.len().is_multiple_of(n_envs) {
        return Err(GaeError::Length {
            name: "reward",
            got: steps.len(),
            expected: steps.len().div_ceil(n_envs) * n_envs,
        });
    }
    if out.len() != steps.len() {
        return Err(GaeError::Length {
            name: "out",
            got: out.len(),
            expected: steps.len(),
        });
    }
    if !gae_block(
        params.gamma,
        params.gae_lambda,
        params.bootstrap,
        n_envs,
        steps,
        out,
    ) {
        // Some input was not finite: name it (the slow path runs only on bad data).
        steps.validate()?;
    }
    Ok(())
}

/// An episode-end flag as CleanRL (float 0/1) or Gymnasium (bool) keeps it.
pub trait Flag: Copy {
    /// 1.0 where the flag is set, 0.0 where not.
    fn value(self) -> f32;
}
impl Flag for bool {
    #[inline]
    fn value(self) -> f32 {
        self as u8 as f32
    }
}
impl Flag for f32 {
    #[inline]
    fn value(self) -> f32 {
        self
    }
}

/// Truncated GAE of one rollout in CleanRL's and Stable-Baselines3's layout, time-major
/// `[t * n_envs + env]`, in one pass that also writes the returns (advantage + value): the
/// same recursion as [`truncated_gae_batch`] over the steps that layout stands for, without
/// building them. `dones[t]` (0/1) says observation t starts an episode, so transition t ends
/// one iff `dones[t + 1]` (the last row: `last_done`), counted as a termination as CleanRL
/// and SB3 count it; V(s_{t+1}) is `value[t + 1]` (the last row: `last_value`). The last
/// row bootstraps by `bootstrap` (`Zero`: r − V there, the paper's Eq. 12). Flags must be 0
/// or 1 (the caller checks). Returns whether every output is finite.
#[allow(clippy::too_many_arguments)]
pub fn rollout_gae_into<F: Flag>(
    gamma: f32,
    gae_lambda: f32,
    bootstrap: Bootstrap,
    n_envs: usize,
    reward: &[f32],
    value: &[f32],
    dones: &[F],
    last_value: &[f32],
    last_done: &[F],
    advantage: &mut [f32],
    returns: &mut [f32],
) -> bool {
    let len = reward.len();
    let n = n_envs;
    debug_assert!(n > 0 && len.is_multiple_of(n));
    debug_assert!(value.len() == len && dones.len() == len && advantage.len() == len);
    debug_assert!(returns.len() == len && last_value.len() == n && last_done.len() == n);
    let rows = len / n;
    if rows == 0 {
        return true;
    }
    let c = gamma * gae_lambda;
    let last = (rows - 1) * n;
    let cut = match bootstrap {
        Bootstrap::Value => 1.0,
        Bootstrap::Zero => 0.0,
    };
    for e in 0..n {
        let j = last + e;
        let nnt = 1.0 - last_done[e].value();
        advantage[j] = reward[j] + gamma * cut * nnt * last_value[e] - value[j];
        returns[j] = advantage[j] + value[j];
    }
    for t in (0..rows - 1).rev() {
        let lo = t * n;
        let (head, tail) = advantage.split_at_mut(lo + n);
        let row = &mut head[lo..];
        let next = &tail[..n];
        let ret = &mut returns[lo..lo + n];
        let (r, v) = (&reward[lo..lo + n], &value[lo..lo + n]);
        let (nv, nd) = (&value[lo + n..lo + 2 * n], &dones[lo + n..lo + 2 * n]);
        for e in 0..n {
            let nnt = 1.0 - nd[e].value();
            let a = r[e] + gamma * nnt * nv[e] - v[e] + c * nnt * next[e];
            row[e] = a;
            ret[e] = a + v[e];
        }
    }
    all_finite(advantage)
}

/// Full-episode GAE (Eq. 16) of one environment's sequence. `None` for the steps of the
/// trailing episode that has not ended inside the data (its full GAE is unknown).
pub fn full_gae(params: &GaeParams, steps: &Steps) -> Result<Vec<Option<f32>>, GaeError> {
    let adv = truncated_gae(params, steps)?;
    let complete = steps.len() - trailing_unfinished(steps);
    Ok(adv
        .into_iter()
        .enumerate()
        .map(|(t, a)| (t < complete).then_some(a))
        .collect())
}

/// How many steps at the end of a single-env sequence belong to an episode that has not ended.
fn trailing_unfinished(steps: &Steps) -> usize {
    (0..steps.len())
        .rev()
        .take_while(|&i| !steps.done(i))
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steps<'a>(
        r: &'a [f32],
        v: &'a [f32],
        nv: &'a [f32],
        te: &'a [bool],
        tr: &'a [bool],
    ) -> Steps<'a> {
        Steps {
            reward: r,
            value: v,
            next_value: nv,
            terminated: te,
            truncated: tr,
        }
    }

    #[test]
    fn rejects_partial_above_horizon() {
        let e = validate_partial(4, 5).unwrap_err();
        assert_eq!(
            e,
            GaeError::Partial {
                partial: 5,
                horizon: 4
            }
        );
        assert!(e.to_string().contains("--partial"));
        assert!(validate_partial(4, 0).is_err());
        assert!(validate_partial(0, 0).is_err());
        assert!(validate_partial(4, 4).is_ok());
    }

    #[test]
    fn rejects_nan_and_bad_lengths() {
        let f = [false; 3];
        let e = steps(&[1.0, f32::NAN, 0.0], &[0.0; 3], &[0.0; 3], &f, &f)
            .validate()
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "`reward` at step 1 is not a finite number (NaN); check the rewards and values for NaN or infinity"
        );
        let e = steps(&[1.0; 3], &[0.0; 2], &[0.0; 3], &f, &f)
            .validate()
            .unwrap_err();
        assert!(matches!(
            e,
            GaeError::Length {
                name: "value",
                got: 2,
                expected: 3
            }
        ));
        assert!(GaeParams::new(1.5, 0.9, Bootstrap::Value).is_err());
        assert!(GaeParams::new(0.9, -0.1, Bootstrap::Value).is_err());
        assert!(GaeParams::new(f32::NAN, 0.9, Bootstrap::Value).is_err());
    }

    #[test]
    fn kernels_report_non_finite_inputs_even_where_they_are_multiplied_by_zero() {
        // next_value is ignored at a terminated step, and γ = 0 ignores it everywhere: still an error.
        let (te, tr) = ([false, true, false], [false; 3]);
        for gamma in [0.0, 0.99] {
            let p = GaeParams::new(gamma, 0.95, Bootstrap::Value).unwrap();
            let s = steps(&[1.0; 3], &[0.0; 3], &[0.0, f32::NAN, 0.0], &te, &tr);
            let e = truncated_gae(&p, &s).unwrap_err();
            assert!(
                matches!(
                    e,
                    GaeError::NonFinite {
                        name: "next_value",
                        index: 1,
                        ..
                    }
                ),
                "{e}"
            );
            let big: Vec<f32> = (0..64)
                .map(|i| if i == 40 { f32::INFINITY } else { 0.5 })
                .collect();
            let f = vec![false; 64];
            let s = steps(&big, &big, &big, &f, &f);
            for n in [1, 8, 16] {
                let e = truncated_gae_batch(&p, n, &s).unwrap_err();
                assert!(
                    matches!(
                        e,
                        GaeError::NonFinite {
                            name: "reward",
                            index: 40,
                            ..
                        }
                    ),
                    "{e}"
                );
            }
        }
    }

    #[test]
    fn rollout_layout_equals_the_steps_it_stands_for() {
        // CleanRL's layout against truncated_gae_batch over the explicit steps: transition t
        // ends iff dones[t + 1] (last: last_done), V(s_{t+1}) = value[t + 1] (last: last_value).
        let (rows, n) = (37, 5);
        let len = rows * n;
        let mut x = 0x2545_f491_u32;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x % 2000) as f32 / 1000.0 - 1.0
        };
        let reward: Vec<f32> = (0..len).map(|_| rnd()).collect();
        let value: Vec<f32> = (0..len).map(|_| rnd()).collect();
        let dones: Vec<f32> = (0..len).map(|_| (rnd() > 0.8) as u8 as f32).collect();
        let last_value: Vec<f32> = (0..n).map(|_| rnd()).collect();
        let last_done: Vec<f32> = vec![0.0, 1.0, 0.0, 0.0, 1.0];
        for bootstrap in [Bootstrap::Value, Bootstrap::Zero] {
            let mut nv = value[n..].to_vec();
            nv.extend(&last_value);
            let mut te: Vec<bool> = dones[n..].iter().map(|d| *d != 0.0).collect();
            te.extend(last_done.iter().map(|d| *d != 0.0));
            let tr = vec![false; len];
            let p = GaeParams::new(0.97, 0.9, bootstrap).unwrap();
            let want = truncated_gae_batch(&p, n, &steps(&reward, &value, &nv, &te, &tr)).unwrap();
            let (mut adv, mut ret) = (vec![0.0; len], vec![0.0; len]);
            assert!(rollout_gae_into(
                0.97,
                0.9,
                bootstrap,
                n,
                &reward,
                &value,
                &dones,
                &last_value,
                &last_done,
                &mut adv,
                &mut ret
            ));
            for i in 0..len {
                assert!(
                    (adv[i] - want[i]).abs() < 1e-5,
                    "{i}: {} vs {}",
                    adv[i],
                    want[i]
                );
                assert!((ret[i] - (want[i] + value[i])).abs() < 1e-5);
            }
            // bool flags give the same numbers
            let db: Vec<bool> = dones.iter().map(|d| *d != 0.0).collect();
            let lb: Vec<bool> = last_done.iter().map(|d| *d != 0.0).collect();
            let (mut a2, mut r2) = (vec![0.0; len], vec![0.0; len]);
            rollout_gae_into(
                0.97,
                0.9,
                bootstrap,
                n,
                &reward,
                &value,
                &db,
                &last_value,
                &lb,
                &mut a2,
                &mut r2,
            );
            assert_eq!(a2, adv);
        }
    }
}
