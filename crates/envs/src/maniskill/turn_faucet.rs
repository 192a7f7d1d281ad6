//! `envs/misc/turn_faucet.py` (TurnFaucet-v0) on procedural stand-in faucets
//! ([`super::articulated::Faucet`]), or on the real PartNet-Mobility faucets when the user has
//! them ([`super::partnet`]): turn the switch past 90% of its range.
//!
//! ManiSkill puts the robot base at x = −0.56 here; the shared Panda scene keeps it at
//! −0.615, so the faucet, its randomisation and the base camera are shifted by −0.055 m in x
//! instead: the robot-relative geometry is the reference's, world x coordinates in the
//! observation are 0.055 m smaller.
//!
//! State observation (40): agent 25; extra tcp_pose 7, target_angle_diff 1,
//! target_joint_axis 3, target_link_pos 3, angle_dist 1. The rgbd extra drops angle_dist (39).

use std::cell::Cell;
use std::sync::Arc;

use rand::Rng;

use rand_distr::{Distribution, Uniform};
use s2v_sim::{Data, Model, ObjKind, SimError};

use super::articulated::{Faucet, FAUCET_DENSITY, SWITCH_DAMPING, SWITCH_FRICTION};
use super::math::{self, Pose, V3};
use super::partnet::{PartNetModel, Placement};
use super::robot::Panda;
use super::scene::TaskObjects;
use super::urdf::JointKind;
use super::{ControlMode, Ctx, Evaluation, ManiTask, RewardVersion};
use crate::TaskRng;

/// World x shift that keeps the faucet where it is relative to ManiSkill's robot base.
pub const SHIFT_X: f64 = super::robot::BASE_POS[0] + 0.56;
/// TurnFaucet's initial pose, gripper closed.
pub const FAUCET_QPOS: [f64; 9] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.57, 0.785, 0.0, 0.0];

/// Surface samples of the finger collision boxes, in each geom's frame.
pub struct FingerClouds {
    geoms: Vec<(usize, Vec<V3>)>,
}

impl FingerClouds {
    pub fn bind(model: &Model, robot: &Panda) -> Self {
        let mut geoms = Vec::new();
        for g in 0..model.ngeom() {
            let body = model.geom_bodyid()[g] as usize;
            if body != robot.left_finger_body && body != robot.right_finger_body {
                continue;
            }
            let s = &model.geom_size()[3 * g..3 * g + 3];
            let mut pts = Vec::new();
            for i in -1..=1 {
                for j in -1..=1 {
                    for k in -1..=1 {
                        if i != 0 || j != 0 || k != 0 {
                            pts.push([i as f64 * s[0], j as f64 * s[1], k as f64 * s[2]]);
                        }
                    }
                }
            }
            geoms.push((g, pts));
        }
        Self { geoms }
    }

    /// All finger samples in world coordinates.
    pub fn world(&self, data: &Data) -> Vec<V3> {
        let mut out = Vec::new();
        for (g, pts) in &self.geoms {
            let p: V3 = data.geom_xpos()[3 * g..3 * g + 3].try_into().unwrap();
            let r: [f64; 9] = data.geom_xmat()[9 * g..9 * g + 9].try_into().unwrap();
            let pose = Pose::new(p, r);
            out.extend(pts.iter().map(|&q| pose.to_world(q)));
        }
        out
    }
}

/// Minimum distance between two point sets.
pub fn cloud_distance(a: &[V3], b: &[V3]) -> f64 {
    let mut best = f64::INFINITY;
    for p in a {
        for q in b {
            best = best.min(math::norm(math::sub(*p, *q)));
        }
    }
    best
}

struct Bound {
    switch_body: usize,
    joint_index: usize,
    joint_qpos: usize,
    fingers: FingerClouds,
}

/// The real model an episode uses and its target switch.
struct RealFaucet {
    model: usize,
    /// URDF indices of the target switch's link and joint.
    link: usize,
    joint: usize,
}

/// Prefix of the real faucet's MuJoCo names.
const REAL_PREFIX: &str = "faucet";

pub struct TurnFaucet {
    pub faucet: Faucet,
    /// Real models to draw from instead of stand-ins.
    models: Option<Arc<Vec<PartNetModel>>>,
    real: Option<RealFaucet>,
    pub base_pos: V3,
    pub base_yaw: f64,
    pub init_angle: f64,
    pub target_angle: f64,
    pub joint_axis: V3,
    pub link_pos: V3,
    switch_points: Vec<V3>,
    bound: Option<Bound>,
    last_angle_diff: Cell<f64>,
}

impl TurnFaucet {
    pub fn new() -> Self {
        let faucet = Faucet::random(&mut crate::rng::task_rng(0));
        Self {
            target_angle: 0.9 * faucet.range_max,
            switch_points: faucet.switch_points(),
            faucet,
            models: None,
            real: None,
            base_pos: [SHIFT_X, 0.0, 0.0],
            base_yaw: 0.0,
            init_angle: 0.0,
            joint_axis: [0.0, 0.0, 1.0],
            link_pos: [0.0; 3],
            bound: None,
            last_angle_diff: Cell::new(0.0),
        }
    }
    /// The task on real models (see [`super::partnet`]); each must have a revolute switch.
    pub fn with_models(models: Arc<Vec<PartNetModel>>) -> Result<Self, String> {
        for m in models.iter() {
            if switch_links(m).is_empty() {
                return Err(format!(
                    "faucet {}: no revolute link marked \"switch\" in its semantics",
                    m.id
                ));
            }
        }
        let mut task = Self::new();
        task.models = Some(models);
        task.reconfigure(&mut crate::rng::task_rng(0));
        Ok(task)
    }
    fn bound(&self) -> &Bound {
        self.bound.as_ref().expect("task is bound")
    }
    fn real_model(&self) -> Option<(&PartNetModel, &RealFaucet)> {
        Some((
            &self.models.as_ref()?[self.real.as_ref()?.model],
            self.real.as_ref()?,
        ))
    }
    /// The target switch's joint limits.
    fn switch_limits(&self) -> (f64, f64) {
        match self.real_model() {
            Some((m, r)) => m.urdf.joints[r.joint].limits,
            None => (0.0, self.faucet.range_max),
        }
    }
    pub fn current_angle(&self, data: &Data) -> f64 {
        data.qpos()[self.bound().joint_qpos]
    }
    /// qpos index of the switch joint.
    pub fn joint_qpos(&self) -> usize {
        self.bound().joint_qpos
    }
    /// Distance between the switch's and the fingers' surface samples.
    pub fn finger_distance(&self, data: &Data) -> f64 {
        let b = self.bound();
        let link = super::robot::body_pose(data, b.switch_body);
        let pts: Vec<V3> = self
            .switch_points
            .iter()
            .map(|&p| link.to_world(p))
            .collect();
        cloud_distance(&pts, &b.fingers.world(data))
    }
    /// Sets the reward's remembered angle difference (ManiSkill does so at reset and in
    /// `set_state`).
    pub fn sync_angle_memory(&self, data: &Data) {
        self.last_angle_diff
            .set(self.target_angle - self.current_angle(data));
    }
    /// The dense reward given the previous angle difference; `dense_reward` then remembers the
    /// current one.
    pub fn reward_terms(&self, distance: f64, angle_diff: f64, last_diff: f64) -> f64 {
        let mut r = 1.0 - (5.0 * distance).tanh();
        r += 3.0 * (1.0 - (2.0 * angle_diff.max(0.0)).tanh());
        let delta = angle_diff - last_diff;
        let turn = if angle_diff > 0.0 {
            -(2.0 * delta).tanh()
        } else {
            (2.0 * delta).tanh()
        };
        r + 5.0 * turn
    }
}

impl Default for TurnFaucet {
    fn default() -> Self {
        Self::new()
    }
}

impl ManiTask for TurnFaucet {
    fn name(&self) -> &'static str {
        "turn-faucet"
    }
    fn reference(&self) -> &'static str {
        if self.models.is_some() {
            "TurnFaucet-v0 (PartNet-Mobility faucets)"
        } else {
            "TurnFaucet-v0 (procedural stand-in faucets)"
        }
    }
    fn default_control(&self) -> ControlMode {
        ControlMode::PdEeDeltaPose
    }
    fn base_camera(&self) -> (V3, V3) {
        ([-0.4 + SHIFT_X, 0.0, 0.3], [SHIFT_X, 0.0, 0.1])
    }
    fn objects(&self) -> TaskObjects {
        let Some((m, _)) = self.real_model() else {
            return TaskObjects {
                contact: String::new(),
                assets: String::new(),
                bodies: self.faucet.body_xml(self.base_pos, self.base_yaw),
            };
        };
        let switches: Vec<usize> = switch_links(m).iter().map(|s| s.1).collect();
        let xml = m.mjcf(
            &Placement {
                prefix: REAL_PREFIX,
                pos: self.base_pos,
                quat: math::yaw_quat(self.base_yaw),
                free_root: false,
                density: m.info["density"].as_f64().unwrap_or(FAUCET_DENSITY),
                no_self_collision: false,
                limit_margin: 0.0,
                rgba: [0.667, 0.667, 0.667, 1.0],
            },
            |joint| {
                let switch = switches
                    .iter()
                    .any(|&j| m.urdf.joints[j].name == joint.name);
                // turn_faucet.py: every joint friction 1 / damping 10, switches 0.1 / 2.
                let (friction, damping) = if switch {
                    (SWITCH_FRICTION, SWITCH_DAMPING)
                } else {
                    (1.0, 10.0)
                };
                format!(r#"frictionloss="{friction}" damping="{damping}""#)
            },
        );
        TaskObjects {
            assets: xml.assets,
            bodies: xml.bodies,
            contact: xml.contact,
        }
    }
    fn reconfigure(&mut self, rng: &mut TaskRng) -> bool {
        let u = Uniform::new(-0.05, 0.05);
        let yaw = Uniform::new(-std::f64::consts::PI / 12.0, std::f64::consts::PI / 12.0);
        if let Some(models) = &self.models {
            let model = rng.gen_range(0..models.len());
            let m = &models[model];
            let switches = switch_links(m);
            let (link, joint) = switches[rng.gen_range(0..switches.len())];
            // The meta file's offset, else -bbox_min * scale (`_set_model`); 1 cm of
            // clearance on top.
            let offset_z = m.info["offset"][2]
                .as_f64()
                .or_else(|| Some(-m.info["bbox"]["min"][2].as_f64()? * m.scale))
                .unwrap_or_else(|| -m.bounds_at(&m.rest_qpos()).map_or(0.0, |b| b.0[2]));
            self.base_pos = [u.sample(rng) + SHIFT_X, u.sample(rng), offset_z + 0.01];
            self.base_yaw = yaw.sample(rng);
            self.switch_points = super::mesh_file::sample_surface(&m.collision[link], 256, rng);
            let (lo, hi) = m.urdf.joints[joint].limits;
            self.init_angle = if lo.is_finite() { lo } else { 0.0 };
            self.target_angle = if hi.is_finite() {
                lo + 0.9 * (hi - lo)
            } else {
                std::f64::consts::FRAC_PI_2
            };
            self.real = Some(RealFaucet { model, link, joint });
            return true;
        }
        self.faucet = Faucet::random(rng);
        self.switch_points = self.faucet.switch_points();
        self.base_pos = [u.sample(rng) + SHIFT_X, u.sample(rng), 0.01];
        self.base_yaw = yaw.sample(rng);
        self.init_angle = 0.0;
        self.target_angle = 0.9 * self.faucet.range_max;
        true
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        let (body, joint) = match self.real_model() {
            Some((m, r)) => (
                m.body_name(REAL_PREFIX, r.link),
                m.joint_name(REAL_PREFIX, r.joint),
            ),
            None => (
                "faucet_switch".to_string(),
                "faucet_switch_joint".to_string(),
            ),
        };
        let joint = model.require_id(ObjKind::Joint, &joint)?;
        let robot = Panda::bind(model)?;
        self.bound = Some(Bound {
            switch_body: model.require_id(ObjKind::Body, &body)?,
            joint_index: joint,
            joint_qpos: model.jnt_qposadr()[joint] as usize,
            fingers: FingerClouds::bind(model, &robot),
        });
        Ok(())
    }
    fn initial_qpos(&self) -> [f64; 9] {
        FAUCET_QPOS
    }
    fn initialize_episode(&mut self, data: &mut Data, _rng: &mut TaskRng) {
        if let Some((m, _)) = self.real_model() {
            // The qpos after loading (the target switch is set to its init angle below).
            let model = data.model().clone();
            for (&j, q) in m.urdf.active_joints().iter().zip(m.rest_qpos()) {
                if let Some(id) = model.id(ObjKind::Joint, &m.joint_name(REAL_PREFIX, j)) {
                    data.qpos_mut()[model.jnt_qposadr()[id] as usize] = q;
                }
            }
        }
        let q = self.bound().joint_qpos;
        data.qpos_mut()[q] = self.init_angle;
        data.forward();
        // The joint frame's x axis in SAPIEN is the hinge axis: MuJoCo's world joint axis.
        let j = self.bound().joint_index;
        self.joint_axis = data.xaxis()[3 * j..3 * j + 3].try_into().unwrap();
        let b = self.bound().switch_body;
        self.link_pos = data.xipos()[3 * b..3 * b + 3].try_into().unwrap();
        self.sync_angle_memory(data);
    }
    fn extra_obs(&self, ctx: &Ctx, state_mode: bool, out: &mut Vec<f64>) {
        out.extend_from_slice(&ctx.robot.tcp_pose(ctx.data).to_vec7());
        out.push(self.target_angle - self.init_angle);
        out.extend_from_slice(&self.joint_axis);
        out.extend_from_slice(&self.link_pos);
        if state_mode {
            out.push(self.target_angle - self.current_angle(ctx.data));
        }
    }
    fn evaluate(&self, ctx: &Ctx) -> Evaluation {
        let success = self.target_angle - self.current_angle(ctx.data) < 0.0;
        Evaluation {
            success,
            checks: vec![],
        }
    }
    fn dense_reward(&self, ctx: &Ctx, eval: &Evaluation, _version: RewardVersion) -> f64 {
        if eval.success {
            return 10.0;
        }
        let diff = self.target_angle - self.current_angle(ctx.data);
        let r = self.reward_terms(
            self.finger_distance(ctx.data),
            diff,
            self.last_angle_diff.get(),
        );
        self.last_angle_diff.set(diff);
        r
    }
    fn reward_scale(&self) -> f64 {
        10.0
    }
    fn task_state(&self) -> serde_json::Value {
        if let Some((m, r)) = self.real_model() {
            return serde_json::json!({
                "model_id": m.id,
                "target_link": m.urdf.links[r.link].name,
                "switch_limits": self.switch_limits(),
                "base_pos": self.base_pos,
                "base_yaw": self.base_yaw,
                "target_angle": self.target_angle,
                "joint_axis": self.joint_axis,
            });
        }
        let base = math::axis_angle([0.0, 0.0, self.base_yaw]);
        let pivot = math::add(
            self.base_pos,
            math::mat_vec(&base, [0.0, 0.0, self.faucet.pivot_height()]),
        );
        serde_json::json!({
            "faucet": self.faucet,
            "base_pos": self.base_pos,
            "base_yaw": self.base_yaw,
            "target_angle": self.target_angle,
            "pivot": pivot,
            "joint_axis": self.joint_axis,
            "lever_direction": math::mat_vec(&base, self.faucet.lever_direction()),
        })
    }
}

/// `(link, joint)` URDF indices of a model's switches: links the meta file's semantics mark
/// "switch" whose parent joint turns.
pub fn switch_links(m: &PartNetModel) -> Vec<(usize, usize)> {
    let names: Vec<&str> = m.info["semantics"]
        .as_array()
        .map(|s| {
            s.iter()
                .filter(|e| e[2].as_str() == Some("switch"))
                .filter_map(|e| e[0].as_str())
                .collect()
        })
        .unwrap_or_default();
    names
        .iter()
        .filter_map(|n| {
            let link = m.link_index(n)?;
            let joint = m.urdf.joints.iter().position(|j| j.child == link)?;
            matches!(
                m.urdf.joints[joint].kind,
                JointKind::Revolute | JointKind::Continuous
            )
            .then_some((link, joint))
        })
        .collect()
}

/// Scripted turn: lower the closed fingers beside the lever, on the side it turns away
/// from, and push it around its arc, leading the current angle by a fixed step.
#[derive(Default)]
pub struct TurnFaucetScript {
    pivot: V3,
    axis: V3,
    lever0: V3,
    length: f64,
    half_width: f64,
    phase: usize,
    timer: usize,
    hold: Option<math::M3>,
}

fn v3_of(v: &serde_json::Value) -> V3 {
    let a = v.as_array().map(|a| a.as_slice()).unwrap_or(&[]);
    let f = |k: usize| a.get(k).and_then(|x| x.as_f64()).unwrap_or(0.0);
    [f(0), f(1), f(2)]
}

impl super::scripted::ScriptedPolicy for TurnFaucetScript {
    fn reset(&mut self) {
        *self = Self::default();
    }
    fn observe_task(&mut self, t: &serde_json::Value) {
        self.pivot = v3_of(&t["pivot"]);
        self.axis = v3_of(&t["joint_axis"]);
        self.lever0 = v3_of(&t["lever_direction"]);
        self.length = t["faucet"]["lever_length"].as_f64().unwrap_or(0.08);
        self.half_width = t["faucet"]["lever_half_width"].as_f64().unwrap_or(0.01);
    }
    fn act(&mut self, s: &[f64]) -> Vec<f64> {
        use super::scripted::{pose_at, servo, vec3, CLOSE};
        let tcp = vec3(s, 25);
        let hold = *self.hold.get_or_insert(pose_at(s, 25).r);
        let angle = s[32] - s[39];
        // Where the fingers sit to push at `a`: 70% out along the lever, behind it.
        let contact = |a: f64, clearance: f64| {
            let dir = math::mat_vec(&math::axis_angle(math::scale(self.axis, a)), self.lever0);
            let tangent = math::cross(self.axis, dir);
            let p = math::add(self.pivot, math::scale(dir, 0.7 * self.length));
            let p = math::sub(p, math::scale(tangent, self.half_width + clearance));
            [p[0], p[1], self.pivot[2] - 0.008]
        };
        self.timer += 1;
        match self.phase {
            0 => {
                let above = math::add(contact(angle, 0.02), [0.0, 0.0, 0.08]);
                if math::norm(math::sub(above, tcp)) < 0.01 || self.timer > 60 {
                    self.phase = 1;
                }
                servo(s, above, &hold, 1.0, CLOSE)
            }
            1 => {
                let start = contact(angle, 0.02);
                if math::norm(math::sub(start, tcp)) < 0.006 || self.timer > 100 {
                    self.phase = 2;
                }
                servo(s, start, &hold, 0.5, CLOSE)
            }
            _ => servo(s, contact(angle + 0.3, 0.0), &hold, 0.3, CLOSE),
        }
    }
}
