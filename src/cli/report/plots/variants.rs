//! An ablation's final returns by variant.

use super::*;

/// An ablation's chart: final return per `[variant.*]` (mean as a tick, its 95 % t-interval
/// where a variant has ≥ 2 seeds, each seed a dot); false when the runs have fewer than two
/// variants. `of` names the runs' other grid values when the variants are crossed with a key
/// (`bootstrap = zero`): one chart per value, so a factorial's split is not pooled away.
pub(crate) fn variant_chart(
    plots: &Path,
    stem: &str,
    env: &str,
    of: &str,
    runs: &[&Run],
) -> Result<bool> {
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
    let caption = format!(
        "{env}{of}: final return per variant (mean, 95 % t-interval, seeds as dots; ≤ {seeds} seeds)"
    );
    // Wide enough for its caption (not wrapped): about 7.5 px a character at 15 px.
    let width = (120 + 110 * n as u32).max(40 + 15 * caption.chars().count() as u32 / 2);
    figure!(plots, format!("variants_{stem}"), (width, 540), |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(&caption, ("sans-serif", 15))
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
    });
    Ok(true)
}
