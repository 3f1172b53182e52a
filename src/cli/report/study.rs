//! The report's first section: the declared study's outcome in words, the family's size (an
//! interim family is said to be one), and the measured bias beside each arm.

use super::three_figures;
use anyhow::Result;
use pgae::experiments::{Experiment, config_label};
use pgae::sweep::{Grid, Study};
use std::fmt::Write as _;

/// The declared study, written first into `md` (and its lines printed).
pub(super) fn section(md: &mut String, exp: &Experiment, grid: &Grid, study: &Study) -> Result<()> {
    let comparisons = pgae::experiments::study::evaluate(exp, study);
    writeln!(md, "## The declared study\n")?;
    writeln!(
        md,
        "Declared in the sweep file before the runs: **{}**. Metric{} `{}`, {} against \
         {}, test `{}`, α = {}, correction `{}` over the {} comparisons below.\n",
        study.hypothesis.trim_end_matches('.'),
        if study.metric.len() > 1 { "s" } else { "" },
        study
            .metric
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join("`, `"),
        study.compare,
        against(study),
        spelled(&study.test),
        study.alpha,
        spelled(&study.correction),
        comparisons.len()
    )?;
    if comparisons.is_empty() {
        writeln!(
            md,
            "No comparison could be made yet (each needs the baseline and ≥ 2 seed-matched runs).\n"
        )?;
    }
    for c in &comparisons {
        let line = c.sentence(study);
        outln!("{line}");
        writeln!(md, "- {line}")?;
    }
    // The family the grid declares (per metric: each pair in each context, and the
    // interaction per context).
    let declared = pgae::experiments::study::declared(grid, study);
    if !comparisons.is_empty() && comparisons.len() < declared {
        let line = format!(
            "Interim: {} of the {} declared comparisons can be made so far (the others' runs \
             have not finished); the adjusted p-values above are over those {} and can only \
             rise as the family fills, so no difference is called significant until it is \
             complete.",
            comparisons.len(),
            declared,
            comparisons.len()
        );
        outln!("{line}");
        writeln!(md, "\n{line}")?;
    } else if !comparisons.is_empty() {
        // Every comparison can be made, but on fewer seeds than the grid declares.
        let done = exp
            .runs
            .iter()
            .filter(|r| r.state == pgae::experiments::RunState::Done)
            .count();
        if done < grid.cells.len() {
            let line = format!(
                "Interim: {done} of the grid's {} runs have finished, so these comparisons are on fewer seeds than declared; the declared test is the one on the complete family, and no difference is called significant before it.",
                grid.cells.len()
            );
            outln!("{line}");
            writeln!(md, "\n{line}")?;
        }
    }
    bias_beside_arms(md, exp)?;
    writeln!(md, "\n## Exploratory: everything else\n")?;
    writeln!(
        md,
        "Nothing below was declared before the runs; no test is run on it.\n"
    )?;
    Ok(())
}

/// Each configuration's measured bias, split where partial GAE cuts: mean |B_t| over the
/// positions before the env's smallest ε < T (trained by every arm) and from it on (what
/// ε < T discards, trained by plain PPO), the mean over seeds of each run's sample-weighted
/// mean (`bias.json`). Descriptive: beside the declared test, not a test.
fn bias_beside_arms(md: &mut String, exp: &Experiment) -> Result<()> {
    let mut header = false;
    for env in exp.envs() {
        let split = exp
            .runs
            .iter()
            .filter(|r| r.env == env)
            .filter_map(|r| r.partial.parse::<usize>().ok().filter(|&e| e < r.horizon))
            .min();
        let Some(split) = split else { continue };
        if !header {
            writeln!(
                md,
                "\n### The measured bias beside each arm\n\nMean |B_t| (`bias.json`: samples whose \
                 episode went on past their window) over the window's positions before ε′ (the \
                 env's smallest ε < T: what every arm trains on) and from ε′ on (what ε < T \
                 discards and plain PPO trains on), the mean over seeds of each run's \
                 sample-weighted mean. Descriptive, beside the declared test. For ε < T a \
                 trained step's B_t also holds the change of V between the window that valued \
                 it and the next (its carried successors are valued again when they are \
                 trained), so near ε it is not Eq. 19's truncation bias alone.\n"
            )?;
            header = true;
        }
        writeln!(md, "{env}, ε′ = {split}:\n")?;
        writeln!(
            md,
            "| configuration | seeds | mean \\|B_t\\|, positions < ε′ | positions ≥ ε′ | samples ≥ ε′ |"
        )?;
        writeln!(md, "|---|---|---|---|---|")?;
        for (cfg, rs) in exp.by_config(env) {
            let parts: Vec<_> = rs
                .iter()
                .filter_map(|r| r.bias.as_ref().map(|b| b.mean_abs_split(split)))
                .collect();
            let avg = |v: Vec<f64>| {
                if v.is_empty() {
                    "–".to_string()
                } else {
                    three_figures(v.iter().sum::<f64>() / v.len() as f64)
                }
            };
            let before = avg(parts.iter().filter_map(|p| p.0.0).collect());
            let after = avg(parts.iter().filter_map(|p| p.1.0).collect());
            let n_after: u64 = parts.iter().map(|p| p.1.1).sum();
            writeln!(
                md,
                "| {} | {} | {before} | {after} | {n_after} |",
                config_label(cfg, env),
                parts.len()
            )?;
        }
        writeln!(md)?;
    }
    Ok(())
}

/// What a study's arms are compared with, in words: `` `partial = T` ``, or its declared pairs
/// and interaction.
fn against(study: &pgae::sweep::Study) -> String {
    let mut s = if study.pairs.is_empty() {
        format!("`{} = {}`", study.compare, study.baseline)
    } else {
        study
            .pairs
            .iter()
            .map(|[a, b]| format!("`{a}` vs `{b}`"))
            .collect::<Vec<_>>()
            .join(" and ")
    };
    if let Some(i) = &study.interaction {
        s.push_str(&format!(
            ", and the interaction (`{a}` − `{b}` | `{k} = {l0}`) − (… | `{k} = {l1}`), seed-matched",
            a = i.pair[0],
            b = i.pair[1],
            k = i.key,
            l0 = i.levels[0],
            l1 = i.levels[1]
        ));
    }
    s
}

/// A study field as the sweep file spells it (`final_return`, `paired_t`, `holm`).
fn spelled(v: &impl serde::Serialize) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|j| j.as_str().map(str::to_string))
        .unwrap_or_default()
}
