//! `envs/pick_and_place/pick_cube.py` (PickCube-v0): lift a 4 cm cube to a goal point.
//!
//! State observation (51): agent 25 (qpos 9, qvel 9, base pose 7); extra tcp_pose 7,
//! goal_pos 3, tcp_to_goal_pos 3, obj_pose 7, tcp_to_obj_pos 3, obj_to_goal_pos 3. The rgbd
//! extra keeps tcp_pose and goal_pos (35).

use rand_distr::{Distribution, Uniform};
use s2v_sim::{Data, Model, SimError};

use super::math::{self, V3};
use super::scene::TaskObjects;
use super::{free_box_xml, ControlMode, Ctx, Evaluation, FreeBody, ManiTask, RewardVersion};
use crate::TaskRng;

pub const CUBE_HALF: f64 = 0.02;
pub const GOAL_THRESHOLD: f64 = 0.025;
const MIN_GOAL_DIST: f64 = 0.05;
/// The goal's height above the resting cube is uniform in [0, this) m: ManiSkill2's
/// PickCube-v0, which this port follows by default (ManiSkill3's PickCube-v1: 0.3 m).
pub const GOAL_MAX_HEIGHT: f64 = 0.5;
/// The most [`PickCube::with_goal_max_height`] accepts: goals stay within the arm's reach.
pub const GOAL_MAX_HEIGHT_LIMIT: f64 = 0.5;

/// The most [`PickCube::with_grasp_min_force`] accepts (N): well above what the gripper's
/// drives can squeeze, so a larger value would only switch the grasp reward off.
pub const GRASP_MIN_FORCE_LIMIT: f64 = 50.0;

pub struct PickCube {
    cube: Option<FreeBody>,
    pub goal: V3,
    goal_max_height: f64,
    /// `None`: ManiSkill2's grasp check (any touch on both sides); `Some(f)`: ManiSkill3's,
    /// each finger pushing with at least `f` N.
    grasp_min_force: Option<f64>,
}

impl PickCube {
    pub fn new() -> Self {
        Self::with_goal_max_height(GOAL_MAX_HEIGHT)
    }
    /// Goals up to `height` m above the resting cube (ManiSkill3's PickCube-v1: 0.3).
    pub fn with_goal_max_height(height: f64) -> Self {
        Self {
            cube: None,
            goal: [0.0, 0.0, 0.1],
            goal_max_height: height,
            grasp_min_force: None,
        }
    }
    /// The dense reward's grasp check asks each finger for at least `newtons` (ManiSkill3's
    /// PickCube-v1: 0.5 N) instead of ManiSkill2's touch. Success does not use it.
    pub fn with_grasp_min_force(mut self, newtons: f64) -> Self {
        self.grasp_min_force = Some(newtons);
        self
    }
    pub fn cube(&self) -> &FreeBody {
        self.cube.as_ref().expect("task is bound")
    }
    pub fn cube_body(&self) -> usize {
        self.cube().body
    }
    pub fn cube_pose(&self, data: &Data) -> math::Pose {
        self.cube().pose(data)
    }
}

impl Default for PickCube {
    fn default() -> Self {
        Self::new()
    }
}

impl ManiTask for PickCube {
    fn name(&self) -> &'static str {
        "pick-cube"
    }
    fn reference(&self) -> &'static str {
        "PickCube-v0"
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
            assets: String::new(),
            bodies: free_box_xml("cube", [CUBE_HALF; 3], [1.0, 0.0, 0.0, 1.0], 1000.0),
        }
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.cube = Some(FreeBody::bind(model, "cube")?);
        Ok(())
    }
    fn initialize_episode(&mut self, data: &mut Data, rng: &mut TaskRng) {
        let u = Uniform::new(-0.1, 0.1);
        let xyz = [u.sample(rng), u.sample(rng), CUBE_HALF];
        let yaw = Uniform::new(0.0, 2.0 * std::f64::consts::PI).sample(rng);
        self.cube().set_pose(data, xyz, math::yaw_quat(yaw));
        for _ in 0..100 {
            let z = Uniform::new(0.0, self.goal_max_height).sample(rng) + xyz[2];
            self.goal = [u.sample(rng), u.sample(rng), z];
            if math::norm(math::sub(self.goal, xyz)) > MIN_GOAL_DIST {
                break;
            }
        }
    }
    fn extra_obs(&self, ctx: &Ctx, state_mode: bool, out: &mut Vec<f64>) {
        let tcp = ctx.robot.tcp_pose(ctx.data);
        out.extend_from_slice(&tcp.to_vec7());
        out.extend_from_slice(&self.goal);
        if state_mode {
            let obj = self.cube_pose(ctx.data);
            out.extend_from_slice(&math::sub(self.goal, tcp.p));
            out.extend_from_slice(&obj.to_vec7());
            out.extend_from_slice(&math::sub(obj.p, tcp.p));
            out.extend_from_slice(&math::sub(self.goal, obj.p));
        }
    }
    fn evaluate(&self, ctx: &Ctx) -> Evaluation {
        let placed = math::norm(math::sub(self.goal, self.cube_pose(ctx.data).p)) <= GOAL_THRESHOLD;
        let robot_static = ctx.robot.is_static(ctx.data, 0.2);
        Evaluation {
            success: placed && robot_static,
            checks: vec![("is_obj_placed", placed), ("is_robot_static", robot_static)],
        }
    }
    fn dense_reward(&self, ctx: &Ctx, eval: &Evaluation, version: RewardVersion) -> f64 {
        if eval.success {
            return 5.0;
        }
        let obj = self.cube_pose(ctx.data).p;
        let tcp = ctx.robot.tcp_pose(ctx.data).p;
        let mut reward = 1.0 - (5.0 * math::norm(math::sub(obj, tcp))).tanh();
        let max_angle = match version {
            RewardVersion::V0 => 30.0,
            RewardVersion::V1 => 85.0,
        };
        let grasped = match self.grasp_min_force {
            None => ctx.robot.check_grasp(ctx.data, self.cube_body(), max_angle),
            Some(f) => ctx
                .robot
                .check_grasp_min_force(ctx.data, self.cube_body(), max_angle, f),
        };
        if grasped {
            let to_goal = math::norm(math::sub(self.goal, obj));
            reward += 1.0 + (1.0 - (5.0 * to_goal).tanh());
            if version == RewardVersion::V1 && to_goal <= GOAL_THRESHOLD {
                let qvel = ctx.robot.qvel(ctx.data);
                let speed = qvel[..7].iter().map(|v| v * v).sum::<f64>().sqrt();
                reward += 1.0 - (5.0 * speed).tanh();
            }
        }
        reward
    }
    fn reward_scale(&self) -> f64 {
        5.0
    }
    fn task_state(&self) -> serde_json::Value {
        serde_json::json!({ "goal_pos": self.goal })
    }
}
