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
