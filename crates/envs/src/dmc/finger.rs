//! `dm_control/suite/finger.py`, the `spin` task: flick a free-spinning hinge body around.
//!
//! Observation (9): `position` = [proximal, distal, tip x − spinner x, tip z − spinner z] (4),
//! `velocity` = [proximal, distal, hinge] joint velocities (3), `touch` =
//! log1p([touchtop, touchbottom]) (2).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::{
    randomize_limited_and_rotational_joints, sensor_adr, DmcTask, EpisodeInit, ModelSource,
};
use crate::TaskRng;

const SPIN_VELOCITY: f64 = 15.0;
const HINGE_DAMPING: f64 = 0.03;
/// dm_control gives up (with an error) after this many colliding samples.
const MAX_ATTEMPTS: usize = 1000;

pub struct FingerSpin {
    proximal: usize,
    distal: usize,
    tip: usize,
    spinner: usize,
    velocities: [usize; 3],
    touch: [usize; 2],
}

impl FingerSpin {
    pub fn new() -> Self {
        Self {
            proximal: 0,
            distal: 0,
            tip: 0,
            spinner: 0,
            velocities: [0; 3],
            touch: [0; 2],
        }
    }
}

impl Default for FingerSpin {
    fn default() -> Self {
        Self::new()
    }
}

impl DmcTask for FingerSpin {
    fn name(&self) -> String {
        "finger-spin".into()
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("finger.xml"))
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
        self.proximal = sensor_adr(model, "proximal")?;
        self.distal = sensor_adr(model, "distal")?;
        self.tip = sensor_adr(model, "tip")?;
        self.spinner = sensor_adr(model, "spinner")?;
        self.velocities = [
            sensor_adr(model, "proximal_velocity")?,
            sensor_adr(model, "distal_velocity")?,
            sensor_adr(model, "hinge_velocity")?,
        ];
        self.touch = [
            sensor_adr(model, "touchtop")?,
            sensor_adr(model, "touchbottom")?,
        ];
        model.require_id(ObjKind::Site, "target")?;
        model.require_id(ObjKind::Site, "tip")?;
        model.require_id(ObjKind::Joint, "hinge")?;
        Ok(())
    }
    /// Spin hides the target and tip sites and damps the hinge (dm_control does this at
    /// every episode start, always to the same values).
    fn configure_model(&self, model: &mut Model) {
        for name in ["target", "tip"] {
            let site = model.id(ObjKind::Site, name).expect("checked in bind");
            model.site_rgba_mut()[4 * site + 3] = 0.0;
        }
        let hinge = model.id(ObjKind::Joint, "hinge").expect("checked in bind");
        let dof = model.jnt_dofadr()[hinge] as usize;
        model.dof_damping_mut()[dof] = HINGE_DAMPING;
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        for _ in 0..MAX_ATTEMPTS {
            randomize_limited_and_rotational_joints(init.data, rng);
            init.after_reset();
            if init.data.ncon() == 0 {
                return;
            }
        }
        panic!("finger-spin: no collision-free start after {MAX_ATTEMPTS} samples");
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        let s = data.sensordata();
        out.extend_from_slice(&[
            s[self.proximal],
            s[self.distal],
            s[self.tip] - s[self.spinner],
            s[self.tip + 2] - s[self.spinner + 2],
        ]);
        out.extend(self.velocities.map(|a| s[a]));
        out.extend(self.touch.map(|a| s[a].ln_1p()));
    }
    fn reward(&self, data: &Data) -> f64 {
        let hinge_velocity = data.sensordata()[self.velocities[2]];
        f64::from(u8::from(hinge_velocity <= -SPIN_VELOCITY))
    }
}
