//! `dm_control/suite/point_mass.py` (`easy`: fixed actuator gains).
//!
//! Observation (4): `position` = qpos (2), `velocity` = qvel (2).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::rewards::{tol, Sigmoid, DEFAULT_VALUE_AT_MARGIN};
use super::{
    randomize_limited_and_rotational_joints, small_control_mean, DmcTask, EpisodeInit, ModelSource,
};
use crate::TaskRng;

pub struct PointMass {
    target_geom: usize,
    mass_geom: usize,
    target_size: f64,
}

impl PointMass {
    pub fn new() -> Self {
        Self {
            target_geom: 0,
            mass_geom: 0,
            target_size: 0.0,
        }
    }
}

impl Default for PointMass {
    fn default() -> Self {
        Self::new()
    }
}

impl DmcTask for PointMass {
    fn name(&self) -> String {
        "point_mass-easy".into()
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("point_mass.xml"))
    }
    fn time_limit(&self) -> f64 {
        20.0
    }
    fn pixel_action_repeat(&self) -> usize {
        2
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.target_geom = model.require_id(ObjKind::Geom, "target")?;
        self.mass_geom = model.require_id(ObjKind::Geom, "pointmass")?;
        self.target_size = model.geom_size()[3 * self.target_geom];
        Ok(())
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        randomize_limited_and_rotational_joints(init.data, rng);
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        out.extend_from_slice(data.qpos());
        out.extend_from_slice(data.qvel());
    }
    fn reward(&self, data: &Data) -> f64 {
        let g = data.geom_xpos();
        let (t, m) = (3 * self.target_geom, 3 * self.mass_geom);
        let d = (0..3)
            .map(|k| (g[t + k] - g[m + k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let near = tol(
            d,
            (0.0, self.target_size),
            self.target_size,
            Sigmoid::Gaussian,
            DEFAULT_VALUE_AT_MARGIN,
        );
        near * (small_control_mean(data.ctrl()) + 4.0) / 5.0
    }
}
