//! The figures of a report, each drawn once into a PNG (in memory, encoded with `image`) and
//! once into an SVG.

use anyhow::{Context, Result};
use pgae::experiments::stats::{mean_ci, median};
use pgae::experiments::{ByConfig, CurveKind, HeatMap, PALETTE, Run, config_label, mean_curve};
use pgae::gae::BiasSummary;
use plotters::prelude::*;
use std::path::Path;

/// The sweep's palette ([`pgae::experiments::PALETTE`]) for plotters.
fn palette(k: usize) -> RGBColor {
    let [r, g, b] = PALETTE[k % PALETTE.len()];
    RGBColor(r, g, b)
}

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

pub(super) fn curves(
    plots: &Path,
    stem: &str,
    env: &str,
    by_cfg: &ByConfig,
    points: usize,
    kind: CurveKind,
) -> Result<()> {
    let series: Vec<(String, Band)> = by_cfg
        .iter()
        .map(|(cfg, rs)| {
            (
                format!("{} ({} seeds)", config_label(cfg, env), rs.len()),
                mean_curve(rs, points, kind),
            )
        })
        .collect();
    let xs = series.iter().flat_map(|s| s.1.iter().map(|p| p.0));
    let max_x = xs.fold(1.0f64, f64::max);
    // The axis spans the runs' own curves and the means, not the bands: a t-band over two or
    // three seeds (t ≈ 12.7 or 4.3) would otherwise flatten every curve; bands are clipped.
    let ys: Vec<f64> = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.1))
        .chain(by_cfg.values().flatten().flat_map(|r| {
            let c = if kind == CurveKind::WinRate {
                &r.win_curve
            } else {
                &r.curve
            };
            c.iter().map(|p| p.1).collect::<Vec<_>>()
        }))
        .collect();
    let (lo, hi) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(*y), b.max(*y))
        });
    let (lo, hi) = if kind == CurveKind::WinRate {
        // A share: its axis is [0, 1] and the band (a t-interval over few seeds can reach
        // far beyond) is clipped to it.
        (-0.02, 1.02)
    } else if lo.is_finite() && hi > lo {
        (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    } else {
        (0.0, 1.0)
    };
    let clip = |y: f64| {
        if kind == CurveKind::WinRate {
            y.clamp(0.0, 1.0)
        } else {
            y.clamp(lo, hi)
        }
    };
    let (file, title, y_desc) = match kind {
        CurveKind::Return => (
            format!("curves_{stem}"),
            format!("{env}: mean return of the last 20 episodes (mean over seeds, 95 % t-band)"),
            "return",
        ),
        CurveKind::WinRate => (
            format!("winrate_{stem}"),
            format!("{env}: games won of the last 100 (mean over seeds, 95 % t-band)"),
            "win rate",
        ),
    };
    figure!(plots, file, (900, 560), |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(&title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..max_x, lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("env steps")
            .y_desc(y_desc)
            .draw()
            .map_err(err)?;
        for (k, (label, pts)) in series.iter().enumerate() {
            let c = palette(k);
            let band: Vec<(f64, f64)> = pts
                .iter()
                .map(|p| (p.0, clip(p.1 + p.2)))
                .chain(pts.iter().rev().map(|p| (p.0, clip(p.1 - p.2))))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(band, c.mix(0.15).filled())))
                .map_err(err)?;
            labelled_line(&mut chart, pts.iter().map(|p| (p.0, p.1)), label, c)?;
        }
        let corner = emptiest_corner(
            series
                .iter()
                .flat_map(|s| s.1.iter())
                .map(|p| (p.0 / max_x, (p.1 - lo) / (hi - lo))),
        );
        legend(&mut chart, corner)?;
    });
    Ok(())
}

/// A curve's points: (x, mean, half-width of its band).
type Band = Vec<(f64, f64, f64)>;

/// The corner whose quarter of the plot (45 % of each axis) holds the fewest of `points`
/// (each as fractions of the axes, 0 at the lower left), for the legend: rising curves end in
/// the lower right and short windows' bias profiles fill the upper left, where a fixed legend
/// hid them. Ties keep the first of lower right, upper left, upper right, lower left.
fn emptiest_corner(points: impl Iterator<Item = (f64, f64)>) -> SeriesLabelPosition {
    let corners = [
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let mut counts = [0usize; 4];
    for (fx, fy) in points {
        for (k, (_, right, upper)) in corners.iter().enumerate() {
            let inx = if *right { fx > 0.55 } else { fx < 0.45 };
            let iny = if *upper { fy > 0.55 } else { fy < 0.45 };
            if inx && iny {
                counts[k] += 1;
            }
        }
    }
    // (min_by_key keeps the first of equal counts: the order above)
    corners
        .into_iter()
        .zip(counts)
        .min_by_key(|(_, n)| *n)
        .map_or(SeriesLabelPosition::LowerRight, |(c, _)| c.0)
}

/// The T × ε heat map of mean final return, with `tests` ([`HeatMap::tests`]) marked.
pub(super) fn heatmap(
    plots: &Path,
    stem: &str,
    env: &str,
    map: &HeatMap,
    tests: &[pgae::experiments::CellTest],
) -> Result<()> {
    let (ts, es) = (&map.horizons, &map.partials);
    let (lo, hi) = map.range().unwrap_or((0.0, 1.0));
    let norm = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    // Enough decimals that the cells' spread shows (8.4 vs 9.1, not 8 vs 9).
    let dec = if hi > lo {
        (1.0 - (hi - lo).log10().floor()).clamp(0.0, 3.0) as usize
    } else {
        0
    };
    let (nx, ny) = (es.len(), ts.len());
    let significant = |i: usize, j: usize| {
        tests
            .iter()
            .any(|c| c.row == i && c.col == j && c.p_holm < 0.05)
    };
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let height = 150 + 90 * ny as u32;
    figure!(plots, format!("heatmap_{stem}"), (860, height), |root| {
        let (area, bar) = root.split_horizontally(760);
        let mut chart = ChartBuilder::on(&area)
            .caption(
                format!("{env}: final return by T and ε (mean over seeds; ε = T is plain PPO)"),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0..nx, 0..ny)
            .map_err(err)?;
        // Every label at the pixel centre of its cell, row or column (plotters' own axis
        // labels sit at cell edges, and segmented axes add an empty cell).
        let centres: Vec<Vec<(i32, i32, i32, i32)>> = (0..nx)
            .map(|j| {
                (0..ny)
                    .map(|i| {
                        let (x0, y0) = chart.backend_coord(&(j, i));
                        let (x1, y1) = chart.backend_coord(&(j + 1, i + 1));
                        ((x0 + x1) / 2, (y0 + y1) / 2, y0.max(y1), x0.min(x1))
                    })
                    .collect()
            })
            .collect();
        let centre = |j: usize, i: usize| centres[j][i];
        let font = |size: i32, c: &RGBColor, h: HPos| {
            ("sans-serif", size)
                .into_font()
                .color(c)
                .pos(Pos::new(h, VPos::Center))
        };
        for (j, eps) in es.iter().enumerate() {
            for i in 0..ny {
                let cell = map.cells.get(&(i, j));
                let (fill, text) = match cell {
                    Some(&(v, n)) => (
                        ViridisRGB::get_color(norm(v)).filled(),
                        format!("{v:.dec$} ({n})"),
                    ),
                    None => (RGBColor(240, 240, 240).filled(), "–".to_string()),
                };
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(j, i), (j + 1, i + 1)],
                        fill,
                    )))
                    .map_err(err)?;
                let baseline = eps == "T";
                let label = if baseline && cell.is_some() {
                    format!("{text}, PPO")
                } else if significant(i, j) {
                    format!("{text} *")
                } else {
                    text
                };
                let colour = if cell.is_none_or(|c| norm(c.0) > 0.6) {
                    BLACK
                } else {
                    WHITE
                };
                let (cx, cy, _, _) = centre(j, i);
                root.draw(&Text::new(label, (cx, cy), font(17, &colour, HPos::Center)))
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
        for (j, e) in es.iter().enumerate() {
            let (cx, _, bottom, _) = centre(j, 0);
            root.draw(&Text::new(
                format!("ε = {e}"),
                (cx, bottom + 16),
                font(15, &BLACK, HPos::Center),
            ))
            .map_err(err)?;
        }
        for (i, t) in ts.iter().enumerate() {
            let (_, cy, _, left) = centre(0, i);
            root.draw(&Text::new(
                format!("T = {t}"),
                (left - 8, cy),
                font(15, &BLACK, HPos::Right),
            ))
            .map_err(err)?;
        }
        // The colour bar: the scale of the cells' means, lowest at the bottom.
        let (top, bottom) = (50i32, height as i32 - 60);
        let steps = 60;
        for k in 0..steps {
            let f0 = k as f64 / steps as f64;
            let y1 = bottom - ((bottom - top) as f64 * f0) as i32;
            let y0 = bottom - ((bottom - top) as f64 * (f0 + 1.0 / steps as f64)) as i32;
            bar.draw(&Rectangle::new(
                [(14, y0), (34, y1 + 1)],
                ViridisRGB::get_color(f0 + 0.5 / steps as f64).filled(),
            ))
            .map_err(err)?;
        }
        bar.draw(&Rectangle::new(
            [(14, top), (34, bottom)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?;
        for (f, v) in [(0.0, lo), (0.5, (lo + hi) / 2.0), (1.0, hi)] {
            let y = bottom - ((bottom - top) as f64 * f) as i32;
            bar.draw(&Text::new(
                format!("{v:.dec$}"),
                (38, y),
                font(13, &BLACK, HPos::Left),
            ))
            .map_err(err)?;
        }
        let note = if tests.is_empty() {
            "no cell has 2 runs beside an ε = T cell with 2: nothing tested".to_string()
        } else {
            format!(
                "* differs from ε = T at the same T: {} over {} cells, Holm-adjusted p < 0.05",
                if tests.iter().all(|c| c.test == "paired t") {
                    "paired t (seed-matched)"
                } else {
                    "paired t where seeds match, else Welch"
                },
                tests.len()
            )
        };
        area.draw(&Text::new(
            note,
            (20, height as i32 - 18),
            font(14, &BLACK, HPos::Left),
        ))
        .map_err(err)?;
    });
    Ok(())
}

/// An ablation's chart: final return per `[variant.*]` (mean as a tick, its 95 % t-interval
/// where a variant has ≥ 2 seeds, each seed a dot); false when the runs have fewer than two
/// variants.
pub(super) fn variant_chart(plots: &Path, stem: &str, env: &str, runs: &[&Run]) -> Result<bool> {
    let (names, per): (Vec<String>, Vec<Vec<f64>>) = pgae::experiments::finals_by_variant(runs)
        .into_iter()
        .unzip();
    if names.len() < 2 {
        return Ok(false);
    }
    let all: Vec<f64> = per.iter().flatten().copied().collect();
    if all.is_empty() {
        return Ok(false);
    }
    let intervals: Vec<Option<(f64, f64, f64)>> = per
        .iter()
        .map(|v| match v.len() {
            0 => None,
            1 => Some((v[0], v[0], v[0])),
            _ => {
                let (m, h) = mean_ci(v);
                Some((m, m - h, m + h))
            }
        })
        .collect();
    let lo = intervals
        .iter()
        .flatten()
        .map(|c| c.1)
        .chain(all.iter().copied())
        .fold(f64::INFINITY, f64::min);
    let hi = intervals
        .iter()
        .flatten()
        .map(|c| c.2)
        .chain(all.iter().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.08).max(1.0);
    let seeds = per.iter().map(|v| v.len()).max().unwrap_or(0);
    let n = names.len();
    figure!(
        plots,
        format!("variants_{stem}"),
        (120 + 110 * n as u32, 520),
        |root| {
            let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{env}: final return per variant (mean, 95 % t-interval, seeds as dots; ≤ {seeds} seeds)"),
                ("sans-serif", 17),
            )
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..n as f64 - 0.5, lo - pad..hi + pad)
            .map_err(err)?;
            chart
                .configure_mesh()
                .x_labels(n)
                .x_label_formatter(&|x| {
                    let i = x.round();
                    if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < n {
                        let k = i as usize;
                        format!("{} ({})", names[k], per[k].len())
                    } else {
                        String::new()
                    }
                })
                .y_desc("final return (mean of the last 20 episodes)")
                .draw()
                .map_err(err)?;
            for (k, c) in intervals.iter().enumerate() {
                let Some((m, a, b)) = *c else { continue };
                let x = k as f64;
                let colour = palette(k);
                // The mean as a wide tick (no bar: a bar's floor would be arbitrary).
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x - 0.3, m), (x + 0.3, m)],
                        colour.stroke_width(4),
                    )))
                    .map_err(err)?;
                if per[k].len() >= 2 {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(x, a), (x, b)],
                            BLACK.stroke_width(2),
                        )))
                        .map_err(err)?;
                    for y in [a, b] {
                        chart
                            .draw_series(std::iter::once(PathElement::new(
                                vec![(x - 0.08, y), (x + 0.08, y)],
                                BLACK.stroke_width(2),
                            )))
                            .map_err(err)?;
                    }
                }
                chart
                    .draw_series(per[k].iter().enumerate().map(|(i, y)| {
                        let dx = (i as f64 - (per[k].len() as f64 - 1.0) / 2.0) * 0.05;
                        Circle::new((x + dx, *y), 4, colour.filled())
                    }))
                    .map_err(err)?;
            }
        }
    );
    Ok(true)
}

/// Mean |B_t| by position per configuration (log scale); false when no run measured it.
pub(super) fn bias_plot(plots: &Path, stem: &str, env: &str, by_cfg: &ByConfig) -> Result<bool> {
    profile_plot(
        plots,
        Texts {
            file: format!("bias_{stem}"),
            caption: format!(
                "{env}: mean |B_t| by position in the window (recent windows, mean over seeds)"
            ),
            y_desc: "mean |B_t| (log)",
        },
        by_cfg,
        env,
        |b| &b.mean_abs_by_position,
        |_, h| h,
        |v| mean_ci(v).0,
    )
}

/// Var(Â_t) by position (Eq. 24), per configuration: the variance half of the paper's
/// trade-off beside the bias plot. The median over seeds, since one seed's few terminations (a
/// large δ, felt by every earlier step of its window) would set a mean; and only the positions
/// every window of every seed trained on (below the smallest ε any of them used): past ε a
/// window trains on a step only when an episode ended later in it, a few samples of another
/// kind that would hide the curve.
pub(super) fn variance_plot(
    plots: &Path,
    stem: &str,
    env: &str,
    by_cfg: &ByConfig,
) -> Result<bool> {
    profile_plot(
        plots,
        Texts {
            file: format!("variance_{stem}"),
            caption: format!(
                "{env}: Var(Â_t) by position, where every window trained (t < ε; Eq. 24; recent windows, median over seeds)"
            ),
            y_desc: "Var(Â_t) (log)",
        },
        by_cfg,
        env,
        |b| &b.advantage_var_by_position,
        every_window_trained,
        median,
    )
}

/// How many of a run's `h` window positions every one of its windows trained on: those below
/// the smallest ε it used (metrics.csv), or below its fixed ε where it has no metrics.
pub(super) fn every_window_trained(r: &Run, h: usize) -> usize {
    r.smallest_partial().map_or(h, |e| e.min(h))
}

/// A plot's file stem, caption and y-axis label.
struct Texts {
    file: String,
    caption: String,
    y_desc: &'static str,
}

/// One line per configuration of a by-position quantity of the runs' bias.json, `center` (mean
/// or median) over the seeds that have it (the legend names how many), on a log axis.
fn profile_plot(
    plots: &Path,
    texts: Texts,
    by_cfg: &ByConfig,
    env: &str,
    pick: impl Fn(&BiasSummary) -> &Vec<Option<f64>>,
    upto: impl Fn(&Run, usize) -> usize,
    center: impl Fn(&[f64]) -> f64,
) -> Result<bool> {
    let series: Vec<(String, Vec<(f64, f64)>)> = by_cfg
        .iter()
        .filter_map(|(cfg, rs)| {
            // Each run with its profile and how many of its positions to show.
            let bs: Vec<(&BiasSummary, usize)> = rs
                .iter()
                .filter_map(|r| {
                    let b = r.bias.as_ref().filter(|b| !pick(b).is_empty())?;
                    Some((b, upto(r, pick(b).len())))
                })
                .collect();
            // Positions every run shows, so that each point is over the same seeds (an
            // `auto` configuration's runs stop at different ε).
            let h = bs.iter().map(|(_, n)| *n).min()?;
            let pts: Vec<(f64, f64)> = (0..h)
                .filter_map(|p| {
                    let v: Vec<f64> = bs
                        .iter()
                        .filter_map(|(b, _)| pick(b).get(p).copied().flatten())
                        .filter(|v| *v > 0.0)
                        .collect();
                    (!v.is_empty()).then(|| (p as f64, center(&v)))
                })
                .collect();
            let label = format!("{} ({} seeds)", config_label(cfg, env), bs.len());
            (!pts.is_empty()).then_some((label, pts))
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
    let Texts {
        file,
        caption,
        y_desc,
    } = texts;
    figure!(plots, file, (900, 520), |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(&caption, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..max_x + 1.0, (lo * 0.8..hi * 1.25).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("position t in the window")
            .y_desc(y_desc)
            .y_label_formatter(&|y| format!("{y:.0e}"))
            .draw()
            .map_err(err)?;
        for (k, (label, pts)) in series.iter().enumerate() {
            let c = palette(k);
            labelled_line(&mut chart, pts.iter().copied(), label, c)?;
        }
        let (ylo, yhi) = ((lo * 0.8).log10(), (hi * 1.25).log10());
        let corner = emptiest_corner(
            series
                .iter()
                .flat_map(|s| s.1.iter())
                .map(|p| (p.0 / (max_x + 1.0), (p.1.log10() - ylo) / (yhi - ylo))),
        );
        legend(&mut chart, corner)?;
    });
    Ok(true)
}

/// rliable's performance profiles: per ε rule, the fraction of runs (tasks pooled) whose
/// normalized score exceeds τ, for τ from 0 to past the largest score.
pub(super) fn performance_profiles(
    plots: &Path,
    n: &pgae::experiments::Normalized,
) -> Result<bool> {
    if n.by_rule.is_empty() {
        return Ok(false);
    }
    let mut all: Vec<f64> = n
        .by_rule
        .iter()
        .flat_map(|(_, p)| p.iter().flatten().copied())
        .collect();
    all.sort_by(f64::total_cmp);
    let max = all.last().copied().unwrap_or(1.0).max(1.0);
    // A task whose plain PPO barely beats the random policy gives a few huge scores: cut the
    // τ axis past 90 % of the scores (and say how many lie beyond) rather than squeeze the
    // profiles into its left edge.
    let p90 = all[(all.len() * 9 / 10).min(all.len() - 1)];
    let hi = (max * 1.05).min((p90 * 1.25).max(2.0)).max(1.2);
    let beyond = all.iter().filter(|s| **s > hi).count();
    let taus: Vec<f64> = (0..=200).map(|i| hi * i as f64 / 200.0).collect();
    let runs: usize = n
        .by_rule
        .iter()
        .map(|(_, p)| p.iter().map(|v| v.len()).sum::<usize>())
        .max()
        .unwrap_or(0);
    let bands: Vec<Option<Vec<(f64, f64)>>> = n
        .by_rule
        .iter()
        .enumerate()
        .map(|(k, (_, per))| {
            let tasks: Vec<Vec<f64>> = per.iter().filter(|v| !v.is_empty()).cloned().collect();
            pgae::experiments::stats::performance_profile_band(
                &tasks,
                &taus,
                super::AGGREGATE_REPS,
                23 + k as u64,
            )
        })
        .collect();
    figure!(plots, "profiles".to_string(), (900, 520), |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Performance profiles over {} tasks (≤ {runs} runs per ε; 0 = random, 1 = plain PPO){}",
                    n.tasks.len(),
                    if beyond > 0 {
                        format!("; {beyond} of {} scores beyond τ = {hi:.1}", all.len())
                    } else {
                        String::new()
                    }
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..hi, 0.0..1.02)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("normalized score τ")
            .y_desc("fraction of runs with score > τ")
            .draw()
            .map_err(err)?;
        // The 95 % stratified-bootstrap bands first, under every line (rliable's shading).
        for (k, b) in bands.iter().enumerate() {
            if let Some(b) = b {
                let mut poly: Vec<(f64, f64)> =
                    taus.iter().zip(b).map(|(t, (_, hi))| (*t, *hi)).collect();
                poly.extend(taus.iter().zip(b).rev().map(|(t, (lo, _))| (*t, *lo)));
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        poly,
                        palette(k).mix(0.15).filled(),
                    )))
                    .map_err(err)?;
            }
        }
        for (k, (rule, per)) in n.by_rule.iter().enumerate() {
            let ys = pgae::experiments::stats::performance_profile(per, &taus);
            let count: usize = per.iter().map(|v| v.len()).sum();
            // A rule whose runs scored exactly as an earlier one's is drawn under it: say so.
            let same = n
                .by_rule
                .iter()
                .enumerate()
                .find(|(j, (_, q))| *j != k && q == per)
                .map(|(j, (r, _))| {
                    let side = if j < k { "under" } else { "over" };
                    format!("; the same scores as ε = {r}, drawn {side} it")
                })
                .unwrap_or_default();
            let label = format!("ε = {rule} ({count} runs{same})");
            labelled_line(&mut chart, taus.iter().copied().zip(ys), &label, palette(k))?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        // Say what the shading is, or why there is none.
        let note = if bands.iter().any(Option::is_some) {
            format!(
                "shaded: 95 % stratified-bootstrap bands ({} resamples of the runs within each task)",
                super::AGGREGATE_REPS
            )
        } else {
            format!(
                "no bands: a task has fewer than {} runs of an ε",
                pgae::experiments::stats::MIN_SEEDS_FOR_BOOTSTRAP
            )
        };
        root.draw(&Text::new(
            note,
            (100, 445),
            ("sans-serif", 14).into_font().color(&BLACK.mix(0.7)),
        ))
        .map_err(err)?;
    });
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points of y = f(x) on [0, 20]² as fractions of the axes.
    fn line(f: impl Fn(f64) -> f64) -> impl Iterator<Item = (f64, f64)> {
        (0..=20).map(move |i| (i as f64 / 20.0, f(i as f64) / 20.0))
    }

    /// The legend goes to a corner no point is in: a rising diagonal leaves the lower right
    /// (the first choice) empty, a falling one fills it and leaves the upper right.
    #[test]
    fn the_legend_goes_to_a_corner_without_the_curves() {
        let rising = emptiest_corner(line(|x| x));
        assert!(
            matches!(rising, SeriesLabelPosition::LowerRight),
            "{rising:?}"
        );
        let falling = emptiest_corner(line(|x| 20.0 - x));
        assert!(
            matches!(falling, SeriesLabelPosition::UpperRight),
            "{falling:?}"
        );
        // A falling curve and one flat at 0 that rises at the end: the fewest points are in
        // the upper right (4, against 9 in the upper left and lower left, 13 in the lower right).
        let both = emptiest_corner(line(|x| 20.0 - x).chain(line(|x| (x - 12.0).max(0.0) * 2.5)));
        assert!(matches!(both, SeriesLabelPosition::UpperRight), "{both:?}");
    }
}
