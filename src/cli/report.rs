//! `pgae report DIR`: the statistics and figures of a sweep (also of a partly finished one).
//!
//! Writes into DIR: `results.csv` (one row per run), `report.md` (per configuration: seeds,
//! mean final return with a 95 % t-interval, interquartile mean with a 95 % bootstrap
//! interval over seeds, as rliable recommends for few runs), and PNG + SVG figures under
//! `plots/`: learning curves per environment (mean over seeds, 95 % band), the T × ε heat map
//! of final return (ε = T marked as the baseline), and mean |B_t| by position per configuration.

use super::run_dir::{RunDir, Summary};
use super::sweep::{RunState, load_grid, run_state};
use anyhow::{Context, Result, bail};
use clap::Args;
use pgae::gae::BiasSummary;
use pgae::telemetry::MetricsCsv;
use pgae::trainer::write_atomic;
use plotters::prelude::*;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A sweep folder (`pgae sweep FILE --out DIR`).
    pub dir: PathBuf,
    /// Steps of the common grid the learning curves are resampled on.
    #[arg(long, default_value_t = 60)]
    pub curve_points: usize,
}

/// One run as the report sees it.
struct RunRow {
    name: String,
    config: String,
    env: String,
    horizon: usize,
    partial: String,
    seed: u64,
    summary: Summary,
    curve: Vec<(f64, f64)>,
    bias: Option<BiasSummary>,
    state: RunState,
}

/// 97.5 % quantile of Student's t with `df` degrees of freedom.
fn t975(df: usize) -> f64 {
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

fn read_runs(dir: &Path) -> Result<(Vec<RunRow>, Vec<String>)> {
    let grid = load_grid(dir)?;
    let mut rows = vec![];
    let mut missing = vec![];
    for c in &grid.cells {
        let rd = RunDir::new(dir.join(&c.name));
        let state = run_state(&rd);
        let Ok(summary) = rd.read_summary() else {
            missing.push(c.name.clone());
            continue;
        };
        let curve = MetricsCsv::read(&rd.metrics())
            .unwrap_or_default()
            .iter()
            .filter_map(|m| m.mean_return_last20.map(|r| (m.global_step as f64, r)))
            .collect();
        let bias = std::fs::read_to_string(rd.path.join("bias.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let config = c.name.rsplit_once('/').map(|x| x.0).unwrap_or(&c.name);
        rows.push(RunRow {
            name: c.name.clone(),
            config: config.to_string(),
            env: c.env.clone(),
            horizon: c.config.horizon,
            partial: c.config.partial.to_string(),
            seed: c.config.seed,
            summary,
            curve,
            bias,
            state,
        });
    }
    Ok((rows, missing))
}

fn final_return(r: &RunRow) -> Option<f64> {
    r.summary.mean_return_last20
}

pub fn report(args: ReportArgs) -> Result<()> {
    let dir = &args.dir;
    let (rows, missing) = read_runs(dir)?;
    if rows.is_empty() {
        bail!(
            "no run in {} has a summary.json yet: run the sweep first (`pgae sweep FILE --out {}`)",
            dir.display(),
            dir.display()
        );
    }
    if !missing.is_empty() {
        eprintln!(
            "note: {} runs have no summary.json yet and are left out: {}",
            missing.len(),
            missing.join(", ")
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
    ])?;
    for r in &rows {
        let f = |x: Option<f64>| x.map(|v| format!("{v:.4}")).unwrap_or_default();
        w.write_record([
            r.name.clone(),
            r.env.clone(),
            r.horizon.to_string(),
            r.partial.clone(),
            r.seed.to_string(),
            format!("{:?}", r.state).to_lowercase(),
            f(final_return(r)),
            f(r.summary.best_mean_return_last20),
            r.summary.total_steps.to_string(),
            format!("{:.1}", r.summary.wall_s),
            format!("{:.0}", r.summary.sps),
            f(r.bias.as_ref().map(|b| b.mean_abs_bias)),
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
         95 % percentile bootstrap (2000 resamples). {} runs read, {} without summary.\n",
        dir.display(),
        rows.len(),
        missing.len()
    )?;
    let mut by_env: BTreeMap<&str, Vec<&RunRow>> = BTreeMap::new();
    for r in &rows {
        by_env.entry(&r.env).or_default().push(r);
    }
    for (env, runs) in &by_env {
        let mut by_cfg: BTreeMap<&str, Vec<&RunRow>> = BTreeMap::new();
        for r in runs {
            by_cfg.entry(&r.config).or_default().push(r);
        }
        writeln!(md, "## {env}\n")?;
        writeln!(
            md,
            "| configuration | seeds | done | steps | final return (mean ± 95 % CI) | IQM [95 % CI] | mean \\|B_t\\| |"
        )?;
        writeln!(md, "|---|---|---|---|---|---|---|")?;
        for (k, (cfg, rs)) in by_cfg.iter().enumerate() {
            let finals: Vec<f64> = rs.iter().filter_map(|r| final_return(r)).collect();
            let (m, ci) = mean_ci(&finals);
            let (lo, hi) = if finals.is_empty() {
                (f64::NAN, f64::NAN)
            } else {
                iqm_bootstrap(std::slice::from_ref(&finals), 2000, k as u64 + 1)
            };
            let bias: Vec<f64> = rs
                .iter()
                .filter_map(|r| r.bias.as_ref().map(|b| b.mean_abs_bias))
                .collect();
            let steps: Vec<f64> = rs.iter().map(|r| r.summary.total_steps as f64).collect();
            writeln!(
                md,
                "| `{}` | {} | {} | {:.0} | {m:.1} ± {ci:.1} | {:.1} [{lo:.1}, {hi:.1}] | {} |",
                cfg.strip_prefix(&format!("{env}/")).unwrap_or(cfg),
                rs.len(),
                rs.iter().filter(|r| r.state == RunState::Done).count(),
                mean_ci(&steps).0,
                iqm(&finals),
                if bias.is_empty() {
                    "–".into()
                } else {
                    format!("{:.4}", mean_ci(&bias).0)
                }
            )?;
        }
        writeln!(md)?;
        let stem = env.replace(['/', ' '], "_");
        curves(&plots, &stem, env, &by_cfg, args.curve_points)?;
        writeln!(md, "![learning curves](plots/curves_{stem}.png)\n")?;
        if heatmap(&plots, &stem, env, runs)? {
            writeln!(md, "![T × ε heat map](plots/heatmap_{stem}.png)\n")?;
        }
        if bias_plot(&plots, &stem, env, &by_cfg)? {
            writeln!(md, "![mean |B_t| by position](plots/bias_{stem}.png)\n")?;
        }
    }
    write_atomic(&dir.join("report.md"), md.as_bytes()).context("writing report.md")?;
    println!(
        "wrote {0}/results.csv, {0}/report.md and {0}/plots/ ({1} runs)",
        dir.display(),
        rows.len()
    );
    Ok(())
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// Renders one figure as PNG and SVG with the same drawing code.
macro_rules! figure {
    ($plots:expr, $name:expr, $size:expr, |$root:ident| $body:block) => {{
        ensure_font();
        let (w, h) = $size;
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let $root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            $root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
            $body
            $root.present().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        }
        let img = image::RgbImage::from_raw(w, h, buf).context("image buffer")?;
        img.save($plots.join(format!("{}.png", $name)))
            .with_context(|| format!("writing {}.png", $name))?;
        let svg_path = $plots.join(format!("{}.svg", $name));
        {
            let $root = SVGBackend::new(&svg_path, (w, h)).into_drawing_area();
            $root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
            $body
            $root.present().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        }
    }};
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plotting: {e:?}")
}

/// One series as a 2-px line with its legend entry.
fn labelled_line<'a, DB: DrawingBackend + 'a, Y: Ranged<ValueType = f64>>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    pts: impl Iterator<Item = (f64, f64)>,
    label: &str,
    c: RGBColor,
) -> Result<()> {
    chart
        .draw_series(LineSeries::new(pts, c.stroke_width(2)))
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    Ok(())
}

/// The legend of the labelled series, boxed, at `pos`.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(pos)
        .draw()
        .map_err(err)
}

/// Mean over seeds (and its 95 % band) of curves resampled on a common step grid.
fn mean_curve(rs: &[&RunRow], points: usize) -> Vec<(f64, f64, f64)> {
    let max_x = rs
        .iter()
        .filter_map(|r| r.curve.last().map(|p| p.0))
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
                    // The last logged value at or before x.
                    r.curve.iter().take_while(|p| p.0 <= x).last().map(|p| p.1)
                })
                .collect();
            (!ys.is_empty()).then(|| {
                let (m, ci) = mean_ci(&ys);
                (x, m, if ci.is_finite() { ci } else { 0.0 })
            })
        })
        .collect()
}

fn curves(
    plots: &Path,
    stem: &str,
    env: &str,
    by_cfg: &BTreeMap<&str, Vec<&RunRow>>,
    points: usize,
) -> Result<()> {
    type Band = Vec<(f64, f64, f64)>;
    let series: Vec<(String, Band)> = by_cfg
        .iter()
        .map(|(cfg, rs)| {
            (
                cfg.strip_prefix(&format!("{env}/"))
                    .unwrap_or(cfg)
                    .to_string(),
                mean_curve(rs, points),
            )
        })
        .collect();
    let xs = series.iter().flat_map(|s| s.1.iter().map(|p| p.0));
    let max_x = xs.fold(1.0f64, f64::max);
    let ys: Vec<f64> = series
        .iter()
        .flat_map(|s| s.1.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]))
        .collect();
    let (lo, hi) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(*y), b.max(*y))
        });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    } else {
        (0.0, 1.0)
    };
    figure!(plots, format!("curves_{stem}"), (900, 560), |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{env}: mean return of the last 20 episodes (mean over seeds, 95 % band)"),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..max_x, lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("env steps")
            .y_desc("return")
            .draw()
            .map_err(err)?;
        for (k, (label, pts)) in series.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            let band: Vec<(f64, f64)> = pts
                .iter()
                .map(|p| (p.0, p.1 + p.2))
                .chain(pts.iter().rev().map(|p| (p.0, p.1 - p.2)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(band, c.mix(0.15).filled())))
                .map_err(err)?;
            labelled_line(&mut chart, pts.iter().map(|p| (p.0, p.1)), label, c)?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    });
    Ok(())
}

/// The T × ε heat map of mean final return; false when the sweep has a single T or ε.
fn heatmap(plots: &Path, stem: &str, env: &str, runs: &[&RunRow]) -> Result<bool> {
    let mut ts: Vec<usize> = runs.iter().map(|r| r.horizon).collect();
    ts.sort();
    ts.dedup();
    let eps_of = |r: &RunRow| -> String {
        if r.partial == r.horizon.to_string() {
            "T".into()
        } else {
            r.partial.clone()
        }
    };
    let mut es: Vec<String> = runs.iter().map(|r| eps_of(r)).collect();
    es.sort_by_key(|e| {
        (
            e == "T",
            e == "auto",
            e.parse::<usize>().unwrap_or(usize::MAX),
        )
    });
    es.dedup();
    if ts.len() < 2 && es.len() < 2 {
        return Ok(false);
    }
    let mut cell: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    for r in runs {
        if let Some(f) = final_return(r) {
            let (i, j) = (
                ts.iter().position(|t| *t == r.horizon).unwrap(),
                es.iter().position(|e| *e == eps_of(r)).unwrap(),
            );
            cell.entry((i, j)).or_default().push(f);
        }
    }
    let means: BTreeMap<(usize, usize), f64> =
        cell.iter().map(|(k, v)| (*k, mean_ci(v).0)).collect();
    let (lo, hi) = means
        .values()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let norm = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    let (nx, ny) = (es.len(), ts.len());
    figure!(
        plots,
        format!("heatmap_{stem}"),
        (760, 120 + 90 * ny as u32),
        |root| {
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!("{env}: final return by T and ε (mean over seeds; ε = T is plain PPO)"),
                    ("sans-serif", 18),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(0..nx, 0..ny)
                .map_err(err)?;
            let es2 = es.clone();
            let ts2 = ts.clone();
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(nx + 1)
                .y_labels(ny + 1)
                .x_label_formatter(&|x| es2.get(*x).map(|e| format!("ε = {e}")).unwrap_or_default())
                .y_label_formatter(&|y| ts2.get(*y).map(|t| format!("T = {t}")).unwrap_or_default())
                .x_label_offset(30)
                .y_label_offset(-30)
                .draw()
                .map_err(err)?;
            #[allow(clippy::needless_range_loop)]
            for j in 0..nx {
                for i in 0..ny {
                    let (fill, text) = match means.get(&(i, j)) {
                        Some(v) => {
                            let c = ViridisRGB::get_color(norm(*v));
                            (c.filled(), format!("{v:.0}"))
                        }
                        None => (RGBColor(240, 240, 240).filled(), "–".to_string()),
                    };
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(j, i), (j + 1, i + 1)],
                            fill,
                        )))
                        .map_err(err)?;
                    let baseline = es[j] == "T";
                    let label = if baseline {
                        format!("{text} (PPO)")
                    } else {
                        text
                    };
                    chart
                        .draw_series(std::iter::once(Text::new(
                            label,
                            (j, i + 1),
                            ("sans-serif", 16).into_font().color(&if means
                                .get(&(i, j))
                                .is_some_and(|v| norm(*v) > 0.6)
                            {
                                BLACK
                            } else {
                                WHITE
                            }),
                        )))
                        .map_err(err)?;
                    if baseline {
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(j, i), (j + 1, i + 1)],
                                RED.stroke_width(3),
                            )))
                            .map_err(err)?;
                    }
                }
            }
        }
    );
    Ok(true)
}

/// Mean |B_t| by position per configuration (log scale); false when no run measured it.
fn bias_plot(
    plots: &Path,
    stem: &str,
    env: &str,
    by_cfg: &BTreeMap<&str, Vec<&RunRow>>,
) -> Result<bool> {
    let series: Vec<(String, Vec<(f64, f64)>)> = by_cfg
        .iter()
        .filter_map(|(cfg, rs)| {
            let bs: Vec<&BiasSummary> = rs.iter().filter_map(|r| r.bias.as_ref()).collect();
            let h = bs.first()?.mean_abs_by_position.len();
            let pts: Vec<(f64, f64)> = (0..h)
                .filter_map(|p| {
                    let v: Vec<f64> = bs
                        .iter()
                        .filter_map(|b| b.mean_abs_by_position.get(p).copied().flatten())
                        .filter(|v| *v > 0.0)
                        .collect();
                    (!v.is_empty()).then(|| (p as f64, mean_ci(&v).0))
                })
                .collect();
            (!pts.is_empty()).then(|| {
                (
                    cfg.strip_prefix(&format!("{env}/"))
                        .unwrap_or(cfg)
                        .to_string(),
                    pts,
                )
            })
        })
        .collect();
    if series.is_empty() {
        return Ok(false);
    }
    let max_x = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.0))
        .fold(1.0, f64::max);
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.1))
        .fold((f64::INFINITY, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
    figure!(plots, format!("bias_{stem}"), (900, 520), |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "{env}: mean |B_t| by position in the window (recent windows, mean over seeds)"
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..max_x + 1.0, (lo * 0.8..hi * 1.25).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("position t in the window")
            .y_desc("mean |B_t| (log)")
            .y_label_formatter(&|y| format!("{y:.0e}"))
            .draw()
            .map_err(err)?;
        for (k, (label, pts)) in series.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            labelled_line(&mut chart, pts.iter().copied(), label, c)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    });
    Ok(true)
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
