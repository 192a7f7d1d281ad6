//! `envs/pick_and_place/pick_clutter.py` (PickClutterYCB-v0) with 4–8 procedural stand-in
//! objects instead of the downloaded YCB episode file: the objects are scattered without
//! overlap and settle under gravity; the target is a random one of them, and
//! `obj_start_pos` a random point on its upper surface (ManiSkill's visible `rep_pts`).
//!
//! With real YCB models in ManiSkill's layout and its episode file beside them
//! ([`objects::clutter_episode_file`]), episodes come from that file instead, as in ManiSkill:
//! one uniformly, each object at its scale and pose (+1 mm), 20 settling substeps, the target
//! a random visible one and `obj_start_pos` one of its `rep_pts`.
//!
//! ManiSkill's robot base is at x = −0.544 here; as in TurnFaucet the scene is shifted by
//! [`SHIFT_X`] instead so the shared Panda keeps x = −0.615.
//!
//! State observation (54): agent 25; extra tcp_pose 7, goal_pos 3, obj_start_pos 3,
//! tcp_to_goal_pos 3, obj_pose 7 (COM), tcp_to_obj_pos 3, obj_to_goal_pos 3. The rgbd extra
//! keeps tcp_pose, goal_pos and obj_start_pos (38).

use std::sync::Arc;

use rand::Rng;
use rand_distr::{Distribution, Uniform};
use s2v_sim::{Data, Model, SimError};

use super::math::{self, Pose, V3};
use super::objects::{self, GraspObject};
use super::pick_single::{pick_reward_v0, settle, BoundObject, HIGH_QPOS, SETTLE_SUBSTEPS};
use super::robot::Panda;
use super::scene::TaskObjects;
use super::{ControlMode, Ctx, Evaluation, ManiTask, RewardVersion};
use crate::TaskRng;

pub const SHIFT_X: f64 = super::robot::BASE_POS[0] + 0.544;
pub const GOAL_THRESHOLD: f64 = 0.025;
/// Settling of an episode file's stored poses: one control period of scene steps.
const EPISODE_SETTLE_SUBSTEPS: usize = 20;
pub const MIN_OBJECTS: usize = 4;
pub const MAX_OBJECTS: usize = 8;
/// Region the objects are scattered over (before the shift).
const REGION: ([f64; 2], [f64; 2]) = ([-0.12, -0.2], [0.12, 0.2]);

pub struct PickClutter {
    /// Objects with their start position and orientation.
    pub objects: Vec<(GraspObject, V3, [f64; 4])>,
    /// Episodes from ManiSkill's file, and the visible points of this episode's objects.
    episodes: Option<Arc<Vec<objects::ClutterEpisode>>>,
    rep_pts: Vec<Option<Vec<V3>>>,
    /// Real models to draw from instead of stand-ins.
    real: Option<Arc<Vec<objects::RealObject>>>,
    bound: Vec<BoundObject>,
    robot: Option<Panda>,
    pub target: usize,
    pub goal: V3,
    pub obj_start_pos: V3,
}

impl PickClutter {
    pub fn new() -> Self {
        let mut task = Self {
            objects: Vec::new(),
            episodes: None,
            rep_pts: Vec::new(),
            real: None,
            bound: Vec::new(),
            robot: None,
            target: 0,
            goal: [SHIFT_X, 0.0, 0.4],
            obj_start_pos: [0.0; 3],
        };
        task.draw_objects(&mut crate::rng::task_rng(0));
        task
    }

    /// The task on real models (see [`objects::load_real_models`]).
    pub fn with_models(models: Arc<Vec<objects::RealObject>>) -> Self {
        let mut task = Self::new();
        task.real = Some(models);
        task.draw_objects(&mut crate::rng::task_rng(0));
        task
    }

    /// The task on ManiSkill's episodes over real models.
    pub fn with_episodes(
        models: Arc<Vec<objects::RealObject>>,
        episodes: Arc<Vec<objects::ClutterEpisode>>,
    ) -> Self {
        let mut task = Self::with_models(models);
        task.episodes = Some(episodes);
        task.draw_objects(&mut crate::rng::task_rng(0));
        task
    }

    fn draw_objects(&mut self, rng: &mut TaskRng) {
        self.objects.clear();
        self.rep_pts.clear();
        if let (Some(episodes), Some(models)) = (&self.episodes, &self.real) {
            let episode = &episodes[rng.gen_range(0..episodes.len())];
            let shift = |p: V3| [p[0] + SHIFT_X, p[1], p[2]];
            for a in &episode.actors {
                let object = models[a.model].at_scale(a.scale);
                let p = shift([a.pose[0], a.pose[1], a.pose[2] + 1e-3]);
                self.objects
                    .push((object, p, [a.pose[3], a.pose[4], a.pose[5], a.pose[6]]));
                self.rep_pts.push(
                    a.rep_pts
                        .as_ref()
                        .map(|pts| pts.iter().map(|&q| shift(q)).collect()),
                );
            }
            return;
        }
        let count = rng.gen_range(MIN_OBJECTS..=MAX_OBJECTS);
        let mut placed: Vec<([f64; 2], f64)> = Vec::new();
        for k in 0..count {
            let object = objects::draw_object(
                rng,
                &format!("stand-in-{k}"),
                self.real.as_deref().map(|v| &v[..]),
            );
            let size = object.bbox_size();
            let radius = 0.5 * (size[0] * size[0] + size[1] * size[1]).sqrt();
            for _ in 0..200 {
                let xy = [
                    rng.gen_range(REGION.0[0]..REGION.1[0]) + SHIFT_X,
                    rng.gen_range(REGION.0[1]..REGION.1[1]),
                ];
                let free = placed.iter().all(|(p, r)| {
                    ((p[0] - xy[0]).powi(2) + (p[1] - xy[1]).powi(2)).sqrt() > r + radius + 0.01
                });
                if free {
                    placed.push((xy, radius));
                    let yaw = rng.gen_range(0.0..std::f64::consts::TAU);
                    let pos = [xy[0], xy[1], object.rest_height() + 0.001];
                    self.objects.push((object, pos, math::yaw_quat(yaw)));
                    break;
                }
            }
        }
    }

    pub fn target_object(&self) -> &BoundObject {
        &self.bound[self.target]
    }
    pub fn obj_pose(&self, data: &Data) -> Pose {
        self.target_object().com_pose(data)
    }
}

impl Default for PickClutter {
    fn default() -> Self {
        Self::new()
    }
}

impl ManiTask for PickClutter {
    fn name(&self) -> &'static str {
        "pick-clutter"
    }
    fn reference(&self) -> &'static str {
        if self.episodes.is_some() {
            "PickClutterYCB-v0 (YCB models, ManiSkill episode file)"
        } else if self.real.is_some() {
            "PickClutterYCB-v0 (YCB models)"
        } else {
            "PickClutterYCB-v0 (procedural stand-in objects)"
        }
    }
    fn default_control(&self) -> ControlMode {
        ControlMode::PdEeDeltaPos
    }
    fn base_camera(&self) -> (V3, V3) {
        ([0.3 + SHIFT_X, 0.0, 0.6], [-0.1 + SHIFT_X, 0.0, 0.1])
    }
    fn objects(&self) -> TaskObjects {
        let mut t = TaskObjects::default();
        for (k, (object, pos, _)) in self.objects.iter().enumerate() {
            let name = format!("obj{k}");
            t.assets.push_str(&object.asset_xml(&name));
            t.bodies.push_str(&object.body_xml(&name, *pos));
        }
        t
    }
    fn reconfigure(&mut self, rng: &mut TaskRng) -> bool {
        self.draw_objects(rng);
        true
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.bound = self
            .objects
            .iter()
            .enumerate()
            .map(|(k, (o, _, _))| BoundObject::bind(model, &format!("obj{k}"), o))
            .collect::<Result<_, _>>()?;
        self.robot = Some(Panda::bind(model)?);
        Ok(())
    }
    fn initial_qpos(&self) -> [f64; 9] {
        HIGH_QPOS
    }
    fn initialize_episode(&mut self, data: &mut Data, rng: &mut TaskRng) {
        for (b, (_, pos, quat)) in self.bound.iter().zip(&self.objects) {
            b.free.set_pose(data, *pos, *quat);
        }
        data.forward();
        if self.episodes.is_some() {
            // ManiSkill settles an episode's stored poses for one control period.
            settle(data, self.robot.as_ref().unwrap(), EPISODE_SETTLE_SUBSTEPS);
            let visible: Vec<usize> = (0..self.rep_pts.len())
                .filter(|&k| self.rep_pts[k].is_some())
                .collect();
            self.target = visible[rng.gen_range(0..visible.len())];
            let pts = self.rep_pts[self.target].as_ref().unwrap();
            self.obj_start_pos = pts[rng.gen_range(0..pts.len())];
            self.goal = [
                Uniform::new(-0.15, 0.15).sample(rng) + SHIFT_X,
                Uniform::new(-0.25, 0.25).sample(rng),
                Uniform::new(0.35, 0.45).sample(rng),
            ];
            return;
        }
        settle(data, self.robot.as_ref().unwrap(), SETTLE_SUBSTEPS);
        self.target = rng.gen_range(0..self.bound.len());
        // A random point of the target's upper surface (what a camera above sees).
        let b = self.target_object();
        let pose = b.free.pose(data);
        let points: Vec<V3> = b
            .object
            .surface_points()
            .iter()
            .map(|&p| pose.to_world(p))
            .collect();
        let top = points.iter().map(|p| p[2]).fold(f64::MIN, f64::max);
        let low = points.iter().map(|p| p[2]).fold(f64::MAX, f64::min);
        let upper: Vec<V3> = points
            .into_iter()
            .filter(|p| p[2] >= 0.5 * (top + low))
            .collect();
        self.obj_start_pos = upper[rng.gen_range(0..upper.len())];
        self.goal = [
            Uniform::new(-0.15, 0.15).sample(rng) + SHIFT_X,
            Uniform::new(-0.25, 0.25).sample(rng),
            Uniform::new(0.35, 0.45).sample(rng),
        ];
    }
    fn extra_obs(&self, ctx: &Ctx, state_mode: bool, out: &mut Vec<f64>) {
        let tcp = ctx.robot.tcp_pose(ctx.data);
        out.extend_from_slice(&tcp.to_vec7());
        out.extend_from_slice(&self.goal);
        out.extend_from_slice(&self.obj_start_pos);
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
        let target = self.target_object();
        let grasped = ctx.robot.check_grasp(ctx.data, target.free.body, 60.0);
        match version {
            RewardVersion::V0 => pick_reward_v0(
                tcp,
                com,
                self.goal,
                math::norm(target.object.bbox_size()),
                grasped,
                eval.success,
            ),
            RewardVersion::V1 => {
                if eval.success {
                    return 12.0;
                }
                let mut r = 3.0 - (3.0 * math::norm(math::sub(tcp, com))).tanh();
                if grasped {
                    r += 3.0 + 3.0 * (1.0 - (3.0 * math::norm(math::sub(self.goal, com))).tanh());
                }
                r
            }
        }
    }
    fn reward_scale(&self) -> f64 {
        10.0
    }
    fn task_state(&self) -> serde_json::Value {
        let target = self.bound.get(self.target);
        serde_json::json!({
            "goal_pos": self.goal,
            "obj_start_pos": self.obj_start_pos,
            "target": self.target,
            "objects": self.objects.iter().map(|(o, _, _)| o).collect::<Vec<_>>(),
            "com_extents": target.map(|b| b.com_extents),
        })
    }
}
