//! `envs/assembly/peg_insertion_side.py` (PegInsertionSide-v0): pick up a peg lying on the
//! ground and push its orange head sideways into a hole in a static box.
//!
//! A new peg (half-length L, half-width r) and box are drawn every reset, so the model is
//! rebuilt per episode (about 4 ms). State observation (50): agent 25; extra tcp_pose 7,
//! peg_pose 7, peg_half_size 3, box_hole_pose 7, box_hole_radius 1. The rgbd extra keeps
//! tcp_pose only (32).

use std::f64::consts::PI;

use rand_distr::{Distribution, Uniform};
use s2v_sim::{Data, Model, ObjKind, SimError};

use super::math::{self, Pose, V3};
use super::robot::PandaVariant;
use super::scene::TaskObjects;
use super::{ControlMode, Ctx, Evaluation, FreeBody, ManiTask, RewardVersion, REST_QPOS};
use crate::TaskRng;

/// Gap between peg and hole on each side.
pub const CLEARANCE: f64 = 0.003;

/// Everything one episode draws.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PegEpisode {
    pub length: f64,
    pub radius: f64,
    /// Hole centre in the box's (y, z).
    pub center: [f64; 2],
    pub peg_xy: [f64; 2],
    pub peg_yaw: f64,
    pub box_xy: [f64; 2],
    pub box_yaw: f64,
}

pub struct PegInsertionSide {
    pub episode: PegEpisode,
    peg: Option<FreeBody>,
    box_body: usize,
}

impl PegInsertionSide {
    pub fn new() -> Self {
        Self {
            episode: PegEpisode {
                length: 0.1,
                radius: 0.02,
                center: [0.0, 0.0],
                peg_xy: [0.0, -0.15],
                peg_yaw: PI / 2.0,
                box_xy: [0.0, 0.3],
                box_yaw: PI / 2.0,
            },
            peg: None,
            box_body: 0,
        }
    }
    pub fn peg(&self) -> &FreeBody {
        self.peg.as_ref().expect("task is bound")
    }
    pub fn inner_radius(&self) -> f64 {
        self.episode.radius + CLEARANCE
    }
    pub fn peg_pose(&self, data: &Data) -> Pose {
        self.peg().pose(data)
    }
    pub fn head_pose(&self, data: &Data) -> Pose {
        self.peg_pose(data)
            .compose(&Pose::translation([self.episode.length, 0.0, 0.0]))
    }
    pub fn hole_pose(&self, data: &Data) -> Pose {
        let c = self.episode.center;
        super::robot::body_pose(data, self.box_body).compose(&Pose::translation([0.0, c[0], c[1]]))
    }
    /// The peg pose with its head at the hole centre (`box · hole · head⁻¹`).
    pub fn goal_pose(&self, data: &Data) -> Pose {
        self.hole_pose(data)
            .compose(&Pose::translation([-self.episode.length, 0.0, 0.0]))
    }
    /// Peg head position in the hole frame.
    pub fn head_in_hole(&self, data: &Data) -> V3 {
        self.hole_pose(data).to_local(self.head_pose(data).p)
    }
}

impl Default for PegInsertionSide {
    fn default() -> Self {
        Self::new()
    }
}

fn hex(rgb: u32) -> String {
    let c = |s: u32| ((rgb >> s) & 0xff) as f64 / 255.0;
    format!("{:.4} {:.4} {:.4} 1", c(16), c(8), c(0))
}

impl ManiTask for PegInsertionSide {
    fn name(&self) -> &'static str {
        "peg-insertion-side"
    }
    fn reference(&self) -> &'static str {
        "PegInsertionSide-v0"
    }
    fn robot_variant(&self) -> PandaVariant {
        PandaVariant::V3
    }
    fn default_control(&self) -> ControlMode {
        ControlMode::PdEeDeltaPose
    }
    fn base_camera(&self) -> (V3, V3) {
        ([0.0, -0.3, 0.2], [0.0, 0.0, 0.1])
    }
    fn objects(&self) -> TaskObjects {
        let e = &self.episode;
        let (l, r) = (e.length, e.radius);
        let mut bodies = format!(
            r#"<body name="peg" pos="{x} {y} {r}"><freejoint name="peg_free"/>
<geom name="peg" class="object" type="box" size="{l} {r} {r}" density="1000" rgba="1 1 1 0" group="3"/>
<geom name="peg_head" type="box" pos="{hl} 0 0" size="{hl} {r} {r}" contype="0" conaffinity="0" density="0" rgba="{head}"/>
<geom name="peg_tail" type="box" pos="-{hl} 0 0" size="{hl} {r} {r}" contype="0" conaffinity="0" density="0" rgba="{tail}"/>
</body>
"#,
            x = e.peg_xy[0],
            y = e.peg_xy[1],
            hl = l / 2.0,
            head = hex(0xEC7357),
            tail = hex(0xEDF6F9),
        );
        // `_build_box_with_hole`: four slabs around a square hole along the box's x axis.
        let (inner, outer, depth) = (r + CLEARANCE, l, l);
        let t = (outer - inner) / 2.0;
        let h = [e.center[0] / 2.0, e.center[1] / 2.0];
        let offset = t + inner;
        let slabs = [
            ([depth, t - h[0], outer], [0.0, offset + h[0], 0.0]),
            ([depth, t + h[0], outer], [0.0, -offset + h[0], 0.0]),
            ([depth, outer, t - h[1]], [0.0, 0.0, offset + h[1]]),
            ([depth, outer, t + h[1]], [0.0, 0.0, -offset + h[1]]),
        ];
        let q = math::yaw_quat(e.box_yaw);
        bodies.push_str(&format!(
            r#"<body name="box_with_hole" pos="{} {} {l}" quat="{} {} {} {}">
"#,
            e.box_xy[0], e.box_xy[1], q[0], q[1], q[2], q[3]
        ));
        for (k, (size, pos)) in slabs.iter().enumerate() {
            bodies.push_str(&format!(
                r#"<geom name="box_{k}" class="static" type="box" size="{} {} {}" pos="{} {} {}" rgba="{}"/>
"#,
                size[0],
                size[1],
                size[2],
                pos[0],
                pos[1],
                pos[2],
                hex(0xFFD289)
            ));
        }
        bodies.push_str("</body>\n");
        TaskObjects {
            contact: String::new(),
            assets: String::new(),
            bodies,
        }
    }
    fn reconfigure(&mut self, rng: &mut TaskRng) -> bool {
        let length = Uniform::new(0.075, 0.125).sample(rng);
        let radius = Uniform::new(0.015, 0.025).sample(rng);
        let u = Uniform::new(-1.0, 1.0);
        let center = [
            0.5 * (length - radius) * u.sample(rng),
            0.5 * (length - radius) * u.sample(rng),
        ];
        let peg_xy = [
            Uniform::new(-0.1, 0.1).sample(rng),
            Uniform::new(-0.3, 0.0).sample(rng),
        ];
        let peg_yaw = PI / 2.0 + Uniform::new(-PI / 3.0, PI / 3.0).sample(rng);
        let box_xy = [
            Uniform::new(-0.05, 0.05).sample(rng),
            Uniform::new(0.2, 0.4).sample(rng),
        ];
        let box_yaw = PI / 2.0 + Uniform::new(-PI / 8.0, PI / 8.0).sample(rng);
        self.episode = PegEpisode {
            length,
            radius,
            center,
            peg_xy,
            peg_yaw,
            box_xy,
            box_yaw,
        };
        true
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.peg = Some(FreeBody::bind(model, "peg")?);
        self.box_body = model.require_id(ObjKind::Body, "box_with_hole")?;
        Ok(())
    }
    fn initial_qpos(&self) -> [f64; 9] {
        let mut q = REST_QPOS;
        q[6] = -PI / 4.0;
        q
    }
    fn initialize_episode(&mut self, data: &mut Data, _rng: &mut TaskRng) {
        let e = &self.episode;
        self.peg().set_pose(
            data,
            [e.peg_xy[0], e.peg_xy[1], e.radius],
            math::yaw_quat(e.peg_yaw),
        );
    }
    fn extra_obs(&self, ctx: &Ctx, state_mode: bool, out: &mut Vec<f64>) {
        out.extend_from_slice(&ctx.robot.tcp_pose(ctx.data).to_vec7());
        if state_mode {
            let e = &self.episode;
            out.extend_from_slice(&self.peg_pose(ctx.data).to_vec7());
            out.extend_from_slice(&[e.length, e.radius, e.radius]);
            out.extend_from_slice(&self.hole_pose(ctx.data).to_vec7());
            out.push(self.inner_radius());
        }
    }
    fn evaluate(&self, ctx: &Ctx) -> Evaluation {
        let h = self.head_in_hole(ctx.data);
        let inner = self.inner_radius();
        let inserted = h[0] >= -0.015 && h[1].abs() <= inner && h[2].abs() <= inner;
        Evaluation {
            success: inserted,
            checks: vec![("peg_inserted", inserted)],
        }
    }
    fn dense_reward(&self, ctx: &Ctx, eval: &Evaluation, version: RewardVersion) -> f64 {
        let data = ctx.data;
        let peg = self.peg_pose(data);
        let tcp = ctx.robot.tcp_pose(data);
        let (l, r) = (self.episode.length, self.episode.radius);
        match version {
            RewardVersion::V1 => {
                if eval.success {
                    return 8.25;
                }
                let head = self.head_pose(data).p;
                let dir = math::scale(math::sub(head, peg.p), 1.0 / l);
                let grasp_point = math::sub(peg.p, math::scale(dir, 0.015 + r));
                let d = math::norm(math::sub(tcp.p, grasp_point));
                let mut reward = 1.0 - (10.0 * d).tanh();
                let grasped = ctx.robot.check_grasp(data, self.peg().body, 85.0) && d < 0.9 * r;
                if grasped {
                    reward += 0.25;
                    let h = self.head_in_hole(data);
                    reward += 2.0 * (1.0 - (5.0 * (l - h[0]).abs()).tanh())
                        + (1.0 - (10.0 * h[1].abs()).tanh())
                        + (1.0 - (10.0 * h[2].abs()).tanh());
                    let hole = self.hole_pose(data);
                    reward += math::dot(math::column(&peg.r, 2), math::column(&hole.r, 2)).abs();
                    reward += math::dot(math::column(&peg.r, 0), math::column(&hole.r, 0)).abs();
                }
                reward
            }
            RewardVersion::V0 => {
                if eval.success {
                    return 25.0;
                }
                // Rotation loss: θ/π of the TCP in the peg frame against the two top-down grasps.
                let rel = math::mat_mul(&math::transpose(&peg.r), &tcp.r);
                let loss = [
                    [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0],
                    [-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0],
                ]
                .iter()
                .map(|g: &[f64; 9]| {
                    let fro: f64 = g.iter().zip(&rel).map(|(a, b)| (a - b).powi(2)).sum();
                    (fro.sqrt() / (2.0 * 2f64.sqrt())).clamp(0.0, 1.0).asin() / (PI / 2.0)
                })
                .fold(f64::INFINITY, f64::min);
                let mut reward = 1.0 - loss;
                let target = peg.to_world([-0.06, 0.0, 0.0]);
                if loss < 0.2 {
                    let d = math::norm(math::sub(tcp.p, target));
                    reward += 1.0 - (4.0 * (d - 0.015).max(0.0)).tanh();
                    let grasped = ctx.robot.check_grasp(data, self.peg().body, 20.0);
                    if grasped {
                        reward += 2.0;
                        let goal = self.goal_pose(data);
                        let yz = |p: V3| {
                            let q = goal.to_local(p);
                            (q[1] * q[1] + q[2] * q[2]).sqrt()
                        };
                        let (dh, dc) = (yz(self.head_pose(data).p), yz(peg.p));
                        let pre_inserted = dh < 0.01 && dc < 0.01;
                        if pre_inserted {
                            reward += 3.0;
                        }
                        reward += 3.0 * (1.0 - (0.5 * (dh + dc) + 4.5 * dh.max(dc)).tanh());
                        if pre_inserted {
                            let h = self.head_in_hole(data);
                            reward += 5.0 * (1.0 - (5.0 * math::norm(h)).tanh());
                        }
                    }
                } else {
                    reward -= 10.0 * (peg.p[2] + r + 0.01 - tcp.p[2]).max(0.0);
                    reward -= 10.0
                        * ((target[0] - tcp.p[0]).powi(2) + (target[1] - tcp.p[1]).powi(2)).sqrt();
                }
                reward
            }
        }
    }
    fn reward_scale(&self) -> f64 {
        25.0
    }
    fn task_state(&self) -> serde_json::Value {
        serde_json::to_value(&self.episode).unwrap_or(serde_json::Value::Null)
    }
}
