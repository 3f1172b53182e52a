//! Cell 6: the current state of env 0, drawn (CartPole/Pendulum/MountainCar/chain in 2-D,
//! MuJoCo bodies projected on the x–z plane), with a button that opens the live stream in
//! Rerun.

use super::{Cell, CellCtx};
use crate::app::Request;
use crate::env::{GeomKind, RenderState};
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
        ui.horizontal(|ui| {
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

/// Maps world (x right, y up) into `rect` with `scale` pixels per unit, origin at `origin`.
struct View {
    origin: Pos2,
    scale: f32,
}

impl View {
    fn p(&self, x: f64, y: f64) -> Pos2 {
        Pos2::new(
            self.origin.x + self.scale * x as f32,
            self.origin.y - self.scale * y as f32,
        )
    }
}

fn draw(painter: &egui::Painter, rect: Rect, s: &RenderState) {
    let ink = Stroke::new(2.0, Color32::from_rgb(200, 200, 210));
    let accent = Color32::from_rgb(230, 140, 50);
    match s {
        RenderState::CartPole { x, theta, x_limit } => {
            let v = View {
                origin: Pos2::new(rect.center().x, rect.bottom() - 50.0),
                scale: rect.width() / (2.0 * *x_limit as f32 + 1.0),
            };
            painter.line_segment([v.p(-x_limit, 0.0), v.p(*x_limit, 0.0)], ink);
            let c = v.p(*x, 0.0);
            painter.rect_filled(
                Rect::from_center_size(c, Vec2::new(0.5 * v.scale, 0.3 * v.scale)),
                2.0,
                Color32::from_rgb(90, 120, 200),
            );
            let tip = v.p(x + theta.sin(), theta.cos());
            painter.line_segment([c, tip], Stroke::new(5.0, accent));
        }
        RenderState::Pendulum { theta, torque } => {
            let v = View {
                origin: rect.center(),
                scale: rect.height() * 0.4,
            };
            let tip = v.p(theta.sin(), theta.cos());
            painter.line_segment([v.p(0.0, 0.0), tip], Stroke::new(6.0, accent));
            painter.circle_filled(v.p(0.0, 0.0), 4.0, ink.color);
            if let Some(u) = torque {
                painter.text(
                    rect.left_top() + Vec2::new(8.0, 8.0),
                    egui::Align2::LEFT_TOP,
                    format!("torque {u:+.2}"),
                    egui::FontId::monospace(12.0),
                    ink.color,
                );
            }
        }
        RenderState::MountainCar {
            position,
            min,
            max,
            goal,
        } => {
            let v = View {
                origin: Pos2::new(
                    rect.left() + 10.0 - (*min as f32) * (rect.width() - 20.0) / (max - min) as f32,
                    rect.bottom() - 10.0,
                ),
                scale: (rect.width() - 20.0) / (max - min) as f32,
            };
            let h = RenderState::mountain_car_height;
            let pts: Vec<Pos2> = RenderState::mountain_car_hill(*min, *max, 80)
                .map(|(x, y)| v.p(x, y * 0.8))
                .collect();
            painter.add(egui::Shape::line(pts, ink));
            painter.circle_filled(v.p(*goal, h(*goal) * 0.8), 5.0, Color32::GREEN);
            painter.circle_filled(v.p(*position, h(*position) * 0.8), 7.0, accent);
        }
        RenderState::Chain { position, len } => {
            let step = (rect.width() - 20.0) / (*len).max(1) as f32;
            for i in 0..*len {
                let c = Pos2::new(
                    rect.left() + 10.0 + step * (i as f32 + 0.5),
                    rect.center().y,
                );
                let color = if i + 1 == *len {
                    Color32::GREEN
                } else {
                    Color32::from_gray(90)
                };
                painter.circle_filled(c, (step * 0.35).min(8.0), color);
                if i == *position {
                    painter.circle_stroke(c, (step * 0.5).min(11.0), Stroke::new(3.0, accent));
                }
            }
        }
        RenderState::Bodies(geoms) => {
            // Side view (x right, z up), following the first body's x.
            let follow = geoms
                .iter()
                .find(|g| g.body == 1)
                .map(|g| g.pos[0])
                .unwrap_or(0.0);
            let v = View {
                origin: Pos2::new(
                    rect.center().x - (follow as f32) * rect.height() / 2.5,
                    rect.bottom() - 20.0,
                ),
                scale: rect.height() / 2.5,
            };
            painter.line_segment(
                [
                    Pos2::new(rect.left(), v.p(0.0, 0.0).y),
                    Pos2::new(rect.right(), v.p(0.0, 0.0).y),
                ],
                ink,
            );
            for g in geoms {
                let c = g.rgba_u8();
                let color = Color32::from_rgb(c[0], c[1], c[2]);
                let [w, x, y, z] = g.quat;
                // The geom's local z axis in world coordinates (third column of R).
                let axis = [
                    2.0 * (x * z + w * y),
                    2.0 * (y * z - w * x),
                    1.0 - 2.0 * (x * x + y * y),
                ];
                match g.kind {
                    GeomKind::Capsule | GeomKind::Cylinder => {
                        let h = g.size[1];
                        let a = v.p(g.pos[0] - h * axis[0], g.pos[2] - h * axis[2]);
                        let b = v.p(g.pos[0] + h * axis[0], g.pos[2] + h * axis[2]);
                        painter.line_segment(
                            [a, b],
                            Stroke::new(2.0 * v.scale * g.size[0] as f32, color),
                        );
                    }
                    GeomKind::Sphere | GeomKind::Ellipsoid => {
                        painter.circle_filled(
                            v.p(g.pos[0], g.pos[2]),
                            v.scale * g.size[0] as f32,
                            color,
                        );
                    }
                    GeomKind::Box => {
                        painter.rect_filled(
                            Rect::from_center_size(
                                v.p(g.pos[0], g.pos[2]),
                                Vec2::new(
                                    2.0 * v.scale * g.size[0] as f32,
                                    2.0 * v.scale * g.size[2] as f32,
                                ),
                            ),
                            0.0,
                            color,
                        );
                    }
                    GeomKind::Plane | GeomKind::Other => {}
                }
            }
        }
    }
}
