//! Every geom's world pose, type and size: what the rollout scene draws (`/rollout/bodies/`).

use super::MujocoEnv;
use crate::env::{GeomKind, GeomPose};

impl MujocoEnv {
    /// World poses of every geom (for the rollout scene).
    pub fn geoms(&self) -> Vec<GeomPose> {
        let model = self.data.model();
        let types = model.geom_type();
        let sizes = model.geom_size();
        let bodies = model.geom_bodyid();
        let rgba = model.geom_rgba();
        let xpos = self.data.geom_xpos();
        let xmat = self.data.geom_xmat();
        (0..types.len())
            .map(|g| GeomPose {
                name: self.geom_names[g].clone(),
                body: bodies[g] as usize,
                kind: geom_kind(types[g] as i32),
                size: sizes[g],
                pos: xpos[g],
                quat: mat_to_quat(&xmat[g]),
                rgba: rgba[g],
            })
            .collect()
    }
}

fn geom_kind(t: i32) -> GeomKind {
    match t {
        0 => GeomKind::Plane,
        2 => GeomKind::Sphere,
        3 => GeomKind::Capsule,
        4 => GeomKind::Ellipsoid,
        5 => GeomKind::Cylinder,
        6 => GeomKind::Box,
        _ => GeomKind::Other,
    }
}

/// Rotation matrix (row-major, MuJoCo's `xmat`) to a unit quaternion (w, x, y, z).
fn mat_to_quat(m: &[f64; 9]) -> [f64; 4] {
    let (r00, r01, r02, r10, r11, r12, r20, r21, r22) =
        (m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]);
    let tr = r00 + r11 + r22;
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s]
    } else if r00 > r11 && r00 > r22 {
        let s = (1.0 + r00 - r11 - r22).sqrt() * 2.0;
        [(r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s]
    } else if r11 > r22 {
        let s = (1.0 + r11 - r00 - r22).sqrt() * 2.0;
        [(r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s]
    } else {
        let s = (1.0 + r22 - r00 - r11).sqrt() * 2.0;
        [(r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s]
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}
