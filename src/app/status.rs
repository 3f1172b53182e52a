//! The app's status bar (the run in one line, the frame timing, the projector's zoom and
//! theme) and the cell shown when training stopped with an error.

use super::PgaeApp;
use std::collections::VecDeque;
use web_time::Instant;

/// Frame-time statistics over the last 120 frames.
#[derive(Debug, Default)]
pub struct FrameStats {
    ui_ms: VecDeque<f64>,
    starts: VecDeque<Instant>,
}

impl FrameStats {
    pub(super) fn push(&mut self, start: Instant, ui_ms: f64) {
        self.ui_ms.push_back(ui_ms);
        self.starts.push_back(start);
        while self.ui_ms.len() > 120 {
            self.ui_ms.pop_front();
            self.starts.pop_front();
        }
    }
    /// Mean CPU time of the app's `ui` per frame, in ms.
    pub fn mean_ui_ms(&self) -> f64 {
        if self.ui_ms.is_empty() {
            0.0
        } else {
            self.ui_ms.iter().sum::<f64>() / self.ui_ms.len() as f64
        }
    }
    /// Frames per second over the window.
    pub fn fps(&self) -> f64 {
        match (self.starts.front(), self.starts.back()) {
            (Some(a), Some(b)) if self.starts.len() > 1 => {
                (self.starts.len() - 1) as f64 / (*b - *a).as_secs_f64().max(1e-9)
            }
            _ => 0.0,
        }
    }
}

impl PgaeApp {
    pub(super) fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.strong("pgae");
            ui.label(format!(
                "{} · step {} · {} episodes · mean return {}",
                self.settings.env_id,
                self.live.global_step,
                self.live.episodes,
                self.live
                    .mean_return_last20()
                    .map(|r| format!("{r:.1}"))
                    .unwrap_or_else(|| "–".into())
            ));
            if let Some(m) = &self.live.last_metrics {
                ui.label(format!("{:.0} steps/s", m.sps));
            }
            if self.show_frame_timing {
                ui.label(format!(
                    "UI {:.1} ms/frame · {:.0} fps",
                    self.frames.mean_ui_ms(),
                    self.frames.fps()
                ));
            }
            #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
            if self.recorder.is_some() {
                ui.colored_label(egui::Color32::RED, "● recording");
            }
            #[cfg(all(feature = "rrd", target_arch = "wasm32"))]
            if let Some(m) = self.page_recording.as_ref().and_then(|r| r.memory()) {
                ui.small(format!(
                    "● recording in the page: {} rows, {:.1} MiB",
                    m.rows(),
                    m.approx_bytes() as f64 / (1u64 << 20) as f64
                ));
            }
            if let Some(n) = &self.notice {
                ui.small(n);
            }
            // For a projector: a light theme and a zoom that scales text and plots alike (also
            // Ctrl + / Ctrl − / Ctrl 0, egui's keyboard zoom).
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                let ctx = ui.ctx().clone();
                let zoom = ctx.zoom_factor();
                if ui
                    .small_button("A+")
                    .on_hover_text("larger (Ctrl +)")
                    .clicked()
                {
                    ctx.set_zoom_factor((zoom * 1.1).min(3.0));
                }
                ui.small(format!("{:.0} %", zoom * 100.0));
                if ui
                    .small_button("A−")
                    .on_hover_text("smaller (Ctrl −)")
                    .clicked()
                {
                    ctx.set_zoom_factor((zoom / 1.1).max(0.5));
                }
                if ui
                    .selectable_label(self.settings.light, "light")
                    .on_hover_text("a light theme (for a projector)")
                    .clicked()
                {
                    self.settings.light = !self.settings.light;
                }
            });
        });
        let theme = if self.settings.light {
            egui::Theme::Light
        } else {
            egui::Theme::Dark
        };
        if ui.ctx().theme() != theme {
            ui.ctx().set_theme(theme);
        }
    }

    /// Shown when the trainer stopped with an error or panicked: the message and a restart.
    pub(super) fn error_cell(&mut self, ui: &mut egui::Ui) {
        let msg = self.runner.error().or_else(|| self.live.failed.clone());
        if let Some(msg) = msg {
            egui::Frame::group(ui.style())
                .fill(ui.visuals().faint_bg_color)
                .show(ui, |ui| {
                    ui.colored_label(
                        ui.visuals().error_fg_color,
                        egui::RichText::new("Training stopped").heading(),
                    );
                    ui.label(&msg);
                    if ui.button("Restart training").clicked() {
                        self.restart();
                    }
                });
        }
    }
}
