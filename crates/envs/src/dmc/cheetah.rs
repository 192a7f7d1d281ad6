//! `dm_control/suite/cheetah.py`: a planar cheetah that runs.
//!
//! Observation (17): `position` = qpos[1:] (8), `velocity` = qvel (9).
//!
//! The episode starts from random joint angles left to settle for 200 physics steps, which
//! leaves a non-zero solver warm start; `task_state()` reports it as `qacc_warmstart` so a
//! copied state replays exactly.

use s2v_sim::{Data, Model, SimError};

use super::rewards::{tol, Sigmoid};
use super::{sensor_adr, uniform, DmcTask, EpisodeInit, ModelSource};
use crate::TaskRng;

const RUN_SPEED: f64 = 10.0;
const SETTLE_STEPS: usize = 200;

pub struct Cheetah {
    subtree_linvel: usize,
    warmstart: Vec<f64>,
}

impl Cheetah {
    pub fn new() -> Self {
        Self {
            subtree_linvel: 0,
            warmstart: Vec::new(),
        }
    }
}

impl Default for Cheetah {
    fn default() -> Self {
        Self::new()
    }
}

impl DmcTask for Cheetah {
    fn name(&self) -> String {
        "cheetah-run".into()
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("cheetah.xml"))
    }
    fn time_limit(&self) -> f64 {
        10.0
    }
    fn pixel_action_repeat(&self) -> usize {
        4
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.subtree_linvel = sensor_adr(model, "torso_subtreelinvel")?;
        Ok(())
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        let data = &mut *init.data;
        let model = data.model().clone();
        for j in 0..model.njnt() {
            if model.jnt_limited()[j] {
                let adr = model.jnt_qposadr()[j] as usize;
                data.qpos_mut()[adr] =
                    uniform(rng, model.jnt_range()[2 * j], model.jnt_range()[2 * j + 1]);
            }
        }
        // dm_control's `physics.step(nstep=200)` with its legacy step order.
        data.step2();
        for _ in 1..SETTLE_STEPS {
            data.step();
        }
        data.step1();
        data.set_time(0.0);
        self.warmstart = data.qacc_warmstart().to_vec();
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        out.extend_from_slice(&data.qpos()[1..]);
        out.extend_from_slice(data.qvel());
    }
    fn reward(&self, data: &Data) -> f64 {
        let speed = data.sensordata()[self.subtree_linvel];
        tol(
            speed,
            (RUN_SPEED, f64::INFINITY),
            RUN_SPEED,
            Sigmoid::Linear,
            0.0,
        )
    }
    fn task_state(&self) -> serde_json::Value {
        serde_json::json!({ "qacc_warmstart": self.warmstart })
    }
    fn set_task_state(&mut self, data: &mut Data, state: &serde_json::Value) -> Result<(), String> {
        let values = state
            .get("qacc_warmstart")
            .and_then(|v| v.as_array())
            .ok_or_else(|| format!("cheetah task state needs `qacc_warmstart`, got {state}"))?;
        let nv = data.model().nv();
        if values.len() != nv {
            return Err(format!(
                "`qacc_warmstart` needs {nv} numbers, got {}",
                values.len()
            ));
        }
        let parsed: Option<Vec<f64>> = values.iter().map(|v| v.as_f64()).collect();
        let parsed = parsed.ok_or("`qacc_warmstart` holds a non-number")?;
        data.qacc_warmstart_mut().copy_from_slice(&parsed);
        self.warmstart = parsed;
        Ok(())
    }
}
