//! Cell 3: the latest rollout of env 0: truncated vs full-episode GAE over t, with the
//! used/carried split.

use super::{Cell, CellCtx};
use crate::app::plot_style::{self as style, hover};
use egui_plot::{Legend, Line, Plot, PlotPoints, Points, Polygon, VLine};

pub struct AdvantagesCell;

const TEXT: &str = r"Env 0's latest window: the truncated advantage $\hat{A}_t^T$ that PPO computed for each step $t$ (blue line), and the full-episode advantage $\hat{A}_t^D$ (vermillion dots), which is known once the step's episode has ended (the dots appear as episodes finish). Shaded green: the samples the update trained on; the rest is carried into the next rollout.";

impl Cell for AdvantagesCell {
    fn id(&self) -> &'static str {
        "advantages"
    }
    fn title(&self) -> &'static str {
        "3 · Advantages of the latest rollout"
    }
    fn explanation(&self) -> &'static str {
        TEXT
    }

    fn ui(&mut self, ui: &mut egui::Ui, cx: &mut CellCtx) {
        let Some(r) = &cx.live.latest else {
            ui.label("waiting for the first rollout…");
            return;
        };
        let n = r.num_envs;
        let t_len = r.horizon;
        let used = r.used.first().copied().unwrap_or(0);
        let trunc: Vec<[f64; 2]> = (0..t_len)
            .filter_map(|t| r.advantage.get(t * n).map(|a| [t as f64, *a as f64]))
            .collect();
        let full: Vec<[f64; 2]> = (0..t_len)
            .filter_map(|t| {
                let step = r.step_index.get(t * n)?;
                cx.live
                    .full_by_step
                    .get(step)
                    .map(|a| [t as f64, *a as f64])
            })
            .collect();
        let (lo, hi) = trunc
            .iter()
            .chain(&full)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[1]), hi.max(p[1]))
            });
        ui.label(format!(
            "iteration {} · T = {t_len}, ε = {} · env 0 trained on {used} of {t_len} steps, carried {}",
            r.iteration,
            r.partial,
            t_len - used
        ));
        Plot::new("advantages_plot")
            .height(220.0)
            .legend(Legend::default())
            .x_axis_label("step t in the window")
            .y_axis_label("advantage")
            .label_formatter(hover("step t", "advantage"))
            .allow_scroll(false)
            .show(ui, |p| {
                if lo.is_finite() && used > 0 {
                    let pad = 0.05 * (hi - lo).max(1e-3);
                    p.polygon(
                        Polygon::new(
                            "used samples",
                            PlotPoints::from(vec![
                                [-0.5, lo - pad],
                                [used as f64 - 0.5, lo - pad],
                                [used as f64 - 0.5, hi + pad],
                                [-0.5, hi + pad],
                            ]),
                        )
                        .fill_color(style::GREEN.gamma_multiply(0.15))
                        .stroke(egui::Stroke::NONE),
                    );
                }
                p.line(
                    Line::new("truncated GAE Â^T", PlotPoints::from(trunc))
                        .color(style::BLUE)
                        .width(2.0),
                );
                p.points(
                    Points::new("full GAE Â^D", PlotPoints::from(full))
                        .color(style::VERMILLION)
                        .radius(2.5),
                );
                p.vline(VLine::new("used | carried", used as f64 - 0.5).color(style::PURPLE));
            });
    }
}
