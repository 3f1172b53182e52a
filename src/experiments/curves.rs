//! Learning curves across seeds: the mean and its band on a common step grid.

use super::{Run, stats};

/// Which learning curve of a run: the return, or (envs with games) the win rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurveKind {
    Return,
    WinRate,
}

impl CurveKind {
    pub fn of(self, r: &Run) -> &[(f64, f64)] {
        match self {
            CurveKind::Return => &r.curve,
            CurveKind::WinRate => &r.win_curve,
        }
    }
}

/// Mean over seeds and the half-width of its 95 % t-interval (0 where it is undefined) of
/// curves resampled on `points` equally spaced steps up to the longest run: at each step the
/// last value each run logged at or before it.
pub fn mean_curve(rs: &[&Run], points: usize, kind: CurveKind) -> Vec<(f64, f64, f64)> {
    let max_x = rs
        .iter()
        .filter_map(|r| kind.of(r).last().map(|p| p.0))
        .fold(0.0f64, f64::max);
    if max_x <= 0.0 {
        return vec![];
    }
    (1..=points)
        .filter_map(|i| {
            let x = max_x * i as f64 / points as f64;
            let ys: Vec<f64> = rs
                .iter()
                .filter_map(|r| {
                    kind.of(r)
                        .iter()
                        .take_while(|p| p.0 <= x)
                        .last()
                        .map(|p| p.1)
                })
                .collect();
            (!ys.is_empty()).then(|| {
                let (m, ci) = stats::mean_ci(&ys);
                (x, m, if ci.is_finite() { ci } else { 0.0 })
            })
        })
        .collect()
}
