//! Which steps of a window are trained on (Algorithm 1), and how ε is chosen: fixed, or from
//! the measured bias ([`PartialRule::Auto`]).

use super::bias::BiasSummary;
use super::{GaeError, GaeParams, Steps, full_gae, gae_block, validate_partial};
use serde::{Deserialize, Serialize};

/// Number of steps of a window that are trained on: max(ε, j + 1), j the relative index of the
/// last episode end in the window (no end: ε). `done[k]` is the episode-end flag of the
/// window's k-th step. ε = T (= `done.len()`) is plain PPO.
pub fn used_len(
    done: impl DoubleEndedIterator<Item = bool> + ExactSizeIterator,
    partial: usize,
) -> usize {
    let n = done.len();
    let last_end = done.rev().position(|d| d).map(|back| n - back);
    partial.max(last_end.unwrap_or(0))
}

/// One rollout window of a single environment: the steps `[start, start + horizon)` are in it,
/// `[start, start + used)` are trained on, the rest are carried into the next window, which
/// starts at `start + used`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WindowSpan {
    pub start: usize,
    pub horizon: usize,
    pub used: usize,
}

impl WindowSpan {
    pub fn end(&self) -> usize {
        self.start + self.horizon
    }
    pub fn carried(&self) -> usize {
        self.horizon - self.used
    }
}

/// Algorithm 1, generalized per environment: windows of length T start at 0; each trains on
/// its first [`used_len`] steps and the next starts right after them. Steps after the last
/// complete window are in no window.
pub fn partial_windows(
    terminated: &[bool],
    truncated: &[bool],
    horizon: usize,
    partial: usize,
) -> Result<Vec<WindowSpan>, GaeError> {
    validate_partial(horizon, partial)?;
    partial_windows_with(
        terminated,
        truncated,
        &PartialSchedule::fixed(horizon, partial),
    )
}

/// [`partial_windows`] with the ε of `rule` (its T is the window length).
pub fn partial_windows_with(
    terminated: &[bool],
    truncated: &[bool],
    rule: &PartialSchedule,
) -> Result<Vec<WindowSpan>, GaeError> {
    let horizon = rule.horizon;
    validate_partial(horizon, rule.partial())?;
    if terminated.len() != truncated.len() {
        return Err(GaeError::Length {
            name: "truncated",
            got: truncated.len(),
            expected: terminated.len(),
        });
    }
    let mut windows = Vec::new();
    let mut start = 0;
    while start + horizon <= terminated.len() {
        let done = (start..start + horizon).map(|i| terminated[i] || truncated[i]);
        let used = rule.used_len(done);
        windows.push(WindowSpan {
            start,
            horizon,
            used,
        });
        start += used;
    }
    Ok(windows)
}

/// Everything known about one step after running partial GAE over a sequence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepReport {
    pub t: usize,
    /// Start of the window whose advantage was used for this step (`None`: never used).
    pub window_start: Option<usize>,
    pub used: bool,
    /// Â^T_t from the window it was used in.
    pub truncated_advantage: Option<f32>,
    /// Â^D_t; `None` if the episode of t does not end inside the data.
    pub full_advantage: Option<f32>,
    /// B_t = Â^D_t − Â^T_t, where both are defined.
    pub bias: Option<f32>,
    /// The return target Â^T_t + V(s_t).
    pub ret: Option<f32>,
}

/// Partial GAE over one environment's sequence, with the full-episode GAE and the bias of
/// every used step: the `pgae gae` table.
pub fn analyze(
    params: &GaeParams,
    steps: &Steps,
    horizon: usize,
    partial: usize,
) -> Result<Vec<StepReport>, GaeError> {
    params.validate()?;
    steps.validate()?;
    let windows = partial_windows(steps.terminated, steps.truncated, horizon, partial)?;
    let full = full_gae(params, steps)?;
    let mut reports: Vec<StepReport> = (0..steps.len())
        .map(|t| StepReport {
            t,
            window_start: None,
            used: false,
            truncated_advantage: None,
            full_advantage: full[t],
            bias: None,
            ret: None,
        })
        .collect();
    let mut adv = vec![0.0; horizon];
    for w in &windows {
        let win = steps.slice(w.start, w.end());
        gae_block(
            params.gamma,
            params.gae_lambda,
            params.bootstrap,
            1,
            &win,
            &mut adv,
        );
        for k in 0..w.used {
            let rep = &mut reports[w.start + k];
            rep.window_start = Some(w.start);
            rep.used = true;
            rep.truncated_advantage = Some(adv[k]);
            rep.ret = Some(adv[k] + win.value[k]);
            rep.bias = rep.full_advantage.map(|d| d - adv[k]);
        }
    }
    Ok(reports)
}

/// How ε is chosen: a fixed number of steps, `T` (ε = T, plain PPO, following T when T
/// changes), or `auto` (from the measured bias, see [`PartialSchedule::observe`]). In TOML and
/// on the command line: `partial = 256`, `partial = "T"` or `partial = "auto"`.
///
/// `Full` is a spelling, not a state: resolving a configuration
/// ([`crate::ppo::PpoConfig::with`]) turns it into `Fixed(T)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartialRule {
    Fixed(usize),
    Full,
    Auto,
}

impl From<usize> for PartialRule {
    fn from(e: usize) -> Self {
        PartialRule::Fixed(e)
    }
}

impl PartialEq<usize> for PartialRule {
    fn eq(&self, other: &usize) -> bool {
        *self == PartialRule::Fixed(*other)
    }
}

impl PartialRule {
    /// The fixed ε, if this is a fixed rule.
    pub fn fixed(&self) -> Option<usize> {
        match self {
            PartialRule::Fixed(e) => Some(*e),
            PartialRule::Full | PartialRule::Auto => None,
        }
    }

    /// The ε a run starts with: the fixed one, or T (plain PPO) for `T` and `auto`.
    pub fn initial(&self, horizon: usize) -> usize {
        self.fixed().unwrap_or(horizon)
    }

    /// `T` as the number it stands for at window length `horizon`; other rules as they are.
    pub fn at(self, horizon: usize) -> Self {
        match self {
            PartialRule::Full => PartialRule::Fixed(horizon),
            other => other,
        }
    }

    /// Checks 1 ≤ ε ≤ T for a fixed rule.
    pub fn validate(&self, horizon: usize) -> Result<(), GaeError> {
        validate_partial(horizon, self.initial(horizon))
    }

    /// The rule with a fixed ε kept within 1 ≤ ε ≤ T (the one clamp: the app's sliders and
    /// its URL hash use it); `T` and `auto` as they are.
    pub fn clamped(self, horizon: usize) -> Self {
        match self {
            PartialRule::Fixed(e) => PartialRule::Fixed(e.clamp(1, horizon.max(1))),
            other => other,
        }
    }

    /// τ of the command line's short form `auto:τ` (`--partial auto:0.2`), if `s` is one.
    pub fn auto_tau_of(s: &str) -> Option<&str> {
        s.trim()
            .split_once(':')
            .filter(|(rule, _)| rule.eq_ignore_ascii_case("auto"))
            .map(|(_, tau)| tau)
    }
}

impl std::fmt::Display for PartialRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PartialRule::Fixed(e) => write!(f, "{e}"),
            PartialRule::Full => f.write_str("T"),
            PartialRule::Auto => f.write_str("auto"),
        }
    }
}

impl std::str::FromStr for PartialRule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("auto") {
            return Ok(PartialRule::Auto);
        }
        if s == "T" || s == "t" {
            return Ok(PartialRule::Full);
        }
        if let Some(tau) = PartialRule::auto_tau_of(s) {
            return Err(format!(
                "`{s}` is the command line's short form: in TOML write partial = \"auto\" and auto_tau = {tau}"
            ));
        }
        s.parse::<usize>().map(PartialRule::Fixed).map_err(|_| {
            format!(
                "partial must be a number of steps (1 ≤ ε ≤ T), `T` (ε = T: plain PPO) or `auto`, got `{s}`"
            )
        })
    }
}

impl Serialize for PartialRule {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            PartialRule::Fixed(e) => s.serialize_u64(*e as u64),
            PartialRule::Full => s.serialize_str("T"),
            PartialRule::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for PartialRule {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = PartialRule;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number of steps, \"T\" or \"auto\"")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<PartialRule, E> {
                Ok(PartialRule::Fixed(v as usize))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<PartialRule, E> {
                usize::try_from(v)
                    .map(PartialRule::Fixed)
                    .map_err(|_| E::custom(format!("partial must be ≥ 1, got {v}")))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<PartialRule, E> {
                v.parse().map_err(E::custom)
            }
        }
        d.deserialize_any(V)
    }
}

/// Positions with fewer open samples than this are estimated from Eq. 19 instead of measured.
pub const AUTO_MIN_SAMPLES: u64 = super::bias::MIN_SAMPLES;

/// What the `auto` rule saw and chose after one update.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AutoChoice {
    /// The ε for the next window.
    #[serde(alias = "epsilon")]
    pub partial: usize,
    /// τ · std of the used advantages: the largest |B_t| the rule accepts.
    pub threshold: f64,
    /// Estimated |B_t| by position: measured where a position has at least
    /// [`AUTO_MIN_SAMPLES`] samples, Eq. 19's decay from the nearest measured position elsewhere.
    pub estimate: Vec<f64>,
    /// Whether `estimate[p]` was measured (false: extrapolated).
    pub measured: Vec<bool>,
    /// The decay ρ used for the extrapolation (the fitted one if it lies in (0, 1], else γλ).
    pub decay: f64,
    /// False while too few episodes have finished (ε = T then).
    pub ready: bool,
}

/// The ε rule in effect during a run, with the state of an adaptive rule (saved in
/// checkpoints, so a resumed run chooses exactly as the uninterrupted one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartialSchedule {
    pub rule: PartialRule,
    pub horizon: usize,
    /// ε of the next window.
    #[serde(alias = "epsilon")]
    pub partial: usize,
    /// `auto`: τ, the accepted |B_t| as a multiple of the std of the used advantages.
    pub tau: f64,
    /// `auto`: the smallest ε it chooses (0: T/8).
    pub min: usize,
    /// `auto`: the last choice (for plots).
    pub last: Option<AutoChoice>,
}

impl PartialSchedule {
    pub fn new(rule: PartialRule, horizon: usize, tau: f64, min: usize) -> Self {
        Self {
            rule,
            horizon,
            partial: rule.initial(horizon).min(horizon),
            tau,
            min,
            last: None,
        }
    }

    /// A fixed ε.
    pub fn fixed(horizon: usize, partial: usize) -> Self {
        Self::new(PartialRule::Fixed(partial), horizon, 0.0, 0)
    }

    pub fn partial(&self) -> usize {
        self.partial
    }

    /// The smallest ε `auto` chooses: `min`, or T/8 (at least 1).
    pub fn partial_min(&self) -> usize {
        partial_min(self.horizon, self.min)
    }

    /// Steps of a window trained on: max(ε, last episode end + 1).
    pub fn used_len(
        &self,
        done: impl DoubleEndedIterator<Item = bool> + ExactSizeIterator,
    ) -> usize {
        used_len(done, self.partial)
    }

    /// After an update: an adaptive rule chooses the next ε from the measured bias (`bias`:
    /// recent windows of length T) and the std of the advantages the update trained on.
    /// A fixed rule ignores both. Returns the new ε.
    ///
    /// `auto`: with ê_p the estimated |B_t| at position p (see [`AutoChoice::estimate`]) and
    /// h = τ·σ(Â), ε* is the number of leading positions whose running maximum of ê stays
    /// ≤ h; the next ε is ε* clamped to [ε_min, T] and to [ε/2, 2ε] of the current one.
    /// Until some position has [`AUTO_MIN_SAMPLES`] samples, ε = T.
    pub fn observe(&mut self, bias: &BiasSummary, adv_std: f64) -> usize {
        if self.rule != PartialRule::Auto {
            return self.partial;
        }
        let choice = auto_choice(
            bias,
            self.horizon,
            self.tau * adv_std.max(0.0),
            self.partial,
            self.partial_min(),
        );
        self.partial = choice.partial;
        self.last = Some(choice);
        self.partial
    }
}

/// The smallest ε `auto` chooses at window length `horizon`: `min`, or T/8 when `min` is 0
/// (at least 1, at most T).
pub fn partial_min(horizon: usize, min: usize) -> usize {
    let m = if min == 0 { horizon / 8 } else { min };
    m.clamp(1, horizon)
}

/// The `auto` rule as a pure function (see [`PartialSchedule::observe`]).
pub fn auto_choice(
    bias: &BiasSummary,
    horizon: usize,
    threshold: f64,
    current: usize,
    min: usize,
) -> AutoChoice {
    let mut c = AutoChoice {
        partial: horizon,
        threshold,
        estimate: vec![0.0; horizon],
        measured: vec![false; horizon],
        decay: bias.gamma_lambda,
        ready: false,
    };
    if bias.horizon() != horizon {
        return c;
    }
    let measured: Vec<Option<f64>> = (0..horizon)
        .map(|p| {
            let n = bias.count_by_position.get(p).copied().unwrap_or(0);
            bias.mean_abs_by_position[p].filter(|_| n >= AUTO_MIN_SAMPLES)
        })
        .collect();
    if measured.iter().all(Option::is_none) {
        return c;
    }
    c.ready = true;
    c.decay = bias
        .fitted_decay
        .filter(|d| *d > 0.0 && *d <= 1.0)
        .unwrap_or(bias.gamma_lambda);
    for p in 0..horizon {
        if let Some(m) = measured[p] {
            c.estimate[p] = m;
            c.measured[p] = true;
            continue;
        }
        // The nearest measured position, preferring the ones before p.
        let q = (0..p)
            .rev()
            .find(|&q| measured[q].is_some())
            .or_else(|| (p + 1..horizon).find(|&q| measured[q].is_some()))
            .expect("one position is measured");
        let m = measured[q].unwrap();
        c.estimate[p] = m * c.decay.powi(q as i32 - p as i32);
    }
    let mut running = 0.0f64;
    let mut star = 0;
    for &e in &c.estimate {
        running = running.max(e);
        if running > threshold {
            break;
        }
        star += 1;
    }
    let min = min.clamp(1, horizon);
    let lo = current.div_ceil(2).max(min);
    let hi = (current * 2).min(horizon).max(lo);
    c.partial = star.clamp(min, horizon).clamp(lo, hi);
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn used_len_follows_last_episode_end() {
        let d = |v: &[u8]| v.iter().map(|&x| x == 1).collect::<Vec<_>>();
        assert_eq!(used_len(d(&[0, 0, 0, 0]).into_iter(), 2), 2);
        assert_eq!(used_len(d(&[0, 1, 0, 0]).into_iter(), 2), 2);
        assert_eq!(used_len(d(&[0, 0, 1, 0]).into_iter(), 2), 3);
        assert_eq!(used_len(d(&[1, 0, 0, 1]).into_iter(), 1), 4);
        assert_eq!(used_len(d(&[0, 0, 0, 0]).into_iter(), 4), 4);
    }

    use crate::gae::{BiasSummary, PositionStats};

    /// A summary whose open samples at position p all have |B| = profile[p] (None: no sample).
    fn profile(values: &[Option<f64>], n: u64, gamma_lambda: f64) -> BiasSummary {
        let stats: Vec<PositionStats> = values
            .iter()
            .map(|v| match v {
                Some(b) => PositionStats {
                    n,
                    sum: n as f64 * b,
                    open_n: n,
                    open_abs_sum: n as f64 * b.abs(),
                    open_sq_sum: n as f64 * b * b,
                    ..Default::default()
                },
                None => PositionStats::default(),
            })
            .collect();
        BiasSummary::from_stats(&stats, gamma_lambda)
    }

    #[test]
    fn auto_on_eq19_decay_gives_the_hand_computed_partial() {
        // |B_t| = (γλ)^(T−1−t) with γλ = 0.99·0.95 = 0.9405, T = 64, σ(Â) = 1, τ = 0.1.
        // |B_t| ≤ 0.1 ⇔ T−1−t ≥ ln 0.1 / ln 0.9405 = 37.54 ⇔ t ≤ 25.46: positions 0..=25, ε = 26.
        let gl = 0.99f64 * 0.95;
        let b: Vec<Option<f64>> = (0..64).map(|t| Some(gl.powi(63 - t))).collect();
        let s = profile(&b, 50, gl);
        assert!((s.fitted_decay.unwrap() - gl).abs() < 1e-9);
        let mut r = PartialSchedule::new(PartialRule::Auto, 64, 0.1, 0);
        r.partial = 32;
        assert_eq!(r.observe(&s, 1.0), 26);
        let c = r.last.clone().unwrap();
        assert!(c.ready && (c.threshold - 0.1).abs() < 1e-12);
        assert!(c.measured.iter().all(|m| *m));
    }

    #[test]
    fn auto_waits_for_episodes_and_extrapolates_empty_positions() {
        let gl = 0.9f64;
        // No samples at all: ε stays T.
        let mut r = PartialSchedule::new(PartialRule::Auto, 32, 0.1, 0);
        assert_eq!(r.partial(), 32);
        assert_eq!(r.observe(&profile(&[None; 32], 0, gl), 1.0), 32);
        assert!(!r.last.as_ref().unwrap().ready);
        // Too few samples (below AUTO_MIN_SAMPLES) count as none.
        let few: Vec<Option<f64>> = (0..32).map(|_| Some(1.0)).collect();
        assert_eq!(r.observe(&profile(&few, AUTO_MIN_SAMPLES - 1, gl), 1.0), 32);
        // Only positions 0..8 measured (|B| = 0.01 · 0.9^(8−t)); beyond them Eq. 19 from
        // position 7 with the fitted decay 0.9: ê_p = 0.009·0.9^(7−p) ≤ 0.05 ⇔ 7−p ≥ −16.27
        // ⇔ p ≤ 23: ε* = 24, within [ε/2, 2ε] of 32.
        let part: Vec<Option<f64>> = (0..32)
            .map(|t| (t < 8).then(|| 0.01 * 0.9f64.powi(8 - t)))
            .collect();
        let s = profile(&part, 40, gl);
        let e = r.observe(&s, 0.5);
        let c = r.last.clone().unwrap();
        assert!(c.measured[..8].iter().all(|m| *m) && c.measured[8..].iter().all(|m| !*m));
        let want = (0..32)
            .take_while(|&p| 0.009 * 0.9f64.powi(7 - p) <= 0.05 + 1e-15)
            .count();
        assert_eq!(want, 24);
        assert_eq!(e, 24);
        // A noisy spike early counts (the running maximum), so ε stops before it.
        let mut spiky = part.clone();
        spiky[3] = Some(1.0);
        r.partial = 8;
        assert_eq!(
            r.observe(&profile(&spiky, 40, gl), 0.5),
            4,
            "clamped at ε_min = T/8 = 4"
        );
    }

    #[test]
    fn auto_clamps_at_tau_zero_and_tau_huge_and_moves_by_at_most_two() {
        let gl = 0.95f64;
        let b: Vec<Option<f64>> = (0..64).map(|t| Some(gl.powi(63 - t))).collect();
        let s = profile(&b, 50, gl);
        let mut r = PartialSchedule::new(PartialRule::Auto, 64, 0.0, 0);
        // τ = 0: every |B| exceeds 0; from T the first step can only halve.
        assert_eq!(r.observe(&s, 1.0), 32);
        assert_eq!(r.observe(&s, 1.0), 16);
        assert_eq!(r.observe(&s, 1.0), 8, "ε_min = T/8");
        assert_eq!(r.observe(&s, 1.0), 8);
        // τ huge: back to T, doubling per update.
        r.tau = 1e9;
        assert_eq!(r.observe(&s, 1.0), 16);
        assert_eq!(r.observe(&s, 1.0), 32);
        assert_eq!(r.observe(&s, 1.0), 64);
        assert_eq!(r.observe(&s, 1.0), 64);
        // A fixed rule never moves.
        let mut f = PartialSchedule::fixed(64, 10);
        assert_eq!(f.observe(&s, 1.0), 10);
        // The window rule itself.
        let r = PartialSchedule::fixed(4, 2);
        assert_eq!(r.used_len([false, false, true, false].into_iter()), 3);
    }

    #[test]
    fn partial_rule_parses_numbers_and_auto() {
        assert_eq!(
            "256".parse::<PartialRule>().unwrap(),
            PartialRule::Fixed(256)
        );
        assert_eq!("auto".parse::<PartialRule>().unwrap(), PartialRule::Auto);
        assert!("half".parse::<PartialRule>().unwrap_err().contains("auto"));
        assert_eq!(PartialRule::Auto.initial(64), 64);
    }
}
