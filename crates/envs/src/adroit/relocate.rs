//! `adroit_relocate.py`: pick up a ball and carry it to a floating target.
//!
//! Observation (39): qpos without the ball's 6 joints (30), palm − ball, palm − target,
//! ball − target. Reset places the ball at x ~ U(−0.15, 0.15), y ~ U(−0.15, 0.3) and the
//! target at x, y ~ U(−0.2, 0.2), z ~ U(0.15, 0.35).

use s2v_sim::{Data, Model, ObjKind, SimError};

use super::util::{norm, read_array, site_pos, sub, uniform};
use super::{AdroitTask, RewardVersion};
use crate::TaskRng;

#[derive(Default)]
pub struct Relocate {
    target_site: usize,
    grasp_site: usize,
    ball_body: usize,
}

impl AdroitTask for Relocate {
    fn name(&self) -> &'static str {
        "relocate"
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        self.target_site = model.require_id(ObjKind::Site, "target")?;
        self.grasp_site = model.require_id(ObjKind::Site, "S_grasp")?;
        self.ball_body = model.require_id(ObjKind::Body, "Object")?;
        Ok(())
    }
    fn randomize(&mut self, model: &mut Model, rng: &mut TaskRng) {
        let (b, s) = (3 * self.ball_body, 3 * self.target_site);
        model.body_pos_mut()[b] = uniform(rng, -0.15, 0.15);
        model.body_pos_mut()[b + 1] = uniform(rng, -0.15, 0.3);
        model.site_pos_mut()[s] = uniform(rng, -0.2, 0.2);
        model.site_pos_mut()[s + 1] = uniform(rng, -0.2, 0.2);
        model.site_pos_mut()[s + 2] = uniform(rng, 0.15, 0.35);
    }
    fn task_state(&self, model: &Model) -> serde_json::Value {
        let (b, s) = (3 * self.ball_body, 3 * self.target_site);
        serde_json::json!({
            "obj_pos": &model.body_pos()[b..b + 3],
            "target_pos": &model.site_pos()[s..s + 3],
        })
    }
    fn set_task_state(
        &mut self,
        model: &mut Model,
        state: &serde_json::Value,
    ) -> Result<(), String> {
        let ball = read_array::<3>(state, "obj_pos")?;
        let target = read_array::<3>(state, "target_pos")?;
        let (b, s) = (3 * self.ball_body, 3 * self.target_site);
        model.body_pos_mut()[b..b + 3].copy_from_slice(&ball);
        model.site_pos_mut()[s..s + 3].copy_from_slice(&target);
        Ok(())
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        let qpos = data.qpos();
        let ball = data.body_xpos(self.ball_body);
        let palm = site_pos(data, self.grasp_site);
        let target = site_pos(data, self.target_site);
        out.extend_from_slice(&qpos[..qpos.len() - 6]);
        out.extend_from_slice(&sub(palm, ball));
        out.extend_from_slice(&sub(palm, target));
        out.extend_from_slice(&sub(ball, target));
    }
    fn dense_reward(&self, data: &Data, version: RewardVersion) -> (f64, bool) {
        let ball = data.body_xpos(self.ball_body);
        let palm = site_pos(data, self.grasp_site);
        let target = site_pos(data, self.target_site);
        let goal_distance = norm(sub(ball, target));
        let to_ball = 0.1 * norm(sub(palm, ball));
        let mut reward = if version == RewardVersion::DenseV2 {
            -to_ball
        } else {
            to_ball
        };
        if ball[2] > 0.04 {
            reward += 1.0;
            reward += -0.5 * norm(sub(palm, target));
            reward += -0.5 * norm(sub(ball, target));
        }
        if goal_distance < 0.1 {
            reward += 10.0;
        }
        if goal_distance < 0.05 {
            reward += 20.0;
        }
        (reward, goal_distance < 0.1)
    }
}
