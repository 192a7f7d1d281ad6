//! `dm_control/suite/walker.py`: a planar biped that stands, walks or runs.
//!
//! Observation (24): `orientations` = [xx, xz] of every body's rotation matrix except the
//! world (7 bodies → 14), `height` = torso z, `velocity` = qvel (9).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::rewards::{tol, Sigmoid, DEFAULT_VALUE_AT_MARGIN};
use super::{
    randomize_limited_and_rotational_joints, sensor_adr, DmcTask, EpisodeInit, ModelSource,
};
use crate::TaskRng;

pub const WALK_SPEED: f64 = 1.0;
pub const RUN_SPEED: f64 = 8.0;
const STAND_HEIGHT: f64 = 1.2;

/// `move_speed` 0 is `stand`.
pub struct Walker {
    move_speed: f64,
    torso: usize,
    subtree_linvel: usize,
}

impl Walker {
    pub fn new(move_speed: f64) -> Self {
        Self {
            move_speed,
            torso: 0,
            subtree_linvel: 0,
        }
    }
}

impl DmcTask for Walker {
    fn name(&self) -> String {
        if self.move_speed == 0.0 {
            "walker-stand".into()
        } else if self.move_speed == WALK_SPEED {
            "walker-walk".into()
        } else if self.move_speed == RUN_SPEED {
            "walker-run".into()
        } else {
            format!("walker-speed{}", self.move_speed)
        }
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("walker.xml"))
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
        self.subtree_linvel = sensor_adr(model, "torso_subtreelinvel")?;
        Ok(())
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        randomize_limited_and_rotational_joints(init.data, rng);
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        for m in data.xmat().chunks_exact(9).skip(1) {
            out.extend_from_slice(&[m[0], m[2]]);
        }
        out.push(data.body_xpos(self.torso)[2]);
        out.extend_from_slice(data.qvel());
    }
    fn reward(&self, data: &Data) -> f64 {
        let height = data.body_xpos(self.torso)[2];
        let standing = tol(
            height,
            (STAND_HEIGHT, f64::INFINITY),
            STAND_HEIGHT / 2.0,
            Sigmoid::Gaussian,
            DEFAULT_VALUE_AT_MARGIN,
        );
        let upright = (1.0 + data.body_xmat(self.torso)[8]) / 2.0;
        let stand = (3.0 * standing + upright) / 4.0;
        if self.move_speed == 0.0 {
            return stand;
        }
        let speed = data.sensordata()[self.subtree_linvel];
        let moving = tol(
            speed,
            (self.move_speed, f64::INFINITY),
            self.move_speed / 2.0,
            Sigmoid::Linear,
            0.5,
        );
        stand * (5.0 * moving + 1.0) / 6.0
    }
}
