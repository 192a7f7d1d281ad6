//! The Franka Panda of ManiSkill2 (`panda_v2.urdf`, `panda_v3.urdf`), turned into MJCF from the
//! wheel's own URDF at model-build time, and the robot queries tasks share (TCP pose, grasp
//! and static checks).
//!
//! The conversion keeps the URDF's kinematics, joint limits, inertials and collision shapes
//! (link STL meshes, the 4 boxes per finger). Visuals reuse the collision meshes: the wheel's
//! DAE visuals are not readable by MuJoCo. Robot geoms never collide with each other (SAPIEN
//! disables most adjacent pairs through the SRDF; MuJoCo-side exclusion of all of them keeps
//! the arm free of spurious self-contacts); `panda_link0` does not collide at all, as it rests
//! on the ground.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use s2v_sim::{AssetSource, Data, Model, ObjKind, SimError};

use super::math::{self, Pose, V3};
use super::urdf::{GeometryShape, Joint, JointKind, Urdf};

/// Which ManiSkill2 Panda description a task uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PandaVariant {
    /// `panda_v2.urdf`.
    V2,
    /// `panda_v3.urdf`: v2 plus the RealSense `camera_link` on the hand (PegInsertionSide).
    V3,
}

impl PandaVariant {
    fn file(self) -> &'static str {
        match self {
            PandaVariant::V2 => "descriptions/panda_v2.urdf",
            PandaVariant::V3 => "descriptions/panda_v3.urdf",
        }
    }
}

pub const ARM_JOINTS: [&str; 7] = [
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
];
pub const FINGER_JOINTS: [&str; 2] = ["panda_finger_joint1", "panda_finger_joint2"];
/// Robot base pose in the stationary tasks (`pick_and_place/base_env.py`).
pub const BASE_POS: V3 = [-0.615, 0.0, 0.0];
/// PD drive gains and force limit of every joint (`agents/configs/panda/defaults.py`).
pub const DRIVE_KP: f64 = 1000.0;
pub const DRIVE_KD: f64 = 100.0;
pub const DRIVE_FORCE_LIMIT: f64 = 100.0;
/// Reflected rotor inertia of the joints. The URDF has none and PhysX needs none, but a
/// 15 g finger pressed by a 1000 N/m drive chatters against MuJoCo's contacts without it.
pub const FINGER_ARMATURE: f64 = 0.1;
pub const ARM_ARMATURE: f64 = 0.0;
/// Finger friction (the "gripper" material); objects use the scene default 1.0.
pub const FINGER_FRICTION: f64 = 2.0;
/// Torsional friction (m) of the finger pads: SAPIEN gives them a 0.1 m friction patch, which
/// stops a pinched cube from pivoting about the closing axis; MuJoCo's analogue is condim 4
/// torsional friction. 0.05 is a compromise between that patch and a real pad.
pub const FINGER_TORSION: f64 = 0.05;

/// The MJCF pieces of the robot: assets, the body tree (to place in `<worldbody>`) and the
/// actuators.
pub struct RobotXml {
    pub assets: String,
    pub bodies: String,
    pub actuators: String,
    /// Folder the mesh file names are relative to (the compiler's `meshdir`).
    pub mesh_dir: PathBuf,
}

fn fmt3(v: V3) -> String {
    format!("{} {} {}", v[0], v[1], v[2])
}
fn fmt4(q: [f64; 4]) -> String {
    format!("{} {} {} {}", q[0], q[1], q[2], q[3])
}

/// Builds the robot's MJCF from the unpacked wheel's URDF, with its base at [`BASE_POS`].
pub fn panda_xml(variant: PandaVariant) -> Result<RobotXml, SimError> {
    let path = AssetSource::ManiSkill2.path(variant.file())?;
    if !path.is_file() {
        return Err(SimError::ModelNotFound { path });
    }
    let err = |message: String| SimError::ModelLoad {
        source_name: path.display().to_string(),
        message,
    };
    let urdf = Urdf::load(&path).map_err(err)?;
    let description_dir = path.parent().unwrap().to_path_buf();
    let mut meshes = Vec::new();
    let mut bodies = String::new();
    write_body(
        &urdf,
        urdf.root,
        None,
        &mut meshes,
        &mut bodies,
        &description_dir,
    )
    .map_err(err)?;

    let mut assets = String::new();
    for (name, file) in &meshes {
        let _ = writeln!(assets, r#"<mesh name="{name}" file="{file}"/>"#);
    }
    let mut actuators = String::new();
    for j in ARM_JOINTS.iter().chain(FINGER_JOINTS.iter()) {
        let _ = writeln!(
            actuators,
            r#"<position name="{j}" joint="{j}" kp="{DRIVE_KP}" kv="{DRIVE_KD}" ctrllimited="false" forcelimited="true" forcerange="-{DRIVE_FORCE_LIMIT} {DRIVE_FORCE_LIMIT}"/>"#
        );
    }
    Ok(RobotXml {
        assets,
        bodies,
        actuators,
        mesh_dir: description_dir,
    })
}

fn write_body(
    urdf: &Urdf,
    link_index: usize,
    joint: Option<&Joint>,
    meshes: &mut Vec<(String, String)>,
    out: &mut String,
    description_dir: &Path,
) -> Result<(), String> {
    let link = &urdf.links[link_index];
    let name = &link.name;
    let (pos, quat) = match joint {
        Some(j) => (j.origin.pos, j.origin.quat),
        None => (BASE_POS, [1.0, 0.0, 0.0, 0.0]),
    };
    let _ = writeln!(
        out,
        r#"<body name="{name}" pos="{}" quat="{}">"#,
        fmt3(pos),
        fmt4(quat)
    );
    if let Some(j) = joint {
        let kind = match j.kind {
            JointKind::Revolute => Some("hinge"),
            JointKind::Prismatic => Some("slide"),
            JointKind::Fixed => None,
            JointKind::Continuous => {
                return Err(format!("joint {}: unsupported type continuous", j.name))
            }
        };
        if let Some(kind) = kind {
            let armature = if kind == "slide" {
                FINGER_ARMATURE
            } else {
                ARM_ARMATURE
            };
            let _ = writeln!(
                out,
                r#"<joint name="{}" type="{kind}" axis="{}" range="{} {}" limited="true" armature="{armature}"/>"#,
                j.name,
                fmt3(j.axis),
                j.limits.0,
                j.limits.1
            );
        }
    }
    if let Some(i) = link.inertial {
        let t = i.inertia;
        let _ = writeln!(
            out,
            r#"<inertial pos="{}" mass="{}" fullinertia="{} {} {} {} {} {}"/>"#,
            fmt3(i.pos),
            i.mass,
            t[0],
            t[1],
            t[2],
            t[3],
            t[4],
            t[5]
        );
    }
    let is_finger = name.contains("finger");
    for (k, g) in link.collisions.iter().enumerate() {
        let class = if name == "panda_link0" {
            "robot_base"
        } else if is_finger {
            "finger"
        } else {
            "robot"
        };
        let geom_name = format!("{name}_collision_{k}");
        let shape = match &g.shape {
            GeometryShape::Mesh { file, .. } => {
                if !file.is_file() {
                    return Err(format!("mesh {} is missing", file.display()));
                }
                // Relative to the compiler's meshdir, as the URDF writes it.
                let relative = file.strip_prefix(description_dir).unwrap_or(file);
                let mesh = format!("{name}_mesh_{k}");
                meshes.push((mesh.clone(), relative.display().to_string()));
                format!(r#"type="mesh" mesh="{mesh}""#)
            }
            GeometryShape::Box { half } => format!(r#"type="box" size="{}""#, fmt3(*half)),
            _ => {
                return Err(format!(
                    "link {name}: only mesh and box collisions are expected"
                ))
            }
        };
        let _ = writeln!(
            out,
            r#"<geom name="{geom_name}" class="{class}" {shape} pos="{}" quat="{}"/>"#,
            fmt3(g.origin.pos),
            fmt4(g.origin.quat)
        );
    }
    let _ = writeln!(out, r#"<site name="{name}" size="0.005" group="5"/>"#);
    for j in urdf.joints.iter().filter(|j| j.parent == link_index) {
        write_body(urdf, j.child, Some(j), meshes, out, description_dir)?;
    }
    out.push_str("</body>\n");
    Ok(())
}

/// The `<default>` classes the robot geoms use.
pub fn default_classes() -> String {
    format!(
        r#"<default class="robot"><geom contype="2" conaffinity="1" group="1" rgba="0.92 0.92 0.94 1" density="0"/></default>
<default class="robot_base"><geom contype="0" conaffinity="0" group="1" rgba="0.92 0.92 0.94 1" density="0"/></default>
<default class="finger"><geom contype="2" conaffinity="1" group="1" rgba="0.25 0.25 0.27 1" density="0" friction="{FINGER_FRICTION} {FINGER_TORSION} 0.0001" condim="4" solref="{solref}" solimp="{solimp}"/></default>
"#,
        solref = super::scene::SOLREF,
        solimp = super::scene::SOLIMP,
    )
}

/// Ids of the robot's parts in a compiled model.
#[derive(Clone, Debug)]
pub struct Panda {
    pub arm_qpos: [usize; 7],
    pub arm_dof: [usize; 7],
    pub finger_qpos: [usize; 2],
    pub finger_dof: [usize; 2],
    pub arm_range: [(f64, f64); 7],
    pub actuators: [usize; 9],
    pub tcp_site: usize,
    pub left_finger_body: usize,
    pub right_finger_body: usize,
    pub hand_body: usize,
    /// All dofs of the robot (gravity compensation acts on them).
    pub dofs: Vec<usize>,
}

impl Panda {
    pub fn bind(model: &Model) -> Result<Self, SimError> {
        let mut arm_qpos = [0; 7];
        let mut arm_dof = [0; 7];
        let mut arm_range = [(0.0, 0.0); 7];
        for (k, name) in ARM_JOINTS.iter().enumerate() {
            let j = model.require_id(ObjKind::Joint, name)?;
            arm_qpos[k] = model.jnt_qposadr()[j] as usize;
            arm_dof[k] = model.jnt_dofadr()[j] as usize;
            arm_range[k] = (model.jnt_range()[2 * j], model.jnt_range()[2 * j + 1]);
        }
        let mut finger_qpos = [0; 2];
        let mut finger_dof = [0; 2];
        for (k, name) in FINGER_JOINTS.iter().enumerate() {
            let j = model.require_id(ObjKind::Joint, name)?;
            finger_qpos[k] = model.jnt_qposadr()[j] as usize;
            finger_dof[k] = model.jnt_dofadr()[j] as usize;
        }
        let mut actuators = [0; 9];
        for (k, name) in ARM_JOINTS.iter().chain(FINGER_JOINTS.iter()).enumerate() {
            actuators[k] = model.require_id(ObjKind::Actuator, name)?;
        }
        let dofs = arm_dof.iter().chain(finger_dof.iter()).copied().collect();
        Ok(Self {
            arm_qpos,
            arm_dof,
            finger_qpos,
            finger_dof,
            arm_range,
            actuators,
            tcp_site: model.require_id(ObjKind::Site, "panda_hand_tcp")?,
            left_finger_body: model.require_id(ObjKind::Body, "panda_leftfinger")?,
            right_finger_body: model.require_id(ObjKind::Body, "panda_rightfinger")?,
            hand_body: model.require_id(ObjKind::Body, "panda_hand")?,
            dofs,
        })
    }

    /// qpos (9) in ManiSkill order: 7 arm joints then the two fingers.
    pub fn qpos(&self, data: &Data) -> [f64; 9] {
        let q = data.qpos();
        let mut out = [0.0; 9];
        for (o, &i) in out
            .iter_mut()
            .zip(self.arm_qpos.iter().chain(&self.finger_qpos))
        {
            *o = q[i];
        }
        out
    }

    pub fn qvel(&self, data: &Data) -> [f64; 9] {
        let v = data.qvel();
        let mut out = [0.0; 9];
        for (o, &i) in out
            .iter_mut()
            .zip(self.arm_dof.iter().chain(&self.finger_dof))
        {
            *o = v[i];
        }
        out
    }

    pub fn set_qpos(&self, data: &mut Data, q: &[f64; 9]) {
        let qpos = data.qpos_mut();
        for (&v, &i) in q.iter().zip(self.arm_qpos.iter().chain(&self.finger_qpos)) {
            qpos[i] = v;
        }
    }

    pub fn tcp_pose(&self, data: &Data) -> Pose {
        site_pose(data, self.tcp_site)
    }

    /// `check_robot_static`: every arm joint slower than `threshold` rad/s.
    pub fn is_static(&self, data: &Data, threshold: f64) -> bool {
        let v = self.qvel(data);
        v[..7].iter().all(|w| w.abs() <= threshold)
    }

    /// Sum of the contact forces that bodies `object` exert on `finger`, in world coordinates.
    pub fn contact_force_on(&self, data: &Data, finger: usize, object: usize) -> V3 {
        let model = data.model();
        let geom_body = model.geom_bodyid();
        let mut total = [0.0; 3];
        for i in 0..data.ncon() {
            let (g1, g2) = data.contact_geoms(i);
            let (b1, b2) = (geom_body[g1] as usize, geom_body[g2] as usize);
            let sign = if b1 == finger && b2 == object {
                // The contact force acts on geom2 along +normal; the finger is geom1.
                -1.0
            } else if b2 == finger && b1 == object {
                1.0
            } else {
                continue;
            };
            let (frame, f) = data.contact_frame_force(i);
            let world = math::mat_t_vec(&frame, f);
            total = math::add(total, math::scale(world, sign));
        }
        total
    }

    /// `check_grasp`: both fingers push on the object (impulse over one 2 ms substep of at
    /// least 1e-6 N·s) and each push is within `max_angle_deg` of that finger's opening
    /// direction.
    pub fn check_grasp(&self, data: &Data, object: usize, max_angle_deg: f64) -> bool {
        const MIN_IMPULSE: f64 = 1e-6;
        self.check_grasp_min_impulse(data, object, max_angle_deg, MIN_IMPULSE)
    }

    /// ManiSkill3's `Panda.is_grasping(min_force=0.5, max_angle=85)`: as [`Self::check_grasp`]
    /// but each finger must push with at least `min_force_n` newtons. ManiSkill2's 1e-6 N·s
    /// per 2 ms substep is 5e-4 N: a touch on both sides already counts as a grasp there.
    pub fn check_grasp_min_force(
        &self,
        data: &Data,
        object: usize,
        max_angle_deg: f64,
        min_force_n: f64,
    ) -> bool {
        let impulse = min_force_n * data.model().timestep();
        self.check_grasp_min_impulse(data, object, max_angle_deg, impulse)
    }

    fn check_grasp_min_impulse(
        &self,
        data: &Data,
        object: usize,
        max_angle_deg: f64,
        min_impulse: f64,
    ) -> bool {
        let dt = data.model().timestep();
        let ok = |finger: usize, sign: f64| {
            let force = self.contact_force_on(data, finger, object);
            let impulse = math::norm(force) * dt;
            if impulse < min_impulse {
                return false;
            }
            let open = math::scale(math::column(&data.body_xmat(finger), 1), sign);
            let cos = (math::dot(open, force) / math::norm(force)).clamp(-1.0, 1.0);
            cos.acos().to_degrees() <= max_angle_deg
        };
        ok(self.left_finger_body, 1.0) && ok(self.right_finger_body, -1.0)
    }
}

pub fn site_pose(data: &Data, site: usize) -> Pose {
    let p: V3 = data.site_xpos()[3 * site..3 * site + 3].try_into().unwrap();
    let r: [f64; 9] = data.site_xmat()[9 * site..9 * site + 9].try_into().unwrap();
    Pose::new(p, r)
}

pub fn body_pose(data: &Data, body: usize) -> Pose {
    Pose::new(data.body_xpos(body), data.body_xmat(body))
}
