//! Procedural articulated objects: stand-ins for the PartNet-Mobility faucets, drawer
//! cabinets and buckets that ManiSkill2 downloads at run time (not reachable here).
//!
//! Faucets: a fixed pillar with a spout and one revolute switch (a lever turning about the
//! vertical axis; bar, paddle, cross or knobbed shapes of varied size and range). Sizes follow
//! the 0.145–0.265 m scale range of `info_faucet_train.json`; density 8000 as in ManiSkill.

use std::fmt::Write;

use rand::Rng;

use super::math::{self, V3};
use crate::TaskRng;

/// Density of faucet parts (`turn_faucet.py`'s default).
pub const FAUCET_DENSITY: f64 = 8000.0;
/// Switch joint friction and damping (`turn_faucet.py`).
pub const SWITCH_FRICTION: f64 = 0.1;
pub const SWITCH_DAMPING: f64 = 2.0;
/// The switch sits this far above the pillar so no lever shape touches it at rest (a fixed
/// base is welded to the world, so MuJoCo does not filter its contacts with the switch).
const PIVOT_CLEARANCE: f64 = 0.02;
const PADDLE_HALF_HEIGHT: f64 = 0.014;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum LeverShape {
    /// A round bar.
    Bar,
    /// A flat vertical blade.
    Paddle,
    /// A bar with a shorter cross bar behind the hub.
    Cross,
    /// A thin bar ending in a ball.
    Knob,
}

/// A faucet in its own frame: z up, the robot on its −x side.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Faucet {
    pub pillar_radius: f64,
    pub pillar_height: f64,
    pub spout_length: f64,
    pub lever: LeverShape,
    pub lever_length: f64,
    /// Half thickness of the lever across its turning direction.
    pub lever_half_width: f64,
    /// Upper joint limit (rad); the lower one is 0.
    pub range_max: f64,
    /// +1: the lever starts along −y and turns about +z; −1: mirrored.
    pub side: f64,
}

impl Faucet {
    pub fn random(rng: &mut TaskRng) -> Self {
        let lever = match rng.gen_range(0..4) {
            0 => LeverShape::Bar,
            1 => LeverShape::Paddle,
            2 => LeverShape::Cross,
            _ => LeverShape::Knob,
        };
        Self {
            pillar_radius: rng.gen_range(0.018..0.028),
            pillar_height: rng.gen_range(0.08..0.16),
            spout_length: rng.gen_range(0.08..0.14),
            lever,
            lever_length: rng.gen_range(0.06..0.11),
            lever_half_width: rng.gen_range(0.006..0.011),
            range_max: rng.gen_range(0.35..0.5) * std::f64::consts::PI,
            side: if rng.gen_bool(0.5) { 1.0 } else { -1.0 },
        }
    }

    /// Height of the switch pivot (lever centre line) above the faucet origin.
    pub fn pivot_height(&self) -> f64 {
        self.pillar_height + PIVOT_CLEARANCE
    }

    /// Joint axis and the lever's direction at angle 0, in the faucet frame.
    pub fn axis(&self) -> V3 {
        [0.0, 0.0, self.side]
    }
    pub fn lever_direction(&self) -> V3 {
        [0.0, -self.side, 0.0]
    }

    /// Fixed base body (`faucet`) with the switch body `faucet_switch` and its hinge
    /// `faucet_switch_joint`; `pos`/`yaw` place the base.
    pub fn body_xml(&self, pos: V3, yaw: f64) -> String {
        let q = math::yaw_quat(yaw);
        let h = self.pillar_height;
        let d = self.lever_direction();
        let l = self.lever_length;
        let w = self.lever_half_width;
        let mut out = String::new();
        let _ = writeln!(
            out,
            r#"<body name="faucet" pos="{} {} {}" quat="{} {} {} {}">"#,
            pos[0], pos[1], pos[2], q[0], q[1], q[2], q[3]
        );
        let grey = r#"rgba="0.67 0.67 0.67 1""#;
        let _ = writeln!(
            out,
            r#"<geom name="faucet_plate" class="static" type="cylinder" size="0.045 0.006" pos="0 0 0.006" {grey}/>
<geom name="faucet_pillar" class="static" type="cylinder" size="{r} {hh}" pos="0 0 {hh}" {grey}/>
<geom name="faucet_spout" class="static" type="capsule" size="0.012" fromto="0 0 {sz} {sx} 0 {ez}" {grey}/>"#,
            r = self.pillar_radius,
            hh = h / 2.0,
            sz = h - 0.02,
            sx = self.spout_length,
            ez = h - 0.05,
        );
        let _ = writeln!(
            out,
            r#"<body name="faucet_switch" pos="0 0 {}">
<joint name="faucet_switch_joint" type="hinge" axis="{}" range="0 {}" damping="{SWITCH_DAMPING}" frictionloss="{SWITCH_FRICTION}" solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"/>
<geom name="faucet_hub" class="object" type="cylinder" size="0.018 0.012" density="{FAUCET_DENSITY}" {grey}/>"#,
            self.pivot_height(),
            f3(self.axis()),
            self.range_max
        );
        let tip = math::scale(d, l);
        let lever_geom = |name: &str, from: V3, to: V3, radius: f64| {
            format!(
                r#"<geom name="{name}" class="object" type="capsule" size="{radius}" fromto="{} {}" density="{FAUCET_DENSITY}" rgba="0.75 0.75 0.78 1"/>"#,
                f3(from),
                f3(to)
            )
        };
        match self.lever {
            LeverShape::Bar => out.push_str(&lever_geom("faucet_lever", [0.0; 3], tip, w)),
            LeverShape::Paddle => {
                let c = math::scale(d, l / 2.0);
                let _ = write!(
                    out,
                    r#"<geom name="faucet_lever" class="object" type="box" size="{w} {} {PADDLE_HALF_HEIGHT}" pos="{}" density="{FAUCET_DENSITY}" rgba="0.75 0.75 0.78 1"/>"#,
                    l / 2.0,
                    f3(c)
                );
            }
            LeverShape::Cross => {
                out.push_str(&lever_geom("faucet_lever", [0.0; 3], tip, w));
                out.push_str(&lever_geom(
                    "faucet_cross",
                    [-0.5 * l, 0.0, 0.0],
                    [0.5 * l, 0.0, 0.0],
                    w * 0.8,
                ));
            }
            LeverShape::Knob => {
                out.push_str(&lever_geom("faucet_lever", [0.0; 3], tip, w * 0.7));
                let _ = write!(
                    out,
                    r#"<geom name="faucet_knob" class="object" type="sphere" size="{}" pos="{}" density="{FAUCET_DENSITY}" rgba="0.75 0.75 0.78 1"/>"#,
                    w * 1.6,
                    f3(tip)
                );
            }
        }
        out.push_str("\n</body>\n</body>\n");
        out
    }

    /// Surface samples of the switch link in its body frame (reward distances).
    pub fn switch_points(&self) -> Vec<V3> {
        let d = self.lever_direction();
        let side = [1.0, 0.0, 0.0];
        let w = self.lever_half_width;
        let mut out = Vec::new();
        let along = |t: f64, out: &mut Vec<V3>, reach: f64, half_h: f64| {
            let c = math::scale(d, t);
            for s in [-1.0, 1.0] {
                out.push(math::add(c, math::scale(side, s * reach)));
                out.push(math::add(c, [0.0, 0.0, s * half_h]));
            }
        };
        for i in 0..=12 {
            let t = self.lever_length * i as f64 / 12.0;
            let half_h = if self.lever == LeverShape::Paddle {
                PADDLE_HALF_HEIGHT
            } else {
                w
            };
            along(t, &mut out, w, half_h);
        }
        if self.lever == LeverShape::Cross {
            for i in 0..=8 {
                let x = self.lever_length * (i as f64 / 8.0 - 0.5);
                out.push([x, 0.0, w]);
                out.push([x, 0.0, -w]);
            }
        }
        for k in 0..12 {
            let a = std::f64::consts::TAU * k as f64 / 12.0;
            out.push([0.018 * a.cos(), 0.018 * a.sin(), 0.012]);
            out.push([0.018 * a.cos(), 0.018 * a.sin(), -0.012]);
        }
        out
    }
}

fn f3(v: V3) -> String {
    format!("{} {} {}", v[0], v[1], v[2])
}

/// Panel thickness of the stand-in cabinets.
pub const PANEL: f64 = 0.015;
const CLEARANCE: f64 = 0.004;

/// A drawer cabinet in its own frame: bottom on z = 0, front face toward −x (the robot),
/// drawers stacked and sliding along −x, each with a bar handle on standoffs.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Cabinet {
    pub depth: f64,
    pub width: f64,
    pub height: f64,
    pub drawers: Vec<Drawer>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Drawer {
    /// Centre height of the drawer front.
    pub z: f64,
    pub half_height: f64,
    /// Travel (m) of the prismatic joint; the lower limit is 0.
    pub travel: f64,
    /// The handle bar is horizontal (along y) when true, vertical otherwise.
    pub horizontal: bool,
    pub handle_length: f64,
    pub handle_radius: f64,
    /// Distance of the bar's axis in front of the drawer face.
    pub handle_standoff: f64,
}

impl Cabinet {
    pub fn random(rng: &mut TaskRng) -> Self {
        let depth = rng.gen_range(0.35..0.5);
        let width = rng.gen_range(0.4..0.8);
        let height = rng.gen_range(0.3..0.8);
        let count = rng
            .gen_range(1..=3usize)
            .min(((height - 2.0 * PANEL) / 0.12) as usize)
            .max(1);
        let slot = (height - 2.0 * PANEL) / count as f64;
        let drawers = (0..count)
            .map(|k| {
                let half_height = slot / 2.0 - CLEARANCE;
                let horizontal = rng.gen_bool(0.6);
                let handle_length = if horizontal {
                    rng.gen_range(0.08..(0.3f64).min(width - 0.1))
                } else {
                    rng.gen_range(0.06..(0.2f64).min(2.0 * half_height - 0.03).max(0.061))
                };
                Drawer {
                    z: PANEL + slot * (k as f64 + 0.5),
                    half_height,
                    travel: rng.gen_range(0.6..0.85) * (depth - 2.0 * PANEL),
                    horizontal,
                    handle_length,
                    handle_radius: rng.gen_range(0.007..0.011),
                    handle_standoff: rng.gen_range(0.035..0.05),
                }
            })
            .collect();
        Self {
            depth,
            width,
            height,
            drawers,
        }
    }

    /// x of the carcass front.
    pub fn front_x(&self) -> f64 {
        -self.depth / 2.0
    }

    /// Bodies `cabinet` (fixed) and `drawer_k` (slide joints `drawer_k_joint`) and their
    /// contact exclusions.
    pub fn xml(&self, joint_friction: f64, joint_damping: f64) -> (String, String) {
        let (d, w, h, t) = (self.depth, self.width, self.height, PANEL);
        let wood = r#"rgba="0.55 0.42 0.3 1""#;
        let mut out = String::new();
        let _ = writeln!(out, r#"<body name="cabinet">"#);
        let panel = |out: &mut String, name: &str, half: V3, pos: V3| {
            let _ = writeln!(
                out,
                r#"<geom name="{name}" class="static" type="box" size="{}" pos="{}" {wood}/>"#,
                f3(half),
                f3(pos)
            );
        };
        panel(
            &mut out,
            "cabinet_bottom",
            [d / 2.0, w / 2.0, t / 2.0],
            [0.0, 0.0, t / 2.0],
        );
        panel(
            &mut out,
            "cabinet_top",
            [d / 2.0, w / 2.0, t / 2.0],
            [0.0, 0.0, h - t / 2.0],
        );
        for (name, s) in [("cabinet_left", 1.0), ("cabinet_right", -1.0)] {
            panel(
                &mut out,
                name,
                [d / 2.0, t / 2.0, h / 2.0],
                [0.0, s * (w / 2.0 - t / 2.0), h / 2.0],
            );
        }
        panel(
            &mut out,
            "cabinet_back",
            [t / 2.0, w / 2.0, h / 2.0],
            [d / 2.0 - t / 2.0, 0.0, h / 2.0],
        );
        let mut exclude = String::new();
        let inner_w = w / 2.0 - t - CLEARANCE;
        let inner_d = d - 2.0 * t - CLEARANCE;
        for (k, dr) in self.drawers.iter().enumerate() {
            let front = self.front_x();
            let _ = writeln!(
                out,
                r#"<body name="drawer_{k}" pos="{front} 0 {}">
<joint name="drawer_{k}_joint" type="slide" axis="-1 0 0" range="0 {}" frictionloss="{joint_friction}" damping="{joint_damping}" solreflimit="0.004 1"/>"#,
                dr.z, dr.travel
            );
            let hh = dr.half_height;
            let geom = |out: &mut String, name: &str, half: V3, pos: V3, density: f64| {
                let _ = writeln!(
                    out,
                    r#"<geom name="drawer_{k}_{name}" class="object" type="box" size="{}" pos="{}" density="{density}" rgba="0.7 0.55 0.4 1"/>"#,
                    f3(half),
                    f3(pos)
                );
            };
            // Front panel outside the carcass, tray inside it.
            geom(
                &mut out,
                "front",
                [t / 2.0, w / 2.0 - CLEARANCE, hh],
                [-t / 2.0, 0.0, 0.0],
                500.0,
            );
            geom(
                &mut out,
                "floor",
                [inner_d / 2.0, inner_w, t / 4.0],
                [inner_d / 2.0, 0.0, -hh + t / 4.0],
                500.0,
            );
            for (name, s) in [("side_l", 1.0), ("side_r", -1.0)] {
                geom(
                    &mut out,
                    name,
                    [inner_d / 2.0, t / 4.0, hh * 0.6],
                    [inner_d / 2.0, s * (inner_w - t / 4.0), -hh * 0.4],
                    500.0,
                );
            }
            geom(
                &mut out,
                "rear",
                [t / 4.0, inner_w, hh * 0.6],
                [inner_d - t / 4.0, 0.0, -hh * 0.4],
                500.0,
            );
            // Handle: a bar on two standoffs.
            let (l, r, s) = (dr.handle_length, dr.handle_radius, dr.handle_standoff);
            let along: V3 = if dr.horizontal {
                [0.0, 1.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            };
            let bar_c = [-t - s, 0.0, 0.0];
            let _ = writeln!(
                out,
                r#"<geom name="drawer_{k}_handle" class="object" type="capsule" size="{r}" fromto="{} {}" density="2000" rgba="0.85 0.85 0.88 1"/>"#,
                f3(math::add(bar_c, math::scale(along, -l / 2.0))),
                f3(math::add(bar_c, math::scale(along, l / 2.0)))
            );
            for (name, sign) in [("post_a", 1.0), ("post_b", -1.0)] {
                let c = math::add(
                    [-t - s / 2.0, 0.0, 0.0],
                    math::scale(along, sign * (l / 2.0 - r)),
                );
                let _ = writeln!(
                    out,
                    r#"<geom name="drawer_{k}_handle_{name}" class="object" type="box" size="{} {} {}" pos="{}" density="2000" rgba="0.85 0.85 0.88 1"/>"#,
                    s / 2.0,
                    0.6 * r,
                    0.6 * r,
                    f3(c)
                );
            }
            out.push_str("</body>\n");
            let _ = writeln!(exclude, r#"<exclude body1="cabinet" body2="drawer_{k}"/>"#);
        }
        out.push_str("</body>\n");
        (out, exclude)
    }
}

impl Drawer {
    /// Corners of the handle's convex hull (bar and standoffs) in the drawer frame.
    pub fn handle_box(&self) -> (V3, V3) {
        let (l, r, s, t) = (
            self.handle_length,
            self.handle_radius,
            self.handle_standoff,
            PANEL,
        );
        let half_along = l / 2.0 + r;
        if self.horizontal {
            ([-t - s - r, -half_along, -r], [-t, half_along, r])
        } else {
            ([-t - s - r, -r, -half_along], [-t, r, half_along])
        }
    }

    /// 100 points on the handle bar's surface, drawer frame.
    pub fn handle_points(&self) -> Vec<V3> {
        let (l, r, s, t) = (
            self.handle_length,
            self.handle_radius,
            self.handle_standoff,
            PANEL,
        );
        let mut out = Vec::with_capacity(100);
        for i in 0..10 {
            let u = -l / 2.0 + l * i as f64 / 9.0;
            for k in 0..10 {
                let a = std::f64::consts::TAU * k as f64 / 10.0;
                let (c1, c2) = (r * a.cos(), r * a.sin());
                out.push(if self.horizontal {
                    [-t - s + c1, u, c2]
                } else {
                    [-t - s + c1, c2, u]
                });
            }
        }
        out
    }

    /// Centre of the handle bar, drawer frame.
    pub fn handle_center(&self) -> V3 {
        [-PANEL - self.handle_standoff, 0.0, 0.0]
    }
}

/// Signed distance of `p` to an axis-aligned box, positive inside (trimesh's convention).
pub fn box_signed_distance(lo: V3, hi: V3, p: V3) -> f64 {
    let mut outside = [0.0; 3];
    let mut inside = f64::INFINITY;
    for k in 0..3 {
        let below = lo[k] - p[k];
        let above = p[k] - hi[k];
        outside[k] = below.max(above).max(0.0);
        inside = inside.min(-below).min(-above);
    }
    let out = math::norm(outside);
    if out > 0.0 {
        -out
    } else {
        inside
    }
}

/// A bucket in its own frame (bottom centre at the origin, z up): a round wall of box
/// staves on a disc, and a semicircular handle hinged at the rim about the bucket's y axis.
/// Sizes follow the 0.3-scaled PartNet buckets.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Bucket {
    pub radius: f64,
    pub height: f64,
    pub wall_half_thickness: f64,
    pub staves: usize,
    pub density: f64,
}

/// Radius of the bucket handle's bar.
pub const HANDLE_RADIUS: f64 = 0.008;
/// Joint range of the handle: ±π/2 shrunk by 10% of its span at each end.
pub const BUCKET_HANDLE_RANGE: (f64, f64) =
    (-0.4 * std::f64::consts::PI, 0.4 * std::f64::consts::PI);

impl Bucket {
    pub fn random(rng: &mut TaskRng) -> Self {
        Self {
            radius: rng.gen_range(0.11..0.16),
            height: rng.gen_range(0.18..0.28),
            wall_half_thickness: rng.gen_range(0.004..0.007),
            staves: rng.gen_range(10..=16),
            density: rng.gen_range(400.0..800.0),
        }
    }

    /// Body `bucket` (free joint `bucket_free`) with child `bucket_handle`.
    pub fn xml(&self, pos: V3) -> String {
        let (r, h, t) = (self.radius, self.height, self.wall_half_thickness);
        let colour = r#"rgba="0.3 0.5 0.75 1""#;
        let mut out = String::new();
        let _ = writeln!(
            out,
            r#"<body name="bucket" pos="{}"><freejoint name="bucket_free"/>
<geom name="bucket_bottom" class="object" type="cylinder" size="{r} 0.008" pos="0 0 0.008" density="{d}" {colour}/>"#,
            f3(pos),
            d = self.density
        );
        let n = self.staves;
        let half_w = r * (std::f64::consts::PI / n as f64).tan() + t;
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let q = math::yaw_quat(a);
            let _ = writeln!(
                out,
                r#"<geom name="bucket_wall_{k}" class="object" type="box" size="{t} {half_w} {hh}" pos="{} {} {hh}" quat="{} {} {} {}" density="{d}" {colour}/>"#,
                r * a.cos(),
                r * a.sin(),
                q[0],
                q[1],
                q[2],
                q[3],
                hh = h / 2.0,
                d = self.density
            );
        }
        let _ = writeln!(
            out,
            r#"<body name="bucket_handle" pos="0 0 {h}">
<joint name="bucket_handle_joint" type="hinge" axis="0 1 0" range="{} {}" damping="0.05" solreflimit="0.004 1"/>"#,
            BUCKET_HANDLE_RANGE.0, BUCKET_HANDLE_RANGE.1
        );
        let segments = 8;
        let hr = r + t + 0.006;
        for k in 0..segments {
            let p = |j: usize| {
                let phi = std::f64::consts::PI * j as f64 / segments as f64;
                [0.0, hr * phi.cos(), hr * phi.sin()]
            };
            let _ = writeln!(
                out,
                r#"<geom name="bucket_handle_{k}" class="object" type="capsule" size="{HANDLE_RADIUS}" fromto="{} {}" density="1500" rgba="0.7 0.7 0.72 1"/>"#,
                f3(p(k)),
                f3(p(k + 1))
            );
        }
        out.push_str("</body>\n</body>\n");
        out
    }

    /// Bounds of the body link in its frame (the ball must end up inside).
    pub fn local_aabb(&self) -> (V3, V3) {
        let r = self.radius + self.wall_half_thickness;
        ([-r, -r, 0.0], [r, r, self.height])
    }

    /// Surface samples of the wall and rim (body frame) and of the handle (handle frame).
    pub fn point_clouds(&self) -> (Vec<V3>, Vec<V3>) {
        let (r, h) = (self.radius, self.height);
        let mut body = Vec::new();
        for i in 0..32 {
            let a = std::f64::consts::TAU * i as f64 / 32.0;
            for j in 0..16 {
                let z = h * j as f64 / 15.0;
                body.push([r * a.cos(), r * a.sin(), z]);
            }
        }
        let hr = r + self.wall_half_thickness + 0.006;
        let handle = (0..64)
            .map(|i| {
                let phi = std::f64::consts::PI * i as f64 / 63.0;
                [0.0, hr * phi.cos(), hr * phi.sin()]
            })
            .collect();
        (body, handle)
    }
}
