//! Scripted solutions from privileged state: proof that the ports are solvable and that their
//! success checks fire. Each reads only the task's state observation (ManiSkill's layout),
//! a few dozen lines per task.

use serde::Serialize;

use super::math::{self, V3};
use super::{make_with_options, ControlMode, ManiSkillOptions};
use crate::{Env, EnvError};

/// A policy from state observations to actions.
pub trait ScriptedPolicy {
    fn reset(&mut self);
    fn act(&mut self, state: &[f64]) -> Vec<f64>;
    /// Per-episode privileged facts (`Env::task_state`, e.g. object extents), after reset.
    fn observe_task(&mut self, _task_state: &serde_json::Value) {}
}

/// Index of the TCP pose in every stationary task's state (after the 25 agent numbers).
const TCP: usize = 25;

fn tcp_pose(state: &[f64]) -> math::Pose {
    pose_at(state, TCP)
}

pub(crate) fn pose_at(state: &[f64], at: usize) -> math::Pose {
    math::Pose::from_quat(
        [state[at], state[at + 1], state[at + 2]],
        [state[at + 3], state[at + 4], state[at + 5], state[at + 6]],
    )
}

pub(crate) fn vec3(state: &[f64], at: usize) -> V3 {
    [state[at], state[at + 1], state[at + 2]]
}

/// `pd_ee_delta_pose` action moving the TCP toward `target` (world) at most `speed` (in units
/// of 10 cm) per step while turning it toward rotation `want`.
pub(crate) fn servo(
    state: &[f64],
    target: V3,
    want: &math::M3,
    speed: f64,
    gripper: f64,
) -> Vec<f64> {
    let tcp = tcp_pose(state);
    let local = math::mat_t_vec(&tcp.r, math::sub(target, tcp.p));
    let step = math::scale(local, 1.0 / 0.1);
    let step = math::scale(step, (speed / math::norm(step).max(1e-9)).min(1.0));
    let rot = math::scale(
        math::rotvec(&math::mat_mul(&math::transpose(&tcp.r), want)),
        1.0 / 0.1,
    );
    let n = math::norm(rot).max(1.0);
    let mut a: Vec<f64> = step.iter().map(|d| d.clamp(-1.0, 1.0)).collect();
    a.extend(rot.iter().map(|r| r / n));
    a.push(gripper);
    a
}

/// The TCP rotation turned by `yaw` about world z.
pub(crate) fn turned(state: &[f64], yaw: f64) -> math::M3 {
    math::mat_mul(&math::axis_angle([0.0, 0.0, yaw]), &tcp_pose(state).r)
}

pub(crate) const OPEN: f64 = 1.0;
pub(crate) const CLOSE: f64 = -1.0;

/// World-z rotation that brings the TCP x axis onto the nearest face axis of a box with
/// rotation `object` (boxes are symmetric under quarter turns about z).
fn yaw_to_box(state: &[f64], object: &math::M3) -> f64 {
    let tcp_x = math::column(&tcp_pose(state).r, 0);
    let box_x = math::column(object, 0);
    let delta = box_x[1].atan2(box_x[0]) - tcp_x[1].atan2(tcp_x[0]);
    let quarter = std::f64::consts::FRAC_PI_2;
    delta - quarter * (delta / quarter).round()
}

/// PickCube: hover while turning to the cube's faces, descend, close, carry to the goal
/// keeping the grasp orientation.
#[derive(Default)]
pub struct PickCubeScript {
    phase: usize,
    timer: usize,
    hold: Option<math::M3>,
}

impl ScriptedPolicy for PickCubeScript {
    fn reset(&mut self) {
        *self = Self::default();
    }
    fn act(&mut self, s: &[f64]) -> Vec<f64> {
        let tcp = vec3(s, TCP);
        let goal = vec3(s, 32);
        let cube = pose_at(s, 38);
        let above = math::add(cube.p, [0.0, 0.0, 0.06]);
        let yaw = yaw_to_box(s, &cube.r);
        let aligned = turned(s, yaw);
        self.timer += 1;
        match self.phase {
            0 => {
                if math::norm(math::sub(above, tcp)) < 0.01 && yaw.abs() < 0.02 {
                    self.phase = 1;
                }
                servo(s, above, &aligned, 1.0, OPEN)
            }
            1 => {
                if math::norm(math::sub(cube.p, tcp)) < 0.005 {
                    self.phase = 2;
                    self.timer = 0;
                    self.hold = Some(aligned);
                }
                servo(s, cube.p, &aligned, 1.0, OPEN)
            }
            2 => {
                if self.timer >= 6 {
                    self.phase = 3;
                }
                servo(s, tcp, &self.hold.unwrap(), 1.0, CLOSE)
            }
            // Bring the cube (not the TCP) to the goal: it may sit off-centre in the hand.
            _ => servo(
                s,
                math::add(tcp, math::sub(goal, cube.p)),
                &self.hold.unwrap(),
                0.6,
                CLOSE,
            ),
        }
    }
}

/// StackCube: pick A as in PickCube, carry it 2 cm above B, lower it onto B, let go and
/// back off upwards.
#[derive(Default)]
pub struct StackCubeScript {
    pick: PickCubeScript,
    phase: usize,
    timer: usize,
}

impl ScriptedPolicy for StackCubeScript {
    fn reset(&mut self) {
        *self = Self::default();
    }
    fn act(&mut self, s: &[f64]) -> Vec<f64> {
        let tcp = vec3(s, TCP);
        let a = pose_at(s, 32);
        let b = vec3(s, 39);
        let on_b = math::add(b, [0.0, 0.0, 2.0 * 0.02 + 0.002]);
        let above_b = math::add(on_b, [0.0, 0.0, 0.03]);
        // Phases 0–2 of PickCube grasp cube A (its pose sits where PickCube's cube does).
        if self.pick.phase < 3 {
            let mut view = s.to_vec();
            view[38..45].copy_from_slice(&s[32..39]);
            return self.pick.act(&view);
        }
        let hold = self.pick.hold.unwrap();
        let carry = |target: V3| math::add(tcp, math::sub(target, a.p));
        self.timer += 1;
        match self.phase {
            0 => {
                if math::norm(math::sub(above_b, a.p)) < 0.008 {
                    self.phase = 1;
                }
                servo(s, carry(above_b), &hold, 0.6, CLOSE)
            }
            1 => {
                if math::norm(math::sub(on_b, a.p)) < 0.004 {
                    self.phase = 2;
                    self.timer = 0;
                }
                servo(s, carry(on_b), &hold, 0.2, CLOSE)
            }
            2 => {
                if self.timer >= 5 {
                    self.phase = 3;
                }
                servo(s, tcp, &hold, 1.0, OPEN)
            }
            _ => servo(s, math::add(a.p, [0.0, 0.0, 0.08]), &hold, 0.3, OPEN),
        }
    }
}

/// PegInsertionSide: turn the hand across the peg, grasp it behind its centre, lift it in
/// front of the hole with the hole's orientation, then push it in along the hole axis. Every
/// target is recomputed from the peg's current pose in the hand.
#[derive(Default)]
pub struct PegInsertionScript {
    phase: usize,
    timer: usize,
    /// Integral of the TCP position error: the peg's weight makes the PD drives sag.
    sag: V3,
    lifted: bool,
}

impl ScriptedPolicy for PegInsertionScript {
    fn reset(&mut self) {
        *self = Self::default();
    }
    fn act(&mut self, s: &[f64]) -> Vec<f64> {
        let tcp = tcp_pose(s);
        let peg = pose_at(s, 32);
        let (l, r) = (s[39], s[40]);
        let hole = pose_at(s, 42);
        // Grasp behind the centre so the head and the fingers stay clear of the box.
        let grasp = peg.to_world([-(l - 0.015), 0.0, 0.0]);
        // TCP x along the peg axis (fingers close across it), the closer of the two signs.
        let yaw = {
            let (px, tx) = (math::column(&peg.r, 0), math::column(&tcp.r, 0));
            let d = px[1].atan2(px[0]) - tx[1].atan2(tx[0]);
            d - std::f64::consts::PI * (d / std::f64::consts::PI).round()
        };
        let aligned = turned(s, yaw);
        self.timer += 1;
        match self.phase {
            0 => {
                let above = math::add(grasp, [0.0, 0.0, 0.06]);
                if math::norm(math::sub(above, tcp.p)) < 0.01 && yaw.abs() < 0.02 {
                    self.phase = 1;
                }
                servo(s, above, &aligned, 1.0, OPEN)
            }
            1 => {
                if math::norm(math::sub(grasp, tcp.p)) < 0.004 {
                    self.phase = 2;
                    self.timer = 0;
                }
                servo(s, grasp, &aligned, 0.5, OPEN)
            }
            2 => {
                if self.timer >= 6 {
                    self.phase = 3;
                }
                servo(s, tcp.p, &tcp.r, 1.0, CLOSE)
            }
            _ => {
                // Where the TCP must be for the peg to sit at `depth` along the hole axis
                // (head at the hole centre for depth 0), keeping the grip as it is now.
                let in_hand = peg.inverse().compose(&tcp);
                let tcp_for = |depth: f64| {
                    hole.compose(&math::Pose::translation([depth - l, 0.0, 0.0]))
                        .compose(&in_hand)
                };
                let head_in_hole = hole.to_local(peg.to_world([l, 0.0, 0.0]));
                let off_axis = (head_in_hole[1].powi(2) + head_in_hole[2].powi(2)).sqrt();
                let tail_in_hole = hole.to_local(peg.to_world([-l, 0.0, 0.0]));
                let tail_off = (tail_in_hole[1].powi(2) + tail_in_hole[2].powi(2)).sqrt();
                let _ = r;
                let lined_up = off_axis < 0.002 && tail_off < 0.002;
                let (target, speed) = if self.phase == 3 {
                    let pre = tcp_for(-l - 0.04);
                    if lined_up && math::norm(math::sub(pre.p, tcp.p)) < 0.01 {
                        self.phase = 4;
                    }
                    // Lift straight up first: the peg must clear the ground before it turns.
                    self.lifted |= tcp.p[2] >= 0.1;
                    if !self.lifted {
                        let up = math::Pose::new(math::add(tcp.p, [0.0, 0.0, 0.05]), tcp.r);
                        return servo(s, up.p, &up.r, 0.3, CLOSE);
                    }
                    // Turn at half rate while swinging over: a fast swing shakes the peg loose.
                    let half = math::scale(
                        math::rotvec(&math::mat_mul(&math::transpose(&tcp.r), &pre.r)),
                        0.5,
                    );
                    let gentle =
                        math::Pose::new(pre.p, math::mat_mul(&tcp.r, &math::axis_angle(half)));
                    if math::norm(half) > 0.05 {
                        (gentle, 0.3)
                    } else {
                        (pre, 0.5)
                    }
                } else {
                    // Advance 1 cm past the head's current depth once lined up; otherwise hold
                    // the depth and correct sideways.
                    let advance = if lined_up { 0.01 } else { 0.0 };
                    (tcp_for((head_in_hole[0] + advance).min(0.02)), 1.0)
                };
                let error = math::sub(target.p, tcp.p);
                if math::norm(error) < 0.02 {
                    self.sag = math::add(self.sag, math::scale(error, 0.5));
                }
                servo(s, math::add(target.p, self.sag), &target.r, speed, CLOSE)
            }
        }
    }
}

/// The scripted solution of a task id or alias (any reward version), if there is one (see
/// [`super::TASKS`]). Every script drives the TCP with `pd_ee_delta_pose` (turning the hand to
/// a cube's faces needs rotation).
pub fn policy_for(task_id: &str) -> Option<Box<dyn ScriptedPolicy>> {
    let (task, _, _) = super::lookup(task_id).ok()?;
    task.script.map(|make| make())
}

/// Scripted success over seeded episodes.
#[derive(Clone, Debug, Serialize)]
pub struct ScriptedReport {
    pub task: String,
    pub episodes: usize,
    pub successes: usize,
    pub mean_steps_to_success: f64,
    pub mean_return: f64,
}

impl ScriptedReport {
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.episodes.max(1) as f64
    }
}

/// Runs the scripted policy of `task_id` for `episodes` episodes seeded `seed`, `seed + 1`, ...
pub fn run_scripted(task_id: &str, episodes: usize, seed: u64) -> Result<ScriptedReport, EnvError> {
    let task_id = crate::canonical_id(task_id)?;
    let mut env = make_with_options(
        task_id,
        ManiSkillOptions {
            // The mobile tasks have their own single control mode.
            control: (!super::is_mobile(task_id)).then_some(ControlMode::PdEeDeltaPose),
            ..ManiSkillOptions::default()
        },
    )?;
    let mut policy = policy_for(task_id).ok_or_else(|| EnvError::BadOption {
        task: task_id.to_string(),
        reason: "no scripted solution for this task".into(),
    })?;
    let (mut successes, mut steps_sum, mut ret_sum) = (0, 0usize, 0.0);
    for e in 0..episodes {
        let mut ts = env.reset(seed + e as u64)?;
        policy.reset();
        policy.observe_task(&env.task_state());
        let mut steps = 0;
        loop {
            let action = policy.act(&ts.obs.state);
            ts = env.step_state_only(&action)?;
            steps += 1;
            ret_sum += ts.reward;
            if ts.done() {
                break;
            }
        }
        if ts.success == Some(true) {
            successes += 1;
            steps_sum += steps;
        }
    }
    Ok(ScriptedReport {
        task: task_id.to_string(),
        episodes,
        successes,
        mean_steps_to_success: steps_sum as f64 / successes.max(1) as f64,
        mean_return: ret_sum / episodes.max(1) as f64,
    })
}
