//! The T × ε heat map with its colour bar and the Holm-corrected marks.

use super::*;

/// The T × ε heat map of mean final return, with `tests` ([`HeatMap::tests`]) marked.
pub(crate) fn heatmap(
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
