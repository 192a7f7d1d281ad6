//! `adroit_door.py`: unlatch and swing open a door.
//!
//! Observation (39): qpos without the first arm joint and the last two (door, latch), latch
//! angle, hinge angle, palm position, handle position, palm − handle, and ±1 for "open"
//! (hinge > 1). Reset moves the door frame to x ~ U(−0.3, −0.2), y ~ U(0.25, 0.35),
//! z ~ U(0.252, 0.35).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::util::{norm, read_array, site_pos, sub, uniform};
use super::{AdroitTask, RewardVersion};
use crate::TaskRng;

#[derive(Default)]
pub struct Door {
    /// The reference reads the hinge angle at the joint's dof address (equal to its qpos
    /// address here: every joint is a hinge or slide).
    hinge: usize,
    grasp_site: usize,
    handle_site: usize,
    frame_body: usize,
}

impl AdroitTask for Door {
    fn name(&self) -> &'static str {
        "door"
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        let joint = model.require_id(ObjKind::Joint, "door_hinge")?;
        self.hinge = model.jnt_dofadr()[joint] as usize;
        self.grasp_site = model.require_id(ObjKind::Site, "S_grasp")?;
        self.handle_site = model.require_id(ObjKind::Site, "S_handle")?;
        self.frame_body = model.require_id(ObjKind::Body, "frame")?;
        Ok(())
    }
    fn randomize(&mut self, model: &mut Model, rng: &mut TaskRng) {
        let b = 3 * self.frame_body;
        model.body_pos_mut()[b] = uniform(rng, -0.3, -0.2);
        model.body_pos_mut()[b + 1] = uniform(rng, 0.25, 0.35);
        model.body_pos_mut()[b + 2] = uniform(rng, 0.252, 0.35);
    }
    fn task_state(&self, model: &Model) -> serde_json::Value {
        let b = 3 * self.frame_body;
        serde_json::json!({ "door_body_pos": &model.body_pos()[b..b + 3] })
    }
    fn set_task_state(
        &mut self,
        model: &mut Model,
        state: &serde_json::Value,
    ) -> Result<(), String> {
        let pos = read_array::<3>(state, "door_body_pos")?;
        let b = 3 * self.frame_body;
        model.body_pos_mut()[b..b + 3].copy_from_slice(&pos);
        Ok(())
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        let qpos = data.qpos();
        let n = qpos.len();
        let door = qpos[self.hinge];
        let palm = site_pos(data, self.grasp_site);
        let handle = site_pos(data, self.handle_site);
        out.extend_from_slice(&qpos[1..n - 2]);
        out.push(qpos[n - 1]);
        out.push(door);
        out.extend_from_slice(&palm);
        out.extend_from_slice(&handle);
        out.extend_from_slice(&sub(palm, handle));
        out.push(if door > 1.0 { 1.0 } else { -1.0 });
    }
    fn dense_reward(&self, data: &Data, version: RewardVersion) -> (f64, bool) {
        let door = data.qpos()[self.hinge];
        let palm = site_pos(data, self.grasp_site);
        let handle = site_pos(data, self.handle_site);
        let to_handle = 0.1 * norm(sub(palm, handle));
        let mut reward = if version == RewardVersion::DenseV2 {
            -to_handle
        } else {
            to_handle
        };
        reward += -0.1 * (door - 1.57) * (door - 1.57);
        reward += -1e-5 * data.qvel().iter().map(|v| v * v).sum::<f64>();
        if door > 0.2 {
            reward += 2.0;
        }
        if door > 1.0 {
            reward += 8.0;
        }
        if door > 1.35 {
            reward += 10.0;
        }
        (reward, door >= 1.35)
    }
}
