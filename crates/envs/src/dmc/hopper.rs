//! `dm_control/suite/hopper.py`: a one-legged planar hopper.
//!
//! Observation (15): `position` = qpos[1:] (6), `velocity` = qvel (7), `touch` =
//! log1p([touch_toe, touch_heel]) (2).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::rewards::{tol, Sigmoid, DEFAULT_VALUE_AT_MARGIN};
use super::{
    randomize_limited_and_rotational_joints, sensor_adr, small_control_mean, DmcTask, EpisodeInit,
    ModelSource,
};
use crate::TaskRng;

const STAND_HEIGHT: f64 = 0.6;
const HOP_SPEED: f64 = 2.0;

/// `hopping` is `hop`; otherwise `stand`.
pub struct Hopper {
    hopping: bool,
    torso: usize,
    foot: usize,
    subtree_linvel: usize,
    touch: [usize; 2],
}

impl Hopper {
    pub fn new(hopping: bool) -> Self {
        Self {
            hopping,
            torso: 0,
            foot: 0,
            subtree_linvel: 0,
            touch: [0; 2],
        }
    }
}

impl DmcTask for Hopper {
    fn name(&self) -> String {
        if self.hopping {
            "hopper-hop"
        } else {
            "hopper-stand"
        }
        .into()
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("hopper.xml"))
    }
    fn time_limit(&self) -> f64 {
        20.0
    }
    fn control_timestep(&self) -> Option<f64> {
        Some(0.02)
    }
    fn pixel_action_repeat(&self) -> usize {
        2
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.torso = model.require_id(ObjKind::Body, "torso")?;
        self.foot = model.require_id(ObjKind::Body, "foot")?;
        self.subtree_linvel = sensor_adr(model, "torso_subtreelinvel")?;
        self.touch = [
            sensor_adr(model, "touch_toe")?,
            sensor_adr(model, "touch_heel")?,
        ];
        Ok(())
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        randomize_limited_and_rotational_joints(init.data, rng);
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        out.extend_from_slice(&data.qpos()[1..]);
        out.extend_from_slice(data.qvel());
        out.extend(self.touch.map(|a| data.sensordata()[a].ln_1p()));
    }
    fn reward(&self, data: &Data) -> f64 {
        let xipos = data.xipos();
        let height = xipos[3 * self.torso + 2] - xipos[3 * self.foot + 2];
        let standing = tol(
            height,
            (STAND_HEIGHT, 2.0),
            0.0,
            Sigmoid::Gaussian,
            DEFAULT_VALUE_AT_MARGIN,
        );
        if self.hopping {
            let speed = data.sensordata()[self.subtree_linvel];
            let hopping = tol(
                speed,
                (HOP_SPEED, f64::INFINITY),
                HOP_SPEED / 2.0,
                Sigmoid::Linear,
                0.5,
            );
            standing * hopping
        } else {
            standing * (small_control_mean(data.ctrl()) + 4.0) / 5.0
        }
    }
}
