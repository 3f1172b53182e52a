//! Geometry of a 3-D scene (MuJoCo bodies), for drawing rollouts without MuJoCo.

use serde::{Deserialize, Serialize};

/// MuJoCo geometry type of a [`GeomPose`] (MuJoCo's `mjtGeom`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum GeomKind {
    Plane,
    Sphere,
    Capsule,
    Ellipsoid,
    Cylinder,
    Box,
    Other,
}

/// One geom in world coordinates, for drawing: MuJoCo's `size` conventions (sphere: radius;
/// capsule/cylinder: radius, half-length along local z; box/ellipsoid: half-extents; plane:
/// half-sizes in x, y).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeomPose {
    pub name: String,
    pub body: usize,
    pub kind: GeomKind,
    pub size: [f64; 3],
    pub pos: [f64; 3],
    /// Orientation as a unit quaternion (w, x, y, z), MuJoCo's order.
    pub quat: [f64; 4],
    pub rgba: [f32; 4],
}

impl GeomPose {
    /// The colour as 8-bit RGBA, for drawing.
    pub fn rgba_u8(&self) -> [u8; 4] {
        self.rgba.map(|x| (x.clamp(0.0, 1.0) * 255.0) as u8)
    }
}
