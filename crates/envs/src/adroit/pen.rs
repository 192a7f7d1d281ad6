//! `adroit_pen.py`: rotate a pen in hand to a target orientation.
//!
//! Observation (45): qpos without the pen's 6 joints, pen position, pen joint velocities, pen
//! and target orientations (top − bottom over length), position error, orientation error.
//! Reset draws the target's Euler x, y ~ U(−1, 1). Upstream's v2 fix does not touch pen, so
//! v2 equals v1.

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::util::{euler2quat, norm, read_array, site_pos, sub, uniform};
use super::{AdroitTask, RewardVersion};
use crate::TaskRng;

pub struct Pen {
    target_body: usize,
    pen_body: usize,
    eps_ball_site: usize,
    pen_top: usize,
    pen_bottom: usize,
    target_top: usize,
    target_bottom: usize,
    pen_length: f64,
    target_length: f64,
}

impl Default for Pen {
    fn default() -> Self {
        Self {
            target_body: 0,
            pen_body: 0,
            eps_ball_site: 0,
            pen_top: 0,
            pen_bottom: 0,
            target_top: 0,
            target_bottom: 0,
            pen_length: 1.0,
            target_length: 1.0,
        }
    }
}

impl Pen {
    fn orientations(&self, data: &Data) -> ([f64; 3], [f64; 3]) {
        let pen = sub(
            site_pos(data, self.pen_top),
            site_pos(data, self.pen_bottom),
        );
        let target = sub(
            site_pos(data, self.target_top),
            site_pos(data, self.target_bottom),
        );
        (
            pen.map(|v| v / self.pen_length),
            target.map(|v| v / self.target_length),
        )
    }
}

impl AdroitTask for Pen {
    fn name(&self) -> &'static str {
        "pen"
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.target_body = model.require_id(ObjKind::Body, "target")?;
        self.pen_body = model.require_id(ObjKind::Body, "Object")?;
        self.eps_ball_site = model.require_id(ObjKind::Site, "eps_ball")?;
        self.pen_top = model.require_id(ObjKind::Site, "object_top")?;
        self.pen_bottom = model.require_id(ObjKind::Site, "object_bottom")?;
        self.target_top = model.require_id(ObjKind::Site, "target_top")?;
        self.target_bottom = model.require_id(ObjKind::Site, "target_bottom")?;
        Ok(())
    }
    fn randomize(&mut self, model: &mut Model, rng: &mut TaskRng) {
        let x = uniform(rng, -1.0, 1.0);
        let y = uniform(rng, -1.0, 1.0);
        let b = 4 * self.target_body;
        model.body_quat_mut()[b..b + 4].copy_from_slice(&euler2quat([x, y, 0.0]));
    }
    fn after_reset(&mut self, data: &Data) {
        self.pen_length = norm(sub(
            site_pos(data, self.pen_top),
            site_pos(data, self.pen_bottom),
        ));
        self.target_length = norm(sub(
            site_pos(data, self.target_top),
            site_pos(data, self.target_bottom),
        ));
    }
    fn task_state(&self, model: &Model) -> serde_json::Value {
        let b = 4 * self.target_body;
        serde_json::json!({ "desired_orien": &model.body_quat()[b..b + 4] })
    }
    fn set_task_state(
        &mut self,
        model: &mut Model,
        state: &serde_json::Value,
    ) -> Result<(), String> {
        let quat = read_array::<4>(state, "desired_orien")?;
        let b = 4 * self.target_body;
        model.body_quat_mut()[b..b + 4].copy_from_slice(&quat);
        Ok(())
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        let qpos = data.qpos();
        let qvel = data.qvel();
        let pen_pos = data.body_xpos(self.pen_body);
        let desired_pos = site_pos(data, self.eps_ball_site);
        let (pen, target) = self.orientations(data);
        out.extend_from_slice(&qpos[..qpos.len() - 6]);
        out.extend_from_slice(&pen_pos);
        out.extend_from_slice(&qvel[qvel.len() - 6..]);
        out.extend_from_slice(&pen);
        out.extend_from_slice(&target);
        out.extend_from_slice(&sub(pen_pos, desired_pos));
        out.extend_from_slice(&sub(pen, target));
    }
    fn dense_reward(&self, data: &Data, _version: RewardVersion) -> (f64, bool) {
        let pen_pos = data.body_xpos(self.pen_body);
        let desired = site_pos(data, self.eps_ball_site);
        let (pen, target) = self.orientations(data);
        let goal_distance = norm(sub(pen_pos, desired));
        let similarity = pen[0] * target[0] + pen[1] * target[1] + pen[2] * target[2];
        let mut reward = -goal_distance + similarity;
        if goal_distance < 0.075 && similarity > 0.9 {
            reward += 10.0;
        }
        if goal_distance < 0.075 && similarity > 0.95 {
            reward += 50.0;
        }
        if pen_pos[2] < 0.075 {
            reward -= 5.0;
        }
        (reward, goal_distance < 0.075 && similarity > 0.95)
    }
}
