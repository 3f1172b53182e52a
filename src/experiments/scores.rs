//! Normalized scores (0 = the random policy, 1 = the sweep's plain PPO) for aggregates across
//! tasks, and runs grouped by ablation variant.

use super::heatmap::partial_labels;
use super::*;

/// The random policy's measured return on `env` (`configs/scores/random.toml`, compiled in):
/// the 0 of the report's normalized scores; `None` for an environment not measured.
pub fn random_score(env: &str) -> Option<f64> {
    let table: toml::Table = include_str!("../../configs/scores/random.toml")
        .parse()
        .expect("configs/scores/random.toml is TOML");
    table.get(env)?.get("random")?.as_float()
}

/// Across-task normalized scores of a sweep, per ε rule: (return − random) / (reference −
/// random) with the random policy's measured return ([`random_score`]) and, as the reference,
/// the mean final return of the sweep's own plain PPO (ε = T) on that task. Tasks without a
/// random score or without ε = T runs are left out (named in `skipped`).
#[derive(Debug, Clone, PartialEq)]
pub struct Normalized {
    /// The tasks used, in order.
    pub tasks: Vec<String>,
    /// (task, why) of each task left out.
    pub skipped: Vec<(String, String)>,
    /// ε rule (`T`, `64`, `auto`) → per task (in `tasks` order) the normalized scores of its
    /// runs; a rule missing on a task is left out of that rule's entry.
    pub by_rule: Vec<(String, Vec<Vec<f64>>)>,
}

impl Normalized {
    pub fn of(runs: &[Run]) -> Self {
        let mut envs: Vec<String> = runs.iter().map(|r| r.env.clone()).collect();
        envs.sort();
        envs.dedup();
        let (mut tasks, mut skipped, mut bounds) = (vec![], vec![], vec![]);
        for env in &envs {
            let Some(random) = random_score(env) else {
                skipped.push((env.clone(), "no measured random score".into()));
                continue;
            };
            let base: Vec<f64> = runs
                .iter()
                .filter(|r| &r.env == env && r.partial_label() == "T")
                .filter_map(|r| r.final_return())
                .collect();
            if base.is_empty() {
                skipped.push((env.clone(), "no ε = T runs".into()));
                continue;
            }
            let reference = stats::mean_ci(&base).0;
            if (reference - random).abs() < 1e-9 {
                skipped.push((env.clone(), "plain PPO scores as the random policy".into()));
                continue;
            }
            tasks.push(env.clone());
            bounds.push((random, reference));
        }
        let rules = partial_labels(runs.iter());
        let by_rule = rules
            .into_iter()
            .filter_map(|rule| {
                let per: Vec<Vec<f64>> = tasks
                    .iter()
                    .zip(&bounds)
                    .map(|(env, (lo, hi))| {
                        runs.iter()
                            .filter(|r| &r.env == env && r.partial_label() == rule)
                            .filter_map(|r| r.final_return())
                            .map(|x| (x - lo) / (hi - lo))
                            .collect::<Vec<f64>>()
                    })
                    .collect();
                // Only rules run on every task used: an aggregate over fewer tasks would not
                // compare with the others'.
                per.iter().all(|v| !v.is_empty()).then_some((rule, per))
            })
            .collect();
        Self {
            tasks,
            skipped,
            by_rule,
        }
    }
}

/// The distinct `[variant.*]` names of `runs`, in order of first appearance (empty when the
/// sweep has no variants).
pub fn variants(runs: &[&Run]) -> Vec<String> {
    let mut out: Vec<String> = vec![];
    for r in runs {
        if let Some((_, v)) = r.values.iter().find(|(k, _)| k == "variant")
            && !out.contains(v)
        {
            out.push(v.clone());
        }
    }
    out
}

/// Each variant's final returns ([`variants`] order), for the charts of an ablation sweep.
pub fn finals_by_variant(runs: &[&Run]) -> Vec<(String, Vec<f64>)> {
    variants(runs)
        .into_iter()
        .map(|n| {
            let finals = runs
                .iter()
                .filter(|r| r.values.iter().any(|(k, v)| k == "variant" && *v == n))
                .filter_map(|r| r.final_return())
                .collect();
            (n, finals)
        })
        .collect()
}
