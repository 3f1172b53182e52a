//! Cell 5: learning curves (bounded history, older points thinned).

use super::{Cell, CellCtx};
use crate::app::live::CURVES;
use crate::app::plot_style::{BLUE, hover};
use egui_plot::{Line, Plot, PlotPoints};

pub struct LearningCell;

const TEXT: &str = "Episode returns and the update's statistics over environment steps: policy and value loss, entropy, approximate KL, clip fraction, explained variance and throughput.";

impl Cell for LearningCell {
    fn id(&self) -> &'static str {
        "learning"
    }
    fn title(&self) -> &'static str {
        "5 · Learning"
    }
    fn explanation(&self) -> &'static str {
        TEXT
    }

    fn ui(&mut self, ui: &mut egui::Ui, cx: &mut CellCtx) {
        let live = cx.live;
        ui.label(format!(
            "{} steps · {} episodes · mean return (last 20): {}",
            live.global_step,
            live.episodes,
            live.mean_return_last20()
                .map(|r| format!("{r:.1}"))
                .unwrap_or_else(|| "–".into())
        ));
        let w = ((ui.available_width() - 16.0) / 2.0).max(160.0);
        egui::Grid::new("learning_grid")
            .num_columns(2)
            .show(ui, |ui| {
                for (i, name) in CURVES.iter().enumerate() {
                    let s = &live.curves[name];
                    ui.vertical(|ui| {
                        ui.small(format!(
                            "{name}: {}",
                            s.last()
                                .map(|v| format!("{v:.4}"))
                                .unwrap_or_else(|| "–".into())
                        ));
                        Plot::new(("learning", i))
                            .width(w)
                            .height(110.0)
                            .allow_scroll(false)
                            .show_axes([false, true])
                            .label_formatter(hover("env step", name))
                            .show(ui, |p| {
                                p.line(
                                    Line::new(*name, PlotPoints::from(s.points.clone()))
                                        .color(BLUE)
                                        .width(1.5),
                                );
                            });
                    });
                    if i % 2 == 1 {
                        ui.end_row();
                    }
                }
            });
    }
}
