//! `pgae report DIR`: the statistics and figures of a sweep (also of a partly finished one).
//!
//! Writes into DIR: `results.csv` (one row per run), `report.md` (per configuration: seeds,
//! mean final return with a 95 % t-interval, interquartile mean with a 95 % bootstrap
//! interval over seeds, as rliable recommends for few runs), and PNG + SVG figures under
//! `plots/`: learning curves per environment (mean over seeds, 95 % band), the T × ε heat map
//! of final return (ε = T marked as the baseline), and mean |B_t| by position per configuration.

mod plots;
#[cfg(feature = "rrd")]
mod rrd;
mod study;

use anyhow::{Context, Result, bail};
use clap::Args;
use pgae::experiments::stats::{MIN_SEEDS_FOR_BOOTSTRAP, iqm, iqm_bootstrap, mean_ci};
use pgae::experiments::{
    ByConfig, CurveKind, Experiment, Run, RunState, config_label, final_returns, mean_abs_biases,
};
use pgae::trainer::write_atomic;
use plots::{bias_plot, curves, heatmap, variance_plot, variant_chart};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A sweep folder (`pgae sweep FILE --out DIR`).
    pub dir: PathBuf,
    /// Steps of the common grid the learning curves are resampled on.
    #[arg(long, default_value_t = 60)]
    pub curve_points: usize,
}

pub fn report(args: ReportArgs) -> Result<()> {
    let dir = &args.dir;
    let exp = Experiment::read(dir).map_err(anyhow::Error::msg)?;
    let (rows, missing) = (&exp.runs, &exp.missing);
    // Files that are there but cannot be read are said as such, each with why (a corrupt
    // summary.json is not a run that has none yet).
    for u in &exp.unreadable {
        eprintln!("warning: unreadable, left out: {u}");
    }
    if rows.is_empty() && !exp.unreadable.is_empty() && missing.is_empty() {
        bail!(
            "every run's summary.json in {} is unreadable (first: {}); restore the files or rerun those runs",
            dir.display(),
            exp.unreadable[0]
        );
    }
    if rows.is_empty() {
        bail!(
            "no run in {} has a summary.json yet: run the sweep first (`pgae sweep FILE --out {}`)",
            dir.display(),
            dir.display()
        );
    }
    if !missing.is_empty() {
        eprintln!(
            "note: {} runs have no summary.json yet and are left out: {}{}",
            missing.len(),
            missing[..missing.len().min(8)].join(", "),
            if missing.len() > 8 {
                format!(
                    " and {} more (`pgae sweep status {}`)",
                    missing.len() - 8,
                    dir.display()
                )
            } else {
                String::new()
            }
        );
    }
    // results.csv
    let mut w = csv::Writer::from_writer(vec![]);
    w.write_record([
        "run",
        "env",
        "horizon",
        "partial",
        "seed",
        "state",
        "final_return",
        "best_return",
        "steps",
        "wall_s",
        "sps",
        "mean_abs_bias",
        "eval_return",
        "eval_episodes",
        "final_win_rate",
    ])?;
    for r in rows {
        let f = |x: Option<f64>| x.map(|v| format!("{v:.4}")).unwrap_or_default();
        w.write_record([
            r.name.clone(),
            r.env.clone(),
            r.horizon.to_string(),
            r.partial.clone(),
            r.seed.to_string(),
            format!("{:?}", r.state).to_lowercase(),
            f(r.final_return()),
            f(r.summary.best_mean_return_last20),
            r.summary.total_steps.to_string(),
            format!("{:.1}", r.summary.wall_s),
            format!("{:.0}", r.summary.sps),
            f(r.bias.as_ref().map(|b| b.mean_abs_bias)),
            f(r.eval.as_ref().map(|e| e.mean_return)),
            r.eval
                .as_ref()
                .map(|e| e.episodes.to_string())
                .unwrap_or_default(),
            f(r.final_win_rate()),
        ])?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
    write_atomic(&dir.join("results.csv"), &bytes).context("writing results.csv")?;

    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)?;
    let mut md = String::new();
    writeln!(md, "# Sweep report: {}\n", dir.display())?;
    writeln!(
        md,
        "Written by `pgae report {}`. Final return = mean return of the last 20 training episodes; \
         95 % CI of the mean is a t-interval over seeds; IQM = interquartile mean over seeds with a \
         95 % percentile bootstrap (2000 resamples; only with ≥ 4 seeds: with fewer it would be the \
         seeds' range); deterministic eval = `pgae sweep eval` \
         (the final policy's mean action, fresh episodes). {} runs read, {} without summary.\n",
        dir.display(),
        rows.len(),
        missing.len()
    )?;
    let grid = pgae::experiments::load_grid(dir).map_err(anyhow::Error::msg)?;
    if let Some(study) = &grid.study {
        study::section(&mut md, &exp, &grid, study)?;
    }
    across_tasks(&mut md, &plots, &exp.runs)?;
    #[cfg(feature = "rrd")]
    let mut recording = rrd::ReportRecording::new(&dir.display().to_string());
    for env in exp.envs() {
        let by_cfg: ByConfig = exp.by_config(env);
        let runs: Vec<&Run> = by_cfg.values().flatten().copied().collect();
        writeln!(md, "## {env}\n")?;
        let warm: Vec<String> = runs
            .iter()
            .filter_map(|r| {
                let i = r.summary.init_from.as_ref()?;
                Some(format!(
                    "{} from {} ({}, {} steps)",
                    r.name, i.source, i.env_id, i.global_step
                ))
            })
            .collect();
        if !warm.is_empty() {
            writeln!(
                md,
                "Started from trained policies (`init_from`), not from scratch: {}.\n",
                warm.join("; ")
            )?;
        }
        writeln!(
            md,
            "| configuration | seeds | done | steps | final return (mean ± 95 % CI) | IQM [95 % CI] | deterministic eval (mean ± 95 % CI) | mean \\|B_t\\| | ε bound |"
        )?;
        writeln!(md, "|---|---|---|---|---|---|---|---|---|")?;
        for (k, (cfg, rs)) in by_cfg.iter().enumerate() {
            let finals = final_returns(rs);
            let (m, ci) = mean_ci(&finals);
            // Below 4 seeds a percentile bootstrap is about [min, max] of the seeds: no
            // interval is printed then (the seeds are in results.csv).
            let iqm_ci = match iqm_bootstrap(&finals, 2000, k as u64 + 1) {
                Some((lo, hi)) => format!("[{lo:.1}, {hi:.1}]"),
                None => format!(
                    "(no interval: {} seeds < {MIN_SEEDS_FOR_BOOTSTRAP})",
                    finals.len()
                ),
            };
            let bias = mean_abs_biases(rs);
            let steps: Vec<f64> = rs.iter().map(|r| r.summary.total_steps as f64).collect();
            let evals: Vec<f64> = rs
                .iter()
                .filter_map(|r| r.eval.as_ref().map(|e| e.mean_return))
                .collect();
            let eval = if evals.is_empty() {
                "–".to_string()
            } else {
                let (em, eci) = mean_ci(&evals);
                let n = rs
                    .iter()
                    .filter_map(|r| r.eval.as_ref())
                    .map(|e| e.episodes)
                    .min()
                    .unwrap_or(0);
                format!(
                    "{} ({} seeds × {n} ep.)",
                    mean_pm(em, eci, evals.len()),
                    evals.len()
                )
            };
            let bound: Vec<f64> = rs.iter().filter_map(|r| r.partial_bound_share).collect();
            let bound = if bound.is_empty() {
                "–".to_string()
            } else {
                format!("{:.0} %", 100.0 * mean_ci(&bound).0)
            };
            writeln!(
                md,
                "| `{}` | {} | {} | {:.0} | {} | {:.1} {iqm_ci} | {eval} | {} | {bound} |",
                config_label(cfg, env),
                rs.len(),
                rs.iter().filter(|r| r.state == RunState::Done).count(),
                mean_ci(&steps).0,
                mean_pm(m, ci, finals.len()),
                iqm(&finals),
                if bias.is_empty() {
                    "–".into()
                } else {
                    three_figures(mean_ci(&bias).0)
                }
            )?;
        }
        writeln!(md)?;
        let games = runs.iter().any(|r| !r.win_curve.is_empty());
        if games {
            win_table(
                &mut md,
                "Games won of the last 100 at the end of each run (the paper's microRTS score; ties \
                 and losses count as not won; a run that played fewer games counts those): the \
                 seeds' games pooled, with a 95 % Wilson interval (inside [0, 1]), and each seed's \
                 rate:",
                &by_cfg,
                env,
                // Games behind each seed's rate: the last min(100, games played).
                |r| Some((r.final_win_rate()?, r.summary.episodes.min(100) as usize)),
            )?;
        }
        if runs
            .iter()
            .any(|r| r.eval_vs.as_ref().and_then(|e| e.win_rate()).is_some())
        {
            win_table(
                &mut md,
                "Evaluation games against each run's own opponent (`pgae sweep eval --vs`, fresh \
                 games, sampled actions; a tie is not a win), the seeds' games pooled with a 95 % \
                 Wilson interval, and each seed's rate:",
                &by_cfg,
                env,
                |r| r.eval_vs.as_ref().and_then(|e| e.win_rate()),
            )?;
        }
        let stem = env.replace(['/', ' '], "_");
        #[cfg(feature = "rrd")]
        recording.add_env(env, &by_cfg, args.curve_points);
        for (kind, file, alt, wanted) in [
            (CurveKind::Return, "curves", "learning curves", true),
            (CurveKind::WinRate, "winrate", "win rate", games),
        ] {
            if wanted {
                curves(&plots, &stem, env, &by_cfg, args.curve_points, kind)?;
                writeln!(md, "![{alt}](plots/{file}_{stem}.png)\n")?;
            }
        }
        if let Some(map) = pgae::experiments::HeatMap::of(&runs) {
            let tests = map.tests();
            heatmap(&plots, &stem, env, &map, &tests)?;
            writeln!(md, "![T × ε heat map](plots/heatmap_{stem}.png)\n")?;
            if !tests.is_empty() {
                writeln!(
                    md,
                    "Exploratory tests of the heat map (each cell against ε = T at its T; \
                     Holm over the map's {} cells; not a declared study):\n",
                    tests.len()
                )?;
                writeln!(md, "| T | ε | difference | test | p | Holm-adjusted p |")?;
                writeln!(md, "|---|---|---|---|---|---|")?;
                for c in &tests {
                    writeln!(
                        md,
                        "| {} | {} | {:+.1} | {} | {:.3} | {:.3}{} |",
                        map.horizons[c.row],
                        map.partials[c.col],
                        c.difference,
                        c.test,
                        c.p,
                        c.p_holm,
                        if c.p_holm < 0.05 { " *" } else { "" }
                    )?;
                }
                writeln!(md)?;
            }
        }
        // Crossed with another key (a factorial's `bootstrap`): one chart per value of it.
        let skip = ["variant", "seed", "env", "horizon", "partial"];
        let varies = |k: &str| {
            let mut seen = runs
                .iter()
                .filter_map(|r| r.values.iter().find(|(key, _)| key == k).map(|(_, v)| v));
            let first = seen.next();
            seen.any(|v| Some(v) != first)
        };
        let mut groups: Vec<(String, String, Vec<&Run>)> = vec![];
        for r in runs.iter().copied() {
            let other: Vec<&(String, String)> = r
                .values
                .iter()
                .filter(|(k, _)| !skip.contains(&k.as_str()) && varies(k))
                .collect();
            let of: String = other.iter().map(|(k, v)| format!(", {k} = {v}")).collect();
            let tag: String = other.iter().map(|(k, v)| format!("_{k}{v}")).collect();
            match groups.iter_mut().find(|g| g.0 == tag) {
                Some(g) => g.2.push(r),
                None => groups.push((tag, of, vec![r])),
            }
        }
        if groups.len() == 1 {
            groups[0].0.clear();
            groups[0].1.clear();
        }
        for (tag, of, group) in &groups {
            let stem = format!("{stem}{tag}");
            if variant_chart(&plots, &stem, env, of, group)? {
                writeln!(
                    md,
                    "![final return per variant{of}](plots/variants_{stem}.png)\n"
                )?;
            }
        }
        if bias_plot(&plots, &stem, env, &by_cfg)? {
            writeln!(md, "![mean |B_t| by position](plots/bias_{stem}.png)\n")?;
        }
        if variance_plot(&plots, &stem, env, &by_cfg)? {
            writeln!(
                md,
                "![Var(Â_t) by position (Eq. 24)](plots/variance_{stem}.png)\n"
            )?;
        }
        let mut ratios: Vec<f64> = runs.iter().filter_map(|r| r.variance_end_ratio()).collect();
        if !ratios.is_empty() {
            ratios.sort_by(f64::total_cmp);
            let n = ratios.len();
            let median = pgae::experiments::stats::median(&ratios);
            writeln!(
                md,
                "Eq. 24 at the window's two ends (exploratory): in the {n} run(s) that trained on every \
                 position (ε = T throughout), Var(Â_t) at t = 0 (T steps ahead) over Var(Â_t) at t = T − 1 \
                 (one step ahead): median {median:.2} (range {:.2}–{:.2}); above 1, as Eq. 24 says, in {} of {n}.\n",
                ratios[0],
                ratios[n - 1],
                ratios.iter().filter(|&&x| x > 1.0).count()
            )?;
        }
    }
    #[cfg(feature = "rrd")]
    {
        writeln!(
            md,
            "The learning curves of every configuration (mean, 95 % band) and every run are also in \
             `report.rrd` (`rerun report.rrd`): `/curves/<env>/<configuration>/{{mean,ci95_lower,ci95_upper}}`, \
             `/runs/<env>/<configuration>/seed<k>` on the `env_step` timeline.\n"
        )?;
        let bytes = recording
            .finish()
            .map_err(|e| anyhow::anyhow!("report.rrd: {e}"))?;
        write_atomic(&dir.join("report.rrd"), &bytes).context("writing report.rrd")?;
    }
    write_atomic(&dir.join("report.md"), md.as_bytes()).context("writing report.md")?;
    outln!(
        "wrote {0}/results.csv, {0}/report.md{2} and {0}/plots/ ({1} runs)",
        dir.display(),
        rows.len(),
        if cfg!(feature = "rrd") {
            ", report.rrd"
        } else {
            ""
        }
    );
    Ok(())
}

/// Bootstrap resamples of the across-task aggregates (rliable's default is 50 000; 2 000
/// keeps a report quick and the interval ends steady to about ±0.01 in normalized score).
const AGGREGATE_REPS: usize = 2000;

/// A table of games won per configuration: each run's (win rate, games) from `per_run`, the
/// seeds' games pooled with a 95 % Wilson interval, and each seed's rate.
fn win_table(
    md: &mut String,
    intro: &str,
    by_cfg: &ByConfig,
    env: &str,
    per_run: impl Fn(&Run) -> Option<(f64, usize)>,
) -> Result<()> {
    writeln!(md, "{intro}\n")?;
    writeln!(
        md,
        "| configuration | seeds | games | won (pooled) [95 % Wilson] | per seed |"
    )?;
    writeln!(md, "|---|---|---|---|---|")?;
    for (cfg, rs) in by_cfg {
        let per: Vec<(f64, usize)> = rs.iter().filter_map(|r| per_run(r)).collect();
        let games: usize = per.iter().map(|p| p.1).sum();
        let won: usize = per
            .iter()
            .map(|(w, g)| (w * *g as f64).round() as usize)
            .sum();
        let cell = if games > 0 {
            let (lo, hi) = pgae::experiments::stats::wilson(won, games);
            format!("{:.2} [{lo:.2}, {hi:.2}]", won as f64 / games as f64)
        } else {
            "–".into()
        };
        let each: Vec<String> = per.iter().map(|p| format!("{:.2}", p.0)).collect();
        writeln!(
            md,
            "| `{}` | {} | {games} | {cell} | {} |",
            config_label(cfg, env),
            per.len(),
            each.join(", ")
        )?;
    }
    writeln!(md)?;
    Ok(())
}

/// A mean with its 95 % t-interval, or the mean alone where one seed gives no interval.
fn mean_pm(m: f64, ci: f64, n: usize) -> String {
    if n < 2 || !ci.is_finite() {
        format!("{m:.1} (n = {n}: no interval)")
    } else {
        format!("{m:.1} ± {ci:.1}")
    }
}

/// "Across tasks": normalized scores (random → 0, the sweep's plain PPO → 1), rliable's
/// aggregates with stratified-bootstrap 95 % intervals, and a performance profile; written
/// when at least two tasks can be normalized and more than one ε rule ran on all of them.
fn across_tasks(md: &mut String, plots: &std::path::Path, runs: &[Run]) -> Result<()> {
    use pgae::experiments::stats::{Aggregate, stratified_bootstrap};
    let n = pgae::experiments::Normalized::of(runs);
    // Two tasks at least, and something to set beside plain PPO.
    if n.tasks.len() < 2 || n.by_rule.len() < 2 {
        return Ok(());
    }
    writeln!(
        md,
        "## Across tasks (exploratory)
"
    )?;
    writeln!(
        md,
        "Scores normalized per task: 0 = the random policy's measured return \
         (`configs/scores/random.toml`: uniform random actions, 100 episodes), 1 = this sweep's \
         plain PPO (ε = T), its mean final return on the task. Tasks: {}{}. Aggregates as \
         rliable computes them (IQM over all runs, mean and median of the task means, \
         optimality gap 1 − mean of min(score, 1)), each with a 95 % stratified-bootstrap \
         percentile interval ({AGGREGATE_REPS} resamples, runs redrawn within each task; only \
         where every task has ≥ {MIN_SEEDS_FOR_BOOTSTRAP} runs).\n",
        n.tasks.join(", "),
        if n.skipped.is_empty() {
            String::new()
        } else {
            format!(
                " (left out: {})",
                n.skipped
                    .iter()
                    .map(|(t, why)| format!("{t}: {why}"))
                    .collect::<Vec<_>>()
                    .join("; ")
            )
        }
    )?;
    writeln!(
        md,
        "| ε | runs per task | IQM | mean | median | optimality gap |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|")?;
    for (rule, per) in &n.by_rule {
        let counts: Vec<String> = per.iter().map(|v| v.len().to_string()).collect();
        let cells: Vec<String> = Aggregate::ALL
            .iter()
            .enumerate()
            .map(|(k, a)| {
                let point = a.of(per);
                match stratified_bootstrap(per, |s| a.of(s), AGGREGATE_REPS, 17 + k as u64) {
                    Some((lo, hi)) => format!("{point:.3} [{lo:.3}, {hi:.3}]"),
                    None => format!("{point:.3} (no interval: < {MIN_SEEDS_FOR_BOOTSTRAP} runs)"),
                }
            })
            .collect();
        writeln!(
            md,
            "| {rule} | {} | {} |",
            counts.join(" / "),
            cells.join(" | ")
        )?;
    }
    writeln!(md)?;
    if plots::performance_profiles(plots, &n)? {
        writeln!(md, "![performance profiles](plots/profiles.png)\n")?;
    }
    Ok(())
}

/// A small positive number to three significant figures, in scientific notation below 0.01
/// (mean |B_t| spans 1e-6 … 1e2 across tasks: a fixed `{:.4}` printed 3e-5 as 0.0000).
fn three_figures(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        format!("{x}")
    } else if x.abs() < 0.01 || x.abs() >= 1e4 {
        format!("{x:.2e}")
    } else {
        let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.digits$}")
    }
}

#[cfg(test)]
mod format_tests {
    use super::three_figures;

    #[test]
    fn three_significant_figures_at_every_scale() {
        assert_eq!(three_figures(2.904e-5), "2.90e-5");
        assert_eq!(three_figures(0.06523), "0.0652");
        assert_eq!(three_figures(0.6523), "0.652");
        assert_eq!(three_figures(12.345), "12.3");
        assert_eq!(three_figures(123.45), "123");
        assert_eq!(three_figures(0.0), "0");
    }
}
