//! `dm_control/suite/reacher.py`: a two-link planar arm reaching a random target.
//!
//! Observation (6): `position` = qpos (2), `to_target` = target − finger, xy (2), `velocity` =
//! qvel (2). The target's xy position is the task state (`{"target": [x, y]}`).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::rewards::{tol, Sigmoid, DEFAULT_VALUE_AT_MARGIN};
use super::{
    json_array, randomize_limited_and_rotational_joints, uniform, DmcTask, EpisodeInit, ModelEdit,
    ModelSource,
};
use crate::TaskRng;

pub const BIG_TARGET: f64 = 0.05;
pub const SMALL_TARGET: f64 = 0.015;

pub struct Reacher {
    target_size: f64,
    target_geom: usize,
    finger_geom: usize,
    finger_size: f64,
    target_z: f64,
    target: [f64; 2],
}

impl Reacher {
    pub fn new(target_size: f64) -> Self {
        Self {
            target_size,
            target_geom: 0,
            finger_geom: 0,
            finger_size: 0.0,
            target_z: 0.0,
            target: [0.0; 2],
        }
    }
}

impl DmcTask for Reacher {
    fn name(&self) -> String {
        if self.target_size == SMALL_TARGET {
            "reacher-hard"
        } else {
            "reacher-easy"
        }
        .into()
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("reacher.xml"))
    }
    fn time_limit(&self) -> f64 {
        20.0
    }
    fn pixel_action_repeat(&self) -> usize {
        4
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.target_geom = model.require_id(ObjKind::Geom, "target")?;
        self.finger_geom = model.require_id(ObjKind::Geom, "finger")?;
        self.finger_size = model.geom_size()[3 * self.finger_geom];
        self.target_z = model.geom_pos()[3 * self.target_geom + 2];
        Ok(())
    }
    fn configure_model(&self, model: &mut Model) {
        model.geom_size_mut()[3 * self.target_geom] = self.target_size;
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        randomize_limited_and_rotational_joints(init.data, rng);
        let angle = uniform(rng, 0.0, 2.0 * std::f64::consts::PI);
        let radius = uniform(rng, 0.05, 0.20);
        self.target = [radius * angle.sin(), radius * angle.cos()];
    }
    fn episode_model_edits(&self) -> Vec<ModelEdit> {
        vec![ModelEdit::GeomPos {
            geom: self.target_geom,
            pos: [self.target[0], self.target[1], self.target_z],
        }]
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        out.extend_from_slice(data.qpos());
        let g = data.geom_xpos();
        let (t, f) = (3 * self.target_geom, 3 * self.finger_geom);
        out.extend_from_slice(&[g[t] - g[f], g[t + 1] - g[f + 1]]);
        out.extend_from_slice(data.qvel());
    }
    fn reward(&self, data: &Data) -> f64 {
        let g = data.geom_xpos();
        let (t, f) = (3 * self.target_geom, 3 * self.finger_geom);
        let d = ((g[t] - g[f]).powi(2) + (g[t + 1] - g[f + 1]).powi(2)).sqrt();
        let radii = self.target_size + self.finger_size;
        tol(
            d,
            (0.0, radii),
            0.0,
            Sigmoid::Gaussian,
            DEFAULT_VALUE_AT_MARGIN,
        )
    }
    fn task_state(&self) -> serde_json::Value {
        serde_json::json!({ "target": self.target })
    }
    fn set_task_state(
        &mut self,
        _data: &mut Data,
        state: &serde_json::Value,
    ) -> Result<(), String> {
        self.target = json_array::<2>(state, "target")?;
        Ok(())
    }
}
