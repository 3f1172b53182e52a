//! The figures of a report, each drawn once into a PNG (in memory, encoded with `image`) and
//! once into an SVG.

use anyhow::{Context, Result};
use pgae::experiments::stats::{mean_ci, median};
use pgae::experiments::{ByConfig, CurveKind, HeatMap, Run, config_label, mean_curve};
use pgae::gae::BiasSummary;
use pgae::palette::PALETTE;
use plotters::prelude::*;
use std::path::Path;

/// The sweep's palette ([`pgae::palette::PALETTE`]) for plotters.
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

// The plots, one room each (after `figure!`, which they use).
mod bias;
mod curves;
mod heatmap;
mod profiles;
mod variants;
pub(super) use bias::{bias_plot, variance_plot};
pub(super) use curves::curves;
pub(super) use heatmap::heatmap;
pub(super) use profiles::performance_profiles;
pub(super) use variants::variant_chart;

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
