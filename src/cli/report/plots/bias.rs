//! Profiles by position in the window: mean |B_t| with Eq. 19's curve, and Var(Â_t) (Eq. 24).

use super::*;

/// Mean |B_t| by position per configuration (log scale); false when no run measured it.
pub(crate) fn bias_plot(plots: &Path, stem: &str, env: &str, by_cfg: &ByConfig) -> Result<bool> {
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
pub(crate) fn variance_plot(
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
fn every_window_trained(r: &Run, h: usize) -> usize {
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
