//! `envs/pick_and_place/stack_cube.py` (StackCube-v0): put the red cube A on the green cube B
//! and let go.
//!
//! State observation (55): agent 25; extra tcp_pose 7, cubeA_pose 7, cubeB_pose 7,
//! tcp_to_cubeA_pos 3, tcp_to_cubeB_pos 3, cubeA_to_cubeB_pos 3. The rgbd extra keeps
//! tcp_pose only (32).

use rand_distr::{Distribution, Uniform};
use s2v_sim::{Data, Model, SimError};

use super::math::{self, V3};
use super::scene::TaskObjects;
use super::{free_box_xml, ControlMode, Ctx, Evaluation, FreeBody, ManiTask, RewardVersion};
use crate::TaskRng;

pub const HALF: f64 = 0.02;
/// Fully open gripper width (both finger limits), `get_qlimits()[-1, 1] * 2`.
const GRIPPER_WIDTH: f64 = 0.08;

pub struct StackCube {
    cubes: Option<(FreeBody, FreeBody)>,
}

impl StackCube {
    pub fn new() -> Self {
        Self { cubes: None }
    }
    pub fn cube_a(&self) -> &FreeBody {
        &self.cubes.as_ref().expect("task is bound").0
    }
    pub fn cube_b(&self) -> &FreeBody {
        &self.cubes.as_ref().expect("task is bound").1
    }

    /// `_check_cubeA_on_cubeB`.
    pub fn a_on_b(&self, data: &Data) -> bool {
        let d = math::sub(self.cube_a().pose(data).p, self.cube_b().pose(data).p);
        let xy = (d[0] * d[0] + d[1] * d[1]).sqrt();
        xy <= (2.0 * HALF * HALF).sqrt() + 0.005 && (d[2] - 2.0 * HALF).abs() <= 0.005
    }
}

impl Default for StackCube {
    fn default() -> Self {
        Self::new()
    }
}

/// `UniformSampler` over x ∈ [−0.1, 0.1], y ∈ [−0.2, 0.2]: the second position is redrawn (up
/// to 100 times) until it is more than two radii from the first.
fn sample_pair(rng: &mut TaskRng, radius: f64) -> ([f64; 2], [f64; 2]) {
    let (ux, uy) = (Uniform::new(-0.1f64, 0.1), Uniform::new(-0.2f64, 0.2));
    let a = [ux.sample(rng), uy.sample(rng)];
    let mut b = a;
    for _ in 0..100 {
        b = [ux.sample(rng), uy.sample(rng)];
        if ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt() > 2.0 * radius {
            break;
        }
    }
    (a, b)
}

impl ManiTask for StackCube {
    fn name(&self) -> &'static str {
        "stack-cube"
    }
    fn reference(&self) -> &'static str {
        "StackCube-v0"
    }
    fn default_control(&self) -> ControlMode {
        ControlMode::PdEeDeltaPos
    }
    fn base_camera(&self) -> (V3, V3) {
        ([0.3, 0.0, 0.6], [-0.1, 0.0, 0.1])
    }
    fn objects(&self) -> TaskObjects {
        let mut bodies = free_box_xml("cubeA", [HALF; 3], [1.0, 0.0, 0.0, 1.0], 1000.0);
        bodies.push_str(&free_box_xml(
            "cubeB",
            [HALF; 3],
            [0.0, 1.0, 0.0, 1.0],
            1000.0,
        ));
        TaskObjects {
            contact: String::new(),
            assets: String::new(),
            bodies,
        }
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.cubes = Some((
            FreeBody::bind(model, "cubeA")?,
            FreeBody::bind(model, "cubeB")?,
        ));
        Ok(())
    }
    fn initialize_episode(&mut self, data: &mut Data, rng: &mut TaskRng) {
        let u = Uniform::new(-0.1, 0.1);
        let offset = [u.sample(rng), u.sample(rng)];
        let radius = (2.0 * HALF * HALF).sqrt() + 0.001;
        let (a, b) = sample_pair(rng, radius);
        let yaw = Uniform::new(0.0, 2.0 * std::f64::consts::PI);
        let (qa, qb) = (
            math::yaw_quat(yaw.sample(rng)),
            math::yaw_quat(yaw.sample(rng)),
        );
        self.cube_a()
            .set_pose(data, [offset[0] + a[0], offset[1] + a[1], HALF], qa);
        self.cube_b()
            .set_pose(data, [offset[0] + b[0], offset[1] + b[1], HALF], qb);
    }
    fn extra_obs(&self, ctx: &Ctx, state_mode: bool, out: &mut Vec<f64>) {
        let tcp = ctx.robot.tcp_pose(ctx.data);
        out.extend_from_slice(&tcp.to_vec7());
        if state_mode {
            let a = self.cube_a().pose(ctx.data);
            let b = self.cube_b().pose(ctx.data);
            out.extend_from_slice(&a.to_vec7());
            out.extend_from_slice(&b.to_vec7());
            out.extend_from_slice(&math::sub(a.p, tcp.p));
            out.extend_from_slice(&math::sub(b.p, tcp.p));
            out.extend_from_slice(&math::sub(b.p, a.p));
        }
    }
    fn evaluate(&self, ctx: &Ctx) -> Evaluation {
        let on = self.a_on_b(ctx.data);
        let still = self.cube_a().is_static(ctx.data, 1e-3, 1e-2);
        let grasped = ctx.robot.check_grasp(ctx.data, self.cube_a().body, 85.0);
        Evaluation {
            success: on && still && !grasped,
            checks: vec![
                ("is_cubaA_grasped", grasped),
                ("is_cubeA_on_cubeB", on),
                ("is_cubeA_static", still),
            ],
        }
    }
    fn dense_reward(&self, ctx: &Ctx, eval: &Evaluation, version: RewardVersion) -> f64 {
        let data = ctx.data;
        let (a, b) = (self.cube_a().pose(data), self.cube_b().pose(data));
        let tcp = ctx.robot.tcp_pose(data);
        let grasped = || ctx.robot.check_grasp(data, self.cube_a().body, 85.0);
        let q = ctx.robot.qpos(data);
        let opening = (q[7] + q[8]) / GRIPPER_WIDTH;
        let goal = math::add(b.p, [0.0, 0.0, 2.0 * HALF]);
        match version {
            RewardVersion::V1 => {
                if eval.success {
                    8.0
                } else if self.a_on_b(data) {
                    let ungrasp = if grasped() { opening } else { 1.0 };
                    let va = math::norm(self.cube_a().linvel(data));
                    let wa = math::norm(self.cube_a().angvel(data));
                    6.0 + (ungrasp + (1.0 - (10.0 * va + wa).tanh())) / 2.0
                } else if grasped() {
                    4.0 + (1.0 - (5.0 * math::norm(math::sub(goal, a.p))).tanh())
                } else {
                    2.0 + (1.0 - (5.0 * math::norm(math::sub(tcp.p, a.p))).tanh())
                }
            }
            RewardVersion::V0 => {
                if eval.success {
                    return 15.0;
                }
                // Rotation of the TCP in cube A's frame against the four top-down grasps.
                let r = math::mat_mul(&math::transpose(&a.r), &tcp.r);
                let grasps: [[f64; 9]; 4] = [
                    [0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0],
                    [0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0],
                    [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0],
                    [-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0],
                ];
                let loss = grasps
                    .iter()
                    .map(|g| {
                        let fro2: f64 = g.iter().zip(&r).map(|(x, y)| (x - y).powi(2)).sum();
                        (fro2 / 8.0).tanh()
                    })
                    .fold(f64::INFINITY, f64::min);
                let mut reward = 1.0 - loss;
                reward -=
                    math::norm(self.cube_b().linvel(data)) + math::norm(self.cube_b().angvel(data));
                reward += 1.0 - (3.0 * math::norm(math::sub(tcp.p, a.p))).tanh();
                let dxy = ((goal[0] - a.p[0]).powi(2) + (goal[1] - a.p[1]).powi(2)).sqrt();
                let on = dxy < HALF * 0.8 && (goal[2] - a.p[2]).abs() <= 0.005;
                if on {
                    reward = 10.0;
                    if grasped() {
                        reward += 2.0 * opening;
                    } else {
                        reward += 2.0;
                    }
                } else if grasped() {
                    reward += 1.0;
                    let to_goal = math::sub(goal, a.p);
                    let height = (2.0 * to_goal[2])
                        .max(0.0)
                        .max((2.0 * (-0.02 - to_goal[2])).max(0.0));
                    let reach = 2.0 * (1.0 - (5.0 * height).tanh())
                        + 4.0 * (1.0 - (5.0 * math::norm(to_goal)).tanh());
                    reward += reach.max(0.0);
                }
                reward
            }
        }
    }
    fn reward_scale(&self) -> f64 {
        15.0
    }
    fn task_state(&self) -> serde_json::Value {
        serde_json::json!({})
    }
}
