//! `dm_control/suite/humanoid.py` (feature observations, not `pure_state`).
//!
//! Observation (67): `joint_angles` = qpos[7:] (21), `head_height` (1), `extremities` =
//! left hand, left foot, right hand, right foot relative to the torso in its frame (12),
//! `torso_vertical` = torso [zx, zy, zz] (3), `com_velocity` = torso subtree linvel (3),
//! `velocity` = qvel (27).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::rewards::{tol, Sigmoid, DEFAULT_VALUE_AT_MARGIN};
use super::{
    randomize_limited_and_rotational_joints, sensor_adr, small_control_mean, DmcTask, EpisodeInit,
    ModelSource,
};
use crate::TaskRng;

pub const WALK_SPEED: f64 = 1.0;
pub const RUN_SPEED: f64 = 10.0;
const STAND_HEIGHT: f64 = 1.4;

/// `move_speed` 0 is `stand`.
pub struct Humanoid {
    move_speed: f64,
    torso: usize,
    head: usize,
    limbs: [usize; 4],
    subtree_linvel: usize,
}

impl Humanoid {
    pub fn new(move_speed: f64) -> Self {
        Self {
            move_speed,
            torso: 0,
            head: 0,
            limbs: [0; 4],
            subtree_linvel: 0,
        }
    }
}

impl DmcTask for Humanoid {
    fn name(&self) -> String {
        if self.move_speed == 0.0 {
            "humanoid-stand".into()
        } else if self.move_speed == WALK_SPEED {
            "humanoid-walk".into()
        } else if self.move_speed == RUN_SPEED {
            "humanoid-run".into()
        } else {
            format!("humanoid-speed{}", self.move_speed)
        }
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("humanoid.xml"))
    }
    fn time_limit(&self) -> f64 {
        25.0
    }
    fn control_timestep(&self) -> Option<f64> {
        Some(0.025)
    }
    fn pixel_action_repeat(&self) -> usize {
        2
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.torso = model.require_id(ObjKind::Body, "torso")?;
        self.head = model.require_id(ObjKind::Body, "head")?;
        let names = ["left_hand", "left_foot", "right_hand", "right_foot"];
        for (slot, name) in self.limbs.iter_mut().zip(names) {
            *slot = model.require_id(ObjKind::Body, name)?;
        }
        self.subtree_linvel = sensor_adr(model, "torso_subtreelinvel")?;
        Ok(())
    }
    /// Re-samples until the pose has no contact, as dm_control does.
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        loop {
            randomize_limited_and_rotational_joints(init.data, rng);
            init.after_reset();
            if init.data.ncon() == 0 {
                break;
            }
        }
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        out.extend_from_slice(&data.qpos()[7..]);
        out.push(data.body_xpos(self.head)[2]);
        let frame = data.body_xmat(self.torso);
        let origin = data.body_xpos(self.torso);
        for &limb in &self.limbs {
            let p = data.body_xpos(limb);
            let d = [p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]];
            // Row vector times the rotation matrix: coordinates in the torso frame.
            out.extend((0..3).map(|j| d[0] * frame[j] + d[1] * frame[3 + j] + d[2] * frame[6 + j]));
        }
        out.extend_from_slice(&frame[6..9]);
        out.extend_from_slice(&data.sensordata()[self.subtree_linvel..self.subtree_linvel + 3]);
        out.extend_from_slice(data.qvel());
    }
    fn reward(&self, data: &Data) -> f64 {
        let standing = tol(
            data.body_xpos(self.head)[2],
            (STAND_HEIGHT, f64::INFINITY),
            STAND_HEIGHT / 4.0,
            Sigmoid::Gaussian,
            DEFAULT_VALUE_AT_MARGIN,
        );
        let upright = tol(
            data.body_xmat(self.torso)[8],
            (0.9, f64::INFINITY),
            1.9,
            Sigmoid::Linear,
            0.0,
        );
        let small_control = (4.0 + small_control_mean(data.ctrl())) / 5.0;
        let v = &data.sensordata()[self.subtree_linvel..self.subtree_linvel + 2];
        if self.move_speed == 0.0 {
            let dont_move = v
                .iter()
                .map(|&x| {
                    tol(
                        x,
                        (0.0, 0.0),
                        2.0,
                        Sigmoid::Gaussian,
                        DEFAULT_VALUE_AT_MARGIN,
                    )
                })
                .sum::<f64>()
                / 2.0;
            return small_control * standing * upright * dont_move;
        }
        let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
        let moving = tol(
            speed,
            (self.move_speed, f64::INFINITY),
            self.move_speed,
            Sigmoid::Linear,
            0.0,
        );
        small_control * standing * upright * (5.0 * moving + 1.0) / 6.0
    }
}
