//! The rollout scene in Rerun: env 0's 2-D scene (`/rollout/<shape>`) and MuJoCo's bodies
//! (`/rollout/bodies/`, one `Transform3D` each).

use super::rerun_sink::RerunLogger;
use crate::env::{RenderState, Scene2D, Shape2D};
use re_sdk_types::archetypes as ar;
use re_sdk_types::components::FillMode;
use re_sdk_types::datatypes::Quaternion;

impl RerunLogger {
    fn log_bodies(&mut self, geoms: &[crate::env::GeomPose]) {
        use crate::env::GeomKind;
        let path = |g: &crate::env::GeomPose, i: usize| {
            let name: String = g
                .name
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '_' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            format!("/rollout/bodies/{i:02}_{name}")
        };
        if !self.shapes_logged {
            self.shapes_logged = true;
            for (i, g) in geoms.iter().enumerate() {
                let color = g.rgba_u8();
                let [a, b, h] = g.size.map(|x| x as f32);
                let p = path(g, i);
                match g.kind {
                    GeomKind::Capsule => self.rec().log_static(
                        &p,
                        &ar::Capsules3D::from_lengths_and_radii([2.0 * b], [a])
                            .with_translations([[0.0, 0.0, -b]])
                            .with_colors([color]),
                    ),
                    GeomKind::Cylinder => self.rec().log_static(
                        &p,
                        &ar::Cylinders3D::from_lengths_and_radii([2.0 * b], [a])
                            .with_colors([color]),
                    ),
                    GeomKind::Sphere => self.rec().log_static(
                        &p,
                        &ar::Ellipsoids3D::from_radii([a])
                            .with_fill_mode(FillMode::Solid)
                            .with_colors([color]),
                    ),
                    GeomKind::Ellipsoid => self.rec().log_static(
                        &p,
                        &ar::Ellipsoids3D::from_half_sizes([[a, b, h]])
                            .with_fill_mode(FillMode::Solid)
                            .with_colors([color]),
                    ),
                    GeomKind::Box => self.rec().log_static(
                        &p,
                        &ar::Boxes3D::from_half_sizes([[a, b, h]])
                            .with_fill_mode(FillMode::Solid)
                            .with_colors([color]),
                    ),
                    GeomKind::Plane => {
                        // size 0 means an infinite plane in MuJoCo: draw 10 m.
                        let half = |x: f32| if x > 0.0 { x } else { 10.0 };
                        self.rec().log_static(
                            &p,
                            &ar::Boxes3D::from_half_sizes([[half(a), half(b), 0.001]])
                                .with_colors([[90u8, 110, 130, 255]]),
                        )
                    }
                    GeomKind::Other => {}
                }
            }
        }
        for (i, g) in geoms.iter().enumerate() {
            let [w, x, y, z] = g.quat.map(|v| v as f32);
            self.rec().log(
                &path(g, i),
                &ar::Transform3D::from_translation_rotation(
                    g.pos.map(|v| v as f32),
                    Quaternion::from_xyzw([x, y, z, w]),
                ),
            );
        }
    }

    pub(super) fn log_frame(&mut self, s: &RenderState) {
        match s {
            RenderState::Bodies(geoms) => self.log_bodies(geoms),
            other => self.log_scene(&other.shapes()),
        }
    }

    /// A 2-D scene (the same one the app draws), each shape at `/rollout/<name>`.
    fn log_scene(&mut self, scene: &Scene2D) {
        let f = |q: &[f64; 2]| [q[0] as f32, q[1] as f32];
        for shape in &scene.shapes {
            match shape {
                Shape2D::Line {
                    name,
                    points,
                    width,
                    color,
                } => {
                    let mut a = ar::LineStrips2D::new([points.iter().map(f).collect::<Vec<_>>()]);
                    if *width > 0.0 {
                        a = a.with_radii([(*width / 2.0) as f32]);
                    }
                    if let Some(c) = color {
                        a = a.with_colors([*c]);
                    }
                    self.rec().log(&format!("/rollout/{name}"), &a);
                }
                Shape2D::Box {
                    name,
                    center,
                    size,
                    color,
                } => {
                    let mut a = ar::Boxes2D::from_centers_and_sizes(
                        [(center[0] as f32, center[1] as f32)],
                        [(size[0] as f32, size[1] as f32)],
                    );
                    if let Some(c) = color {
                        a = a.with_colors([*c]);
                    }
                    self.rec().log(&format!("/rollout/{name}"), &a);
                }
                Shape2D::Points {
                    name,
                    points,
                    radius,
                    colors,
                    ..
                } => {
                    let a = ar::Points2D::new(points.iter().map(|q| (q[0] as f32, q[1] as f32)))
                        .with_radii([*radius as f32])
                        .with_colors(colors.iter().copied());
                    self.rec().log(&format!("/rollout/{name}"), &a);
                }
            }
        }
    }
}
