//! One 2-D drawing of every environment, in world units (x right, y up), that both the
//! app's rollout cell and the Rerun sink render: a new environment is drawn in one place,
//! [`RenderState::shapes`]. (MuJoCo bodies are 3-D in Rerun; their 2-D scene is the side view.)

use super::{GeomKind, RenderState};

/// An RGB colour; `None` in a shape means the renderer's default ink.
pub type Rgb = [u8; 3];

pub const ACCENT: Rgb = [230, 140, 50];
pub const GOAL: Rgb = [44, 160, 44];
pub const CART: Rgb = [90, 120, 200];
pub const CELL: Rgb = [90, 90, 90];

/// One named element of a scene (the name becomes the entity `/rollout/<name>` in Rerun).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape2D {
    /// A polyline; `width` in world units (0: a hairline).
    Line {
        name: String,
        points: Vec<[f64; 2]>,
        width: f64,
        color: Option<Rgb>,
    },
    /// An axis-aligned filled box.
    Box {
        name: String,
        center: [f64; 2],
        size: [f64; 2],
        color: Option<Rgb>,
    },
    /// Filled discs, one colour each; `ring`: drawn as an outline.
    Points {
        name: String,
        points: Vec<[f64; 2]>,
        radius: f64,
        colors: Vec<Rgb>,
        ring: bool,
    },
}

/// What to draw, and the part of the world to show.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene2D {
    pub shapes: Vec<Shape2D>,
    /// `[min, max]` corners of the region to show.
    pub bounds: [[f64; 2]; 2],
    /// A caption (e.g. Pendulum's torque).
    pub caption: Option<String>,
}

fn line(name: &str, points: Vec<[f64; 2]>, width: f64, color: Option<Rgb>) -> Shape2D {
    Shape2D::Line {
        name: name.into(),
        points,
        width,
        color,
    }
}

fn points(name: &str, points: Vec<[f64; 2]>, radius: f64, colors: Vec<Rgb>) -> Shape2D {
    Shape2D::Points {
        name: name.into(),
        points,
        radius,
        colors,
        ring: false,
    }
}

/// The agent's units (blue), the opponent's (red), resources (green).
pub const PLAYER: [Rgb; 3] = [[150, 150, 150], [60, 110, 220], [220, 60, 60]];
pub const RESOURCE: Rgb = [60, 170, 80];
const UNIT_NAMES: [&str; 8] = [
    "empty", "resource", "base", "barracks", "worker", "light", "heavy", "ranged",
];

/// A microRTS board: cell (column c, row r from the top) centred at (c + ½, H − r − ½).
/// Buildings are squares, units discs sized by type, each hit point a ring step; entities
/// `board/<owner>/<kind>` so a viewer can hide one side.
fn board_scene(width: usize, height: usize, cells: &[[u8; 4]]) -> Scene2D {
    let (w, h) = (width as f64, height as f64);
    let mut shapes = Vec::new();
    for c in 0..=width {
        let x = c as f64;
        shapes.push(line(
            &format!("board/grid/v{c}"),
            vec![[x, 0.0], [x, h]],
            0.0,
            Some(CELL),
        ));
    }
    for r in 0..=height {
        let y = r as f64;
        shapes.push(line(
            &format!("board/grid/h{r}"),
            vec![[0.0, y], [w, y]],
            0.0,
            Some(CELL),
        ));
    }
    let center = |i: usize| [(i % width) as f64 + 0.5, h - (i / width) as f64 - 0.5];
    let mut counts = [[0usize; 8]; 3];
    // Discs per (owner, kind), so each group is one entity.
    let mut groups: std::collections::BTreeMap<(u8, u8), Vec<[f64; 2]>> = Default::default();
    let mut pips = Vec::new();
    for (i, &[owner, kind, hp, res]) in cells.iter().enumerate() {
        let (o, k) = (owner.min(2), kind.min(7));
        counts[o as usize][k as usize] += 1;
        if k >= 2 {
            // Hit points: one pip each along the cell's bottom edge (4 = 4 or more).
            let [x, y] = center(i);
            pips.extend((0..hp.min(4)).map(|j| [x - 0.3 + 0.2 * j as f64, y - 0.4]));
        }
        match k {
            0 => {}
            1..=3 => {
                let side = match k {
                    1 => 0.3 + 0.12 * res as f64,
                    2 => 0.9,
                    _ => 0.7,
                };
                let name = if k == 1 {
                    format!("board/resource/{i}")
                } else {
                    format!(
                        "board/{}/{}/{i}",
                        ["none", "agent", "opponent"][o as usize],
                        UNIT_NAMES[k as usize]
                    )
                };
                shapes.push(Shape2D::Box {
                    name,
                    center: center(i),
                    size: [side, side],
                    color: Some(if k == 1 { RESOURCE } else { PLAYER[o as usize] }),
                });
            }
            _ => groups.entry((o, k)).or_default().push(center(i)),
        }
    }
    for ((o, k), pts) in groups {
        let radius = match k {
            4 => 0.22,
            5 => 0.3,
            6 => 0.4,
            _ => 0.3,
        };
        let n = pts.len();
        shapes.push(Shape2D::Points {
            name: format!(
                "board/{}/{}",
                ["none", "agent", "opponent"][o as usize],
                UNIT_NAMES[k as usize]
            ),
            points: pts,
            radius,
            colors: vec![PLAYER[o as usize]; n],
            ring: k == 7,
        });
    }
    if !pips.is_empty() {
        let n = pips.len();
        shapes.push(Shape2D::Points {
            name: "board/hit_points".into(),
            points: pips,
            radius: 0.06,
            colors: vec![[240, 240, 240]; n],
            ring: false,
        });
    }
    // Only what a side has, so the caption stays short enough to sit above the board.
    let side = |o: usize| {
        let c = &counts[o];
        let parts: Vec<String> = (2..8)
            .filter(|&k| c[k] > 0)
            .map(|k| format!("{} {}", c[k], UNIT_NAMES[k]))
            .collect();
        if parts.is_empty() {
            "nothing".to_string()
        } else {
            parts.join(", ")
        }
    };
    Scene2D {
        shapes,
        // Room above the board for the caption's three lines.
        bounds: [[-0.5, -0.5], [w + 0.5, h + 0.4 + 0.2 * h.max(8.0)]],
        caption: Some(format!(
            "agent (blue): {}\nopponent (red): {}\nresources (green): {} piles",
            side(1),
            side(2),
            counts[0][1]
        )),
    }
}

impl RenderState {
    /// The state as a 2-D scene in world units.
    pub fn shapes(&self) -> Scene2D {
        match self {
            RenderState::CartPole { x, theta, x_limit } => Scene2D {
                shapes: vec![
                    line("track", vec![[-x_limit, 0.0], [*x_limit, 0.0]], 0.0, None),
                    Shape2D::Box {
                        name: "cart".into(),
                        center: [*x, 0.0],
                        size: [0.5, 0.3],
                        color: Some(CART),
                    },
                    line(
                        "pole",
                        vec![[*x, 0.0], [x + theta.sin(), theta.cos()]],
                        0.08,
                        Some(ACCENT),
                    ),
                ],
                bounds: [[-x_limit - 0.5, -0.4], [x_limit + 0.5, 1.2]],
                caption: None,
            },
            RenderState::Pendulum { theta, torque } => Scene2D {
                shapes: vec![
                    line(
                        "pendulum",
                        vec![[0.0, 0.0], [theta.sin(), theta.cos()]],
                        0.1,
                        Some(ACCENT),
                    ),
                    points("pivot", vec![[0.0, 0.0]], 0.05, vec![[200, 200, 210]]),
                ],
                bounds: [[-1.25, -1.25], [1.25, 1.25]],
                caption: torque.map(|u| format!("torque {u:+.2}")),
            },
            RenderState::MountainCar {
                position,
                min,
                max,
                goal,
            } => {
                let h = RenderState::mountain_car_height;
                let hill = RenderState::mountain_car_hill(*min, *max, 80)
                    .map(|(x, y)| [x, y])
                    .collect();
                Scene2D {
                    shapes: vec![
                        line("hill", hill, 0.0, None),
                        points("goal", vec![[*goal, h(*goal)]], 0.03, vec![GOAL]),
                        points("car", vec![[*position, h(*position)]], 0.05, vec![ACCENT]),
                    ],
                    bounds: [[*min, 0.0], [*max, 1.1]],
                    caption: None,
                }
            }
            RenderState::Chain { position, len } => {
                let cells = (0..*len).map(|i| [i as f64, 0.0]).collect();
                let colors = (0..*len)
                    .map(|i| if i + 1 == *len { GOAL } else { CELL })
                    .collect();
                Scene2D {
                    shapes: vec![
                        points("cells", cells, 0.35, colors),
                        Shape2D::Points {
                            name: "agent".into(),
                            points: vec![[*position as f64, 0.0]],
                            radius: 0.5,
                            colors: vec![ACCENT],
                            ring: true,
                        },
                    ],
                    bounds: [[-1.0, -1.0], [*len as f64, 1.0]],
                    caption: None,
                }
            }
            RenderState::Board {
                width,
                height,
                cells,
            } => board_scene(*width, *height, cells),
            RenderState::Bodies(geoms) => {
                // Side view (x right, z up), following the first body's x.
                let follow = geoms
                    .iter()
                    .find(|g| g.body == 1)
                    .map(|g| g.pos[0])
                    .unwrap_or(0.0);
                let mut shapes = vec![line(
                    "floor",
                    vec![[follow - 3.0, 0.0], [follow + 3.0, 0.0]],
                    0.0,
                    None,
                )];
                for (i, g) in geoms.iter().enumerate() {
                    let c = g.rgba_u8();
                    let color = [c[0], c[1], c[2]];
                    let name = format!("side/{i}");
                    let [w, x, y, z] = g.quat;
                    // The geom's local z axis in world coordinates (third column of R).
                    let axis = [
                        2.0 * (x * z + w * y),
                        2.0 * (y * z - w * x),
                        1.0 - 2.0 * (x * x + y * y),
                    ];
                    let (px, pz) = (g.pos[0], g.pos[2]);
                    match g.kind {
                        GeomKind::Capsule | GeomKind::Cylinder => {
                            let h = g.size[1];
                            shapes.push(line(
                                &name,
                                vec![
                                    [px - h * axis[0], pz - h * axis[2]],
                                    [px + h * axis[0], pz + h * axis[2]],
                                ],
                                2.0 * g.size[0],
                                Some(color),
                            ));
                        }
                        GeomKind::Sphere | GeomKind::Ellipsoid => {
                            shapes.push(points(&name, vec![[px, pz]], g.size[0], vec![color]));
                        }
                        GeomKind::Box => shapes.push(Shape2D::Box {
                            name,
                            center: [px, pz],
                            size: [2.0 * g.size[0], 2.0 * g.size[2]],
                            color: Some(color),
                        }),
                        GeomKind::Plane | GeomKind::Other => {}
                    }
                }
                Scene2D {
                    shapes,
                    bounds: [[follow - 1.5, -0.1], [follow + 1.5, 2.4]],
                    caption: None,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_classic_scene_has_named_shapes_inside_its_bounds() {
        let states = [
            RenderState::CartPole {
                x: 1.0,
                theta: 0.1,
                x_limit: 2.4,
            },
            RenderState::Pendulum {
                theta: 3.0,
                torque: Some(1.5),
            },
            RenderState::MountainCar {
                position: -0.5,
                min: -1.2,
                max: 0.6,
                goal: 0.45,
            },
            RenderState::Chain {
                position: 3,
                len: 40,
            },
            board_3x2(),
        ];
        for s in states {
            let sc = s.shapes();
            assert!(!sc.shapes.is_empty());
            let [lo, hi] = sc.bounds;
            let inside = |p: &[f64; 2]| {
                p[0] >= lo[0] - 1e-9 && p[0] <= hi[0] + 1e-9 && p[1] >= lo[1] && p[1] <= hi[1]
            };
            for sh in &sc.shapes {
                match sh {
                    Shape2D::Line { points, .. } | Shape2D::Points { points, .. } => {
                        assert!(
                            points.iter().all(inside),
                            "{s:?}: {sh:?} leaves {:?}",
                            sc.bounds
                        )
                    }
                    Shape2D::Box { center, .. } => assert!(inside(center)),
                }
            }
        }
        // The cart is where the state says, the pole tip one unit away at angle θ.
        let sc = RenderState::CartPole {
            x: 1.0,
            theta: 0.0,
            x_limit: 2.4,
        }
        .shapes();
        assert!(sc.shapes.iter().any(|s| matches!(s,
            Shape2D::Line { name, points, .. } if name == "pole" && points[1] == [1.0, 1.0])));
    }

    /// A 3×2 board: agent base (4 hp) top left, a resource pile, an opponent worker (1 hp)
    /// bottom right, two agent workers.
    fn board_3x2() -> RenderState {
        RenderState::Board {
            width: 3,
            height: 2,
            cells: vec![
                [1, 2, 4, 0],
                [0, 1, 0, 3],
                [1, 4, 1, 0],
                [1, 4, 1, 0],
                [0, 0, 0, 0],
                [2, 4, 1, 0],
            ],
        }
    }

    #[test]
    fn a_board_puts_each_unit_in_its_cell_by_owner() {
        let sc = board_3x2().shapes();
        let boxes: Vec<(&str, [f64; 2])> = sc
            .shapes
            .iter()
            .filter_map(|s| match s {
                Shape2D::Box { name, center, .. } => Some((name.as_str(), *center)),
                _ => None,
            })
            .collect();
        // Row 0 is the top row: y = H − ½.
        assert_eq!(
            boxes,
            [
                ("board/agent/base/0", [0.5, 1.5]),
                ("board/resource/1", [1.5, 1.5])
            ]
        );
        let points = |n: &str| {
            sc.shapes.iter().find_map(|s| match s {
                Shape2D::Points {
                    name,
                    points,
                    colors,
                    ..
                } if name == n => Some((points.clone(), colors[0])),
                _ => None,
            })
        };
        assert_eq!(
            points("board/agent/worker"),
            Some((vec![[2.5, 1.5], [0.5, 0.5]], PLAYER[1]))
        );
        assert_eq!(
            points("board/opponent/worker"),
            Some((vec![[2.5, 0.5]], PLAYER[2]))
        );
        // 4 + 1 + 1 + 1 hit points.
        assert_eq!(points("board/hit_points").map(|p| p.0.len()), Some(7));
        let cap = sc.caption.unwrap();
        assert!(cap.contains("agent (blue): 1 base, 2 worker\n"), "{cap}");
        assert!(cap.contains("opponent (red): 1 worker\n"), "{cap}");
        assert!(cap.contains("resources (green): 1 piles"), "{cap}");
    }
}
