//! The statistics of a sweep, as rliable ("Deep RL at the Edge of the Statistical Precipice")
//! and scipy compute them: t-intervals, the interquartile mean, stratified-bootstrap intervals
//! of aggregate metrics, probability of improvement, Wilson intervals for proportions, paired
//! and unpaired tests (paired t, Wilcoxon signed-rank, Welch) and Holm's correction. Checked
//! against scipy 1.x and rliable 1.2.0 by `tests/integration/stats_golden.rs`
//! (`tests/golden/gen_stats.py`).

use rand::{Rng, SeedableRng};

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9: about 15 digits).
pub fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1−x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let s = C[1..]
        .iter()
        .enumerate()
        .fold(C[0], |s, (i, c)| s + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + s.ln()
}

/// The regularized incomplete beta function I_x(a, b) (continued fraction, modified Lentz).
pub fn beta_inc(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    // The continued fraction converges fast for x < (a + 1) / (a + b + 2).
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - beta_inc(b, a, 1.0 - x);
    }
    let tiny = 1e-300;
    let (mut c, mut d) = (1.0, 1.0 - (a + b) * x / (a + 1.0));
    d = if d.abs() < tiny { tiny } else { d };
    d = 1.0 / d;
    let mut f = d;
    for m in 1..=300 {
        let m = m as f64;
        for num in [
            m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0)),
        ] {
            d = 1.0 + num * d;
            d = if d.abs() < tiny { tiny } else { d };
            c = 1.0 + num / c;
            c = if c.abs() < tiny { tiny } else { c };
            d = 1.0 / d;
            f *= c * d;
        }
        if (c * d - 1.0).abs() < 1e-15 {
            break;
        }
    }
    front * f / a
}

/// P(T ≤ t) for Student's t with `df` (real, > 0) degrees of freedom.
pub fn t_cdf(t: f64, df: f64) -> f64 {
    let tail = 0.5 * beta_inc(df / 2.0, 0.5, df / (df + t * t));
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// The p-quantile of Student's t with `df` degrees of freedom (bisection on [`t_cdf`]).
pub fn t_quantile(p: f64, df: f64) -> f64 {
    if !(0.0 < p && p < 1.0 && df > 0.0) {
        return f64::NAN;
    }
    let (mut lo, mut hi) = (-1e4, 1e4);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if t_cdf(mid, df) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Φ(x), the standard normal CDF (through erfc's relation to the incomplete gamma, here the
/// complementary error function by its continued fraction / series).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// erfc(x) (W. J. Cody's rational approximations are long; this is Numerical Recipes'
/// Chebyshev fit, |error| < 1.2e-7, enough for p-values).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// 97.5 % quantile of Student's t with `df` degrees of freedom.
pub fn t975(df: usize) -> f64 {
    if df == 0 {
        f64::NAN
    } else {
        t_quantile(0.975, df as f64)
    }
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Sample variance (n − 1).
pub fn variance(x: &[f64]) -> f64 {
    let m = mean(x);
    x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64
}

/// Mean and the half-width of its 95 % t-interval.
pub fn mean_ci(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let m = mean(x);
    if n < 2 {
        return (m, f64::NAN);
    }
    (m, t975(n - 1) * (variance(x) / n as f64).sqrt())
}

/// Interquartile mean as rliable computes it: `scipy.stats.trim_mean(x, 0.25)`, i.e. the
/// mean after cutting ⌊n/4⌋ values from each end.
pub fn iqm(x: &[f64]) -> f64 {
    let n = x.len();
    if n == 0 {
        return f64::NAN;
    }
    let mut v = x.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let k = n / 4;
    let mid = &v[k..n - k];
    mid.iter().sum::<f64>() / mid.len() as f64
}

/// The median (the mean of the middle two for an even count), as `numpy.median`.
pub fn median(x: &[f64]) -> f64 {
    let n = x.len();
    if n == 0 {
        return f64::NAN;
    }
    let mut v = x.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The fewest seeds for which a bootstrap interval is reported as a 95 % interval: with fewer,
/// a percentile bootstrap over n seeds is close to [min, max] of the seeds and covers far less.
pub const MIN_SEEDS_FOR_BOOTSTRAP: usize = 4;

/// An aggregate metric of normalized scores over tasks, as rliable's `metrics.aggregate_*`:
/// `scores[task][run]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Aggregate {
    /// IQM of all runs of all tasks pooled (`aggregate_iqm`).
    Iqm,
    /// Mean over tasks of each task's mean (`aggregate_mean`).
    Mean,
    /// Median over tasks of each task's mean (`aggregate_median`).
    Median,
    /// 1 − mean of min(score, 1) over all runs (`aggregate_optimality_gap`, γ = 1).
    OptimalityGap,
}

impl Aggregate {
    pub const ALL: [Aggregate; 4] = [
        Aggregate::Iqm,
        Aggregate::Mean,
        Aggregate::Median,
        Aggregate::OptimalityGap,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Aggregate::Iqm => "IQM",
            Aggregate::Mean => "mean",
            Aggregate::Median => "median",
            Aggregate::OptimalityGap => "optimality gap",
        }
    }

    pub fn of(self, scores: &[Vec<f64>]) -> f64 {
        let task_means: Vec<f64> = scores.iter().map(|s| mean(s)).collect();
        match self {
            Aggregate::Iqm => iqm(&scores.concat()),
            Aggregate::Mean => mean(&task_means),
            Aggregate::Median => median(&task_means),
            Aggregate::OptimalityGap => {
                let all = scores.concat();
                1.0 - all.iter().map(|s| s.min(1.0)).sum::<f64>() / all.len() as f64
            }
        }
    }
}

/// The (lo, hi) percentiles of sorted values with numpy's linear interpolation.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    let h = p * (sorted.len() - 1) as f64;
    let (i, f) = (h.floor() as usize, h - h.floor());
    if i + 1 >= sorted.len() {
        sorted[sorted.len() - 1]
    } else {
        sorted[i] + f * (sorted[i + 1] - sorted[i])
    }
}

/// 95 % percentile interval of `stat` under the stratified bootstrap (rliable's
/// `StratifiedBootstrap`): each resample draws, within every stratum (task), as many runs as
/// it has, with replacement. `None` when a stratum has fewer than
/// [`MIN_SEEDS_FOR_BOOTSTRAP`] runs.
pub fn stratified_bootstrap(
    strata: &[Vec<f64>],
    stat: impl Fn(&[Vec<f64>]) -> f64,
    reps: usize,
    seed: u64,
) -> Option<(f64, f64)> {
    if strata.is_empty() || strata.iter().any(|s| s.len() < MIN_SEEDS_FOR_BOOTSTRAP) {
        return None;
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut resample: Vec<Vec<f64>> = strata.iter().map(|s| vec![0.0; s.len()]).collect();
    let mut stats: Vec<f64> = (0..reps)
        .map(|_| {
            for (r, s) in resample.iter_mut().zip(strata) {
                for v in r.iter_mut() {
                    *v = s[rng.random_range(0..s.len())];
                }
            }
            stat(&resample)
        })
        .collect();
    stats.sort_by(|a, b| a.total_cmp(b));
    Some((percentile(&stats, 0.025), percentile(&stats, 0.975)))
}

/// [`stratified_bootstrap`] of a vector-valued statistic: every resample feeds all its
/// components (as rliable's `get_interval_estimates` on a metric that returns an array), and
/// each component gets its own 95 % percentile interval. `None` as there.
pub fn stratified_bootstrap_vec(
    strata: &[Vec<f64>],
    stat: impl Fn(&[Vec<f64>]) -> Vec<f64>,
    reps: usize,
    seed: u64,
) -> Option<Vec<(f64, f64)>> {
    if strata.is_empty() || strata.iter().any(|s| s.len() < MIN_SEEDS_FOR_BOOTSTRAP) {
        return None;
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut resample: Vec<Vec<f64>> = strata.iter().map(|s| vec![0.0; s.len()]).collect();
    let mut per: Vec<Vec<f64>> = Vec::new();
    for _ in 0..reps {
        for (r, s) in resample.iter_mut().zip(strata) {
            for v in r.iter_mut() {
                *v = s[rng.random_range(0..s.len())];
            }
        }
        let values = stat(&resample);
        if per.is_empty() {
            per = vec![Vec::with_capacity(reps); values.len()];
        }
        for (p, v) in per.iter_mut().zip(values) {
            p.push(v);
        }
    }
    Some(
        per.into_iter()
            .map(|mut v| {
                v.sort_by(|a, b| a.total_cmp(b));
                (percentile(&v, 0.025), percentile(&v, 0.975))
            })
            .collect(),
    )
}

/// 95 % stratified-bootstrap band of a performance profile ([`performance_profile`]) at each
/// τ: runs resampled within each task, as rliable's `create_performance_profile`. `None` when
/// a task has fewer than [`MIN_SEEDS_FOR_BOOTSTRAP`] runs.
pub fn performance_profile_band(
    scores: &[Vec<f64>],
    taus: &[f64],
    reps: usize,
    seed: u64,
) -> Option<Vec<(f64, f64)>> {
    stratified_bootstrap_vec(scores, |s| performance_profile(s, taus), reps, seed)
}

/// 95 % interval of the IQM of one task's runs (a stratified bootstrap of one stratum).
pub fn iqm_bootstrap(runs: &[f64], reps: usize, seed: u64) -> Option<(f64, f64)> {
    stratified_bootstrap(&[runs.to_vec()], |s| iqm(&s[0]), reps, seed)
}

/// P(X > Y) of one task: the Mann–Whitney U statistic over all pairs divided by their number
/// (ties count one half), as rliable's `probability_of_improvement`.
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> f64 {
    let mut u = 0.0;
    for a in x {
        for b in y {
            u += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    u / (x.len() * y.len()) as f64
}

/// P(X > Y) averaged over tasks, with its 95 % stratified-bootstrap interval (both arms
/// resampled within each task, as rliable's `get_interval_estimates` on paired score dicts).
pub fn probability_of_improvement_ci(
    x: &[Vec<f64>],
    y: &[Vec<f64>],
    reps: usize,
    seed: u64,
) -> (f64, Option<(f64, f64)>) {
    let poi = |x: &[Vec<f64>], y: &[Vec<f64>]| {
        x.iter()
            .zip(y)
            .map(|(a, b)| probability_of_improvement(a, b))
            .sum::<f64>()
            / x.len() as f64
    };
    let point = poi(x, y);
    let tasks = x.len();
    let joined: Vec<Vec<f64>> = x.iter().chain(y).cloned().collect();
    let ci = stratified_bootstrap(&joined, |s| poi(&s[..tasks], &s[tasks..]), reps, seed);
    (point, ci)
}

/// Wilson's 95 % score interval of a proportion k/n (inside [0, 1]).
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054;
    let (n, p) = (n as f64, k as f64 / n as f64);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// A test's statistic and its two-sided p-value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestResult {
    pub statistic: f64,
    pub p: f64,
}

/// Paired t-test of x − y (`scipy.stats.ttest_rel`), two-sided.
pub fn paired_t(x: &[f64], y: &[f64]) -> TestResult {
    let d: Vec<f64> = x.iter().zip(y).map(|(a, b)| a - b).collect();
    let n = d.len() as f64;
    let t = mean(&d) / (variance(&d) / n).sqrt();
    TestResult {
        statistic: t,
        p: 2.0 * t_cdf(-t.abs(), n - 1.0),
    }
}

/// mean(x) − mean(y), its standard error and the Welch–Satterthwaite degrees of freedom.
fn welch_parts(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let (nx, ny) = (x.len() as f64, y.len() as f64);
    let (vx, vy) = (variance(x) / nx, variance(y) / ny);
    let df = (vx + vy).powi(2) / (vx * vx / (nx - 1.0) + vy * vy / (ny - 1.0));
    (mean(x) - mean(y), (vx + vy).sqrt(), df)
}

/// Welch's unequal-variance t-test (`scipy.stats.ttest_ind(x, y, equal_var=False)`).
pub fn welch_t(x: &[f64], y: &[f64]) -> TestResult {
    let (diff, se, df) = welch_parts(x, y);
    let t = diff / se;
    TestResult {
        statistic: t,
        p: 2.0 * t_cdf(-t.abs(), df),
    }
}

/// mean(x) − mean(y) and the half-width of Welch's 95 % interval of it.
pub fn welch_ci(x: &[f64], y: &[f64]) -> (f64, f64) {
    let (diff, se, df) = welch_parts(x, y);
    (diff, t_quantile(0.975, df) * se)
}

/// Wilcoxon's signed-rank test of x − y, two-sided, zero differences dropped, as
/// `scipy.stats.wilcoxon(x, y)` (scipy ≥ 1.13, `method="auto"`): the exact null distribution
/// when there are at most 50 pairs and no ties or zeros; with ties or zeros and at most 13
/// pairs, every sign pattern enumerated (scipy's permutation test, exact at that size); else
/// the normal approximation with the tie correction and no continuity correction. The
/// statistic is the smaller rank sum.
pub fn wilcoxon(x: &[f64], y: &[f64]) -> TestResult {
    let all: Vec<f64> = x.iter().zip(y).map(|(a, b)| a - b).collect();
    let zeros = all.iter().filter(|d| **d == 0.0).count();
    let d: Vec<f64> = all.iter().copied().filter(|d| *d != 0.0).collect();
    let n = d.len();
    if n == 0 {
        return TestResult {
            statistic: 0.0,
            p: 1.0,
        };
    }
    // Average ranks of |d|.
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&i, &j| d[i].abs().total_cmp(&d[j].abs()));
    let mut rank = vec![0.0; n];
    let mut tie_term = 0.0;
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && d[idx[j + 1]].abs() == d[idx[i]].abs() {
            j += 1;
        }
        for k in i..=j {
            rank[idx[k]] = (i + j) as f64 / 2.0 + 1.0;
        }
        let t = (j - i + 1) as f64;
        tie_term += t * t * t - t;
        i = j + 1;
    }
    let ties = tie_term > 0.0;
    let r_plus: f64 = (0..n).filter(|&i| d[i] > 0.0).map(|i| rank[i]).sum();
    let total_rank = n as f64 * (n as f64 + 1.0) / 2.0;
    let stat = r_plus.min(total_rank - r_plus);
    let p = if all.len() <= 50 && !ties && zeros == 0 {
        // Subsets of {1..n} counted by rank sum: the exact null distribution.
        let max = n * (n + 1) / 2;
        let mut count = vec![0f64; max + 1];
        count[0] = 1.0;
        for k in 1..=n {
            for s in (k..=max).rev() {
                count[s] += count[s - k];
            }
        }
        let le: f64 = count[..=(stat as usize)].iter().sum();
        (2.0 * le / 2f64.powi(n as i32)).min(1.0)
    } else if all.len() <= 50 && all.len() <= 13 {
        // Every sign pattern of the nonzero differences, ranks fixed.
        let (mut ge, mut le) = (0u64, 0u64);
        let eps = 1e-9 * total_rank;
        for mask in 0u64..(1 << n) {
            let rp: f64 = (0..n)
                .filter(|&i| mask >> i & 1 == 1)
                .map(|i| rank[i])
                .sum();
            ge += (rp >= r_plus - eps) as u64;
            le += (rp <= r_plus + eps) as u64;
        }
        (2.0 * ge.min(le) as f64 / (1u64 << n) as f64).min(1.0)
    } else {
        let nf = n as f64;
        let mu = nf * (nf + 1.0) / 4.0;
        let sd = ((nf * (nf + 1.0) * (2.0 * nf + 1.0) - tie_term / 2.0) / 24.0).sqrt();
        (2.0 * normal_cdf(-(r_plus - mu).abs() / sd)).min(1.0)
    };
    TestResult { statistic: stat, p }
}

/// Holm's step-down adjustment of a family's p-values (same order as given).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut out = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (k, &i) in order.iter().enumerate() {
        running = running.max(((m - k) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

/// rliable's performance profile: for each threshold τ, the fraction of all runs (tasks
/// pooled) whose normalized score exceeds τ.
pub fn performance_profile(scores: &[Vec<f64>], taus: &[f64]) -> Vec<f64> {
    let all = scores.concat();
    taus.iter()
        .map(|t| all.iter().filter(|s| *s > t).count() as f64 / all.len() as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_matches_a_trimmed_mean() {
        // scipy.stats.trim_mean([1..8], 0.25) = mean(3, 4, 5, 6) = 4.5
        assert!((iqm(&[1., 2., 3., 4., 5., 6., 7., 8.]) - 4.5).abs() < 1e-12);
        // scipy.stats.trim_mean([0, 10, 100], 0.25) = 36.666… (n = 3 cuts nothing);
        // trim_mean([5, 1, 9, 3, 7], 0.25) = mean(3, 5, 7) = 5.
        assert!((iqm(&[0., 10., 100.]) - 110.0 / 3.0).abs() < 1e-9);
        assert!((iqm(&[5., 1., 9., 3., 7.]) - 5.0).abs() < 1e-12);
        let (m, ci) = mean_ci(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12 && (ci - 4.303 / 3f64.sqrt()).abs() < 1e-3);
        let (lo, hi) = iqm_bootstrap(&[1.0, 2.0, 3.0, 4.0], 500, 1).unwrap();
        assert!(lo >= 1.0 && hi <= 4.0 && lo <= hi);
        // Three seeds get no interval: it would be [min, max], not a 95 % interval.
        assert!(iqm_bootstrap(&[1.0, 2.0, 3.0], 500, 1).is_none());
    }

    #[test]
    fn t_quantiles_are_the_tables() {
        // Student's t tables: t_{0.975} for df 1, 2, 10, 30 and the normal limit.
        for (df, q) in [
            (1.0, 12.7062),
            (2.0, 4.3027),
            (10.0, 2.2281),
            (30.0, 2.0423),
        ] {
            assert!((t_quantile(0.975, df) - q).abs() < 1e-3, "df {df}");
        }
        assert!((t_quantile(0.975, 1e6) - 1.95996).abs() < 1e-3);
        assert!((normal_cdf(1.959964) - 0.975).abs() < 1e-6);
        // Holm by hand: p = (0.01, 0.04, 0.03) → (0.03, 0.06, 0.06).
        let h = holm(&[0.01, 0.04, 0.03]);
        for (a, b) in h.iter().zip([0.03, 0.06, 0.06]) {
            assert!((a - b).abs() < 1e-12, "{h:?}");
        }
        // Wilson for 0 of 10 stays inside [0, 1].
        let (lo, hi) = wilson(0, 10);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 1e-3);
    }
}
