//! `envs/ms1/open_cabinet_door_drawer.py` (OpenCabinetDrawer-v1) with the single-arm mobile
//! Panda and procedural stand-in cabinets ([`super::articulated::Cabinet`]), or the real
//! PartNet-Mobility cabinets when the user has them ([`super::partnet`]): open the target
//! drawer to 90% of its travel and leave it still.
//!
//! Versions: `-v0` keeps ManiSkill2's state observation (75: agent 26; cabinet root pose 7,
//! root velocity 6, qpos and qvel padded to 8 each, fingers_pos 6, fingers_vel 6,
//! target_indicator 8); `-v1` is ManiSkill_Baselines' `OpenCabinetDrawer_unified-v1`
//! (51: agent 26; fingers_pos 6, ee_pose 7, target_link_pose 7, target_angle_to_go 1,
//! handle_direction 1, handle_center 3). Both use the same reward and success test; the
//! static test is the per-step cached one of the Baselines.

use std::sync::Arc;

use rand::Rng;
use s2v_sim::{Data, Model, ObjKind, SimError};

use super::articulated::{box_signed_distance, Cabinet};
use super::math::{self, Pose, V3};
use super::mesh_file::ConvexHull;
use super::mobile::{
    MobileCtx, MobileObjects, MobileRobot, MobileTask, StaticCheck, ARM_VEL_BOUND, BASE_VEL_BOUNDS,
};
use super::partnet::{PartNetModel, Placement};
use super::urdf::JointKind;
use super::Evaluation;
use crate::TaskRng;

/// Initial arm pose (fingers half open) and torso height.
pub const ARM_QPOS: [f64; 9] = [0.0, 0.0, 0.0, -1.5, 0.0, 3.0, 0.78, 0.02, 0.02];
pub const INIT_HEIGHT: f64 = 1e-4;
const MAX_DOF: usize = 8;

fn clip01n(x: f64, lo: f64, hi: f64) -> f64 {
    (x.clamp(lo, hi) - lo) / (hi - lo)
}

/// Bodies and joints by MuJoCo id: every active cabinet joint (the articulation's qpos
/// layout) and the target link's body.
struct Bound {
    target_body: usize,
    joint_ids: Vec<usize>,
    joint_qpos: Vec<usize>,
    joint_dof: Vec<usize>,
}

/// The target handle in its link's frame: what the reward measures against.
#[derive(Clone, Debug)]
pub struct Handle {
    /// 100 surface samples.
    pub points: Vec<V3>,
    pub shape: HandleShape,
    pub center: V3,
    /// Longer along world y than z with the cabinet at the identity pose.
    pub horizontal: bool,
}

/// The handle's convex hull, for the signed distance of the fingers' midpoints.
#[derive(Clone, Debug)]
pub enum HandleShape {
    /// The stand-in's bar and standoffs (their hull is this box).
    Box(V3, V3),
    Hull(Box<ConvexHull>),
}

impl HandleShape {
    pub fn signed_distance(&self, p: V3) -> f64 {
        match self {
            HandleShape::Box(lo, hi) => box_signed_distance(*lo, *hi, p),
            HandleShape::Hull(h) => h.signed_distance(p),
        }
    }
}

/// A real cabinet's target: URDF link and joint, and the joint's place among the active ones.
#[derive(Clone, Copy, Debug)]
struct RealTarget {
    link: usize,
    joint: usize,
    active_index: usize,
}

/// Prefix of the real cabinet's MuJoCo names.
const REAL_PREFIX: &str = "cabinet";

/// `(link, joint, active index)` of a model's targets: links on a prismatic joint with a
/// visual named "*handle*" (`_set_cabinet_handles`).
fn real_targets(m: &PartNetModel) -> Vec<RealTarget> {
    let active = m.urdf.active_joints();
    (0..m.urdf.links.len())
        .filter_map(|link| {
            let joint = m.urdf.joints.iter().position(|j| j.child == link)?;
            let handle = m.visual[link].iter().any(|v| v.name.contains("handle"));
            (m.urdf.joints[joint].kind == JointKind::Prismatic && handle).then(|| RealTarget {
                link,
                joint,
                active_index: active.iter().position(|&a| a == joint).unwrap(),
            })
        })
        .collect()
}
pub struct OpenCabinetDrawer {
    /// Baselines' unified observation (`-v1`).
    pub unified: bool,
    pub cabinet: Cabinet,
    /// Real models to draw from instead of stand-ins, and this episode's.
    models: Option<Arc<Vec<PartNetModel>>>,
    real: Option<(usize, RealTarget)>,
    /// Index of the target among the cabinet's active joints.
    pub target: usize,
    pub handle: Handle,
    /// Cabinet root position (its bottom rests on the ground).
    pub root_pos: V3,
    pub joint_friction: f64,
    pub joint_damping: f64,
    pub target_qpos: f64,
    /// World COM of the target link at init.
    pub target_link_pos: V3,
    /// World axis of the target joint (the rgbd observation's target_joint_axis).
    pub target_joint_axis: V3,
    /// World centre of the target handle at init (privileged, for the scripted solution).
    pub handle_center_init: V3,
    bound: Option<Bound>,
    static_check: StaticCheck,
}

impl OpenCabinetDrawer {
    pub fn new(unified: bool) -> Self {
        let cabinet = Cabinet::random(&mut <TaskRng as rand::SeedableRng>::seed_from_u64(0));
        Self {
            unified,
            target_qpos: 0.9 * cabinet.drawers[0].travel,
            handle: stand_in_handle(&cabinet, 0),
            cabinet,
            models: None,
            real: None,
            target: 0,
            root_pos: [0.0; 3],
            joint_friction: 0.1,
            joint_damping: 10.0,
            target_link_pos: [0.0; 3],
            target_joint_axis: [-1.0, 0.0, 0.0],
            handle_center_init: [0.0; 3],
            bound: None,
            static_check: StaticCheck::default(),
        }
    }
    /// The task on real models (see [`super::partnet`]): each needs a target drawer and at
    /// most 8 joints.
    pub fn with_models(unified: bool, models: Arc<Vec<PartNetModel>>) -> Result<Self, String> {
        for m in models.iter() {
            if real_targets(m).is_empty() {
                return Err(format!(
                    "cabinet {}: no prismatic link with a visual named \"*handle*\"",
                    m.id
                ));
            }
            let dof = m.urdf.active_joints().len();
            if dof > MAX_DOF {
                return Err(format!("cabinet {}: {dof} joints, at most {MAX_DOF}", m.id));
            }
            for &j in &m.urdf.active_joints() {
                let (lo, hi) = m.urdf.joints[j].limits;
                if !(lo.is_finite() && hi.is_finite()) {
                    return Err(format!(
                        "cabinet {}: joint {} has no limits",
                        m.id, m.urdf.joints[j].name
                    ));
                }
            }
        }
        let mut task = Self::new(unified);
        task.models = Some(models);
        task.reconfigure(&mut crate::rng::task_rng(0));
        Ok(task)
    }
    fn real_model(&self) -> Option<(&PartNetModel, RealTarget)> {
        let (m, t) = self.real?;
        Some((&self.models.as_ref()?[m], t))
    }
    fn bound(&self) -> &Bound {
        self.bound.as_ref().expect("task is bound")
    }
    pub fn link_qpos(&self, data: &Data) -> f64 {
        data.qpos()[self.bound().joint_qpos[self.target]]
    }
    /// qpos index of the target drawer's joint.
    pub fn target_joint_qpos(&self) -> usize {
        self.bound().joint_qpos[self.target]
    }
    pub fn link_pose(&self, data: &Data) -> Pose {
        super::robot::body_pose(data, self.bound().target_body)
    }
    fn link_speed(&self, data: &Data) -> (f64, f64) {
        let v = data.object_velocity(ObjKind::Body, self.bound().target_body, false);
        (
            math::norm([v[3], v[4], v[5]]),
            math::norm([v[0], v[1], v[2]]),
        )
    }
    fn handle_center_world(&self, data: &Data) -> V3 {
        self.link_pose(data).to_world(self.handle.center)
    }
    /// The two grasp rotations (world; the cabinet is not rotated): approach +x, closing
    /// along the handle's short axis.
    pub fn grasp_rotations(&self) -> [math::M3; 2] {
        let approach = [1.0, 0.0, 0.0];
        let closing = if self.handle.horizontal {
            [0.0, 0.0, 1.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        [1.0, -1.0].map(|s| {
            let c = math::scale(closing, s);
            let x = math::cross(c, approach);
            [
                x[0],
                c[0],
                approach[0],
                x[1],
                c[1],
                approach[1],
                x[2],
                c[2],
                approach[2],
            ]
        })
    }

    /// The reward terms before the stage bonus, from their inputs (tests check the formula).
    pub fn reward_from(
        finger_dist: [f64; 2],
        center_sdf: f64,
        rot_angle: f64,
        qpos: f64,
        qvel: f64,
        target_qpos: f64,
        link_speed: (f64, f64),
    ) -> f64 {
        use std::f64::consts::PI;
        let mut r = -(finger_dist[0] + finger_dist[1]);
        r += clip01n(center_sdf, -0.01, 0.004) - 1.0;
        r -= 3.0 * (rot_angle / PI) / PI;
        let mut stage = -7.0;
        if finger_dist[0].max(finger_dist[1]) <= 0.01 && center_sdf > 0.0 {
            stage += 0.5;
            r += 0.5 * clip01n(qpos, 0.0, target_qpos);
            if qpos < target_qpos {
                r += 1.5 * clip01n(qvel, -0.1, 0.5);
            } else {
                stage += 3.5;
                r -= link_speed.0 + 0.5 * link_speed.1;
                if link_speed.0 <= 0.1 && link_speed.1 <= 1.0 {
                    stage += 1.0;
                }
            }
        }
        r + stage
    }
}

impl MobileTask for OpenCabinetDrawer {
    fn name(&self) -> &'static str {
        "open-cabinet-drawer"
    }
    fn reference(&self) -> &'static str {
        if self.models.is_some() {
            return if self.unified {
                "OpenCabinetDrawer_unified-v1 (PartNet-Mobility cabinets)"
            } else {
                "OpenCabinetDrawer-v1 (PartNet-Mobility cabinets)"
            };
        }
        if self.unified {
            "OpenCabinetDrawer_unified-v1 (procedural stand-in cabinets)"
        } else {
            "OpenCabinetDrawer-v1 (procedural stand-in cabinets)"
        }
    }
    fn dual_arm(&self) -> bool {
        false
    }
    fn objects(&self) -> MobileObjects {
        let Some((m, _)) = self.real_model() else {
            let (bodies, contact) = self.cabinet.xml(self.joint_friction, self.joint_damping);
            return MobileObjects {
                assets: String::new(),
                bodies,
                contact,
            };
        };
        let attrs = format!(
            r#"frictionloss="{}" damping="{}""#,
            self.joint_friction, self.joint_damping
        );
        let xml = m.mjcf(
            &Placement {
                prefix: REAL_PREFIX,
                pos: self.root_pos,
                quat: [1.0, 0.0, 0.0, 0.0],
                free_root: false,
                density: 1000.0,
                no_self_collision: true,
                limit_margin: 0.0,
                rgba: [0.55, 0.42, 0.3, 1.0],
            },
            |_| attrs.clone(),
        );
        MobileObjects {
            assets: xml.assets,
            bodies: xml.bodies,
            contact: xml.contact,
        }
    }
    fn reconfigure(&mut self, rng: &mut TaskRng) {
        if let Some(models) = &self.models {
            let model = rng.gen_range(0..models.len());
            let m = &models[model];
            let targets = real_targets(m);
            let target = targets[rng.gen_range(0..targets.len())];
            let lower = m.lower_limits();
            // Pose (0, 0, -bbox_min_z) with the joints at their lower limits.
            let bottom = m.bounds_at(&lower).map_or(0.0, |b| b.0[2]);
            self.root_pos = [0.0, 0.0, -bottom];
            let (lo, hi) = m.urdf.joints[target.joint].limits;
            self.target_qpos = lo + 0.9 * (hi - lo);
            self.target = target.active_index;
            self.handle = real_handle(m, target.link, &lower, rng);
            self.real = Some((model, target));
        } else {
            self.cabinet = Cabinet::random(rng);
            self.target = rng.gen_range(0..self.cabinet.drawers.len());
            self.target_qpos = 0.9 * self.cabinet.drawers[self.target].travel;
            self.handle = stand_in_handle(&self.cabinet, self.target);
        }
        self.joint_friction = rng.gen_range(0.05..0.15);
        self.joint_damping = rng.gen_range(5.0..20.0);
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        let (joint_names, target_body): (Vec<String>, String) = match self.real_model() {
            Some((m, t)) => (
                m.urdf
                    .active_joints()
                    .iter()
                    .map(|&j| m.joint_name(REAL_PREFIX, j))
                    .collect(),
                m.body_name(REAL_PREFIX, t.link),
            ),
            None => (
                (0..self.cabinet.drawers.len())
                    .map(|k| format!("drawer_{k}_joint"))
                    .collect(),
                format!("drawer_{}", self.target),
            ),
        };
        let mut b = Bound {
            target_body: model.require_id(ObjKind::Body, &target_body)?,
            joint_ids: Vec::new(),
            joint_qpos: Vec::new(),
            joint_dof: Vec::new(),
        };
        for name in joint_names {
            let j = model.require_id(ObjKind::Joint, &name)?;
            b.joint_ids.push(j);
            b.joint_qpos.push(model.jnt_qposadr()[j] as usize);
            b.joint_dof.push(model.jnt_dofadr()[j] as usize);
        }
        self.bound = Some(b);
        Ok(())
    }
    fn initialize_episode(&mut self, data: &mut Data, robot: &MobileRobot, rng: &mut TaskRng) {
        use std::f64::consts::PI;
        let rho = rng.gen_range(1.6..1.8);
        let theta = rng.gen_range(0.9 * PI..1.1 * PI);
        let xy = [rho * theta.cos(), 0.8 + rho * theta.sin()];
        let yaw = theta - PI + rng.gen_range(-0.05 * PI..0.05 * PI);
        robot.set_qpos(data, [xy[0], xy[1], yaw, INIT_HEIGHT], &ARM_QPOS);
        if let Some((m, _)) = self.real_model() {
            // Every cabinet joint at its lower limit.
            for (k, lo) in m.lower_limits().into_iter().enumerate() {
                data.qpos_mut()[self.bound().joint_qpos[k]] = lo;
            }
        }
        data.forward();
        let j = self.bound().joint_ids[self.target];
        self.target_joint_axis = data.xaxis()[3 * j..3 * j + 3].try_into().unwrap();
        let body = self.bound().target_body;
        self.target_link_pos = data.xipos()[3 * body..3 * body + 3].try_into().unwrap();
        self.handle_center_init = self.handle_center_world(data);
        self.static_check.clear();
    }
    fn extra_obs(&self, ctx: &MobileCtx, state_mode: bool, out: &mut Vec<f64>) {
        let data = ctx.data;
        let arm = &ctx.robot.arms[0];
        let qpos = self.link_qpos(data);
        if !state_mode {
            out.push(self.target_qpos - qpos);
            out.extend_from_slice(&self.target_joint_axis);
            out.extend_from_slice(&self.target_link_pos);
            out.extend_from_slice(&super::robot::site_pose(data, tcp_site(data)).to_vec7());
            return;
        }
        let tips = arm.fingertips(data);
        if self.unified {
            out.extend(tips.iter().flatten());
            out.extend_from_slice(&arm.hand_pose(data).to_vec7());
            out.extend_from_slice(&self.link_pose(data).to_vec7());
            out.push(clip01n(qpos, 0.0, self.target_qpos));
            out.push(f64::from(u8::from(self.handle.horizontal)));
            out.extend_from_slice(&self.handle_center_world(data));
            return;
        }
        // Fixed root: its pose and zero velocity.
        out.extend_from_slice(&self.root_pos);
        out.extend_from_slice(&[1.0, 0.0, 0.0, 0.0]);
        out.extend_from_slice(&[0.0; 6]);
        let b = self.bound();
        for k in 0..MAX_DOF {
            out.push(b.joint_qpos.get(k).map_or(0.0, |&i| data.qpos()[i]));
        }
        for k in 0..MAX_DOF {
            out.push(b.joint_dof.get(k).map_or(0.0, |&i| data.qvel()[i]));
        }
        out.extend(tips.iter().flatten());
        out.extend(arm.finger_velocities(data).iter().flatten());
        for k in 0..MAX_DOF {
            out.push(f64::from(u8::from(k == self.target)));
        }
    }
    fn evaluate(&self, ctx: &MobileCtx) -> Evaluation {
        let qpos = self.link_qpos(ctx.data);
        let open_enough = qpos >= self.target_qpos;
        let is_static = self.static_check.is_static(
            &self.link_pose(ctx.data),
            self.link_speed(ctx.data),
            ctx.elapsed_steps,
            0.1,
            1.0,
        );
        Evaluation {
            success: open_enough && is_static,
            checks: vec![("open_enough", open_enough), ("link_static", is_static)],
        }
    }
    fn dense_reward(&self, ctx: &MobileCtx, _eval: &Evaluation) -> f64 {
        let data = ctx.data;
        let arm = &ctx.robot.arms[0];
        let link = self.link_pose(data);
        let handle: Vec<V3> = self
            .handle
            .points
            .iter()
            .map(|&p| link.to_world(p))
            .collect();
        let samples = arm.finger_samples(data);
        let finger_dist = samples.map(|pts| {
            pts.iter()
                .flat_map(|p| handle.iter().map(move |h| math::norm(math::sub(*p, *h))))
                .fold(f64::INFINITY, f64::min)
        });
        let center_sdf = (0..10)
            .map(|i| {
                let mid = math::scale(math::add(samples[0][i], samples[1][i]), 0.5);
                self.handle.shape.signed_distance(link.to_local(mid))
            })
            .fold(f64::NEG_INFINITY, f64::max);
        let hand = arm.hand_pose(data).r;
        let rot_angle = self
            .grasp_rotations()
            .iter()
            .map(|g| math::rotation_angle(&math::mat_mul(&math::transpose(&hand), g)))
            .fold(f64::INFINITY, f64::min);
        let qvel = data.qvel()[self.bound().joint_dof[self.target]];
        Self::reward_from(
            finger_dist,
            center_sdf,
            rot_angle,
            self.link_qpos(data),
            qvel,
            self.target_qpos,
            self.link_speed(data),
        )
    }
    fn end_step(&mut self, ctx: &MobileCtx) {
        let pose = self.link_pose(ctx.data);
        self.static_check.remember(pose);
    }
    fn reward_scale(&self) -> f64 {
        10.0
    }
    fn task_state(&self) -> serde_json::Value {
        if let Some((m, t)) = self.real_model() {
            return serde_json::json!({
                "model_id": m.id,
                "target_link": m.urdf.links[t.link].name,
                "target": self.target,
                "target_qpos": self.target_qpos,
                "horizontal": self.handle.horizontal,
                "root_pos": self.root_pos,
                "joint_friction": self.joint_friction,
                "joint_damping": self.joint_damping,
                "handle_center_init": self.handle_center_init,
            });
        }
        serde_json::json!({
            "horizontal": self.handle.horizontal,
            "cabinet": self.cabinet,
            "target": self.target,
            "target_qpos": self.target_qpos,
            "joint_friction": self.joint_friction,
            "joint_damping": self.joint_damping,
            "handle_center_init": self.handle_center_init,
        })
    }
}

fn stand_in_handle(cabinet: &Cabinet, target: usize) -> Handle {
    let d = &cabinet.drawers[target];
    let (lo, hi) = d.handle_box();
    Handle {
        points: d.handle_points(),
        shape: HandleShape::Box(lo, hi),
        center: d.handle_center(),
        horizontal: d.horizontal,
    }
}

/// The hull of a link's handle visuals (`_set_cabinet_handles_mesh`), 100 samples on it, and
/// its orientation measured with the cabinet at the identity pose and joints at `q`.
fn real_handle(m: &PartNetModel, link: usize, q: &[f64], rng: &mut TaskRng) -> Handle {
    let vertices: Vec<V3> = m.visual[link]
        .iter()
        .filter(|v| v.name.contains("handle"))
        .flat_map(|v| v.parts.iter().flat_map(|p| p.vertices.clone()))
        .collect();
    let bounds_of = |points: Vec<V3>| {
        super::mesh_file::bounds(&[super::mesh_file::Part {
            vertices: points,
            triangles: Vec::new(),
        }])
        .unwrap_or(([0.0; 3], [0.0; 3]))
    };
    let pose = m.urdf.link_poses(q)[link];
    let (lo, hi) = bounds_of(
        vertices
            .iter()
            .map(|&v| math::mat_vec(&pose.r, v))
            .collect(),
    );
    let horizontal = hi[1] - lo[1] > hi[2] - lo[2];
    let (local_lo, local_hi) = bounds_of(vertices.clone());
    let center = math::scale(math::add(local_lo, local_hi), 0.5);
    match ConvexHull::of(&vertices) {
        Some(hull) => Handle {
            points: hull.sample_surface(100, rng),
            shape: HandleShape::Hull(Box::new(hull)),
            center,
            horizontal,
        },
        // A flat handle has no hull; its bounds stand in.
        None => Handle {
            points: vertices.iter().take(100).copied().collect(),
            shape: HandleShape::Box(local_lo, local_hi),
            center,
            horizontal,
        },
    }
}

fn tcp_site(data: &Data) -> usize {
    data.model()
        .id(ObjKind::Site, "right_panda_hand_tcp")
        .expect("the arm has a TCP site")
}

/// Heading of the hand's approach axis relative to the base yaw in the initial arm pose
/// (measured from the forward kinematics: the arm reaches forward, turned 0.071 rad left).
const APPROACH_HEADING_OFFSET: f64 = 0.0707;

/// Scripted drawer opening, base and torso only plus two arm joints: keep the initial arm
/// pose (hand level, approach forward, fingers closing vertically), turn the base so the
/// approach points into the cabinet (+x), match the handle height with the torso (or, below
/// the lowest torso height, by pitching arm joint 1), turn the wrist (joint 7) a quarter turn
/// for vertical handles, drive the fingertips around the bar, close, and back the base away.
/// Reads the state (either layout) and the handle's initial centre from `task_state`.
#[derive(Default)]
pub struct OpenDrawerScript {
    handle0: V3,
    horizontal: bool,
    target_qpos: f64,
    target: usize,
    phase: usize,
    timer: usize,
}

fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI
}

impl super::scripted::ScriptedPolicy for OpenDrawerScript {
    fn reset(&mut self) {
        *self = Self::default();
    }
    fn observe_task(&mut self, t: &serde_json::Value) {
        let v = |x: &serde_json::Value| x.as_f64().unwrap_or(0.0);
        let h = &t["handle_center_init"];
        self.handle0 = [v(&h[0]), v(&h[1]), v(&h[2])];
        self.target = t["target"].as_u64().unwrap_or(0) as usize;
        self.horizontal = t["horizontal"].as_bool().unwrap_or(true);
        self.target_qpos = v(&t["target_qpos"]);
    }
    fn act(&mut self, s: &[f64]) -> Vec<f64> {
        let unified = s.len() == 51;
        let (tips_at, qpos) = if unified {
            (26, s[46] * self.target_qpos)
        } else {
            (55, s[39 + self.target])
        };
        let mid = math::scale(
            math::add(
                [s[tips_at], s[tips_at + 1], s[tips_at + 2]],
                [s[tips_at + 3], s[tips_at + 4], s[tips_at + 5]],
            ),
            0.5,
        );
        let handle = math::sub(self.handle0, [qpos, 0.0, 0.0]);
        let (base_yaw, torso, q1, q7) = (s[22], s[0], s[1], s[7]);
        let mut a = vec![0.0; 12];
        let yaw_err = wrap(-(base_yaw + APPROACH_HEADING_OFFSET));
        a[2] = (4.0 * yaw_err / BASE_VEL_BOUNDS[2]).clamp(-1.0, 1.0);
        let wrist_target = if self.horizontal {
            0.78
        } else {
            0.78 + std::f64::consts::FRAC_PI_2
        };
        let wrist_err = wrist_target - q7;
        a[10] = (3.0 * wrist_err / ARM_VEL_BOUND).clamp(-1.0, 1.0);
        let drive_to = |a: &mut Vec<f64>, p: V3, gain: f64| {
            let e = math::sub(p, mid);
            let (c, sn) = (base_yaw.cos(), base_yaw.sin());
            a[0] = (gain * (c * e[0] + sn * e[1]) / 0.5).clamp(-1.0, 1.0);
            a[1] = (gain * (-sn * e[0] + c * e[1]) / 0.5).clamp(-1.0, 1.0);
            let ez = e[2];
            if q1 < -0.01 || (torso < 0.002 && ez < 0.0) {
                a[4] = (3.0 * ez / 0.66 / ARM_VEL_BOUND).clamp(-1.0, 1.0);
            } else {
                a[3] = (3.0 * ez / 0.5).clamp(-1.0, 1.0);
            }
            math::norm(e)
        };
        self.timer += 1;
        match self.phase {
            0 => {
                let err = drive_to(&mut a, math::sub(handle, [0.10, 0.0, 0.0]), 2.0);
                if (err < 0.015 && yaw_err.abs() < 0.03 && wrist_err.abs() < 0.05)
                    || self.timer > 120
                {
                    self.phase = 1;
                    self.timer = 0;
                }
                a[11] = 1.0;
            }
            1 => {
                let err = drive_to(&mut a, math::add(handle, [0.012, 0.0, 0.0]), 1.5);
                if err < 0.01 || self.timer > 40 {
                    self.phase = 2;
                    self.timer = 0;
                }
                a[11] = 1.0;
            }
            2 => {
                a[2] = 0.0;
                if self.timer >= 8 {
                    self.phase = 3;
                }
                a[11] = -1.0;
            }
            _ => {
                a[2] = 0.0;
                a[11] = -1.0;
                if qpos < self.target_qpos + 0.01 {
                    // Back away along world −x at 0.15 m/s.
                    let (c, sn) = (base_yaw.cos(), base_yaw.sin());
                    a[0] = -0.15 * c / 0.5;
                    a[1] = 0.15 * sn / 0.5;
                }
            }
        }
        a
    }
}
