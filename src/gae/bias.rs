//! The measured bias B_t by position in the window, as numbers (no episodes, no events):
//! per-position sums ([`PositionStats`]) that add up over rollouts, and the summary a plot
//! or the ε rule reads ([`BiasSummary`]).

use serde::{Deserialize, Serialize};

/// One used step whose episode has ended: its bias is known.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BiasSample {
    pub env: usize,
    /// Global step index at which the sample was collected.
    pub step: u64,
    /// Position in its window (t − window start), 0-based.
    pub position: usize,
    /// T of the window it was used in; T − 1 − position steps lay ahead of it in the window.
    pub horizon: usize,
    /// Whether its episode ended inside its window (then Â^T saw the whole rest of the
    /// episode and B_t = 0 up to rounding).
    pub ended_in_window: bool,
    pub truncated_advantage: f32,
    pub full_advantage: f32,
    pub bias: f32,
}

/// Sums of B_t at one position of the window. They add up, so the statistics of several
/// rollouts are the sum of theirs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PositionStats {
    /// Samples at this position, and the sum of their B_t.
    pub n: u64,
    pub sum: f64,
    /// Samples whose episode went on past their window (the ones Eq. 19 speaks of), with the
    /// sums of |B_t| and B_t².
    pub open_n: u64,
    pub open_abs_sum: f64,
    pub open_sq_sum: f64,
    /// Every used step at this position (its episode ended or not), with the sums of Â_t and
    /// Â_t²: the variance of the advantage by position (the paper's Eq. 24).
    #[serde(default)]
    pub adv_n: u64,
    #[serde(default)]
    pub adv_sum: f64,
    #[serde(default)]
    pub adv_sq_sum: f64,
}

impl PositionStats {
    pub fn add(&mut self, s: &BiasSample) {
        let b = s.bias as f64;
        self.n += 1;
        self.sum += b;
        if !s.ended_in_window {
            self.open_n += 1;
            self.open_abs_sum += b.abs();
            self.open_sq_sum += b * b;
        }
    }

    pub fn merge(&mut self, o: &PositionStats) {
        self.n += o.n;
        self.sum += o.sum;
        self.open_n += o.open_n;
        self.open_abs_sum += o.open_abs_sum;
        self.open_sq_sum += o.open_sq_sum;
        self.adv_n += o.adv_n;
        self.adv_sum += o.adv_sum;
        self.adv_sq_sum += o.adv_sq_sum;
    }

    /// One used step's advantage Â_t at this position.
    pub fn add_advantage(&mut self, a: f64) {
        self.adv_n += 1;
        self.adv_sum += a;
        self.adv_sq_sum += a * a;
    }

    /// The sample variance (n − 1) of the used advantages here; `None` below 2.
    pub fn advantage_variance(&self) -> Option<f64> {
        (self.adv_n >= 2).then(|| {
            let n = self.adv_n as f64;
            ((self.adv_sq_sum - self.adv_sum * self.adv_sum / n) / (n - 1.0)).max(0.0)
        })
    }
}

/// Samples a position needs before its mean |B_t| counts as measured (Eq. 19's anchor, the
/// ε rule).
pub const MIN_SAMPLES: u64 = 16;

/// Aggregate of the bias samples of windows of one length T.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BiasSummary {
    pub count: usize,
    pub mean_abs_bias: f64,
    pub mean_bias: f64,
    /// Mean B_t by position in the window (0..T); `None` where no sample fell.
    pub mean_by_position: Vec<Option<f64>>,
    /// Mean |B_t| by position, over samples whose episode went on past their window.
    pub mean_abs_by_position: Vec<Option<f64>>,
    /// Samples behind each entry of `mean_abs_by_position`.
    pub count_by_position: Vec<u64>,
    /// Standard error of `mean_abs_by_position` (s/√n, from the same samples; `None` below 2).
    pub sem_abs_by_position: Vec<Option<f64>>,
    /// Eq. 19's curve for |B|: (γλ)^{a−p} · mean |B_a|, anchored at the last position a that
    /// has [`MIN_SAMPLES`] samples (else the last one with any). Positions past a are
    /// extrapolated: with ε < T they are not trained on, so they are rarely measured.
    pub theory_by_position: Vec<Option<f64>>,
    /// The anchor a of `theory_by_position`.
    pub theory_anchor: Option<usize>,
    /// The per-step decay of |B_t| towards the window's start fitted by least squares on
    /// log mean |B_t| (Eq. 19 predicts γλ).
    pub fitted_decay: Option<f64>,
    pub gamma_lambda: f64,
    /// Var(Â_t) by position over every used step (Eq. 24: it grows with T − t, the other half
    /// of the bias/variance trade-off); `None` below 2 steps. Empty in files from before it
    /// was measured.
    #[serde(default)]
    pub advantage_var_by_position: Vec<Option<f64>>,
}

impl BiasSummary {
    pub fn horizon(&self) -> usize {
        self.mean_abs_by_position.len()
    }

    /// The summary of per-position sums of windows of length `stats.len()`.
    pub fn from_stats(stats: &[PositionStats], gamma_lambda: f64) -> Self {
        let horizon = stats.len();
        let total: u64 = stats.iter().map(|p| p.n).sum();
        let open: u64 = stats.iter().map(|p| p.open_n).sum();
        let mut s = BiasSummary {
            gamma_lambda,
            count: total as usize,
            ..Default::default()
        };
        if total > 0 {
            s.mean_bias = stats.iter().map(|p| p.sum).sum::<f64>() / total as f64;
        }
        if open > 0 {
            // |B| of samples that ended in their window is 0 up to rounding.
            s.mean_abs_bias = stats.iter().map(|p| p.open_abs_sum).sum::<f64>() / total as f64;
        }
        let mean = |x: f64, c: u64| (c > 0).then(|| x / c as f64);
        s.mean_by_position = stats.iter().map(|p| mean(p.sum, p.n)).collect();
        s.mean_abs_by_position = stats
            .iter()
            .map(|p| mean(p.open_abs_sum, p.open_n))
            .collect();
        s.count_by_position = stats.iter().map(|p| p.open_n).collect();
        s.advantage_var_by_position = stats
            .iter()
            .map(PositionStats::advantage_variance)
            .collect();
        s.sem_abs_by_position = stats
            .iter()
            .map(|p| {
                (p.open_n >= 2).then(|| {
                    let n = p.open_n as f64;
                    let m = p.open_abs_sum / n;
                    let var = ((p.open_sq_sum - n * m * m) / (n - 1.0)).max(0.0);
                    (var / n).sqrt()
                })
            })
            .collect();
        let last_with = |min: u64| {
            (0..horizon)
                .rev()
                .find(|&p| stats[p].open_n >= min && s.mean_abs_by_position[p].is_some())
        };
        s.theory_anchor = last_with(MIN_SAMPLES).or_else(|| last_with(1));
        s.theory_by_position = match s.theory_anchor {
            Some(a) => {
                let b = s.mean_abs_by_position[a].unwrap_or(0.0);
                (0..horizon)
                    .map(|p| Some(gamma_lambda.powi(a as i32 - p as i32) * b))
                    .collect()
            }
            None => vec![None; horizon],
        };
        s.fitted_decay = fit_decay(&s.mean_abs_by_position);
        s
    }
}

impl BiasSummary {
    /// Mean |B_t| over the positions before `split` and over those from `split` on, each
    /// weighted by its samples (episodes that went on past their window), with the samples
    /// behind each: `((mean, n) before, (mean, n) from)`. A mean is `None` without samples.
    /// With `split = ε` it separates what partial GAE trains on from the tail it discards.
    pub fn mean_abs_split(&self, split: usize) -> ((Option<f64>, u64), (Option<f64>, u64)) {
        let part = |range: std::ops::Range<usize>| {
            let (mut sum, mut n) = (0.0, 0u64);
            for p in range {
                if let (Some(m), Some(&c)) = (
                    self.mean_abs_by_position.get(p).copied().flatten(),
                    self.count_by_position.get(p),
                ) {
                    sum += m * c as f64;
                    n += c;
                }
            }
            ((n > 0).then(|| sum / n as f64), n)
        };
        let split = split.min(self.horizon());
        (part(0..split), part(split..self.horizon()))
    }

    /// Eq. 19's curve where a linear plot can show it next to the measurements: `None` where
    /// it exceeds 1.5 × the largest measured mean |B_t| (extrapolated far past its anchor,
    /// (γλ)^{a−p} grows without bound). Log plots show the whole `theory_by_position`.
    pub fn theory_within_measured(&self) -> Vec<Option<f64>> {
        let top = self
            .mean_abs_by_position
            .iter()
            .flatten()
            .fold(0.0f64, |a, &b| a.max(b));
        self.theory_by_position
            .iter()
            .map(|x| x.filter(|v| top > 0.0 && v.abs() <= 1.5 * top))
            .collect()
    }
}

/// log |B_p| = (T−1−p)·log ρ + c  ⇒  the least-squares slope in p is −log ρ.
fn fit_decay(mean_abs: &[Option<f64>]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = mean_abs
        .iter()
        .enumerate()
        .filter_map(|(p, m)| m.filter(|v| *v > 1e-12).map(|v| (p as f64, v.ln())))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx = pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    let sxy = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>();
    (sxx > 0.0).then(|| (-(sxy / sxx)).exp())
}

/// The per-position sums of the samples of windows of length `horizon`.
pub fn position_stats(samples: &[BiasSample], horizon: usize) -> Vec<PositionStats> {
    let mut stats = vec![PositionStats::default(); horizon];
    for x in samples.iter().filter(|x| x.horizon == horizon) {
        stats[x.position].add(x);
    }
    stats
}

/// Aggregates samples of windows of length `horizon` (samples of other lengths count in
/// `count`, `mean_bias` and `mean_abs_bias` only).
pub fn summarize(samples: &[BiasSample], horizon: usize, gamma_lambda: f64) -> BiasSummary {
    summarize_stats(&position_stats(samples, horizon), samples, gamma_lambda)
}

/// [`summarize`] with the samples' [`position_stats`] already at hand.
pub fn summarize_stats(
    stats: &[PositionStats],
    samples: &[BiasSample],
    gamma_lambda: f64,
) -> BiasSummary {
    let mut s = BiasSummary::from_stats(stats, gamma_lambda);
    s.count = samples.len();
    if !samples.is_empty() {
        let n = samples.len() as f64;
        s.mean_abs_bias = samples.iter().map(|x| x.bias.abs() as f64).sum::<f64>() / n;
        s.mean_bias = samples.iter().map(|x| x.bias as f64).sum::<f64>() / n;
    } else {
        s.mean_abs_bias = 0.0;
        s.mean_bias = 0.0;
    }
    s
}

#[cfg(test)]
mod split_tests {
    use super::*;

    /// Positions 0–3 of a T = 4 window: |B| of 1 and 3 at position 0, 2 at 1, nothing at 2, 8
    /// and 8 and 2 at 3 (one sample that ended in its window, B = 0, is not an open one).
    /// Split at 2: (1 + 3 + 2) / 3 = 2 over 3 samples; from 2: (8 + 8 + 2) / 3 = 6 over 3.
    #[test]
    fn mean_abs_split_weights_each_position_by_its_samples() {
        let s = |position: usize, bias: f32, ended: bool| BiasSample {
            env: 0,
            step: 0,
            position,
            horizon: 4,
            ended_in_window: ended,
            truncated_advantage: 0.0,
            full_advantage: bias,
            bias,
        };
        let samples = [
            s(0, 1.0, false),
            s(0, -3.0, false),
            s(1, 2.0, false),
            s(3, 8.0, false),
            s(3, -8.0, false),
            s(3, 2.0, false),
            s(2, 0.0, true),
        ];
        let b = summarize(&samples, 4, 0.9);
        let ((before, nb), (after, na)) = b.mean_abs_split(2);
        assert_eq!((nb, na), (3, 3));
        assert!((before.unwrap() - 2.0).abs() < 1e-12 && (after.unwrap() - 6.0).abs() < 1e-12);
        // Split at T (plain PPO's ε): nothing after; past T is clamped.
        assert_eq!(b.mean_abs_split(9).1, (None, 0));
        assert_eq!(b.mean_abs_split(0).0, (None, 0));
    }
}
