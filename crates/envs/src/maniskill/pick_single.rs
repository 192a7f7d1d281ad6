//! `envs/pick_and_place/pick_single.py` (PickSingleYCB-v0) with procedural stand-ins for the
//! YCB models (see [`super::objects`]; `S2V_YCB_DIR` loads real meshes instead).
//!
//! State observation (51): agent 25; extra tcp_pose 7, goal_pos 3, tcp_to_goal_pos 3,
//! obj_pose 7 (centre-of-mass frame, principal axes), tcp_to_obj_pos 3, obj_to_goal_pos 3.
//! The rgbd extra keeps tcp_pose and goal_pos (35).

use std::sync::Arc;

use rand_distr::{Distribution, Uniform};
use s2v_sim::{Data, Model, SimError};

use super::math::{self, Pose, V3};
use super::objects::{self, GraspObject};
use super::scene::TaskObjects;
use super::{ControlMode, Ctx, Evaluation, FreeBody, ManiTask, RewardVersion, REST_QPOS};
use crate::TaskRng;

pub const GOAL_THRESHOLD: f64 = 0.025;
const MIN_GOAL_DIST: f64 = 0.05;
/// Scaled bbox height above which the robot starts in the "high" pose.
const HIGH_POSE_HEIGHT: f64 = 0.15;
/// ManiSkill2's "v1 / high" initial pose.
pub const HIGH_QPOS: [f64; 9] = [
    0.0,
    0.0,
    0.0,
    -2.0 * std::f64::consts::PI / 3.0,
    0.0,
    2.0 * std::f64::consts::PI / 3.0,
    std::f64::consts::FRAC_PI_4,
    0.04,
    0.04,
];
/// Physics substeps the object settles for before the episode starts (0.5 s).
pub const SETTLE_SUBSTEPS: usize = 250;

/// A free graspable object bound to a compiled model.
pub struct BoundObject {
    pub object: GraspObject,
    pub free: FreeBody,
    /// Half extents along the centre-of-mass frame's axes.
    pub com_extents: V3,
}

impl BoundObject {
    pub fn bind(model: &Model, name: &str, object: &GraspObject) -> Result<Self, SimError> {
        let free = FreeBody::bind(model, name)?;
        let b = free.body;
        let ipos: V3 = model.body_ipos()[3 * b..3 * b + 3].try_into().unwrap();
        let iquat: [f64; 4] = model.body_iquat()[4 * b..4 * b + 4].try_into().unwrap();
        let r = math::quat_to_mat(iquat);
        let mut ext = [0.0f64; 3];
        for p in object.surface_points() {
            let local = math::mat_t_vec(&r, math::sub(p, ipos));
            for k in 0..3 {
                ext[k] = ext[k].max(local[k].abs());
            }
        }
        Ok(Self {
            object: object.clone(),
            free,
            com_extents: ext,
        })
    }

    /// Pose of the centre-of-mass frame (ManiSkill's `obj_pose`).
    pub fn com_pose(&self, data: &Data) -> Pose {
        com_pose(data, self.free.body)
    }
}

/// World pose of a body's inertial frame.
pub fn com_pose(data: &Data, body: usize) -> Pose {
    let p: V3 = data.xipos()[3 * body..3 * body + 3].try_into().unwrap();
    let r: [f64; 9] = data.ximat()[9 * body..9 * body + 9].try_into().unwrap();
    Pose::new(p, r)
}

/// Lets the objects settle under gravity with the robot held at its current pose, then
/// puts the robot back exactly and zeroes the object velocities.
pub fn settle(data: &mut Data, robot: &super::robot::Panda, substeps: usize) {
    let q = robot.qpos(data);
    for (k, &a) in robot.actuators.iter().enumerate() {
        data.ctrl_mut()[a] = q[k];
    }
    for _ in 0..substeps {
        data.step();
    }
    robot.set_qpos(data, &q);
    data.qvel_mut().iter_mut().for_each(|v| *v = 0.0);
    data.forward();
}

/// The reward terms PickSingle and PickClutter share (`compute_dense_reward`, v0).
pub fn pick_reward_v0(
    tcp: V3,
    com: V3,
    goal: V3,
    bbox_diagonal: f64,
    grasped: bool,
    success: bool,
) -> f64 {
    if success {
        return 10.0;
    }
    let reach = (math::norm(math::sub(tcp, com)) - bbox_diagonal).max(0.0);
    let mut r = 1.0 - (3.0 * reach).tanh();
    if grasped {
        r += 3.0 + 3.0 * (1.0 - (3.0 * math::norm(math::sub(goal, com))).tanh());
    }
    r
}

pub struct PickSingle {
    pub object: GraspObject,
    /// Real models to draw from instead of stand-ins.
    real: Option<Arc<Vec<objects::RealObject>>>,
    bound: Option<BoundObject>,
    pub goal: V3,
    robot: Option<super::robot::Panda>,
}

impl PickSingle {
    pub fn new() -> Self {
        Self {
            object: GraspObject::random(&mut crate::rng::task_rng(0), "stand-in"),
            real: None,
            bound: None,
            goal: [0.0, 0.0, 0.1],
            robot: None,
        }
    }
    /// The task on real models (see [`objects::load_real_models`]).
    pub fn with_models(models: Arc<Vec<objects::RealObject>>) -> Self {
        let mut task = Self::new();
        task.object = models[0].object.clone();
        task.real = Some(models);
        task
    }
    pub fn bound(&self) -> &BoundObject {
        self.bound.as_ref().expect("task is bound")
    }
    pub fn obj_pose(&self, data: &Data) -> Pose {
        self.bound().com_pose(data)
    }
}

impl Default for PickSingle {
    fn default() -> Self {
        Self::new()
    }
}

impl ManiTask for PickSingle {
    fn name(&self) -> &'static str {
        "pick-single"
    }
    fn reference(&self) -> &'static str {
        if self.real.is_some() {
            "PickSingleYCB-v0 (YCB models)"
        } else {
            "PickSingleYCB-v0 (procedural stand-in objects)"
        }
    }
    fn default_control(&self) -> ControlMode {
        ControlMode::PdEeDeltaPos
    }
    fn base_camera(&self) -> (V3, V3) {
        ([0.3, 0.0, 0.6], [-0.1, 0.0, 0.1])
    }
    fn objects(&self) -> TaskObjects {
        TaskObjects {
            contact: String::new(),
            assets: self.object.asset_xml("obj"),
            bodies: self
                .object
                .body_xml("obj", [0.0, 0.0, self.object.rest_height()]),
        }
    }
    fn reconfigure(&mut self, rng: &mut TaskRng) -> bool {
        self.object = objects::draw_object(rng, "stand-in", self.real.as_deref().map(|v| &v[..]));
        true
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.bound = Some(BoundObject::bind(model, "obj", &self.object)?);
        self.robot = Some(super::robot::Panda::bind(model)?);
        Ok(())
    }
    fn initial_qpos(&self) -> [f64; 9] {
        if self.object.bbox_size()[2] > HIGH_POSE_HEIGHT {
            HIGH_QPOS
        } else {
            REST_QPOS
        }
    }
    fn initialize_episode(&mut self, data: &mut Data, rng: &mut TaskRng) {
        let u = Uniform::new(-0.1, 0.1);
        let xyz = [
            u.sample(rng),
            u.sample(rng),
            self.object.rest_height() + 0.002,
        ];
        let yaw = Uniform::new(0.0, std::f64::consts::TAU).sample(rng);
        self.bound().free.set_pose(data, xyz, math::yaw_quat(yaw));
        data.forward();
        settle(data, self.robot.as_ref().unwrap(), SETTLE_SUBSTEPS);
        let com = self.obj_pose(data).p;
        let gx = Uniform::new(-0.15, 0.15);
        let gy = Uniform::new(-0.25, 0.25);
        let gz = Uniform::new(0.0, 0.5);
        for _ in 0..100 {
            self.goal = [
                gx.sample(rng),
                gy.sample(rng),
                (com[2] + gz.sample(rng)).min(0.5),
            ];
            if math::norm(math::sub(self.goal, com)) > MIN_GOAL_DIST {
                break;
            }
        }
    }
    fn extra_obs(&self, ctx: &Ctx, state_mode: bool, out: &mut Vec<f64>) {
        let tcp = ctx.robot.tcp_pose(ctx.data);
        out.extend_from_slice(&tcp.to_vec7());
        out.extend_from_slice(&self.goal);
        if state_mode {
            let obj = self.obj_pose(ctx.data);
            out.extend_from_slice(&math::sub(self.goal, tcp.p));
            out.extend_from_slice(&obj.to_vec7());
            out.extend_from_slice(&math::sub(obj.p, tcp.p));
            out.extend_from_slice(&math::sub(self.goal, obj.p));
        }
    }
    fn evaluate(&self, ctx: &Ctx) -> Evaluation {
        let placed = math::norm(math::sub(self.goal, self.obj_pose(ctx.data).p)) <= GOAL_THRESHOLD;
        let robot_static = ctx.robot.is_static(ctx.data, 0.2);
        Evaluation {
            success: placed && robot_static,
            checks: vec![("is_obj_placed", placed), ("is_robot_static", robot_static)],
        }
    }
    fn dense_reward(&self, ctx: &Ctx, eval: &Evaluation, version: RewardVersion) -> f64 {
        let com = self.obj_pose(ctx.data).p;
        let tcp = ctx.robot.tcp_pose(ctx.data).p;
        let body = self.bound().free.body;
        match version {
            RewardVersion::V0 => pick_reward_v0(
                tcp,
                com,
                self.goal,
                math::norm(self.object.bbox_size()),
                ctx.robot.check_grasp(ctx.data, body, 30.0),
                eval.success,
            ),
            RewardVersion::V1 => {
                let origin = self.bound().free.pose(ctx.data).p;
                let mut r = 1.0 + (1.0 - (5.0 * math::norm(math::sub(origin, tcp))).tanh());
                if ctx.robot.check_grasp(ctx.data, body, 85.0) {
                    r += 1.0 + (1.0 - (5.0 * math::norm(math::sub(self.goal, origin))).tanh());
                    if math::norm(math::sub(self.goal, com)) <= GOAL_THRESHOLD {
                        let q = ctx.robot.qvel(ctx.data);
                        let speed = q[..7].iter().map(|v| v * v).sum::<f64>().sqrt();
                        r += 1.0 + (1.0 - (5.0 * speed).tanh());
                        if eval.success {
                            r += 1.0;
                        }
                    }
                }
                r
            }
        }
    }
    fn reward_scale(&self) -> f64 {
        10.0
    }
    fn task_state(&self) -> serde_json::Value {
        let b = self.bound.as_ref();
        serde_json::json!({
            "goal_pos": self.goal,
            "model_id": self.object.model_id,
            "shape": self.object.shape,
            "mass": self.object.mass,
            "bbox_size": self.object.bbox_size(),
            "com_extents": b.map(|b| b.com_extents),
        })
    }
}

/// Scripted pick: hover over the object with the fingers closing across its narrowest
/// near-horizontal principal axis, descend to a few centimetres below its top, close, and
/// carry the centre of mass to the goal. Reads the state (ManiSkill layout) and the object's
/// principal extents from `task_state`.
#[derive(Default)]
pub struct PickSingleScript {
    /// Half extents of the object along its COM-frame axes.
    pub extents: V3,
    /// Index of the COM pose in the state (38 for PickSingle, 41 for PickClutter).
    pub obj_at: usize,
    phase: usize,
    timer: usize,
    hold: Option<math::M3>,
}

impl PickSingleScript {
    pub fn new(obj_at: usize) -> Self {
        Self {
            obj_at,
            ..Self::default()
        }
    }

    /// World yaw that turns the TCP closing axis (its y) onto the object's narrowest
    /// near-horizontal axis, modulo half turns; and the object's top height above its COM.
    fn grasp_geometry(&self, s: &[f64], obj: &Pose) -> (f64, f64) {
        let mut best = (f64::INFINITY, 0.0);
        let mut top = 0.0;
        for k in 0..3 {
            let axis = math::column(&obj.r, k);
            top += self.extents[k] * axis[2].abs();
            if axis[2].abs() < 0.75 && self.extents[k] < best.0 {
                best = (self.extents[k], axis[1].atan2(axis[0]));
            }
        }
        let tcp_y = math::column(&super::scripted::pose_at(s, 25).r, 1);
        let delta = best.1 - tcp_y[1].atan2(tcp_y[0]);
        let half = std::f64::consts::PI;
        (delta - half * (delta / half).round(), top)
    }
}

impl super::scripted::ScriptedPolicy for PickSingleScript {
    fn reset(&mut self) {
        *self = Self::new(if self.obj_at == 0 { 38 } else { self.obj_at });
    }
    fn observe_task(&mut self, task_state: &serde_json::Value) {
        if let Some(e) = task_state["com_extents"].as_array() {
            for (x, v) in self.extents.iter_mut().zip(e) {
                *x = v.as_f64().unwrap_or(0.03);
            }
        }
    }
    fn act(&mut self, s: &[f64]) -> Vec<f64> {
        use super::scripted::{pose_at, servo, turned, vec3, CLOSE, OPEN};
        let tcp = vec3(s, 25);
        let goal = vec3(s, 32);
        let obj = pose_at(s, self.obj_at);
        let (yaw, top) = self.grasp_geometry(s, &obj);
        let grasp_z = (obj.p[2] + top - 0.03).max(obj.p[2] - 0.02).max(0.015);
        let grasp = [obj.p[0], obj.p[1], grasp_z];
        let above = [obj.p[0], obj.p[1], obj.p[2] + top + 0.05];
        let aligned = turned(s, yaw);
        self.timer += 1;
        match self.phase {
            0 => {
                if math::norm(math::sub(above, tcp)) < 0.015 && yaw.abs() < 0.03 {
                    self.phase = 1;
                }
                if self.timer > 80 {
                    self.phase = 1;
                }
                servo(s, above, &aligned, 1.0, OPEN)
            }
            1 => {
                if math::norm(math::sub(grasp, tcp)) < 0.006 {
                    self.phase = 2;
                    self.timer = 0;
                    self.hold = Some(aligned);
                }
                servo(s, grasp, &aligned, 0.6, OPEN)
            }
            2 => {
                if self.timer >= 6 {
                    self.phase = 3;
                }
                servo(s, tcp, &self.hold.unwrap(), 1.0, CLOSE)
            }
            _ => servo(
                s,
                math::add(tcp, math::sub(goal, obj.p)),
                &self.hold.unwrap(),
                0.5,
                CLOSE,
            ),
        }
    }
}
