//! `envs/ms1/move_bucket.py` (MoveBucket-v1) with the dual-arm mobile Panda and procedural
//! stand-in buckets ([`super::articulated::Bucket`]), or the real PartNet-Mobility buckets
//! when the user has them ([`super::partnet`]): carry a bucket with a ball in it onto
//! the 0.6 × 0.6 × 0.2 m platform at the origin and leave it upright and still.
//!
//! Versions: `-v0` keeps ManiSkill2's state observation (98: agent 44; ball state 13, bucket
//! articulation state 17 (pose 7, velocity 6, qpos and qvel padded to 2), fingers_pos 12,
//! fingers_vel 12); `-v1` is ManiSkill_Baselines' `MoveBucket_unified-v1` (54: agent 44; ball
//! position 3, bucket body pose 7). Same reward and success test in both.
//!
//! The reward's two cosine terms are NaN in ManiSkill when a vector is zero (scipy's cosine
//! distance); here a zero vector counts as orthogonal (cosine 0).
//!
//! No scripted solution: a one-hand lift by the handle (tried: base and torso placement,
//! the velocity-driven arm held by feedback) loses the round bar from the pinch once the
//! folded handle swings upright and takes the load, and the robot's body box may not enter
//! the platform's footprint, which rules out many approach sides. A reliable script needs
//! two-handed rim grasps with inverse kinematics for both joint-velocity arms.

use std::sync::Arc;

use rand::Rng;
use s2v_sim::{Data, Model, ObjKind, SimError};

use super::articulated::{Bucket, BUCKET_HANDLE_RANGE};
use super::math::{self, Pose, V3};
use super::mobile::{MobileCtx, MobileObjects, MobileRobot, MobileTask, StaticCheck};
use super::partnet::{PartNetModel, Placement};
use super::Evaluation;
use crate::TaskRng;

pub const ARM_QPOS: [f64; 9] = [0.0, 0.0, 0.0, -1.5, 0.0, 3.0, 0.78, 0.02, 0.02];
pub const INIT_HEIGHT: f64 = 0.5;
pub const BALL_RADIUS: f64 = 0.05;
const PLATFORM_HALF: V3 = [0.3, 0.3, 0.1];

/// Cosine of the angle between two vectors; 0 when either is zero (the NaN guard).
pub fn safe_cos(a: &[f64], b: &[f64]) -> f64 {
    let (na, nb) = (
        a.iter().map(|x| x * x).sum::<f64>().sqrt(),
        b.iter().map(|x| x * x).sum::<f64>().sqrt(),
    );
    if na < 1e-12 || nb < 1e-12 {
        return 0.0;
    }
    a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() / (na * nb)
}

/// The inputs of the dense reward, so tests can check the formula on constructed values.
#[derive(Clone, Debug, Default)]
pub struct BucketRewardInputs {
    /// Mean over the 4 fingertips of the distance to the bucket cloud.
    pub finger_dist: f64,
    /// Midpoints of the right and left hands' fingertips.
    pub mid_right: V3,
    pub mid_left: V3,
    /// Body COM raised by the centre offset.
    pub center: V3,
    /// (m_R − m_L) in the root frame, z component.
    pub hands_height_diff: f64,
    pub tilt: f64,
    pub action_norm: f64,
    pub com_z: f64,
    pub com_z_init: f64,
    pub root_xy: [f64; 2],
    pub lin_vel: V3,
    pub ang_speed: f64,
}

pub fn bucket_reward(x: &BucketRewardInputs) -> f64 {
    use std::f64::consts::PI;
    let mut r = -20.0;
    let d = x.finger_dist;
    r += -d - (d + 1e-5).ln().clamp(-10.0, 0.0);
    let o = 1.0
        - safe_cos(
            &math::sub(x.mid_right, x.center),
            &math::sub(x.mid_left, x.center),
        );
    r += -0.2 * (x.hands_height_diff.abs() + 1e-5).ln().clamp(-10.0, 0.0)
        - 0.2 * x.tilt
        - 1e-6 * x.action_norm;
    let mut stage = 0.0;
    let dh = (x.com_z - x.com_z_init - 0.2).abs();
    let dist = (x.root_xy[0].powi(2) + x.root_xy[1].powi(2)).sqrt();
    let speed = math::norm(x.lin_vel);
    if d < 0.1 {
        stage += 2.0;
        r += 2.0 * o;
        if dh < 0.03 {
            stage += 2.0;
            r -= (x.tilt + 1e-5).ln().clamp(-4.0, 0.0);
            if dist <= 0.3 {
                stage += 2.0;
                r += 2.0 * (-10.0 * speed).exp();
                if speed <= 0.1 && x.ang_speed <= 0.2 {
                    stage += 2.0;
                    if x.tilt <= 0.1 * PI {
                        stage += 2.0;
                    }
                }
            } else {
                let u = -safe_cos(&x.lin_vel[..2], &x.root_xy) * speed;
                r += 2.0 * (1.0 - (-u).exp()).max(-1.0) - 2.0 * dist;
            }
        } else {
            r += 2.0 * (1.0 - (-x.lin_vel[2]).exp()).max(-1.0) - 20.0 * dh;
        }
    }
    if x.tilt > 0.4 * PI {
        stage -= 2.0;
    }
    r + stage
}

struct Bound {
    /// The root link (free joint) and the body link (the handle joint's parent).
    bucket: usize,
    body_link: usize,
    bucket_qpos: usize,
    bucket_dof: usize,
    /// Bodies the reward's point clouds ride on, in `clouds` order.
    cloud_bodies: Vec<usize>,
    handle_qpos: usize,
    handle_dof: usize,
    ball: usize,
    ball_qpos: usize,
    ball_dof: usize,
}

/// What the task needs of a bucket, stand-in or real.
#[derive(Clone, Debug)]
pub struct BucketGeometry {
    /// MuJoCo names: root body, body link, handle joint.
    pub root_body: String,
    pub body_link: String,
    pub handle_joint: String,
    /// Handle joint range after the 10% trim.
    pub handle_range: (f64, f64),
    /// The body link's bounds in its frame (the ball must end up inside).
    pub body_aabb: (V3, V3),
    /// Height of the whole bucket's bounds (ball drop height, reward centre offset × 5).
    pub height: f64,
    /// Root height that puts the bottom on the ground.
    pub ground_z: f64,
    /// Surface samples per link body (the reward's bucket cloud), in each body's frame.
    pub clouds: Vec<(String, Vec<V3>)>,
}

impl BucketGeometry {
    fn stand_in(bucket: &Bucket) -> Self {
        let (body, handle) = bucket.point_clouds();
        Self {
            root_body: "bucket".into(),
            body_link: "bucket".into(),
            handle_joint: "bucket_handle_joint".into(),
            handle_range: BUCKET_HANDLE_RANGE,
            body_aabb: bucket.local_aabb(),
            height: bucket.height,
            ground_z: 0.001,
            clouds: vec![("bucket".into(), body), ("bucket_handle".into(), handle)],
        }
    }

    fn real(m: &PartNetModel, rng: &mut TaskRng) -> Self {
        let handle = m.urdf.active_joints()[0];
        let body = m.urdf.joints[handle].parent;
        let (lo, hi) = m.bounds_at(&m.rest_qpos()).unwrap_or(([0.0; 3], [0.0; 3]));
        let clouds = (0..m.urdf.links.len())
            .filter(|&l| !m.visual[l].is_empty())
            .map(|l| {
                let parts = m.visual_parts(l);
                (
                    m.body_name(REAL_PREFIX, l),
                    super::mesh_file::sample_surface(&parts, 512, rng),
                )
            })
            .collect();
        Self {
            root_body: m.body_name(REAL_PREFIX, m.urdf.root),
            body_link: m.body_name(REAL_PREFIX, body),
            handle_joint: m.joint_name(REAL_PREFIX, handle),
            handle_range: super::partnet::trimmed(m.urdf.joints[handle].limits, 0.1),
            body_aabb: super::mesh_file::bounds(&m.collision[body]).unwrap_or(([0.0; 3], [0.0; 3])),
            height: hi[2] - lo[2],
            ground_z: -lo[2],
            clouds,
        }
    }
}

/// Prefix of the real bucket's MuJoCo names (its free joint is `bucket_free`, as the
/// stand-in's).
const REAL_PREFIX: &str = "bucket";

pub struct MoveBucket {
    pub unified: bool,
    pub bucket: Bucket,
    pub geometry: BucketGeometry,
    /// Real models to draw from instead of stand-ins, and this episode's.
    models: Option<Arc<Vec<PartNetModel>>>,
    real: Option<usize>,
    pub com_z_init: f64,
    bound: Option<Bound>,
    static_check: StaticCheck,
}

impl MoveBucket {
    pub fn new(unified: bool) -> Self {
        let bucket = Bucket::random(&mut <TaskRng as rand::SeedableRng>::seed_from_u64(0));
        Self {
            unified,
            geometry: BucketGeometry::stand_in(&bucket),
            bucket,
            models: None,
            real: None,
            com_z_init: 0.0,
            bound: None,
            static_check: StaticCheck::default(),
        }
    }
    /// The task on real models (see [`super::partnet`]): each needs one or two joints, the
    /// first being the handle's.
    pub fn with_models(unified: bool, models: Arc<Vec<PartNetModel>>) -> Result<Self, String> {
        for m in models.iter() {
            let dof = m.urdf.active_joints().len();
            if !(1..=2).contains(&dof) {
                return Err(format!(
                    "bucket {}: {dof} joints; the task needs 1 or 2 (handle first)",
                    m.id
                ));
            }
            let (lo, hi) = m.urdf.joints[m.urdf.active_joints()[0]].limits;
            if !(lo.is_finite() && hi.is_finite()) {
                return Err(format!("bucket {}: the handle joint has no limits", m.id));
            }
        }
        let mut task = Self::new(unified);
        task.models = Some(models);
        task.reconfigure(&mut crate::rng::task_rng(0));
        Ok(task)
    }
    /// This episode's real model, if the task runs on real ones.
    fn real_model(&self) -> Option<&PartNetModel> {
        Some(&self.models.as_ref()?[self.real?])
    }
    fn bound(&self) -> &Bound {
        self.bound.as_ref().expect("task is bound")
    }
    pub fn bucket_pose(&self, data: &Data) -> Pose {
        super::robot::body_pose(data, self.bound().bucket)
    }
    pub fn ball_pos(&self, data: &Data) -> V3 {
        data.body_xpos(self.bound().ball)
    }
    /// qpos indices of the bucket's and the ball's free joints.
    pub fn free_qpos(&self) -> (usize, usize) {
        (self.bound().bucket_qpos, self.bound().ball_qpos)
    }
    pub fn tilt(&self, data: &Data) -> f64 {
        self.bucket_pose(data).r[8].clamp(-1.0, 1.0).acos()
    }
    /// COM of the body link.
    fn com(&self, data: &Data) -> V3 {
        let b = self.bound().body_link;
        data.xipos()[3 * b..3 * b + 3].try_into().unwrap()
    }
    fn velocity(&self, data: &Data) -> (V3, V3) {
        let v = data.qvel();
        let d = self.bound().bucket_dof;
        ([v[d], v[d + 1], v[d + 2]], [v[d + 3], v[d + 4], v[d + 5]])
    }
    pub fn reward_inputs(&self, ctx: &MobileCtx) -> BucketRewardInputs {
        let data = ctx.data;
        let pose = self.bucket_pose(data);
        let cloud: Vec<V3> = self
            .geometry
            .clouds
            .iter()
            .zip(&self.bound().cloud_bodies)
            .flat_map(|((_, points), &body)| {
                let link = super::robot::body_pose(data, body);
                points.iter().map(move |&p| link.to_world(p))
            })
            .collect();
        let tips: Vec<V3> = ctx
            .robot
            .arms
            .iter()
            .flat_map(|a| a.fingertips(data))
            .collect();
        let finger_dist = tips
            .iter()
            .map(|t| {
                cloud
                    .iter()
                    .map(|c| math::norm(math::sub(*t, *c)))
                    .fold(f64::INFINITY, f64::min)
            })
            .sum::<f64>()
            / tips.len() as f64;
        let mid = |k: usize| math::scale(math::add(tips[2 * k], tips[2 * k + 1]), 0.5);
        let (mid_right, mid_left) = (mid(0), mid(1));
        let offset = self.geometry.height / 5.0;
        let com = self.com(data);
        let (lin, ang) = self.velocity(data);
        let diff = pose.r_t_vec(math::sub(mid_right, mid_left));
        BucketRewardInputs {
            finger_dist,
            mid_right,
            mid_left,
            center: math::add(com, [0.0, 0.0, offset]),
            hands_height_diff: diff[2],
            tilt: self.tilt(data),
            action_norm: ctx.action.iter().map(|a| a * a).sum::<f64>().sqrt(),
            com_z: com[2],
            com_z_init: self.com_z_init,
            root_xy: [pose.p[0], pose.p[1]],
            lin_vel: lin,
            ang_speed: math::norm(ang),
        }
    }
}

trait RotateInto {
    fn r_t_vec(&self, v: V3) -> V3;
}
impl RotateInto for Pose {
    fn r_t_vec(&self, v: V3) -> V3 {
        math::mat_t_vec(&self.r, v)
    }
}

impl MobileTask for MoveBucket {
    fn name(&self) -> &'static str {
        "move-bucket"
    }
    fn reference(&self) -> &'static str {
        if self.models.is_some() {
            return if self.unified {
                "MoveBucket_unified-v1 (PartNet-Mobility buckets)"
            } else {
                "MoveBucket-v1 (PartNet-Mobility buckets)"
            };
        }
        if self.unified {
            "MoveBucket_unified-v1 (procedural stand-in buckets)"
        } else {
            "MoveBucket-v1 (procedural stand-in buckets)"
        }
    }
    fn dual_arm(&self) -> bool {
        true
    }
    fn objects(&self) -> MobileObjects {
        let p = PLATFORM_HALF;
        let mut bodies = format!(
            r#"<geom name="platform" class="static" type="box" size="{} {} {}" pos="0 0 {}" rgba="0.5 0.5 0.45 1"/>
"#,
            p[0], p[1], p[2], p[2]
        );
        let mut assets = String::new();
        let mut contact = String::new();
        match self.real_model() {
            None => bodies.push_str(&self.bucket.xml([1.0, 0.0, 0.001])),
            Some(m) => {
                let xml = m.mjcf(
                    &Placement {
                        prefix: REAL_PREFIX,
                        pos: [1.0, 0.0, self.geometry.ground_z],
                        quat: [1.0, 0.0, 0.0, 0.0],
                        free_root: true,
                        density: 1000.0,
                        no_self_collision: false,
                        limit_margin: 0.1,
                        rgba: [0.3, 0.5, 0.75, 1.0],
                    },
                    |_| String::new(),
                );
                assets = xml.assets;
                bodies.push_str(&xml.bodies);
                contact = xml.contact;
            }
        }
        bodies.push_str(&format!(
            r#"<body name="ball" pos="1 0 0.5"><freejoint name="ball_free"/><geom name="ball" class="object" type="sphere" size="{BALL_RADIUS}" density="1000" rgba="0.9 0.2 0.2 1"/></body>
"#
        ));
        MobileObjects {
            assets,
            bodies,
            contact,
        }
    }
    fn reconfigure(&mut self, rng: &mut TaskRng) {
        if let Some(models) = &self.models {
            let model = rng.gen_range(0..models.len());
            self.geometry = BucketGeometry::real(&models[model], rng);
            self.real = Some(model);
        } else {
            self.bucket = Bucket::random(rng);
            self.geometry = BucketGeometry::stand_in(&self.bucket);
        }
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        let joint = |n: &str| model.require_id(ObjKind::Joint, n);
        let g = &self.geometry;
        let (bf, hj, balf) = (
            joint("bucket_free")?,
            joint(&g.handle_joint)?,
            joint("ball_free")?,
        );
        let cloud_bodies = g
            .clouds
            .iter()
            .map(|(name, _)| model.require_id(ObjKind::Body, name))
            .collect::<Result<_, _>>()?;
        let q = |j: usize| model.jnt_qposadr()[j] as usize;
        let dof = |j: usize| model.jnt_dofadr()[j] as usize;
        self.bound = Some(Bound {
            bucket: model.require_id(ObjKind::Body, &g.root_body)?,
            body_link: model.require_id(ObjKind::Body, &g.body_link)?,
            bucket_qpos: q(bf),
            bucket_dof: dof(bf),
            cloud_bodies,
            handle_qpos: q(hj),
            handle_dof: dof(hj),
            ball: model.require_id(ObjKind::Body, "ball")?,
            ball_qpos: q(balf),
            ball_dof: dof(balf),
        });
        Ok(())
    }
    fn initialize_episode(&mut self, data: &mut Data, robot: &MobileRobot, rng: &mut TaskRng) {
        use std::f64::consts::PI;
        let rho = rng.gen_range(0.8..1.2);
        let theta = rng.gen_range(-PI..PI);
        let xy = [rho * theta.cos(), rho * theta.sin()];
        let yaw = rng.gen_range(-PI..PI);
        let b = self.bound();
        let (bq, hq, ballq) = (b.bucket_qpos, b.handle_qpos, b.ball_qpos);
        {
            let q = data.qpos_mut();
            q[bq..bq + 3].copy_from_slice(&[xy[0], xy[1], self.geometry.ground_z]);
            q[bq + 3..bq + 7].copy_from_slice(&math::yaw_quat(yaw));
            q[hq] = self.geometry.handle_range.0;
            let z = self.geometry.height + BALL_RADIUS;
            q[ballq..ballq + 3].copy_from_slice(&[xy[0], xy[1], z]);
            q[ballq + 3..ballq + 7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
        }
        let rho2 = rng.gen_range(0.6..0.8);
        let theta2 = theta + rng.gen_range(-0.4 * PI..0.4 * PI);
        let base = [xy[0] + rho2 * theta2.cos(), xy[1] + rho2 * theta2.sin()];
        let base_yaw = theta2 - PI + rng.gen_range(-0.05 * PI..0.05 * PI);
        robot.set_qpos(data, [base[0], base[1], base_yaw, INIT_HEIGHT], &ARM_QPOS);
        data.qvel_mut().iter_mut().for_each(|v| *v = 0.0);
        data.forward();
        // 25 substeps without the controller hook, as ManiSkill does after placing.
        for _ in 0..25 {
            data.step();
        }
        data.forward();
        self.com_z_init = self.com(data)[2];
        self.static_check.clear();
    }
    fn extra_obs(&self, ctx: &MobileCtx, state_mode: bool, out: &mut Vec<f64>) {
        let data = ctx.data;
        if !state_mode {
            for site in ["left_panda_hand_tcp", "right_panda_hand_tcp"] {
                let tcp = data
                    .model()
                    .id(ObjKind::Site, site)
                    .expect("arms have TCP sites");
                out.extend_from_slice(&super::robot::site_pose(data, tcp).to_vec7());
            }
            return;
        }
        let b = self.bound();
        let pose = self.bucket_pose(data);
        if self.unified {
            out.extend_from_slice(&self.ball_pos(data));
            out.extend_from_slice(&pose.to_vec7());
            return;
        }
        let ball = super::robot::body_pose(data, b.ball);
        out.extend_from_slice(&ball.to_vec7());
        out.extend_from_slice(&data.qvel()[b.ball_dof..b.ball_dof + 6]);
        out.extend_from_slice(&pose.to_vec7());
        let (lin, ang) = self.velocity(data);
        out.extend_from_slice(&lin);
        out.extend_from_slice(&ang);
        out.extend_from_slice(&[data.qpos()[b.handle_qpos], 0.0]);
        out.extend_from_slice(&[data.qvel()[b.handle_dof], 0.0]);
        for arm in &ctx.robot.arms {
            out.extend(arm.fingertips(data).iter().flatten());
        }
        for arm in &ctx.robot.arms {
            out.extend(arm.finger_velocities(data).iter().flatten());
        }
    }
    fn evaluate(&self, ctx: &MobileCtx) -> Evaluation {
        let data = ctx.data;
        let pose = self.bucket_pose(data);
        let (lo, hi) = self.geometry.body_aabb;
        let body = super::robot::body_pose(data, self.bound().body_link);
        let ball = body.to_local(self.ball_pos(data));
        let ball_inside = (0..3).all(|k| ball[k] > lo[k] && ball[k] < hi[k]);
        let on_platform = (pose.p[0].powi(2) + pose.p[1].powi(2)).sqrt() < 0.3;
        let upright = self.tilt(data) < 0.1 * std::f64::consts::PI;
        let (lin, ang) = self.velocity(data);
        let is_static = self.static_check.is_static(
            &pose,
            (math::norm(lin), math::norm(ang)),
            ctx.elapsed_steps,
            0.1,
            0.2,
        );
        Evaluation {
            success: ball_inside && on_platform && upright && is_static,
            checks: vec![
                ("ball_in_bucket", ball_inside),
                ("bucket_on_platform", on_platform),
                ("bucket_upright", upright),
                ("bucket_static", is_static),
            ],
        }
    }
    fn dense_reward(&self, ctx: &MobileCtx, _eval: &Evaluation) -> f64 {
        bucket_reward(&self.reward_inputs(ctx))
    }
    fn end_step(&mut self, ctx: &MobileCtx) {
        let pose = self.bucket_pose(ctx.data);
        self.static_check.remember(pose);
    }
    fn reward_scale(&self) -> f64 {
        20.0
    }
    fn task_state(&self) -> serde_json::Value {
        match self.real_model() {
            Some(m) => serde_json::json!({ "model_id": m.id, "com_z_init": self.com_z_init }),
            None => serde_json::json!({ "bucket": self.bucket, "com_z_init": self.com_z_init }),
        }
    }
}
