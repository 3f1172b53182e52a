//! A sweep folder read back (`pgae sweep FILE --out DIR`): where each run stands, what it
//! reached, its learning curve and measured bias, and the statistics over seeds. `pgae
//! report` writes its tables and figures from this; the app's Experiments cell draws it.
//! Reading only: nothing here writes into a run folder.
//!
//! One completion rule for both sweep backends (local child processes and Slurm), read from
//! the run folder alone ([`run_state`]):
//!
//! * done: `summary.json` says `complete`;
//! * failed: `error.txt` exists;
//! * running: `.running` exists and was touched in the last 10 minutes;
//! * interrupted: a checkpoint but none of the above (the next start resumes it);
//! * pending: nothing yet.

pub mod stats;
pub mod study;

use crate::gae::BiasSummary;
use crate::sweep::Grid;
use crate::telemetry::MetricsCsv;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

mod curves;
mod heatmap;
mod records;
mod scores;
mod state;
pub use curves::{CurveKind, mean_curve};
pub use heatmap::{CellTest, HeatMap};
pub use records::{EvalRecord, Summary, VsRecord, VsRow};
pub use scores::{Normalized, finals_by_variant, random_score, variants};
pub use state::{RunState, WIN_WINDOW, heartbeat_fresh, run_state};

/// The expanded grid a sweep folder holds (written by `pgae sweep`).
pub const GRID_FILE: &str = "grid.json";
/// A run folder's training state (written by the CLI and the app).
pub const CHECKPOINT_FILE: &str = "checkpoint.pgae";
/// A run folder's outcome so far ([`Summary`]).
pub const SUMMARY_FILE: &str = "summary.json";
/// What `pgae eval --vs` writes into a run folder ([`VsRecord`]).
pub const EVAL_VS_FILE: &str = "eval-vs.json";

/// One environment's runs by configuration name ([`Experiment::by_config`]).
pub type ByConfig<'a> = BTreeMap<&'a str, Vec<&'a Run>>;

/// The final returns of `runs` that have one.
pub fn final_returns(runs: &[&Run]) -> Vec<f64> {
    runs.iter().filter_map(|r| r.final_return()).collect()
}

/// The final win rates of `runs` that have games.
pub fn final_win_rates(runs: &[&Run]) -> Vec<f64> {
    runs.iter().filter_map(|r| r.final_win_rate()).collect()
}

/// Mean |B_t| of the used samples of `runs` that measured it.
pub fn mean_abs_biases(runs: &[&Run]) -> Vec<f64> {
    runs.iter()
        .filter_map(|r| r.bias.as_ref().map(|b| b.mean_abs_bias))
        .collect()
}

/// The grid of the sweep folder `dir`.
pub fn load_grid(dir: &Path) -> Result<Grid, String> {
    let p = dir.join(GRID_FILE);
    let text = std::fs::read_to_string(&p).map_err(|e| {
        format!(
            "cannot read {} ({e}): is {} a sweep folder (made by `pgae sweep FILE --out DIR`)?",
            p.display(),
            dir.display()
        )
    })?;
    serde_json::from_str(&text).map_err(|e| format!("parsing {}: {e}", p.display()))
}

/// One run of a sweep as read back from its folder.
#[derive(Debug, Clone)]
pub struct Run {
    /// The cell's name, e.g. `Hopper-v5/horizon512-partial256/seed3` (its folder under the sweep's).
    pub name: String,
    /// The configuration: the name without its seed (`Hopper-v5/horizon512-partial256`).
    pub config: String,
    pub env: String,
    pub horizon: usize,
    /// The ε rule as written in the grid (`256`, `512` for ε = T = 512, `auto`).
    pub partial: String,
    pub seed: u64,
    /// The cell's grid values by key (`horizon`, `partial`, `seed`, …), as text.
    pub values: Vec<(String, String)>,
    /// The cell's preset, or empty for the environment's defaults.
    pub preset: String,
    pub path: PathBuf,
    pub summary: Summary,
    /// Mean return of the last 20 episodes by env step (metrics.csv).
    pub curve: Vec<(f64, f64)>,
    /// Games won of the last 100 by env step (envs with games: microRTS); empty otherwise.
    pub win_curve: Vec<(f64, f64)>,
    /// Games played by then, one per point of `win_curve`.
    pub win_curve_games: Vec<u64>,
    /// Mean over the run's iterations of the share of windows in which ε bound
    /// ([`crate::events::IterationMetrics::partial_bound_share`]); `None` for ε = T and for
    /// runs recorded before it was measured.
    pub partial_bound_share: Option<f64>,
    /// The smallest ε any of the run's windows used (metrics.csv's `partial`): positions below
    /// it were trained on in every window. `None` for runs without metrics.
    pub min_partial: Option<usize>,
    pub bias: Option<BiasSummary>,
    /// `pgae eval` of the final policy (deterministic), if `eval.json` exists.
    pub eval: Option<EvalRecord>,
    /// `pgae eval --vs` of the final policy (microRTS bots), if `eval-vs.json` exists.
    pub eval_vs: Option<VsRecord>,
    pub state: RunState,
}

impl Run {
    /// Mean return of the last 20 training episodes at the run's end (or so far).
    pub fn final_return(&self) -> Option<f64> {
        self.summary.mean_return_last20
    }
    /// Games won of the last 100 at the run's last iteration (envs with games).
    pub fn final_win_rate(&self) -> Option<f64> {
        self.win_curve.last().map(|p| p.1)
    }
    /// The first env step at which the training win rate over the last [`WIN_WINDOW`] games
    /// reached `threshold`, counting only points where that many games had been played (the
    /// window is full); `None` if it never did, or the run has no games.
    pub fn steps_to_win_rate(&self, threshold: f64) -> Option<f64> {
        self.win_curve
            .iter()
            .zip(&self.win_curve_games)
            .find(|((_, w), g)| **g >= WIN_WINDOW && *w >= threshold)
            .map(|((s, _), _)| *s)
    }
    /// The smallest ε any of the run's windows used (metrics.csv), else its fixed ε; `None`
    /// for `auto` without metrics. Positions below it were trained on in every window.
    pub fn smallest_partial(&self) -> Option<usize> {
        self.min_partial.or_else(|| self.partial.parse().ok())
    }

    /// Eq. 24 at the window's two ends: Var(Â_t) at t = 0 (T steps ahead) over Var(Â_t) at
    /// t = T − 1 (one step ahead), for a run whose every window trained on every position
    /// (ε = T throughout); `None` otherwise, or where either end was not measured.
    pub fn variance_end_ratio(&self) -> Option<f64> {
        let v = &self.bias.as_ref()?.advantage_var_by_position;
        let every = self.smallest_partial()?;
        if v.len() < 2 || every < v.len() {
            return None;
        }
        let (first, last) = ((*v.first()?)?, (*v.last()?)?);
        (last > 0.0).then(|| first / last)
    }

    /// ε as a heat map column: `T` for plain PPO (ε = T), else the rule as written.
    pub fn partial_label(&self) -> String {
        if self.partial == self.horizon.to_string() {
            "T".into()
        } else {
            self.partial.clone()
        }
    }
    /// The configuration's name without its environment (`horizon512-partial256`).
    pub fn config_label(&self) -> &str {
        config_label(&self.config, &self.env)
    }
}

/// `Hopper-v5/horizon512-partial256` → `horizon512-partial256`.
pub fn config_label<'a>(config: &'a str, env: &str) -> &'a str {
    config
        .strip_prefix(env)
        .and_then(|c| c.strip_prefix('/'))
        .unwrap_or(config)
}

/// A sweep folder read back: the runs that have a `summary.json`, and the names of those
/// that have none yet.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub dir: PathBuf,
    pub runs: Vec<Run>,
    pub missing: Vec<String>,
    /// Files that exist but could not be read, each with why (`RUN/summary.json: …`): a run
    /// whose summary.json is unreadable is left out (and not in `missing`); an unreadable
    /// metrics.csv or bias.json leaves the run in without its curve or bias.
    pub unreadable: Vec<String>,
}

impl Experiment {
    /// Reads every run of the sweep in `dir` (also of a partly finished one).
    pub fn read(dir: &Path) -> Result<Self, String> {
        let grid = load_grid(dir)?;
        let mut runs = vec![];
        let mut missing = vec![];
        let mut unreadable = vec![];
        for c in &grid.cells {
            let path = dir.join(&c.name);
            let state = run_state(&path);
            let summary = match Summary::read(&path) {
                Ok(s) => s,
                Err(_) if !path.join(SUMMARY_FILE).exists() => {
                    missing.push(c.name.clone());
                    continue;
                }
                Err(e) => {
                    unreadable.push(format!("{}/{SUMMARY_FILE}: {e}", c.name));
                    continue;
                }
            };
            let metrics_path = path.join("metrics.csv");
            let metrics = match MetricsCsv::read(&metrics_path) {
                Ok(m) => m,
                Err(e) => {
                    if metrics_path.exists() {
                        unreadable.push(format!("{}/metrics.csv: {e}", c.name));
                    }
                    vec![]
                }
            };
            let curve = metrics
                .iter()
                .filter_map(|m| m.mean_return_last20.map(|r| (m.global_step as f64, r)))
                .collect();
            let (win_curve, win_curve_games) = metrics
                .iter()
                .filter_map(|m| {
                    m.win_rate_last100
                        .map(|w| ((m.global_step as f64, w), m.episodes))
                })
                .unzip();
            let bound: Vec<f64> = metrics
                .iter()
                .filter_map(|m| m.partial_bound_share)
                .collect();
            let partial_bound_share =
                (!bound.is_empty()).then(|| bound.iter().sum::<f64>() / bound.len() as f64);
            let min_partial = metrics.iter().map(|m| m.partial).min();
            let json = |f: &str| std::fs::read_to_string(path.join(f)).ok();
            let bias = json("bias.json").and_then(|t| match serde_json::from_str(&t) {
                Ok(b) => Some(b),
                Err(e) => {
                    unreadable.push(format!("{}/bias.json: {e}", c.name));
                    None
                }
            });
            let eval = json("eval.json").and_then(|t| serde_json::from_str(&t).ok());
            let eval_vs = VsRecord::read(&path);
            let config = c.name.rsplit_once('/').map(|x| x.0).unwrap_or(&c.name);
            runs.push(Run {
                name: c.name.clone(),
                config: config.to_string(),
                env: c.env.clone(),
                horizon: c.config.horizon,
                partial: c.config.partial.to_string(),
                seed: c.config.seed,
                values: c.values.clone(),
                preset: c.preset.map(|p| p.to_string()).unwrap_or_default(),
                path,
                summary,
                curve,
                win_curve,
                win_curve_games,
                partial_bound_share,
                min_partial,
                bias,
                eval,
                eval_vs,
                state,
            });
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            runs,
            missing,
            unreadable,
        })
    }

    /// The environments, in name order.
    pub fn envs(&self) -> Vec<&str> {
        let mut e: Vec<&str> = self.runs.iter().map(|r| r.env.as_str()).collect();
        e.sort();
        e.dedup();
        e
    }

    /// The runs of `env`, grouped by configuration (name order).
    pub fn by_config(&self, env: &str) -> ByConfig<'_> {
        let mut m = ByConfig::new();
        for r in self.runs.iter().filter(|r| r.env == env) {
            m.entry(&r.config).or_default().push(r);
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(horizon: usize, partial: &str, seed: u64, ret: f64, variant: Option<&str>) -> Run {
        let mut values = vec![
            ("horizon".to_string(), horizon.to_string()),
            ("partial".to_string(), partial.to_string()),
            ("seed".to_string(), seed.to_string()),
        ];
        if let Some(v) = variant {
            values.insert(0, ("variant".to_string(), v.to_string()));
        }
        Run {
            name: format!("E/h{horizon}-p{partial}/seed{seed}"),
            config: format!("E/h{horizon}-p{partial}"),
            env: "E".into(),
            horizon,
            partial: partial.to_string(),
            seed,
            values,
            preset: String::new(),
            path: PathBuf::new(),
            summary: Summary {
                env: "E".into(),
                total_steps: 10,
                target_steps: 10,
                complete: true,
                episodes: 1,
                iterations: 1,
                mean_return_last20: Some(ret),
                best_mean_return_last20: Some(ret),
                wall_s: 1.0,
                cpu_s: 1.0,
                cpu_budget_s: None,
                sps: 10.0,
                horizon,
                partial: 0,
                partial_rule: partial.to_string(),
                seed,
                skipped_minibatches: 0,
                dropped_events: 0,
                init_from: None,
                fresh_games: None,
                build: None,
            },
            curve: vec![],
            win_curve: vec![],
            win_curve_games: vec![],
            partial_bound_share: None,
            min_partial: None,
            bias: None,
            eval: None,
            eval_vs: None,
            state: RunState::Done,
        }
    }

    #[test]
    fn variance_end_ratio_needs_every_position_trained() {
        let bias = |v: Vec<Option<f64>>| BiasSummary {
            advantage_var_by_position: v,
            ..Default::default()
        };
        let mut r = run(4, "4", 1, 0.0, None);
        assert_eq!(r.variance_end_ratio(), None, "no bias.json");
        r.bias = Some(bias(vec![Some(6.0), Some(5.0), Some(4.0), Some(2.0)]));
        assert_eq!(
            r.variance_end_ratio(),
            Some(3.0),
            "ε = T from its name alone"
        );
        r.min_partial = Some(4);
        assert_eq!(r.variance_end_ratio(), Some(3.0));
        // An `auto` run that once used ε = 3 < T: its last position was not always trained.
        r.partial = "auto".into();
        r.min_partial = Some(3);
        assert_eq!(r.variance_end_ratio(), None);
        let mut p = run(4, "2", 1, 0.0, None);
        p.bias = Some(bias(vec![Some(6.0), Some(5.0), Some(4.0), Some(2.0)]));
        assert_eq!(p.variance_end_ratio(), None, "ε = 2 < T");
        r.min_partial = Some(4);
        r.bias = Some(bias(vec![Some(6.0), Some(5.0), Some(4.0), None]));
        assert_eq!(r.variance_end_ratio(), None, "an end not measured");
    }

    /// A microRTS-like study on two metrics: the evaluation win rate (eval-vs.json) and the
    /// steps to a 50 % training win rate (censored where never reached), paired t over 4 seeds,
    /// Holm over both. References from scipy 1.x: `ttest_rel([.62, .55, .71, .48], [.50, .52,
    /// .60, .49])` p = 0.14112193971403442; `ttest_rel([20000, 30000, 10000, 50000], [40000,
    /// 50000, 30000, 40000])` p = 0.19417134561205848; Holm: both 2 × 0.14112… = 0.28224….
    #[test]
    fn a_study_compares_evaluation_win_rates_and_steps_to_a_win_rate() {
        let vs = |wins: usize| VsRecord {
            run_env: "E".into(),
            global_step: 50_000,
            seed: 1,
            rows: vec![
                VsRow {
                    opponent: "WorkerRush".into(),
                    env: "E".into(),
                    games: 100,
                    wins,
                    ties: 1,
                    losses: 99 - wins,
                    win_rate: wins as f64 / 100.0,
                    mean_return: 0.0,
                    mean_length: 0.0,
                },
                // Another bot (a later Fig. 6 table): not the run's opponent, not counted.
                VsRow {
                    opponent: "CoacAI".into(),
                    env: "E-vs-CoacAI".into(),
                    games: 100,
                    wins: 0,
                    ties: 0,
                    losses: 100,
                    win_rate: 0.0,
                    mean_return: 0.0,
                    mean_length: 0.0,
                },
            ],
        };
        // (step, win rate of the last 100, games so far): the first point's 0.8 comes before
        // 100 games were played and must not count.
        let curve = |reach: Option<f64>| -> Vec<(f64, f64, u64)> {
            let mut c = vec![(5_000.0, 0.8, 40), (8_000.0, 0.3, 120)];
            for step in (10_000..=50_000).step_by(10_000) {
                let w = match reach {
                    Some(at) if step as f64 >= at => 0.5 + (step as f64 - at) / 1e6,
                    _ => 0.45,
                };
                c.push((step as f64, w, 200 + step as u64 / 100));
            }
            c
        };
        let arm_wins = [62, 55, 71, 48];
        let base_wins = [50, 52, 60, 49];
        let arm_reach = [Some(20_000.0), Some(30_000.0), Some(10_000.0), None];
        let base_reach = [Some(40_000.0), None, Some(30_000.0), Some(40_000.0)];
        let mut runs = vec![];
        for s in 0..4 {
            for (partial, wins, reach) in [
                ("256", arm_wins[s], arm_reach[s]),
                ("512", base_wins[s], base_reach[s]),
            ] {
                let mut r = run(512, partial, s as u64 + 1, 0.0, None);
                r.summary.total_steps = 50_000;
                let c = curve(reach);
                r.win_curve = c.iter().map(|p| (p.0, p.1)).collect();
                r.win_curve_games = c.iter().map(|p| p.2).collect();
                r.eval_vs = Some(vs(wins));
                runs.push(r);
            }
        }
        assert_eq!(runs[0].steps_to_win_rate(0.5), Some(20_000.0));
        assert_eq!(runs[6].steps_to_win_rate(0.5), None);
        assert_eq!(
            runs[0].eval_vs.as_ref().unwrap().win_rate(),
            Some((0.62, 100))
        );
        let exp = Experiment {
            dir: PathBuf::new(),
            runs,
            missing: vec![],
            unreadable: vec![],
        };
        let study: crate::sweep::Study = toml::from_str(
            "hypothesis = \"h\"\nmetric = [\"eval_win_rate\", \"steps_to_win_rate_50\"]",
        )
        .unwrap();
        let c = study::evaluate(&exp, &study);
        assert_eq!(c.len(), 2);
        let (e, s50) = (&c[0], &c[1]);
        assert_eq!(
            (e.metric, s50.metric),
            (
                crate::sweep::StudyMetric::EvalWinRate,
                crate::sweep::StudyMetric::StepsToWinRate50
            )
        );
        assert!((e.diff - 0.0625).abs() < 1e-12 && (s50.diff + 12_500.0).abs() < 1e-9);
        assert!(
            (e.test.p / 0.14112193971403442 - 1.0).abs() < 1e-6,
            "{}",
            e.test.p
        );
        assert!(
            (s50.test.p / 0.19417134561205848 - 1.0).abs() < 1e-6,
            "{}",
            s50.test.p
        );
        for x in [e, s50] {
            assert!(
                (x.p_adjusted - 0.28224387942806884).abs() < 1e-6,
                "{}",
                x.p_adjusted
            );
        }
        assert_eq!((e.censored, s50.censored), (0, 2));
        let line = s50.sentence(&study);
        assert!(
            line.starts_with("steps_to_win_rate_50: partial = 256 vs T"),
            "{line}"
        );
        assert!(line.contains("2 of the runs never reached 50 %"), "{line}");
        // A proportion prints with two decimals (+0.06, not +0.1 or +0.0), a step count with none.
        let win = e.sentence(&study);
        assert!(win.contains(": +0.06 ["), "{win}");
        assert!(line.contains(": -12500 ["), "{line}");
    }

    /// A factorial study (`pairs` and an `interaction`) against scipy's `ttest_rel` and
    /// statsmodels' Holm over its 5 comparisons: plain PPO 10, 20, 30, 40 in every context;
    /// with bootstrap = zero, partial256 = plain512 + (5, 7, 6, 8) and plain256 = plain512 +
    /// (1, 2, 0, 1); with bootstrap = value, + (1, −1, 2, 0) and + (0, 1, −1, 0). The
    /// interaction compares (5, 7, 6, 8) with (1, −1, 2, 0) seed by seed: mean +6.
    #[test]
    fn a_factorial_study_tests_its_pairs_and_interaction_with_holm() {
        let base = [10.0, 20.0, 30.0, 40.0];
        let arms = [
            ("zero", [5.0, 7.0, 6.0, 8.0], [1.0, 2.0, 0.0, 1.0]),
            ("value", [1.0, -1.0, 2.0, 0.0], [0.0, 1.0, -1.0, 0.0]),
        ];
        let mut runs = vec![];
        for (level, partial, plain256) in arms {
            for s in 0..4 {
                for (variant, ret) in [
                    ("plain512", base[s]),
                    ("partial256", base[s] + partial[s]),
                    ("plain256", base[s] + plain256[s]),
                ] {
                    let mut r = run(512, "512", s as u64 + 1, ret, Some(variant));
                    r.values.insert(1, ("bootstrap".into(), level.into()));
                    runs.push(r);
                }
            }
        }
        // An unfinished run is not counted (its seed-4 pair drops out of nothing: it is extra).
        let mut extra = run(512, "512", 9, 1e6, Some("partial256"));
        extra.values.insert(1, ("bootstrap".into(), "zero".into()));
        extra.state = RunState::Running;
        runs.push(extra);
        let exp = Experiment {
            dir: PathBuf::new(),
            runs,
            missing: vec![],
            unreadable: vec![],
        };
        let study: crate::sweep::Study = toml::from_str(
            "hypothesis = \"h\"\ncompare = \"variant\"\n\
             pairs = [[\"partial256\", \"plain512\"], [\"partial256\", \"plain256\"]]\n\
             interaction = { key = \"bootstrap\", levels = [\"zero\", \"value\"], pair = [\"partial256\", \"plain512\"] }",
        )
        .unwrap();
        let c = study::evaluate(&exp, &study);
        let find = |ctx: &str, baseline: &str, inter: bool| {
            c.iter()
                .find(|x| {
                    x.context == ctx && x.baseline == baseline && x.interaction.is_some() == inter
                })
                .unwrap_or_else(|| panic!("no comparison {ctx} {baseline} {inter}: {c:?}"))
        };
        assert_eq!(c.len(), 5, "{c:?}");
        // (context, baseline, interaction?, mean difference, scipy p, Holm-adjusted p)
        let expected = [
            (
                "bootstrap=value",
                "plain512",
                false,
                0.5,
                0.4950253460597111,
                0.9900506921194222,
            ),
            (
                "bootstrap=value",
                "plain256",
                false,
                0.5,
                0.6638080120323687,
                0.9900506921194222,
            ),
            (
                "bootstrap=zero",
                "plain512",
                false,
                6.5,
                0.0020854803149752783,
                0.010427401574876392,
            ),
            (
                "bootstrap=zero",
                "plain256",
                false,
                5.5,
                0.0033957770638589793,
                0.013583108255435917,
            ),
            (
                "",
                "plain512",
                true,
                6.0,
                0.013846832988859045,
                0.04154049896657713,
            ),
        ];
        for (ctx, b, inter, diff, p, adj) in expected {
            let x = find(ctx, b, inter);
            assert_eq!((x.arm.as_str(), x.n), ("partial256", 4));
            assert!((x.diff - diff).abs() < 1e-9, "{x:?}");
            assert!((x.test.p / p - 1.0).abs() < 1e-6, "{x:?} vs {p}");
            assert!((x.p_adjusted / adj - 1.0).abs() < 1e-6, "{x:?} vs {adj}");
        }
        let line = find("", "plain512", true).sentence(&study);
        assert!(
            line.starts_with(
                "interaction (variant = partial256 − plain512 | bootstrap = zero) − (… | bootstrap = value) on E: +6.0 ["
            ),
            "{line}"
        );
        assert!(
            line.contains(": significant at α = 0.05 (4 seed pairs)"),
            "{line}"
        );
    }

    /// The heat map's tests against scipy's: ε = 64 at T = 128 is +100 on every seed with a
    /// small spread (paired differences 99, 101, 100, 100), ε = 32 equal to the baseline on
    /// average (differences +1, −1, +1, −1: t = 0, p = 1); two tests, so Holm multiplies the
    /// smaller p by 2.
    #[test]
    fn heat_map_cells_are_tested_against_plain_ppo_with_holm() {
        let base = [10.0, 20.0, 30.0, 40.0];
        let mut runs = vec![];
        for (s, b) in base.iter().enumerate() {
            let seed = s as u64 + 1;
            runs.push(run(128, "128", seed, *b, None));
            runs.push(run(
                128,
                "64",
                seed,
                b + [99.0, 101.0, 100.0, 100.0][s],
                None,
            ));
            runs.push(run(128, "32", seed, b + [1.0, -1.0, 1.0, -1.0][s], None));
        }
        let refs: Vec<&Run> = runs.iter().collect();
        let map = HeatMap::of(&refs).unwrap();
        assert_eq!(map.partials, ["32", "64", "T"]);
        let tests = map.tests();
        assert_eq!(tests.len(), 2);
        let c64 = tests.iter().find(|c| map.partials[c.col] == "64").unwrap();
        let c32 = tests.iter().find(|c| map.partials[c.col] == "32").unwrap();
        assert_eq!(c64.test, "paired t");
        assert!((c64.difference - 100.0).abs() < 1e-9);
        // scipy.stats.ttest_rel([109, 121, 130, 140], [10, 20, 30, 40]): t = 244.94897,
        // p = 1.5004372e-07.
        assert!(
            (c64.p / 1.5004371667864335e-07 - 1.0).abs() < 1e-4,
            "{}",
            c64.p
        );
        assert!((c64.p_holm - 2.0 * c64.p).abs() < 1e-12);
        assert!((c32.p - 1.0).abs() < 1e-9 && (c32.p_holm - 1.0).abs() < 1e-9);
        // Different seeds in a cell: Welch's test instead.
        runs.retain(|r| !(r.partial == "32" && r.seed == 4));
        let refs: Vec<&Run> = runs.iter().collect();
        let tests = HeatMap::of(&refs).unwrap().tests();
        assert!(tests.iter().any(|c| c.test == "Welch"));
    }

    /// Normalized by hand: Hopper-v5's random policy scores 15.04 (configs/scores/random.toml)
    /// and plain PPO 1015.04 on average here, so a return of 515.04 is 0.5; CartPole-v1's
    /// random 21.91, PPO 221.91, so 421.91 is 2.0. SparseChain-v0 has no random score and is
    /// left out, named.
    #[test]
    fn scores_are_normalized_between_the_random_policy_and_plain_ppo() {
        let mut runs = vec![];
        for (env, t_returns, e_return) in [
            ("Hopper-v5", [1015.04, 1000.04, 1030.04], 515.04),
            ("CartPole-v1", [221.91, 221.91, 221.91], 421.91),
            ("SparseChain-v0", [1.0, 1.0, 1.0], 1.0),
        ] {
            for (s, r) in t_returns.iter().enumerate() {
                let mut t = run(128, "128", s as u64 + 1, *r, None);
                let mut e = run(128, "64", s as u64 + 1, e_return, None);
                t.env = env.into();
                e.env = env.into();
                runs.push(t);
                runs.push(e);
            }
        }
        let n = Normalized::of(&runs);
        assert_eq!(n.tasks, ["CartPole-v1", "Hopper-v5"]);
        assert_eq!(n.skipped.len(), 1);
        assert_eq!(n.skipped[0].0, "SparseChain-v0");
        let (rule, per) = &n.by_rule[0];
        assert_eq!(rule, "64");
        for (v, want) in per[0]
            .iter()
            .zip([2.0; 3])
            .chain(per[1].iter().zip([0.5; 3]))
        {
            assert!((v - want).abs() < 1e-9, "{v} vs {want}");
        }
        let (_, base) = &n.by_rule[1];
        let hopper_mean = base[1].iter().sum::<f64>() / 3.0;
        assert!((hopper_mean - 1.0).abs() < 1e-9);
    }

    #[test]
    fn variants_are_never_averaged_into_a_heat_map() {
        let runs = [
            run(128, "64", 1, 1.0, Some("a")),
            run(128, "128", 1, 2.0, Some("a")),
            run(128, "64", 1, 3.0, Some("b")),
            run(128, "128", 1, 4.0, Some("b")),
        ];
        let refs: Vec<&Run> = runs.iter().collect();
        assert!(HeatMap::of(&refs).is_none());
        assert_eq!(variants(&refs), ["a", "b"]);
        assert!(HeatMap::of(&refs[..2]).is_some());
    }
}
