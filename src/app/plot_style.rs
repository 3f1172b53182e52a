//! How the notebook's plots look and read: Okabe and Ito's palette ("Color Universal
//! Design", 2008), told apart with each of the common colour-vision deficiencies and readable
//! on the dark and the light theme (the sweeps' [`PALETTE`]; one role, one colour, in every
//! cell), and the hover label
//! that names a point's series and both its quantities.

use crate::palette::PALETTE;
use egui::Color32;
use egui_plot::HoverPosition;

const fn colour(k: usize) -> Color32 {
    let [r, g, b] = PALETTE[k];
    Color32::from_rgb(r, g, b)
}

/// Okabe–Ito blue: measured values, and plain PPO (ε = T).
pub const BLUE: Color32 = colour(0);
/// Okabe–Ito vermillion: theory curves, and partial GAE (ε < T).
pub const VERMILLION: Color32 = colour(1);
/// Okabe–Ito bluish green: the bias B_t itself, and the samples trained on.
pub const GREEN: Color32 = colour(2);
/// Okabe–Ito orange: the `auto` rule's estimates and thresholds.
pub const ORANGE: Color32 = colour(3);
/// Okabe–Ito sky blue: a second measured quantity (Var(Â_t)).
pub const SKY: Color32 = colour(4);
/// Okabe–Ito reddish purple: markers (ε, an episode's end, steps never used).
pub const PURPLE: Color32 = colour(5);

/// Plain PPO's colour in every plot that sets the two side by side.
pub const PLAIN: Color32 = BLUE;
/// Partial GAE's colour in every plot that sets the two side by side.
pub const PARTIAL: Color32 = VERMILLION;

/// The hover label of a plot whose axes are `x` and `y`: near a point, its series and both
/// values by name ("mean |B_t| (ε = 16)\nposition t = 12\nmean |B_t| = 0.0421"); elsewhere
/// the pointer's coordinates, named the same way.
pub fn hover(x: &'static str, y: &'static str) -> impl Fn(&HoverPosition<'_>) -> Option<String> {
    move |pos| {
        Some(match pos {
            HoverPosition::NearDataPoint {
                plot_name,
                position,
                ..
            } if !plot_name.is_empty() => {
                format!(
                    "{plot_name}\n{x} = {}\n{y} = {}",
                    num(position.x),
                    num(position.y)
                )
            }
            HoverPosition::NearDataPoint { position, .. }
            | HoverPosition::Elsewhere { position } => {
                format!("{x} = {}\n{y} = {}", num(position.x), num(position.y))
            }
        })
    }
}

/// A plot of `quantity` (its log₁₀ with `log`; both spellings given, as labels are
/// `'static`) over the positions t of the window: both axes named, the hover saying both,
/// the mouse wheel left to the page.
pub fn by_position<'a>(
    id: &'a str,
    quantity: &'static str,
    log_quantity: &'static str,
    log: bool,
) -> egui_plot::Plot<'a> {
    let y = if log { log_quantity } else { quantity };
    egui_plot::Plot::new(id)
        .x_axis_label("position t in the window")
        .y_axis_label(y)
        .label_formatter(hover("position t", y))
        .allow_scroll(false)
}

/// A value as a label shows it: integers whole, others to 4 significant digits.
/// A number with about four significant digits (scientific below 10⁻³ and from 10⁶).
pub fn num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e6) {
        format!("{v:.3e}")
    } else {
        let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.digits$}")
    }
}

/// Where a legend covers the least of a series over the window's positions: at the top, on
/// the side whose highest point is lower (the report picks its emptiest corner the same way).
pub fn quiet_top_corner(points: &[[f64; 2]]) -> egui_plot::Corner {
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[0]), b.max(p[0]))
        });
    let third = (hi - lo) / 3.0;
    let top = |keep: &dyn Fn(f64) -> bool| {
        points
            .iter()
            .filter(|p| keep(p[0]) && p[1].is_finite())
            .map(|p| p[1])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    if top(&|x| x <= lo + third) <= top(&|x| x >= hi - third) {
        egui_plot::Corner::LeftTop
    } else {
        egui_plot::Corner::RightTop
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egui_plot::PlotPoint;

    #[test]
    fn a_hovered_point_says_its_series_and_both_quantities() {
        let f = hover("position t", "mean |B_t|");
        let near = HoverPosition::NearDataPoint {
            plot_name: "plain PPO",
            position: PlotPoint::new(12.0, 0.042137),
            index: 3,
        };
        assert_eq!(
            f(&near).unwrap(),
            "plain PPO\nposition t = 12\nmean |B_t| = 0.04214"
        );
        let away = HoverPosition::Elsewhere {
            position: PlotPoint::new(2.5, 1234.5678),
        };
        assert_eq!(f(&away).unwrap(), "position t = 2.500\nmean |B_t| = 1235");
        assert_eq!(num(3.0e-5), "3.000e-5");
        assert_eq!(num(-0.5), "-0.5000");
    }

    #[test]
    fn the_legend_goes_to_the_top_corner_above_the_lower_end() {
        let rising: Vec<[f64; 2]> = (0..32)
            .map(|t| [t as f64, (t as f64 / 8.0).exp()])
            .collect();
        let falling: Vec<[f64; 2]> = rising.iter().map(|p| [31.0 - p[0], p[1]]).collect();
        assert_eq!(quiet_top_corner(&rising), egui_plot::Corner::LeftTop);
        assert_eq!(quiet_top_corner(&falling), egui_plot::Corner::RightTop);
    }
}
