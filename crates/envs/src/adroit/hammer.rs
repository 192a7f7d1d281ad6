//! `adroit_hammer.py`: drive a nail into a board with a hammer.
//!
//! Observation (46): qpos without the hammer's 6 joints (26 hand + nail), the hammer's joint
//! velocities clipped to [−1, 1], palm position, hammer position and Euler angles, nail head
//! position, and the nail's touch sensor clipped to [−1, 1]. Reset raises the board to
//! z ~ U(0.1, 0.25).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::util::{norm, norm_n, quat2euler, read_array, site_pos, sub, uniform};
use super::{AdroitTask, RewardVersion};
use crate::TaskRng;

#[derive(Default)]
pub struct Hammer {
    nail_site: usize,
    grasp_site: usize,
    hammer_body: usize,
    tool_site: usize,
    goal_site: usize,
    board_body: usize,
    nail_sensor_adr: usize,
}

impl AdroitTask for Hammer {
    fn name(&self) -> &'static str {
        "hammer"
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.nail_site = model.require_id(ObjKind::Site, "S_target")?;
        self.grasp_site = model.require_id(ObjKind::Site, "S_grasp")?;
        self.hammer_body = model.require_id(ObjKind::Body, "Object")?;
        self.tool_site = model.require_id(ObjKind::Site, "tool")?;
        self.goal_site = model.require_id(ObjKind::Site, "nail_goal")?;
        self.board_body = model.require_id(ObjKind::Body, "nail_board")?;
        // The reference indexes sensordata by sensor id; this model has one scalar sensor.
        self.nail_sensor_adr = model.require_id(ObjKind::Sensor, "S_nail")?;
        Ok(())
    }
    fn randomize(&mut self, model: &mut Model, rng: &mut TaskRng) {
        model.body_pos_mut()[3 * self.board_body + 2] = uniform(rng, 0.1, 0.25);
    }
    fn task_state(&self, model: &Model) -> serde_json::Value {
        let b = 3 * self.board_body;
        serde_json::json!({ "board_pos": &model.body_pos()[b..b + 3] })
    }
    fn set_task_state(
        &mut self,
        model: &mut Model,
        state: &serde_json::Value,
    ) -> Result<(), String> {
        let pos = read_array::<3>(state, "board_pos")?;
        let b = 3 * self.board_body;
        model.body_pos_mut()[b..b + 3].copy_from_slice(&pos);
        Ok(())
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        let qpos = data.qpos();
        let qvel = data.qvel();
        out.extend_from_slice(&qpos[..qpos.len() - 6]);
        out.extend(qvel[qvel.len() - 6..].iter().map(|v| v.clamp(-1.0, 1.0)));
        out.extend_from_slice(&site_pos(data, self.grasp_site));
        out.extend_from_slice(&data.body_xpos(self.hammer_body));
        let q = &data.xquat()[4 * self.hammer_body..4 * self.hammer_body + 4];
        out.extend_from_slice(&quat2euler(q.try_into().unwrap()));
        out.extend_from_slice(&site_pos(data, self.nail_site));
        out.push(data.sensordata()[self.nail_sensor_adr].clamp(-1.0, 1.0));
    }
    fn dense_reward(&self, data: &Data, version: RewardVersion) -> (f64, bool) {
        let hammer = data.body_xpos(self.hammer_body);
        let palm = site_pos(data, self.grasp_site);
        let head = site_pos(data, self.tool_site);
        let nail = site_pos(data, self.nail_site);
        let goal = site_pos(data, self.goal_site);
        let goal_distance = norm(sub(nail, goal));
        let to_hammer = 0.1 * norm(sub(palm, hammer));
        let mut reward = if version == RewardVersion::DenseV2 {
            -to_hammer
        } else {
            to_hammer
        };
        reward -= norm(sub(head, nail));
        reward -= 10.0 * goal_distance;
        reward -= 1e-2 * norm_n(data.qvel());
        if hammer[2] > 0.04 && head[2] > 0.04 {
            reward += 2.0;
        }
        if goal_distance < 0.020 {
            reward += 25.0;
        }
        if goal_distance < 0.010 {
            reward += 75.0;
        }
        (reward, goal_distance < 0.01)
    }
}
