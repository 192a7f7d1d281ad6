//! `dm_control/suite/pendulum.py`: swing a torque-limited pendulum up and hold it.
//!
//! Observation (3): `orientation` = pole [zz, xz], `velocity` = hinge qvel.

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::rewards::{tol, Sigmoid, DEFAULT_VALUE_AT_MARGIN};
use super::{uniform, DmcTask, EpisodeInit, ModelSource};
use crate::TaskRng;

pub struct Pendulum {
    pole: usize,
    hinge_qpos: usize,
    hinge_dof: usize,
}

impl Pendulum {
    pub fn new() -> Self {
        Self {
            pole: 0,
            hinge_qpos: 0,
            hinge_dof: 0,
        }
    }
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

impl DmcTask for Pendulum {
    fn name(&self) -> String {
        "pendulum-swingup".into()
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("pendulum.xml"))
    }
    fn time_limit(&self) -> f64 {
        20.0
    }
    fn pixel_action_repeat(&self) -> usize {
        2
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.pole = model.require_id(ObjKind::Body, "pole")?;
        let hinge = model.require_id(ObjKind::Joint, "hinge")?;
        self.hinge_qpos = model.jnt_qposadr()[hinge] as usize;
        self.hinge_dof = model.jnt_dofadr()[hinge] as usize;
        Ok(())
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        use std::f64::consts::PI;
        init.data.qpos_mut()[self.hinge_qpos] = uniform(rng, -PI, PI);
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        let m = data.body_xmat(self.pole);
        out.extend_from_slice(&[m[8], m[2], data.qvel()[self.hinge_dof]]);
    }
    fn reward(&self, data: &Data) -> f64 {
        let cosine_bound = 8f64.to_radians().cos();
        tol(
            data.body_xmat(self.pole)[8],
            (cosine_bound, 1.0),
            0.0,
            Sigmoid::Gaussian,
            DEFAULT_VALUE_AT_MARGIN,
        )
    }
}
