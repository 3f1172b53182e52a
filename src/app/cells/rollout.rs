//! Cell 6: the current state of env 0, drawn (CartPole/Pendulum/MountainCar/chain in 2-D,
//! MuJoCo bodies projected on the x–z plane), with a button that opens the live stream in
//! Rerun.

use super::{Cell, CellCtx};
use crate::app::Request;
use crate::env::{RenderState, Shape2D};
use egui::{Color32, Pos2, Rect, Stroke, Vec2};

pub struct RolloutCell;

#[cfg(not(target_arch = "wasm32"))]
const TEXT: &str = "Env 0 as it trains. The full 3-D scene, every advantage and bias series and the learning curves stream to the Rerun viewer with “Open in Rerun”; “Record” writes them to an .rrd file.";
#[cfg(target_arch = "wasm32")]
const TEXT: &str = "Env 0 as it trains. The page records every advantage and bias series, the learning curves and these drawings; “Download .rrd” saves the recording of this run so far (a restart begins a new one), which opens in the Rerun viewer (0.36).";

impl Cell for RolloutCell {
    fn id(&self) -> &'static str {
        "rollout"
    }
    fn title(&self) -> &'static str {
        "6 · Rollout view"
    }
    fn explanation(&self) -> &'static str {
        TEXT
    }

    fn ui(&mut self, ui: &mut egui::Ui, cx: &mut CellCtx) {
        ui.horizontal_wrapped(|ui| {
            #[cfg(not(target_arch = "wasm32"))]
            {
                if ui.button("Open in Rerun").clicked() {
                    cx.requests.push(Request::OpenRerun);
                }
                if ui.button("Record to .rrd").clicked() {
                    cx.requests.push(Request::ToggleRecord);
                }
            }
            #[cfg(target_arch = "wasm32")]
            {
                if ui
                    .button("Download .rrd")
                    .on_hover_text("everything this run logged, as a Rerun 0.36 recording")
                    .clicked()
                {
                    cx.requests.push(Request::DownloadRrd);
                }
            }
        });
        let (rect, _) = ui.allocate_exact_size(
            Vec2::new(ui.available_width().min(520.0), 220.0),
            egui::Sense::hover(),
        );
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 4.0, ui.visuals().extreme_bg_color);
        match &cx.live.last_frame {
            None => {
                painter.text(
                    rect.center(),
                    egui::Align2::CENTER_CENTER,
                    "waiting for frames…",
                    egui::FontId::proportional(14.0),
                    ui.visuals().text_color(),
                );
            }
            Some(s) => draw(&painter, rect, s),
        }
    }
}

/// Draws a [`Scene2D`] into `rect`: its bounds fitted with one scale (aspect kept), y up.
fn draw(painter: &egui::Painter, rect: Rect, s: &RenderState) {
    let scene = s.shapes();
    let ink = Color32::from_rgb(200, 200, 210);
    let rgb = |c: Option<[u8; 3]>| c.map_or(ink, |[r, g, b]| Color32::from_rgb(r, g, b));
    let [lo, hi] = scene.bounds;
    let inner = rect.shrink(10.0);
    let scale = (inner.width() as f64 / (hi[0] - lo[0]).max(1e-9))
        .min(inner.height() as f64 / (hi[1] - lo[1]).max(1e-9));
    let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let p = |q: [f64; 2]| {
        inner.center()
            + Vec2::new(
                ((q[0] - mid[0]) * scale) as f32,
                (-(q[1] - mid[1]) * scale) as f32,
            )
    };
    let px = |w: f64| ((w * scale) as f32).max(1.0);
    for shape in &scene.shapes {
        match shape {
            Shape2D::Line {
                points,
                width,
                color,
                ..
            } => {
                let pts: Vec<Pos2> = points.iter().map(|q| p(*q)).collect();
                let w = if *width > 0.0 { px(*width) } else { 2.0 };
                painter.add(egui::Shape::line(pts, Stroke::new(w, rgb(*color))));
            }
            Shape2D::Box {
                center,
                size,
                color,
                ..
            } => {
                let r = Rect::from_center_size(p(*center), Vec2::new(px(size[0]), px(size[1])));
                painter.rect_filled(r, 2.0, rgb(*color));
            }
            Shape2D::Points {
                points,
                radius,
                colors,
                ring,
                ..
            } => {
                for (k, q) in points.iter().enumerate() {
                    let c = rgb(colors.get(k).or(colors.last()).copied());
                    if *ring {
                        painter.circle_stroke(p(*q), px(*radius), Stroke::new(3.0, c));
                    } else {
                        painter.circle_filled(p(*q), px(*radius), c);
                    }
                }
            }
        }
    }
    if let Some(text) = &scene.caption {
        painter.text(
            rect.left_top() + Vec2::new(8.0, 8.0),
            egui::Align2::LEFT_TOP,
            text,
            egui::FontId::monospace(12.0),
            ink,
        );
    }
}
