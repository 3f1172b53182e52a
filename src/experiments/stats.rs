//! The statistics of a sweep: t-intervals, rliable's interquartile mean and its bootstrap.

use rand::{Rng, SeedableRng};

/// 97.5 % quantile of Student's t with `df` degrees of freedom.
pub fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if df == 0 {
        f64::NAN
    } else {
        T.get(df - 1).copied().unwrap_or(1.96)
    }
}

/// Mean and the half-width of its 95 % t-interval.
pub fn mean_ci(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let m = x.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (m, f64::NAN);
    }
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (m, t975(n - 1) * (var / n as f64).sqrt())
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

/// 95 % percentile-bootstrap interval of the IQM, resampling runs within each stratum (task).
pub fn iqm_bootstrap(strata: &[Vec<f64>], reps: usize, seed: u64) -> (f64, f64) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut stats: Vec<f64> = (0..reps)
        .map(|_| {
            let mut pooled = vec![];
            for s in strata {
                for _ in 0..s.len() {
                    pooled.push(s[rng.random_range(0..s.len())]);
                }
            }
            iqm(&pooled)
        })
        .collect();
    stats.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| stats[((p * (reps - 1) as f64).round() as usize).min(reps - 1)];
    (q(0.025), q(0.975))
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
        let (lo, hi) = iqm_bootstrap(&[vec![1.0, 2.0, 3.0, 4.0]], 500, 1);
        assert!(lo >= 1.0 && hi <= 4.0 && lo <= hi);
    }
}
