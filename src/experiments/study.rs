//! A sweep's pre-declared study ([`crate::sweep::Study`]) evaluated on its runs: each arm
//! against the baseline in every context (environment and the other grid values), seed-matched
//! for the paired tests, with the declared test and the correction over the whole family.

use super::stats::{self, TestResult};
use super::{Experiment, Run};
use crate::sweep::{Correction, Study, StudyMetric, StudyTest};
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
        format!(
            "{metric}{} = {} vs {} on {}{ctx}: {:+.d$} [{:.d$}, {:.d$}], {test} p = {:.3}{adj}: {} at α = {} ({} {unit}{censored})",
            study.compare,
            self.arm,
            self.baseline,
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

/// Every grid value of a run but the compared key, the seed, and the keys that have one
/// value in the whole sweep (`constant`).
fn context(r: &Run, study: &Study, constant: &[String]) -> String {
    let mut parts: Vec<String> = r
        .values
        .iter()
        .filter(|(k, _)| *k != study.compare && k != "seed" && !constant.contains(k))
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    if !constant.iter().any(|k| k == "preset") {
        parts.insert(0, format!("preset={}", r.preset));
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

/// The comparisons on one metric, uncorrected.
fn evaluate_metric(exp: &Experiment, study: &Study, m: StudyMetric) -> Vec<Comparison> {
    // (env, context) → arm → seed → (value, censored)
    type Arms = BTreeMap<String, BTreeMap<u64, (f64, bool)>>;
    let mut groups: BTreeMap<(String, String), Arms> = BTreeMap::new();
    let mut seen: BTreeMap<&str, std::collections::BTreeSet<&str>> = BTreeMap::new();
    for r in &exp.runs {
        for (k, v) in &r.values {
            seen.entry(k).or_default().insert(v);
        }
    }
    let presets: std::collections::BTreeSet<&str> =
        exp.runs.iter().map(|r| r.preset.as_str()).collect();
    let mut constant: Vec<String> = seen
        .iter()
        .filter(|(_, v)| v.len() == 1)
        .map(|(k, _)| k.to_string())
        .collect();
    if presets.len() < 2 {
        constant.push("preset".into());
    }
    // Only finished runs count: a run still going (or interrupted) has not had its budget,
    // and its metric would move.
    for r in exp.runs.iter().filter(|r| r.state == super::RunState::Done) {
        let (Some(a), Some(v)) = (arm(r, study), metric(r, m)) else {
            continue;
        };
        groups
            .entry((r.env.clone(), context(r, study, &constant)))
            .or_default()
            .entry(a)
            .or_default()
            .insert(r.seed, v);
    }
    let mut out = vec![];
    for ((env, ctx), arms) in &groups {
        let Some(base) = arms.get(&study.baseline) else {
            continue;
        };
        for (a, runs) in arms {
            if *a == study.baseline {
                continue;
            }
            let c = match study.test {
                StudyTest::PairedT | StudyTest::Wilcoxon => {
                    let pairs: Vec<((f64, bool), (f64, bool))> = runs
                        .iter()
                        .filter_map(|(s, v)| base.get(s).map(|b| (*v, *b)))
                        .collect();
                    if pairs.len() < 2 {
                        continue;
                    }
                    let censored = pairs.iter().map(|(a, b)| a.1 as usize + b.1 as usize).sum();
                    let (x, y): (Vec<f64>, Vec<f64>) =
                        pairs.iter().map(|(a, b)| (a.0, b.0)).unzip();
                    let d: Vec<f64> = x.iter().zip(&y).map(|(a, b)| a - b).collect();
                    let (mean, half) = stats::mean_ci(&d);
                    let test = if study.test == StudyTest::PairedT {
                        stats::paired_t(&x, &y)
                    } else {
                        stats::wilcoxon(&x, &y)
                    };
                    (x.len(), mean, (mean - half, mean + half), test, censored)
                }
                StudyTest::Welch => {
                    let x: Vec<f64> = runs.values().map(|v| v.0).collect();
                    let y: Vec<f64> = base.values().map(|v| v.0).collect();
                    if x.len() < 2 || y.len() < 2 {
                        continue;
                    }
                    let censored = runs.values().chain(base.values()).filter(|v| v.1).count();
                    let test = stats::welch_t(&x, &y);
                    let (diff, half) = stats::welch_ci(&x, &y);
                    (
                        x.len().min(y.len()),
                        diff,
                        (diff - half, diff + half),
                        test,
                        censored,
                    )
                }
            };
            out.push(Comparison {
                metric: m,
                env: env.clone(),
                context: ctx.clone(),
                arm: a.clone(),
                baseline: study.baseline.clone(),
                n: c.0,
                diff: c.1,
                ci: c.2,
                test: c.3,
                p_adjusted: c.3.p,
                censored: c.4,
            });
        }
    }
    out
}
