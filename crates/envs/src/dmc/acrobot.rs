//! `dm_control/suite/acrobot.py`: a two-link underactuated pendulum to swing up.
//!
//! Observation (6): `orientations` = [upper_arm xz, lower_arm xz, upper_arm zz, lower_arm zz]
//! (horizontal then vertical components of both links' rotation matrices), `velocity` = qvel
//! [shoulder, elbow].

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::rewards::{tol, Sigmoid, DEFAULT_VALUE_AT_MARGIN};
use super::{uniform, DmcTask, EpisodeInit, ModelSource};
use crate::TaskRng;

pub struct Acrobot {
    sparse: bool,
    arms: [usize; 2],
    joints_qpos: [usize; 2],
    tip_site: usize,
    target_site: usize,
    target_radius: f64,
}

impl Acrobot {
    pub fn new(sparse: bool) -> Self {
        Self {
            sparse,
            arms: [0; 2],
            joints_qpos: [0; 2],
            tip_site: 0,
            target_site: 0,
            target_radius: 0.0,
        }
    }
}

impl DmcTask for Acrobot {
    fn name(&self) -> String {
        if self.sparse {
            "acrobot-swingup_sparse"
        } else {
            "acrobot-swingup"
        }
        .to_string()
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("acrobot.xml"))
    }
    fn time_limit(&self) -> f64 {
        10.0
    }
    fn pixel_action_repeat(&self) -> usize {
        2
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.arms = [
            model.require_id(ObjKind::Body, "upper_arm")?,
            model.require_id(ObjKind::Body, "lower_arm")?,
        ];
        for (slot, name) in self.joints_qpos.iter_mut().zip(["shoulder", "elbow"]) {
            let j = model.require_id(ObjKind::Joint, name)?;
            *slot = model.jnt_qposadr()[j] as usize;
        }
        self.tip_site = model.require_id(ObjKind::Site, "tip")?;
        self.target_site = model.require_id(ObjKind::Site, "target")?;
        self.target_radius = model.site_size()[3 * self.target_site];
        Ok(())
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        use std::f64::consts::PI;
        for &adr in &self.joints_qpos {
            init.data.qpos_mut()[adr] = uniform(rng, -PI, PI);
        }
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        let mats = self.arms.map(|b| data.body_xmat(b));
        out.extend_from_slice(&[mats[0][2], mats[1][2], mats[0][8], mats[1][8]]);
        out.extend_from_slice(data.qvel());
    }
    fn reward(&self, data: &Data) -> f64 {
        let s = data.site_xpos();
        let (t, p) = (3 * self.target_site, 3 * self.tip_site);
        let d = (0..3)
            .map(|k| (s[t + k] - s[p + k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let margin = if self.sparse { 0.0 } else { 1.0 };
        tol(
            d,
            (0.0, self.target_radius),
            margin,
            Sigmoid::Gaussian,
            DEFAULT_VALUE_AT_MARGIN,
        )
    }
}
