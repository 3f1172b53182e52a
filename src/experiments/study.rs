//! A sweep's pre-declared study ([`crate::sweep::Study`]) evaluated on its runs: each arm
//! against the baseline in every context (environment and the other grid values), seed-matched
//! for the paired tests, with the declared test and the correction over the whole family.

use super::stats::{self, TestResult};
use super::{Experiment, Run};
use crate::sweep::{Correction, Interaction, Study, StudyMetric, StudyTest};
use std::collections::BTreeMap;

/// One arm against the baseline in one context.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The metric compared (one of the study's).
    pub metric: StudyMetric,
    pub env: String,
    /// The other grid values that hold this comparison fixed (e.g. `horizon=512`), or empty.
    pub context: String,
    pub arm: String,
    pub baseline: String,
    /// Seed pairs (paired tests) or runs of the smaller arm (Welch).
    pub n: usize,
    /// Mean difference arm − baseline and its 95 % t-interval (paired: of the differences;
    /// Welch: Welch's interval).
    pub diff: f64,
    pub ci: (f64, f64),
    pub test: TestResult,
    /// The p-value after the study's correction over all its comparisons.
    pub p_adjusted: f64,
    /// Runs of this comparison (both arms) whose value is censored: a steps-to-win-rate
    /// metric that the run never reached, counted at its last step.
    pub censored: usize,
    /// For an interaction: its key and two levels; `diff` is then `(arm − baseline | key =
    /// levels[0]) − (arm − baseline | key = levels[1])`, per seed.
    pub interaction: Option<(String, [String; 2])>,
}

impl Comparison {
    pub fn significant(&self, alpha: f64) -> bool {
        self.p_adjusted < alpha
    }

    /// The outcome in words, e.g. `partial = 256 vs T on Hopper-v5: +112.0 [−40.0, 260.0],
    /// paired t p = 0.210, Holm-adjusted 0.630: not significant (10 seed pairs)`.
    pub fn sentence(&self, study: &Study) -> String {
        let test = match study.test {
            StudyTest::PairedT => "paired t",
            StudyTest::Wilcoxon => "Wilcoxon signed-rank",
            StudyTest::Welch => "Welch's t",
        };
        let adj = match study.correction {
            Correction::Holm => format!(", Holm-adjusted {:.3}", self.p_adjusted),
            Correction::None => String::new(),
        };
        let ctx = if self.context.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.context)
        };
        let unit = match study.test {
            StudyTest::Welch => "runs in the smaller arm",
            _ => "seed pairs",
        };
        let metric = if study.metric.len() > 1 {
            format!("{}: ", self.metric.name())
        } else {
            String::new()
        };
        let censored = if self.censored > 0 {
            format!(
                "; {} of the runs never reached {:.0} %, counted at their last step",
                self.censored,
                100.0 * self.metric.win_threshold().unwrap_or(0.0)
            )
        } else {
            String::new()
        };
        let d = self.metric.decimals();
        let what = match &self.interaction {
            None => format!("{} = {} vs {}", study.compare, self.arm, self.baseline),
            Some((key, [a, b])) => format!(
                "interaction ({c} = {} − {} | {key} = {a}) − (… | {key} = {b})",
                self.arm,
                self.baseline,
                c = study.compare
            ),
        };
        format!(
            "{metric}{what} on {}{ctx}: {:+.d$} [{:.d$}, {:.d$}], {test} p = {:.3}{adj}: {} at α = {} ({} {unit}{censored})",
            self.env,
            self.diff,
            self.ci.0,
            self.ci.1,
            self.test.p,
            if self.significant(study.alpha) {
                "significant"
            } else {
                "not significant"
            },
            study.alpha,
            self.n,
        )
    }
}

/// A run's value of `m`, and whether it is censored (a win rate the run never reached).
fn metric(r: &Run, m: StudyMetric) -> Option<(f64, bool)> {
    let plain = |v: Option<f64>| v.map(|v| (v, false));
    match m {
        StudyMetric::FinalReturn => plain(r.final_return()),
        StudyMetric::EvalReturn => plain(r.eval.as_ref().map(|e| e.mean_return)),
        StudyMetric::WinRate => plain(r.final_win_rate()),
        StudyMetric::EvalWinRate => {
            plain(r.eval_vs.as_ref().and_then(|e| e.win_rate()).map(|w| w.0))
        }
        StudyMetric::StepsToWinRate50 | StudyMetric::StepsToWinRate90 => {
            if r.win_curve.is_empty() {
                return None;
            }
            let threshold = m.win_threshold().expect("a steps-to metric");
            Some(match r.steps_to_win_rate(threshold) {
                Some(s) => (s, false),
                None => (r.summary.total_steps as f64, true),
            })
        }
    }
}

/// The arm a run belongs to: its value of the compared key (`T` for ε = T).
fn arm(r: &Run, study: &Study) -> Option<String> {
    if study.compare == "partial" {
        return Some(r.partial_label());
    }
    r.values
        .iter()
        .find(|(k, _)| *k == study.compare)
        .map(|(_, v)| v.clone())
}

/// Every grid value of a run but the compared key, the seed, the keys that have one value in
/// the whole sweep (`constant`) and `drop` (an interaction's key, or nothing).
fn context(r: &Run, study: &Study, constant: &[String], drop: Option<&str>) -> String {
    context_of(&r.values, &r.preset, study, constant, drop)
}

/// [`context`] of a run's grid values and preset (a run read back, or a cell of the grid).
fn context_of(
    values: &[(String, String)],
    preset: &str,
    study: &Study,
    constant: &[String],
    drop: Option<&str>,
) -> String {
    let mut parts: Vec<String> = values
        .iter()
        .filter(|(k, _)| {
            *k != study.compare && k != "seed" && !constant.contains(k) && Some(k.as_str()) != drop
        })
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    if !constant.iter().any(|k| k == "preset") {
        parts.insert(0, format!("preset={preset}"));
    }
    parts.join(", ")
}

/// The study's comparisons (those with at least 2 pairs, or 2 runs per arm for Welch), the
/// correction applied over all of them.
pub fn evaluate(exp: &Experiment, study: &Study) -> Vec<Comparison> {
    let mut out: Vec<Comparison> = study
        .metric
        .iter()
        .flat_map(|m| evaluate_metric(exp, study, *m))
        .collect();
    if study.correction == Correction::Holm {
        let p: Vec<f64> = out.iter().map(|c| c.test.p).collect();
        for (c, a) in out.iter_mut().zip(stats::holm(&p)) {
            c.p_adjusted = a;
        }
    }
    out
}

/// One arm's runs: seed → (value, censored).
type Seeds = BTreeMap<u64, (f64, bool)>;
/// arm → its runs.
type Arms = BTreeMap<String, Seeds>;

/// The grid keys (and `preset`) that take one value over the whole sweep.
fn constant_keys(exp: &Experiment) -> Vec<String> {
    constant_of(
        exp.runs.iter().map(|r| r.values.as_slice()),
        exp.runs.iter().map(|r| r.preset.clone()),
    )
}

/// The grid keys that take one value over `values` (each run's or cell's), and `preset` when
/// the presets are all one.
fn constant_of<'a>(
    values: impl Iterator<Item = &'a [(String, String)]>,
    presets: impl Iterator<Item = String>,
) -> Vec<String> {
    let mut seen: BTreeMap<&str, std::collections::BTreeSet<&str>> = BTreeMap::new();
    for vs in values {
        for (k, v) in vs {
            seen.entry(k).or_default().insert(v);
        }
    }
    let presets: std::collections::BTreeSet<String> = presets.collect();
    let mut constant: Vec<String> = seen
        .iter()
        .filter(|(_, v)| v.len() == 1)
        .map(|(k, _)| k.to_string())
        .collect();
    if presets.len() < 2 {
        constant.push("preset".into());
    }
    constant
}

/// The finished runs' values of `m`, by (env, context) and arm. Only finished runs count: a
/// run still going (or interrupted) has not had its budget, and its metric would move.
fn finished<'a>(
    exp: &'a Experiment,
    study: &Study,
    m: StudyMetric,
) -> impl Iterator<Item = (&'a Run, String, (f64, bool))> {
    let study = study.clone();
    exp.runs
        .iter()
        .filter(|r| r.state == super::RunState::Done)
        .filter_map(move |r| Some((r, arm(r, &study)?, metric(r, m)?)))
}

/// The `[arm, baseline]` pairs compared in one context: the declared pairs, or every arm
/// present against the baseline.
fn pairs_of(study: &Study, arms: &Arms) -> Vec<(String, String)> {
    if !study.pairs.is_empty() {
        return study
            .pairs
            .iter()
            .map(|[a, b]| (a.clone(), b.clone()))
            .collect();
    }
    arms.keys()
        .filter(|a| **a != study.baseline)
        .map(|a| (a.clone(), study.baseline.clone()))
        .collect()
}

/// One declared test's numbers: pairs (or the smaller arm's runs), the mean difference, its
/// 95 % interval, the test, and the censored runs.
type Tested = (usize, f64, (f64, f64), TestResult, usize);

/// The declared test of `x` against `y`: seed-matched pairs, or Welch's unpaired. `None` with
/// fewer than 2 pairs (2 runs per arm for Welch).
fn test_arms(study: &Study, x: &Seeds, y: &Seeds) -> Option<Tested> {
    match study.test {
        StudyTest::PairedT | StudyTest::Wilcoxon => {
            let pairs: Vec<((f64, bool), (f64, bool))> = x
                .iter()
                .filter_map(|(s, v)| y.get(s).map(|b| (*v, *b)))
                .collect();
            if pairs.len() < 2 {
                return None;
            }
            let censored = pairs.iter().map(|(a, b)| a.1 as usize + b.1 as usize).sum();
            let (x, y): (Vec<f64>, Vec<f64>) = pairs.iter().map(|(a, b)| (a.0, b.0)).unzip();
            let d: Vec<f64> = x.iter().zip(&y).map(|(a, b)| a - b).collect();
            let (mean, half) = stats::mean_ci(&d);
            let test = if study.test == StudyTest::PairedT {
                stats::paired_t(&x, &y)
            } else {
                stats::wilcoxon(&x, &y)
            };
            Some((x.len(), mean, (mean - half, mean + half), test, censored))
        }
        StudyTest::Welch => {
            let xs: Vec<f64> = x.values().map(|v| v.0).collect();
            let ys: Vec<f64> = y.values().map(|v| v.0).collect();
            if xs.len() < 2 || ys.len() < 2 {
                return None;
            }
            let censored = x.values().chain(y.values()).filter(|v| v.1).count();
            let test = stats::welch_t(&xs, &ys);
            let (diff, half) = stats::welch_ci(&xs, &ys);
            Some((
                xs.len().min(ys.len()),
                diff,
                (diff - half, diff + half),
                test,
                censored,
            ))
        }
    }
}

/// The comparisons on one metric, uncorrected: the pairs in every context, then the
/// interaction (if declared) in every context but its key.
fn evaluate_metric(exp: &Experiment, study: &Study, m: StudyMetric) -> Vec<Comparison> {
    let constant = constant_keys(exp);
    let mut groups: BTreeMap<(String, String), Arms> = BTreeMap::new();
    for (r, a, v) in finished(exp, study, m) {
        groups
            .entry((r.env.clone(), context(r, study, &constant, None)))
            .or_default()
            .entry(a)
            .or_default()
            .insert(r.seed, v);
    }
    let mut out = vec![];
    for ((env, ctx), arms) in &groups {
        for (a, b) in pairs_of(study, arms) {
            let (Some(x), Some(y)) = (arms.get(&a), arms.get(&b)) else {
                continue;
            };
            let Some(c) = test_arms(study, x, y) else {
                continue;
            };
            out.push(Comparison {
                metric: m,
                env: env.clone(),
                context: ctx.clone(),
                arm: a,
                baseline: b,
                n: c.0,
                diff: c.1,
                ci: c.2,
                test: c.3,
                p_adjusted: c.3.p,
                censored: c.4,
                interaction: None,
            });
        }
    }
    if let Some(i) = &study.interaction {
        out.extend(evaluate_interaction(exp, study, i, m, &constant));
    }
    out
}

/// `(arm − baseline | key = a) − (arm − baseline | key = b)` per env (and context), seed by
/// seed: the declared test of the per-seed differences at level a against those at level b.
fn evaluate_interaction(
    exp: &Experiment,
    study: &Study,
    i: &Interaction,
    m: StudyMetric,
    constant: &[String],
) -> Vec<Comparison> {
    // (env, context without the key) → level → arm → seeds
    let mut groups: BTreeMap<(String, String), BTreeMap<String, Arms>> = BTreeMap::new();
    for (r, a, v) in finished(exp, study, m) {
        let Some((_, level)) = r.values.iter().find(|(k, _)| *k == i.key) else {
            continue;
        };
        groups
            .entry((r.env.clone(), context(r, study, constant, Some(&i.key))))
            .or_default()
            .entry(level.clone())
            .or_default()
            .entry(a)
            .or_default()
            .insert(r.seed, v);
    }
    let [arm, base] = &i.pair;
    // A seed's difference arm − baseline at one level (censored if either run is).
    let diffs = |levels: &BTreeMap<String, Arms>, level: &str| -> Seeds {
        let (Some(x), Some(y)) = (
            levels.get(level).and_then(|l| l.get(arm)),
            levels.get(level).and_then(|l| l.get(base)),
        ) else {
            return Seeds::new();
        };
        x.iter()
            .filter_map(|(s, a)| y.get(s).map(|b| (*s, (a.0 - b.0, a.1 || b.1))))
            .collect()
    };
    let mut out = vec![];
    for ((env, ctx), levels) in &groups {
        let (x, y) = (diffs(levels, &i.levels[0]), diffs(levels, &i.levels[1]));
        let Some(c) = test_arms(study, &x, &y) else {
            continue;
        };
        out.push(Comparison {
            metric: m,
            env: env.clone(),
            context: ctx.clone(),
            arm: arm.clone(),
            baseline: base.clone(),
            n: c.0,
            diff: c.1,
            ci: c.2,
            test: c.3,
            p_adjusted: c.3.p,
            censored: c.4,
            interaction: Some((i.key.clone(), i.levels.clone())),
        });
    }
    out
}

/// How many comparisons the grid declares: per metric, one per pair and context, plus one
/// interaction per context without its key. `pgae report` calls a study with fewer
/// comparisons than this interim.
pub fn declared(grid: &crate::sweep::Grid, study: &Study) -> usize {
    use std::collections::BTreeSet;
    let arm_of = |c: &crate::sweep::Cell| -> Option<String> {
        if study.compare == "partial" {
            return Some(
                if c.config.partial.to_string() == c.config.horizon.to_string() {
                    "T".to_string()
                } else {
                    c.config.partial.to_string()
                },
            );
        }
        c.values
            .iter()
            .find(|(k, _)| *k == study.compare)
            .map(|(_, v)| v.clone())
    };
    let constant = constant_of(
        grid.cells.iter().map(|c| c.values.as_slice()),
        grid.cells.iter().map(|c| format!("{:?}", c.preset)),
    );
    let ctx_of = |c: &crate::sweep::Cell, drop: Option<&str>| -> (String, String) {
        let preset = format!("{:?}", c.preset);
        let ctx = context_of(&c.values, &preset, study, &constant, drop);
        (c.env.clone(), ctx)
    };
    let mut arms: BTreeMap<(String, String), BTreeSet<String>> = BTreeMap::new();
    for c in &grid.cells {
        if let Some(a) = arm_of(c) {
            arms.entry(ctx_of(c, None)).or_default().insert(a);
        }
    }
    let mut n = 0;
    for present in arms.values() {
        n += if study.pairs.is_empty() {
            present.iter().filter(|a| **a != study.baseline).count()
                * present.contains(&study.baseline) as usize
        } else {
            study
                .pairs
                .iter()
                .filter(|[a, b]| present.contains(a) && present.contains(b))
                .count()
        };
    }
    if let Some(i) = &study.interaction {
        let contexts: BTreeSet<(String, String)> =
            grid.cells.iter().map(|c| ctx_of(c, Some(&i.key))).collect();
        n += contexts.len();
    }
    n * study.metric.len()
}
