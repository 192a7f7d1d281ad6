//! `dm_control/suite/ball_in_cup.py`: swing a tethered ball into a cup.
//!
//! Observation (8): `position` = qpos (4), `velocity` = qvel (4).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::{uniform, DmcTask, EpisodeInit, ModelSource};
use crate::TaskRng;

pub struct BallInCup {
    ball_x: usize,
    ball_z: usize,
    ball_body: usize,
    target_site: usize,
    target_half: [f64; 2],
    ball_radius: f64,
}

impl BallInCup {
    pub fn new() -> Self {
        Self {
            ball_x: 0,
            ball_z: 0,
            ball_body: 0,
            target_site: 0,
            target_half: [0.0; 2],
            ball_radius: 0.0,
        }
    }
}

impl Default for BallInCup {
    fn default() -> Self {
        Self::new()
    }
}

impl DmcTask for BallInCup {
    fn name(&self) -> String {
        "ball_in_cup-catch".into()
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("ball_in_cup.xml"))
    }
    fn time_limit(&self) -> f64 {
        20.0
    }
    fn control_timestep(&self) -> Option<f64> {
        Some(0.02)
    }
    fn pixel_action_repeat(&self) -> usize {
        4
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        let qadr = |name| -> Result<usize, SimError> {
            Ok(model.jnt_qposadr()[model.require_id(ObjKind::Joint, name)?] as usize)
        };
        self.ball_x = qadr("ball_x")?;
        self.ball_z = qadr("ball_z")?;
        self.ball_body = model.require_id(ObjKind::Body, "ball")?;
        self.target_site = model.require_id(ObjKind::Site, "target")?;
        let s = &model.site_size()[3 * self.target_site..3 * self.target_site + 3];
        self.target_half = [s[0], s[2]];
        let ball_geom = model.require_id(ObjKind::Geom, "ball")?;
        self.ball_radius = model.geom_size()[3 * ball_geom];
        Ok(())
    }
    /// Re-samples the ball until it touches nothing, as dm_control does.
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        loop {
            init.data.qpos_mut()[self.ball_x] = uniform(rng, -0.2, 0.2);
            init.data.qpos_mut()[self.ball_z] = uniform(rng, 0.2, 0.5);
            init.after_reset();
            if init.data.ncon() == 0 {
                break;
            }
        }
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        out.extend_from_slice(data.qpos());
        out.extend_from_slice(data.qvel());
    }
    fn reward(&self, data: &Data) -> f64 {
        let site = &data.site_xpos()[3 * self.target_site..];
        let ball = data.body_xpos(self.ball_body);
        let offsets = [site[0] - ball[0], site[2] - ball[2]];
        let inside = offsets
            .iter()
            .zip(self.target_half)
            .all(|(d, half)| d.abs() < half - self.ball_radius);
        f64::from(u8::from(inside))
    }
}
