//! The MJCF scene every stationary ManiSkill2 task shares: ManiSkill's ground plane at z = 0
//! (the "table"), its lights, the Panda with its hand camera, the fixed `base_camera`, and the
//! task's own objects.

use std::fmt::Write;

use s2v_sim::SimError;

use super::math::{self, V3};
use super::robot::{self, PandaVariant};

/// Vertical field of view of every ManiSkill2 camera here (π/2; the hand camera's 1.57).
pub const BASE_FOVY: f64 = std::f64::consts::FRAC_PI_2;
pub const HAND_FOVY: f64 = 1.57;
/// Ground colour of `_add_ground`.
const GROUND_RGB: [f64; 3] = [0.06, 0.08, 0.12];

/// Stiffer contacts than MuJoCo's default (time constant 20 ms), so a 25 N finger squeeze
/// on a 64 g cube does not sink millimetres into it; PhysX contacts are rigid.
pub const SOLREF: &str = "0.004 1";
pub const SOLIMP: &str = "0.95 0.99 0.001";

/// What a task adds to the scene.
#[derive(Default)]
pub struct TaskObjects {
    pub assets: String,
    /// Bodies, sites and geoms placed directly in `<worldbody>`.
    pub bodies: String,
    /// `<exclude>` pairs for `<contact>`.
    pub contact: String,
}

/// MuJoCo camera quaternion for a camera whose SAPIEN frame (x forward, y left, z up) has
/// rotation `r_sapien` in its parent frame.
pub fn mujoco_camera_quat(r_sapien: &math::M3) -> [f64; 4] {
    // MuJoCo cameras look along −z with y up: columns [−y, z, −x] of the SAPIEN frame.
    let c = [0.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    math::mat_to_quat(&math::mat_mul(r_sapien, &c))
}

/// `sapien_utils.look_at`: a camera at `eye` looking at `target` with world z up.
fn look_at_xyaxes(eye: V3, target: V3) -> String {
    let forward = math::normalize(math::sub(target, eye));
    let left = math::normalize(math::cross([0.0, 0.0, 1.0], forward));
    let up = math::cross(forward, left);
    let right = math::scale(left, -1.0);
    format!(
        "{} {} {} {} {} {}",
        right[0], right[1], right[2], up[0], up[1], up[2]
    )
}

fn hand_camera_xml(variant: PandaVariant) -> (&'static str, String) {
    match variant {
        PandaVariant::V2 => {
            // SAPIEN's mount quaternion (0, 0.7071068, 0, 0.7071068) from `base_env.py`.
            let h = std::f64::consts::FRAC_1_SQRT_2;
            let q = mujoco_camera_quat(&math::quat_to_mat([0.0, h, 0.0, h]));
            (
                "panda_hand",
                format!(
                    r#"<camera name="hand_camera" pos="0.0464982 -0.0200011 0.0360011" quat="{} {} {} {}" fovy="{}"/>"#,
                    q[0],
                    q[1],
                    q[2],
                    q[3],
                    HAND_FOVY.to_degrees()
                ),
            )
        }
        PandaVariant::V3 => {
            let q = mujoco_camera_quat(&math::quat_to_mat([1.0, 0.0, 0.0, 0.0]));
            (
                "camera_link",
                format!(
                    r#"<camera name="hand_camera" quat="{} {} {} {}" fovy="{}"/>"#,
                    q[0],
                    q[1],
                    q[2],
                    q[3],
                    HAND_FOVY.to_degrees()
                ),
            )
        }
    }
}

/// The full MJCF text of a task's scene.
pub fn scene_xml(
    name: &str,
    variant: PandaVariant,
    base_camera: (V3, V3),
    objects: &TaskObjects,
) -> Result<String, SimError> {
    let robot = robot::panda_xml(variant)?;
    let (mount, camera) = hand_camera_xml(variant);
    let anchor = format!(r#"<body name="{mount}" "#);
    let at = robot
        .bodies
        .find(&anchor)
        .ok_or_else(|| SimError::UnknownName {
            kind: "body",
            name: mount.into(),
            model: name.into(),
        })?;
    let line_end = at + robot.bodies[at..].find('\n').unwrap() + 1;
    let mut bodies = robot.bodies.clone();
    bodies.insert_str(line_end, &format!("{camera}\n"));

    let mut xml = String::new();
    let _ = write!(
        xml,
        r#"<mujoco model="{name}">
<compiler angle="radian" meshdir="{mesh_dir}" autolimits="true" balanceinertia="true"/>
<option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
<statistic extent="1" center="0 0 0.2"/>
<visual>
  <map znear="0.01" zfar="10"/>
  <headlight ambient="0.3 0.3 0.3" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
  <global offwidth="512" offheight="512"/>
  <quality shadowsize="2048"/>
</visual>
<default>
{classes}<default class="object"><geom contype="1" conaffinity="3" friction="1 0.005 0.0001" condim="4" solref="{SOLREF}" solimp="{SOLIMP}"/></default>
<default class="static"><geom contype="1" conaffinity="3" friction="1 0.005 0.0001" condim="3" solref="{SOLREF}" solimp="{SOLIMP}"/></default>
</default>
<asset>
{robot_assets}{task_assets}</asset>
<worldbody>
<light name="key" directional="true" pos="0 0 2" dir="1 1 -1" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1" castshadow="true"/>
<light name="top" directional="true" pos="0 0 2" dir="0 0 -1" diffuse="0.35 0.35 0.35" specular="0 0 0" castshadow="false"/>
<geom name="ground" class="static" type="plane" size="4 4 0.1" rgba="{gr} {gg} {gb} 1"/>
<camera name="base_camera" pos="{ex} {ey} {ez}" xyaxes="{xyaxes}" fovy="{fovy}"/>
{bodies}{task_bodies}</worldbody>
<contact>
{task_contact}</contact>
<actuator>
{actuators}</actuator>
</mujoco>
"#,
        mesh_dir = robot.mesh_dir.display(),
        classes = robot::default_classes(),
        robot_assets = robot.assets,
        task_assets = objects.assets,
        gr = GROUND_RGB[0],
        gg = GROUND_RGB[1],
        gb = GROUND_RGB[2],
        ex = base_camera.0[0],
        ey = base_camera.0[1],
        ez = base_camera.0[2],
        xyaxes = look_at_xyaxes(base_camera.0, base_camera.1),
        fovy = BASE_FOVY.to_degrees(),
        task_bodies = objects.bodies,
        task_contact = objects.contact,
        actuators = robot.actuators,
    );
    Ok(xml)
}
