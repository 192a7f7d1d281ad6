//! ManiSkill's MS1 mobile Panda (`mobile_panda_single_arm.urdf`, `mobile_panda_dual_arm.urdf`)
//! and the environment the drawer and bucket tasks share (`envs/ms1/base_env.py`).
//!
//! The robot: base joints x, y (prismatic) and yaw, a torso height joint, the 10 kg
//! `adjustable_body` box (it collides with task objects but not with the ground, as ManiSkill's
//! collision group bit 30 does) and one or two Panda arms. The arms reuse the Panda MJCF
//! generated from `panda_v2.urdf` (link1 onward; the mobile URDFs mount joint1 directly on
//! `body_link`), with `right_`/`left_` name prefixes. Sciurus17 body meshes are drawn but do
//! not collide.
//!
//! Control `base_pd_joint_vel_arm_pd_joint_vel`: ego-centric base velocity (vx, vy rotated
//! by the yaw into world joint velocities, yaw rate, torso velocity; damping 1000, limit 500),
//! arm joint velocities (damping 100, limit 100) and the mimic gripper. Layout 12-D single
//! arm `[base 4, right arm 7, right gripper]`, 20-D dual arm `[base 4, left arm 7, left
//! gripper, right arm 7, right gripper]`. Gravity and Coriolis forces of every robot joint are
//! compensated, as `compute_passive_force` does.
//!
//! Cameras: three `overhead_camera_i` on `mobile_base` 1.5 m up, yaw 0/−120/+120°, pitched
//! 45° down, fovy 60°; the paper renders them at 125 × 50 and stacks them along channels.
//! Qpos order of the dual arm (right arm then left) is an unverified reading of the URDF.

use std::fmt::Write;
use std::sync::Arc;

use s2v_sim::{AssetSource, Data, Model, ObjKind, SimError};

use super::math::{self, Pose, V3};
use super::robot;
use crate::rng::task_rng;
use crate::{
    CameraInfo, Env, EnvError, ImageSpec, Observation, PhysicsState, PixelConfig, PixelRenderer,
    Pixels, TaskRng, TaskSpec, TimeStep,
};

pub const EPISODE_STEPS: usize = super::EPISODE_STEPS;
pub const SUBSTEPS: usize = 25;
/// Base velocity bounds: ego-centric vx, vy (m/s), yaw rate (rad/s), torso (m/s). ManiSkill
/// writes 3.14, not π.
#[allow(clippy::approx_constant)]
pub const BASE_VEL_BOUNDS: [f64; 4] = [0.5, 0.5, 3.14, 0.5];
#[allow(clippy::approx_constant)]
pub const ARM_VEL_BOUND: f64 = 3.14;
pub const BASE_DAMPING: f64 = 1000.0;
pub const BASE_FORCE_LIMIT: f64 = 500.0;
pub const ARM_DAMPING: f64 = 100.0;
pub const ARM_FORCE_LIMIT: f64 = 100.0;
/// Mount of each arm's joint 1 on `body_link` (xyz, roll), as the URDF writes them.
#[allow(clippy::approx_constant)]
const RIGHT_MOUNT: (V3, f64) = ([0.08083, -0.3012, 0.2885], 1.57079);
#[allow(clippy::approx_constant)]
const LEFT_MOUNT: (V3, f64) = ([0.08083, 0.3012, 0.2885], -1.57079);
/// Overhead cameras (SAPIEN wxyz quaternions on `mobile_base`).
const OVERHEAD_QUATS: [[f64; 4]; 3] = [
    [0.9238795, 0.0, 0.3826834, 0.0],
    [0.46193977, 0.33141357, 0.19134172, -0.80010315],
    [-0.46193977, 0.33141357, -0.19134172, -0.80010315],
];
pub const OVERHEAD_FOVY_DEG: f64 = 60.0;
pub const IMAGE_WIDTH: usize = 125;
pub const IMAGE_HEIGHT: usize = 50;
/// Offsets of `get_ee_coords_sample` along the approach axis from each finger's origin.
pub fn finger_sample_offsets() -> [f64; 10] {
    std::array::from_fn(|i| 0.052 - 0.004125 * i as f64)
}
/// `get_ee_coords`: 0.035 m along the approach axis beyond the finger origin.
pub const FINGERTIP_OFFSET: f64 = 0.035;

/// Collision bits: the robot body collides with task objects (which carry bit 4 in their
/// affinity) but not with the ground.
pub const TASK_GEOM_BITS: &str = r#"contype="1" conaffinity="7""#;

/// One arm's ids.
#[derive(Clone, Debug)]
pub struct Arm {
    pub qpos: [usize; 9],
    pub dof: [usize; 9],
    pub vel_actuators: [usize; 7],
    pub finger_actuators: [usize; 2],
    pub hand_body: usize,
    /// [finger joint 2's link (right finger), finger joint 1's link (left finger)].
    pub finger_bodies: [usize; 2],
}

impl Arm {
    fn bind(model: &Model, prefix: &str) -> Result<Self, SimError> {
        let joint = |n: &str| model.require_id(ObjKind::Joint, &format!("{prefix}{n}"));
        let mut qpos = [0; 9];
        let mut dof = [0; 9];
        let names: Vec<&str> = robot::ARM_JOINTS
            .iter()
            .chain(robot::FINGER_JOINTS.iter())
            .copied()
            .collect();
        for (k, n) in names.iter().enumerate() {
            let j = joint(n)?;
            qpos[k] = model.jnt_qposadr()[j] as usize;
            dof[k] = model.jnt_dofadr()[j] as usize;
        }
        let act = |n: &str| model.require_id(ObjKind::Actuator, &format!("{prefix}{n}"));
        let mut vel_actuators = [0; 7];
        for (k, n) in robot::ARM_JOINTS.iter().enumerate() {
            vel_actuators[k] = act(n)?;
        }
        let body = |n: &str| model.require_id(ObjKind::Body, &format!("{prefix}{n}"));
        Ok(Self {
            qpos,
            dof,
            vel_actuators,
            finger_actuators: [act(robot::FINGER_JOINTS[0])?, act(robot::FINGER_JOINTS[1])?],
            hand_body: body("panda_hand")?,
            finger_bodies: [body("panda_rightfinger")?, body("panda_leftfinger")?],
        })
    }

    pub fn hand_pose(&self, data: &Data) -> Pose {
        robot::body_pose(data, self.hand_body)
    }

    /// `get_ee_coords`: [right finger tip, left finger tip].
    pub fn fingertips(&self, data: &Data) -> [V3; 2] {
        let z = math::column(&data.body_xmat(self.hand_body), 2);
        self.finger_bodies
            .map(|b| math::add(data.body_xpos(b), math::scale(z, FINGERTIP_OFFSET)))
    }

    /// `get_ee_coords_sample`: 10 points per finger along the approach axis.
    pub fn finger_samples(&self, data: &Data) -> [[V3; 10]; 2] {
        let z = math::column(&data.body_xmat(self.hand_body), 2);
        let offsets = finger_sample_offsets();
        self.finger_bodies.map(|b| {
            let o = data.body_xpos(b);
            offsets.map(|d| math::add(o, math::scale(z, d)))
        })
    }

    /// Linear velocities of the finger links (same order as the tips).
    pub fn finger_velocities(&self, data: &Data) -> [V3; 2] {
        self.finger_bodies.map(|b| {
            let v = data.object_velocity(ObjKind::Body, b, false);
            [v[3], v[4], v[5]]
        })
    }
}

/// The mobile robot's ids.
#[derive(Clone, Debug)]
pub struct MobileRobot {
    /// qpos of x, y, yaw, height.
    pub base_qpos: [usize; 4],
    pub base_dof: [usize; 4],
    pub base_actuators: [usize; 4],
    pub mobile_base_body: usize,
    /// Right arm first; the left arm follows on the dual-arm robot.
    pub arms: Vec<Arm>,
    pub dofs: Vec<usize>,
}

const BASE_JOINTS: [&str; 4] = [
    "root_x_axis_joint",
    "root_y_axis_joint",
    "root_z_rotation_joint",
    "linear_actuator_height",
];

impl MobileRobot {
    pub fn bind(model: &Model, dual: bool) -> Result<Self, SimError> {
        let mut base_qpos = [0; 4];
        let mut base_dof = [0; 4];
        let mut base_actuators = [0; 4];
        for (k, n) in BASE_JOINTS.iter().enumerate() {
            let j = model.require_id(ObjKind::Joint, n)?;
            base_qpos[k] = model.jnt_qposadr()[j] as usize;
            base_dof[k] = model.jnt_dofadr()[j] as usize;
            base_actuators[k] = model.require_id(ObjKind::Actuator, n)?;
        }
        let mut arms = vec![Arm::bind(model, "right_")?];
        if dual {
            arms.push(Arm::bind(model, "left_")?);
        }
        let mut dofs: Vec<usize> = base_dof.to_vec();
        for a in &arms {
            dofs.extend_from_slice(&a.dof);
        }
        Ok(Self {
            base_qpos,
            base_dof,
            base_actuators,
            mobile_base_body: model.require_id(ObjKind::Body, "mobile_base")?,
            arms,
            dofs,
        })
    }

    /// Sets base (x, y, yaw, height) and every arm to `arm` (9 values).
    pub fn set_qpos(&self, data: &mut Data, base: [f64; 4], arm: &[f64; 9]) {
        let q = data.qpos_mut();
        for (k, &i) in self.base_qpos.iter().enumerate() {
            q[i] = base[k];
        }
        for a in &self.arms {
            for (k, &i) in a.qpos.iter().enumerate() {
                q[i] = arm[k];
            }
        }
    }

    pub fn base(&self, data: &Data) -> [f64; 4] {
        self.base_qpos.map(|i| data.qpos()[i])
    }

    /// `DummyMobileAgent.get_proprioception`: qpos[3:], qvel[3:], base_pos 2,
    /// base_orientation 1, base_vel 2, base_ang_vel 1.
    pub fn proprioception(&self, data: &Data, out: &mut Vec<f64>) {
        let (q, v) = (data.qpos(), data.qvel());
        out.push(q[self.base_qpos[3]]);
        for a in &self.arms {
            out.extend(a.qpos.iter().map(|&i| q[i]));
        }
        out.push(v[self.base_dof[3]]);
        for a in &self.arms {
            out.extend(a.dof.iter().map(|&i| v[i]));
        }
        out.extend_from_slice(&[
            q[self.base_qpos[0]],
            q[self.base_qpos[1]],
            q[self.base_qpos[2]],
        ]);
        out.extend_from_slice(&[
            v[self.base_dof[0]],
            v[self.base_dof[1]],
            v[self.base_dof[2]],
        ]);
    }

    /// Maps a normalised action to velocity and gripper targets.
    pub fn apply_action(&self, data: &mut Data, action: &[f64]) {
        let a: Vec<f64> = action.iter().map(|x| x.clamp(-1.0, 1.0)).collect();
        let yaw = data.qpos()[self.base_qpos[2]];
        let (vx, vy) = (a[0] * BASE_VEL_BOUNDS[0], a[1] * BASE_VEL_BOUNDS[1]);
        let world = [
            vx * yaw.cos() - vy * yaw.sin(),
            vx * yaw.sin() + vy * yaw.cos(),
            a[2] * BASE_VEL_BOUNDS[2],
            a[3] * BASE_VEL_BOUNDS[3],
        ];
        let ctrl = data.ctrl_mut();
        for (k, &u) in self.base_actuators.iter().enumerate() {
            ctrl[u] = world[k];
        }
        // Action order: left arm first on the dual robot (`sides = ["left", "right"]`).
        let order: Vec<&Arm> = if self.arms.len() == 2 {
            vec![&self.arms[1], &self.arms[0]]
        } else {
            vec![&self.arms[0]]
        };
        for (s, arm) in order.iter().enumerate() {
            let chunk = &a[4 + 8 * s..4 + 8 * (s + 1)];
            for (k, &u) in arm.vel_actuators.iter().enumerate() {
                ctrl[u] = chunk[k] * ARM_VEL_BOUND;
            }
            let target = super::controllers::GRIPPER_LOW
                + (chunk[7] + 1.0) / 2.0
                    * (super::controllers::GRIPPER_HIGH - super::controllers::GRIPPER_LOW);
            for &u in &arm.finger_actuators {
                ctrl[u] = target;
            }
        }
    }

    pub fn action_dim(&self) -> usize {
        4 + 8 * self.arms.len()
    }
}

/// The arm subtree (link1 onward) of the generated Panda MJCF, mounted at `mount` with names
/// prefixed.
fn arm_xml(panda_bodies: &str, prefix: &str, mount: (V3, f64)) -> Result<String, String> {
    let start = panda_bodies
        .find(r#"<body name="panda_link1""#)
        .ok_or("the Panda MJCF has no panda_link1")?;
    let end = panda_bodies
        .rfind("</body>")
        .ok_or("the Panda MJCF is not closed")?;
    let sub = &panda_bodies[start..end];
    let line_end = sub.find('\n').ok_or("bad Panda MJCF")?;
    let q = math::rpy_to_quat([mount.1, 0.0, 0.0]);
    let head = format!(
        r#"<body name="panda_link1" pos="{} {} {}" quat="{} {} {} {}">"#,
        mount.0[0], mount.0[1], mount.0[2], q[0], q[1], q[2], q[3]
    );
    let text = format!("{head}{}", &sub[line_end..]);
    Ok(text.replace(r#"name="panda_"#, &format!(r#"name="{prefix}panda_"#)))
}

/// What a mobile task adds to the scene.
#[derive(Default)]
pub struct MobileObjects {
    pub assets: String,
    pub bodies: String,
    /// Extra `<contact>` entries (exclusions).
    pub contact: String,
}

/// The MS1 scene: ground (friction 0.5), lights, the mobile robot and the task's objects.
pub fn scene_xml(name: &str, dual: bool, objects: &MobileObjects) -> Result<String, SimError> {
    let panda = robot::panda_xml(robot::PandaVariant::V2)?;
    let err = |message: String| SimError::ModelLoad {
        source_name: name.to_string(),
        message,
    };
    let mut arms = arm_xml(&panda.bodies, "right_", RIGHT_MOUNT).map_err(err)?;
    if dual {
        arms.push_str(&arm_xml(&panda.bodies, "left_", LEFT_MOUNT).map_err(err)?);
    }
    let mut cameras = String::new();
    for (i, q) in OVERHEAD_QUATS.iter().enumerate() {
        let mq = super::scene::mujoco_camera_quat(&math::quat_to_mat(*q));
        let _ = writeln!(
            cameras,
            r#"<camera name="overhead_camera_{i}" pos="0 0 1.5" quat="{} {} {} {}" fovy="{OVERHEAD_FOVY_DEG}"/>"#,
            mq[0], mq[1], mq[2], mq[3]
        );
    }
    let mut actuators = String::new();
    for (j, kv) in BASE_JOINTS.iter().map(|j| (j, BASE_DAMPING)) {
        let _ = writeln!(
            actuators,
            r#"<velocity name="{j}" joint="{j}" kv="{kv}" forcelimited="true" forcerange="-{BASE_FORCE_LIMIT} {BASE_FORCE_LIMIT}"/>"#
        );
    }
    let sides: &[&str] = if dual {
        &["right_", "left_"]
    } else {
        &["right_"]
    };
    for p in sides {
        for j in robot::ARM_JOINTS {
            let _ = writeln!(
                actuators,
                r#"<velocity name="{p}{j}" joint="{p}{j}" kv="{ARM_DAMPING}" forcelimited="true" forcerange="-{ARM_FORCE_LIMIT} {ARM_FORCE_LIMIT}"/>"#
            );
        }
        for j in robot::FINGER_JOINTS {
            let _ = writeln!(
                actuators,
                r#"<position name="{p}{j}" joint="{p}{j}" kp="{kp}" kv="{kd}" forcelimited="true" forcerange="-{f} {f}"/>"#,
                kp = robot::DRIVE_KP,
                kd = robot::DRIVE_KD,
                f = robot::DRIVE_FORCE_LIMIT
            );
        }
    }
    let mut xml = String::new();
    let _ = write!(
        xml,
        r#"<mujoco model="{name}">
<compiler angle="radian" meshdir="{mesh_dir}" autolimits="true" balanceinertia="true"/>
<option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
<statistic extent="1" center="0 0 0.5"/>
<visual>
  <map znear="0.1" zfar="10"/>
  <headlight ambient="0.3 0.3 0.3" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
  <global offwidth="512" offheight="512"/>
</visual>
<default>
{classes}<default class="object"><geom {TASK_GEOM_BITS} friction="0.5 0.005 0.0001" condim="4" solref="{solref}" solimp="{solimp}"/></default>
<default class="static"><geom {TASK_GEOM_BITS} friction="0.5 0.005 0.0001" condim="3" solref="{solref}" solimp="{solimp}"/></default>
</default>
<asset>
{robot_assets}<mesh name="sciurus_base" file="sciurus17_description/meshes/visual/Base.stl"/>
<mesh name="sciurus_body" file="sciurus17_description/meshes/visual/Body.stl"/>
{task_assets}</asset>
<worldbody>
<light name="key" directional="true" pos="0 0 3" dir="1 1 -1" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
<light name="top" directional="true" pos="0 0 3" dir="0 0 -1" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
<geom name="ground" type="plane" size="10 10 0.1" contype="1" conaffinity="3" friction="0.5 0.005 0.0001" rgba="0.06 0.08 0.12 1"/>
<body name="root_arm_1_link_1">
<joint name="root_x_axis_joint" type="slide" axis="1 0 0" range="-10 10"/>
<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
<body name="root_arm_1_link_2">
<joint name="root_y_axis_joint" type="slide" axis="0 1 0" range="-10 10"/>
<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
<body name="mobile_base">
<joint name="root_z_rotation_joint" type="hinge" axis="0 0 1" limited="false"/>
<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
{cameras}<body name="adjustable_body">
<joint name="linear_actuator_height" type="slide" axis="0 0 1" range="0 1.6"/>
<inertial pos="0 0 -0.8" mass="10" diaginertia="2.2 2.2 0.11"/>
<geom name="adjustable_body" type="box" size="0.15 0.1 0.8" pos="0 0 -0.8" contype="4" conaffinity="0" rgba="0.3 0.3 0.32 1" group="1"/>
<geom name="body_base_visual" type="mesh" mesh="sciurus_base" contype="0" conaffinity="0" rgba="0.8 0.8 0.82 1" group="1"/>
<body name="body_link" pos="0 0 0.1315">
<inertial pos="0.05711 0.000372 0.238229" mass="1.482929" diaginertia="0.02 0.02 0.01"/>
<geom name="body_visual" type="mesh" mesh="sciurus_body" contype="0" conaffinity="0" rgba="0.8 0.8 0.82 1" group="1"/>
{arms}</body>
</body>
</body>
</body>
</body>
{task_bodies}</worldbody>
<contact>
{task_contact}</contact>
<actuator>
{actuators}</actuator>
</mujoco>
"#,
        mesh_dir = panda.mesh_dir.display(),
        classes = robot::default_classes(),
        solref = super::scene::SOLREF,
        solimp = super::scene::SOLIMP,
        robot_assets = panda.assets,
        task_assets = objects.assets,
        task_bodies = objects.bodies,
        task_contact = objects.contact,
    );
    Ok(xml)
}

/// MS1 `check_actor_static` by finite differences between control steps (the per-step
/// cached variant of ManiSkill_Baselines: evaluating twice in a step gives the same answer).
#[derive(Clone, Debug, Default)]
pub struct StaticCheck {
    previous: Option<Pose>,
}

impl StaticCheck {
    /// Whether the pose moved less than `max_v`·0.05 m and `max_ang_v`·0.05 (angle / π)
    /// since the last control step; on the first step the instantaneous speeds decide.
    pub fn is_static(
        &self,
        now: &Pose,
        velocity: (f64, f64),
        elapsed_steps: usize,
        max_v: f64,
        max_ang_v: f64,
    ) -> bool {
        match (&self.previous, elapsed_steps <= 1) {
            (Some(prev), false) => {
                let dp = math::norm(math::sub(now.p, prev.p));
                let rel = math::mat_mul(&math::transpose(&prev.r), &now.r);
                let angle = math::rotation_angle(&rel) / std::f64::consts::PI;
                dp <= max_v * 0.05 && angle <= max_ang_v * 0.05
            }
            _ => velocity.0 <= max_v && velocity.1 <= max_ang_v,
        }
    }
    pub fn remember(&mut self, now: Pose) {
        self.previous = Some(now);
    }
    pub fn clear(&mut self) {
        self.previous = None;
    }
}

/// Read-only view for observation, reward and success code.
pub struct MobileCtx<'a> {
    pub data: &'a Data,
    pub robot: &'a MobileRobot,
    pub elapsed_steps: usize,
    /// The last action (the bucket reward penalises its norm).
    pub action: &'a [f64],
}

/// The per-task part of an MS1 environment.
pub trait MobileTask: Send + 'static {
    fn name(&self) -> &'static str;
    fn reference(&self) -> &'static str;
    fn dual_arm(&self) -> bool;
    fn objects(&self) -> MobileObjects;
    /// Draws the per-episode model (always rebuilt: the object changes every episode).
    fn reconfigure(&mut self, rng: &mut TaskRng);
    fn bind(&mut self, model: &Model) -> Result<(), SimError>;
    /// Places robot and objects; `robot` is bound to the current model.
    fn initialize_episode(&mut self, data: &mut Data, robot: &MobileRobot, rng: &mut TaskRng);
    fn extra_obs(&self, ctx: &MobileCtx, state_mode: bool, out: &mut Vec<f64>);
    fn evaluate(&self, ctx: &MobileCtx) -> super::Evaluation;
    fn dense_reward(&self, ctx: &MobileCtx, eval: &super::Evaluation) -> f64;
    /// Called once per control step after reward (static checks remember the pose).
    fn end_step(&mut self, ctx: &MobileCtx);
    fn reward_scale(&self) -> f64;
    fn task_state(&self) -> serde_json::Value;
}

struct Sim {
    data: Data,
    robot: MobileRobot,
    pixels: Option<PixelRenderer>,
}

/// An MS1 task on MuJoCo.
pub struct MobileEnv<T: MobileTask> {
    task: T,
    reward_mode: super::RewardMode,
    pixel_config: Option<PixelConfig>,
    spec: TaskSpec,
    sim: Sim,
    steps: usize,
    needs_reset: bool,
    last_action: Vec<f64>,
}

fn build<T: MobileTask>(task: &mut T, id: &str) -> Result<(Data, MobileRobot), EnvError> {
    let sim_err = |e: SimError| EnvError::sim(id, e);
    let xml = scene_xml(id, task.dual_arm(), &task.objects()).map_err(sim_err)?;
    let path = AssetSource::ManiSkill2
        .path(format!("descriptions/s2v_{}.xml", task.name()))
        .map_err(sim_err)?;
    let model = Model::from_xml_string(&xml, path).map_err(sim_err)?;
    task.bind(&model).map_err(sim_err)?;
    let robot = MobileRobot::bind(&model, task.dual_arm()).map_err(sim_err)?;
    let mut data = Data::new(Arc::new(model));
    data.forward();
    Ok((data, robot))
}

impl<T: MobileTask> MobileEnv<T> {
    pub fn new(
        mut task: T,
        id: &str,
        reward_mode: super::RewardMode,
        pixels: Option<PixelConfig>,
    ) -> Result<Self, EnvError> {
        task.reconfigure(&mut task_rng(0));
        let (data, robot) = build(&mut task, id)?;
        let model = data.model().clone();
        let cameras = (0..model.ncam())
            .map(|i| CameraInfo {
                name: model.name_of(ObjKind::Camera, i),
                index: i,
            })
            .collect();
        let action_dim = robot.action_dim();
        let mut sim = Sim {
            data,
            robot,
            pixels: None,
        };
        let mut obs = Vec::new();
        let last_action = vec![0.0; action_dim];
        observe(&task, &sim, 0, &last_action, true, &mut obs);
        let spec = TaskSpec {
            id: id.to_string(),
            state_dim: obs.len(),
            action_dim,
            action_low: vec![-1.0; action_dim],
            action_high: vec![1.0; action_dim],
            episode_len: EPISODE_STEPS,
            control_timestep: SUBSTEPS as f64 * model.timestep(),
            substeps: SUBSTEPS,
            cameras,
            default_image: ImageSpec {
                width: IMAGE_WIDTH,
                height: IMAGE_HEIGHT,
                cameras: (0..3).map(|i| format!("overhead_camera_{i}")).collect(),
                depth: true,
                frame_stack: 1,
                action_repeat: 1,
            },
            reports_success: true,
            // The image modes insert the base pose before the extras: not a state prefix.
            visual_state_dim: 0,
            description: format!(
                "MuJoCo port of ManiSkill2 {} (base_pd_joint_vel_arm_pd_joint_vel); contact dynamics differ from PhysX",
                task.reference()
            ),
        };
        if let Some(cfg) = &pixels {
            sim.pixels = Some(PixelRenderer::new(&spec, model, cfg.clone())?);
        }
        Ok(Self {
            task,
            reward_mode,
            pixel_config: pixels,
            spec,
            sim,
            steps: 0,
            needs_reset: true,
            last_action,
        })
    }

    pub fn task(&self) -> &T {
        &self.task
    }
    pub fn task_mut(&mut self) -> &mut T {
        &mut self.task
    }
    pub fn data(&self) -> &Data {
        &self.sim.data
    }
    pub fn robot(&self) -> &MobileRobot {
        &self.sim.robot
    }
    fn ctx(&self) -> MobileCtx<'_> {
        MobileCtx {
            data: &self.sim.data,
            robot: &self.sim.robot,
            elapsed_steps: self.steps,
            action: &self.last_action,
        }
    }
    pub fn evaluate(&self) -> super::Evaluation {
        self.task.evaluate(&self.ctx())
    }
    pub fn dense_reward(&self) -> f64 {
        let ctx = self.ctx();
        let eval = self.task.evaluate(&ctx);
        self.task.dense_reward(&ctx, &eval)
    }
    /// The reduced state of the `rgbd` mode (agent with base pose 7 + reduced extra).
    pub fn rgbd_state(&self) -> Vec<f64> {
        let mut out = Vec::new();
        observe(
            &self.task,
            &self.sim,
            self.steps,
            &self.last_action,
            false,
            &mut out,
        );
        out
    }
    /// Overwrites positions and velocities and recomputes (tests build states this way).
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f64>, EnvError> {
        let m = self.sim.data.model().clone();
        if qpos.len() != m.nq() || qvel.len() != m.nv() {
            return Err(EnvError::BadOption {
                task: self.spec.id.clone(),
                reason: format!(
                    "state has {} qpos and {} qvel entries, the model has {} and {}",
                    qpos.len(),
                    qvel.len(),
                    m.nq(),
                    m.nv()
                ),
            });
        }
        self.sim.data.qpos_mut().copy_from_slice(qpos);
        self.sim.data.qvel_mut().copy_from_slice(qvel);
        self.sim.data.forward();
        self.needs_reset = false;
        let mut out = Vec::new();
        observe(
            &self.task,
            &self.sim,
            self.steps,
            &self.last_action,
            true,
            &mut out,
        );
        Ok(out)
    }

    fn simulate(&mut self, substeps: usize, compensate: bool) {
        let sim = &mut self.sim;
        for _ in 0..substeps {
            sim.data.step1();
            if compensate {
                for &dof in &sim.robot.dofs {
                    let bias = sim.data.qfrc_bias()[dof];
                    sim.data.qfrc_applied_mut()[dof] = bias;
                }
            }
            sim.data.step2();
        }
        sim.data.forward();
    }

    fn obs(&self, state_mode: bool) -> Vec<f64> {
        let mut out = Vec::new();
        observe(
            &self.task,
            &self.sim,
            self.steps,
            &self.last_action,
            state_mode,
            &mut out,
        );
        out
    }
}

fn observe<T: MobileTask>(
    task: &T,
    sim: &Sim,
    steps: usize,
    action: &[f64],
    state_mode: bool,
    out: &mut Vec<f64>,
) {
    sim.robot.proprioception(&sim.data, out);
    if !state_mode {
        // Image modes append the base pose (position, wxyz quaternion).
        let b = sim.robot.base(&sim.data);
        out.extend_from_slice(&[b[0], b[1], 0.0]);
        out.extend_from_slice(&math::yaw_quat(b[2]));
    }
    let ctx = MobileCtx {
        data: &sim.data,
        robot: &sim.robot,
        elapsed_steps: steps,
        action,
    };
    task.extra_obs(&ctx, state_mode, out);
}

impl<T: MobileTask> Env for MobileEnv<T> {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        let mut rng = task_rng(seed);
        self.task.reconfigure(&mut rng);
        let (data, robot) = build(&mut self.task, &self.spec.id)?;
        let pixels = match &self.pixel_config {
            Some(cfg) => Some(PixelRenderer::new(
                &self.spec,
                data.model().clone(),
                cfg.clone(),
            )?),
            None => None,
        };
        self.sim = Sim {
            data,
            robot,
            pixels,
        };
        self.task
            .initialize_episode(&mut self.sim.data, &self.sim.robot, &mut rng);
        self.sim.data.forward();
        self.steps = 0;
        self.last_action = vec![0.0; self.spec.action_dim];
        // Velocity targets zero, grippers at their current opening.
        let zero = self.last_action.clone();
        self.sim.robot.apply_action(&mut self.sim.data, &zero);
        for arm in &self.sim.robot.arms {
            let open = self.sim.data.qpos()[arm.qpos[7]];
            for &u in &arm.finger_actuators {
                self.sim.data.ctrl_mut()[u] = open;
            }
        }
        self.needs_reset = false;
        let pixels = self.render()?;
        Ok(TimeStep {
            obs: Observation {
                state: self.obs(true),
                pixels,
            },
            success: Some(false),
            ..TimeStep::default()
        })
    }

    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        super::episode::check_step(self.needs_reset, &self.spec, action)?;
        self.last_action = action.to_vec();
        self.sim.robot.apply_action(&mut self.sim.data, action);
        self.simulate(SUBSTEPS, true);
        self.steps += 1;
        let ctx = self.ctx();
        let eval = self.task.evaluate(&ctx);
        let reward = super::episode::reward(
            self.reward_mode,
            eval.success,
            || self.task.dense_reward(&ctx, &eval),
            || self.task.reward_scale(),
        );
        let ctx = MobileCtx {
            data: &self.sim.data,
            robot: &self.sim.robot,
            elapsed_steps: self.steps,
            action: &self.last_action,
        };
        self.task.end_step(&ctx);
        let (terminated, truncated) = super::episode::end(eval.success, self.steps);
        self.needs_reset = terminated || truncated;
        Ok(TimeStep {
            obs: Observation {
                state: self.obs(true),
                pixels: None,
            },
            reward,
            terminated,
            truncated,
            success: Some(eval.success),
        })
    }

    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        super::episode::render(self.sim.pixels.as_mut(), &mut self.sim.data)
    }

    fn physics_state(&self) -> PhysicsState {
        PhysicsState::of(&self.sim.data)
    }

    fn task_state(&self) -> serde_json::Value {
        let mut state = self.task.task_state();
        if let serde_json::Value::Object(map) = &mut state {
            map.insert("rgbd_state".into(), self.rgbd_state().into());
            map.insert("success".into(), self.evaluate().success.into());
        }
        state
    }

    fn physics(&self) -> Option<&Data> {
        Some(&self.sim.data)
    }
}
