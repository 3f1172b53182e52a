//! The T × ε heat map of final returns and its tests against plain PPO (Holm-corrected).

use super::*;

/// The T × ε table of mean final return over seeds (paper Fig. 3): rows are the horizons
/// (ascending), columns the ε labels (numbers ascending, then `auto`, then `T`).
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    pub horizons: Vec<usize>,
    pub partials: Vec<String>,
    /// (row, column) → (mean final return, number of runs with a final return).
    pub cells: BTreeMap<(usize, usize), (f64, usize)>,
    /// (row, column) → (seed, final return) of each run.
    pub seeds: BTreeMap<(usize, usize), Vec<(u64, f64)>>,
}

/// The distinct ε labels of `runs` ([`Run::partial_label`]) in column order: fixed ε
/// ascending, then `auto`, then plain PPO (`T`).
pub(super) fn partial_labels<'a>(runs: impl Iterator<Item = &'a Run>) -> Vec<String> {
    let mut labels: Vec<String> = runs.map(|r| r.partial_label()).collect();
    labels.sort_by_key(|e| {
        (
            e == "T",
            e == "auto",
            e.parse::<usize>().unwrap_or(usize::MAX),
        )
    });
    labels.dedup();
    labels
}

/// A heat map cell's comparison with ε = T at the same T (its row's `T` column).
#[derive(Debug, Clone, PartialEq)]
pub struct CellTest {
    pub row: usize,
    pub col: usize,
    /// Mean of the cell minus mean of ε = T.
    pub difference: f64,
    /// "paired t" when both cells have the same seeds (≥ 2), else "Welch".
    pub test: &'static str,
    pub p: f64,
    /// Holm-adjusted over every cell the map compares.
    pub p_holm: f64,
}

impl HeatMap {
    /// The table of `runs` (one environment's); `None` when it would be a single cell.
    pub fn of(runs: &[&Run]) -> Option<Self> {
        // An ablation's variants are not averaged into one cell: they get their own chart.
        if variants(runs).len() > 1 {
            return None;
        }
        let mut horizons: Vec<usize> = runs.iter().map(|r| r.horizon).collect();
        horizons.sort();
        horizons.dedup();
        let partials = partial_labels(runs.iter().copied());
        if horizons.len() < 2 && partials.len() < 2 {
            return None;
        }
        let mut seeds: BTreeMap<(usize, usize), Vec<(u64, f64)>> = BTreeMap::new();
        for r in runs {
            if let Some(f) = r.final_return() {
                let i = horizons.iter().position(|t| *t == r.horizon)?;
                let j = partials.iter().position(|e| *e == r.partial_label())?;
                seeds.entry((i, j)).or_default().push((r.seed, f));
            }
        }
        for v in seeds.values_mut() {
            v.sort_by_key(|p| p.0);
        }
        let cells = seeds
            .iter()
            .map(|(k, v)| {
                let x: Vec<f64> = v.iter().map(|p| p.1).collect();
                (*k, (stats::mean_ci(&x).0, x.len()))
            })
            .collect();
        Some(Self {
            horizons,
            partials,
            cells,
            seeds,
        })
    }

    /// Every cell with ε ≠ T against its row's ε = T cell: a paired t-test where both have the
    /// same seeds, else Welch's; Holm's correction over all of them (the map's family). Cells
    /// or baselines with fewer than 2 runs are left out.
    pub fn tests(&self) -> Vec<CellTest> {
        let Some(tcol) = self.partials.iter().position(|e| e == "T") else {
            return vec![];
        };
        let mut out = vec![];
        for (&(row, col), v) in &self.seeds {
            let Some(base) = self.seeds.get(&(row, tcol)) else {
                continue;
            };
            if col == tcol || v.len() < 2 || base.len() < 2 {
                continue;
            }
            let x: Vec<f64> = v.iter().map(|p| p.1).collect();
            let y: Vec<f64> = base.iter().map(|p| p.1).collect();
            let paired = v.iter().map(|p| p.0).eq(base.iter().map(|p| p.0));
            let (test, r) = if paired {
                ("paired t", stats::paired_t(&x, &y))
            } else {
                ("Welch", stats::welch_t(&x, &y))
            };
            out.push(CellTest {
                row,
                col,
                difference: stats::mean_ci(&x).0 - stats::mean_ci(&y).0,
                test,
                p: r.p,
                p_holm: f64::NAN,
            });
        }
        let adj = stats::holm(&out.iter().map(|c| c.p).collect::<Vec<_>>());
        for (c, a) in out.iter_mut().zip(adj) {
            c.p_holm = a;
        }
        out
    }

    /// The smallest and largest cell mean.
    pub fn range(&self) -> Option<(f64, f64)> {
        let mut it = self.cells.values().map(|c| c.0);
        let first = it.next()?;
        Some(it.fold((first, first), |(a, b), v| (a.min(v), b.max(v))))
    }

    /// The configuration name of cell (row, column) for `env`, as the sweep names it.
    pub fn config_of<'a>(&self, runs: &[&'a Run], row: usize, col: usize) -> Option<&'a str> {
        runs.iter()
            .find(|r| r.horizon == self.horizons[row] && r.partial_label() == self.partials[col])
            .map(|r| r.config.as_str())
    }
}
