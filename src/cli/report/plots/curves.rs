//! Learning curves by configuration: mean and 95 % band over seeds, the legend where the curves are not.

use super::*;

pub(crate) fn curves(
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
