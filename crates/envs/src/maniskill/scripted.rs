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
    /// Whether `act` depends on the state (and the episode's task facts) alone, with no
    /// memory of earlier steps. Only such a script can label states that someone else
    /// visited (a DAgger teacher); the others follow their own trajectory's phases.
    fn is_state_function(&self) -> bool {
        false
    }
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

/// Finger joints in the state (qpos 7, 8: each finger's opening, 0.04 m when open) and
/// their velocities (qvel 7, 8).
const FINGERS: [usize; 2] = [7, 8];
const FINGER_SPEEDS: [usize; 2] = [16, 17];

/// Opening between the finger pads (0.08 m open).
fn finger_width(s: &[f64]) -> f64 {
    s[FINGERS[0]] + s[FINGERS[1]]
}

/// Whether the fingers are closed on something `width` wide (across the fingers): not open,
/// and not closed on nothing (the closed target squeezes to −0.02 m). Generous on the wide
/// side: a held object that turns a little in the hand must not read as dropped (the script
/// would open the hand).
fn closed_on(s: &[f64], width: f64) -> bool {
    (width - 0.008..=width + 0.01).contains(&finger_width(s))
}

/// Whether both fingers have come to rest (a grasp has settled; lift only then).
fn fingers_resting(s: &[f64]) -> bool {
    FINGER_SPEEDS.iter().all(|&i| s[i].abs() < 0.05)
}

/// Whether the hand holds an object `width` wide centred at `at`, read from the state alone
/// (a closed hand beside the object, or one closed on nothing, is not holding it).
fn holds(s: &[f64], at: V3, width: f64) -> bool {
    closed_on(s, width) && math::norm(math::sub(at, vec3(s, TCP))) < 0.02
}

/// Horizontal distance.
fn xy_dist(a: V3, b: V3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// How a grasp point is approached: from `hover` above it, descending at `descent_speed`,
/// closing once the TCP is within `reach` of it.
struct Grasp {
    point: V3,
    /// Object width across the fingers.
    width: f64,
    /// The hand's goal rotation and its yaw error (world z) from the current rotation.
    aligned: math::M3,
    yaw: f64,
    hover: f64,
    descent_speed: f64,
    reach: f64,
}

/// Approach, descend and close on a grasp point, every step decided from the state: close
/// when the TCP is at the point (or the fingers are already closing there); descend when it
/// is above the point, turned to it, and not above the hover height; otherwise go to the
/// hover point, rising first when low and off to the side (so it does not sweep the object).
fn grasp_action(s: &[f64], g: &Grasp) -> Vec<f64> {
    let tcp = vec3(s, TCP);
    let above = math::add(g.point, [0.0, 0.0, g.hover]);
    let d = math::norm(math::sub(g.point, tcp));
    let w = finger_width(s);
    let closing = w < 0.075 && w > g.width - 0.008;
    if d < g.reach || (closing && d < 0.015) {
        return servo(s, tcp, &g.aligned, 1.0, CLOSE);
    }
    // Entering the descent asks what the hover point's arrival did; once below it, looser
    // bounds keep the descent going through small drifts of position and yaw.
    let at_hover = math::norm(math::sub(above, tcp)) < 0.01 && g.yaw.abs() < 0.02;
    let descending = tcp[2] < above[2] - 0.005
        && tcp[2] > g.point[2] - 0.01
        && xy_dist(g.point, tcp) < 0.015
        && g.yaw.abs() < 0.05;
    if at_hover || descending {
        return servo(s, g.point, &g.aligned, g.descent_speed, OPEN);
    }
    if tcp[2] < above[2] - 0.02 && xy_dist(g.point, tcp) > 0.02 {
        return servo(s, [tcp[0], tcp[1], above[2]], &g.aligned, 1.0, OPEN);
    }
    servo(s, above, &g.aligned, 1.0, OPEN)
}

/// The grasp of a cube (half-size [`super::pick_cube::CUBE_HALF`]) with pose at `at`.
fn cube_grasp(s: &[f64], at: usize) -> (Grasp, math::Pose) {
    let cube = pose_at(s, at);
    let yaw = yaw_to_box(s, &cube.r);
    let g = Grasp {
        point: cube.p,
        width: 2.0 * super::pick_cube::CUBE_HALF,
        aligned: turned(s, yaw),
        yaw,
        hover: 0.06,
        descent_speed: 1.0,
        reach: 0.005,
    };
    (g, cube)
}

/// PickCube: hover while turning to the cube's faces, descend, close, carry to the goal.
/// A function of the state (no memory): the phase is read from the finger opening, the
/// cube's place relative to the TCP and the heights, so a detour of whoever drives the arm
/// (a DAgger student) does not leave the script in a stale phase.
#[derive(Default)]
pub struct PickCubeScript;

impl ScriptedPolicy for PickCubeScript {
    fn reset(&mut self) {}
    fn act(&mut self, s: &[f64]) -> Vec<f64> {
        let tcp = vec3(s, TCP);
        let goal = vec3(s, 32);
        let (grasp, cube) = cube_grasp(s, 38);
        if holds(s, cube.p, grasp.width) {
            if !fingers_resting(s) && cube.p[2] < super::pick_cube::CUBE_HALF + 0.005 {
                return servo(s, tcp, &grasp.aligned, 1.0, CLOSE);
            }
            // Bring the cube (not the TCP) to the goal: it may sit off-centre in the hand.
            let target = math::add(tcp, math::sub(goal, cube.p));
            return servo(s, target, &grasp.aligned, 0.6, CLOSE);
        }
        grasp_action(s, &grasp)
    }
    fn is_state_function(&self) -> bool {
        true
    }
}

/// StackCube: pick A as in PickCube, carry it 3 cm above its place on B, lower it onto B,
/// let go and back off upwards. A function of the state, as [`PickCubeScript`]: A resting on
/// B means release (then rise once the fingers are open); A in the hand means carry or
/// lower; otherwise grasp A.
#[derive(Default)]
pub struct StackCubeScript;

impl ScriptedPolicy for StackCubeScript {
    fn reset(&mut self) {}
    fn act(&mut self, s: &[f64]) -> Vec<f64> {
        let tcp = vec3(s, TCP);
        let (grasp, a) = cube_grasp(s, 32);
        let b = vec3(s, 39);
        let on_b = math::add(b, [0.0, 0.0, 2.0 * 0.02 + 0.002]);
        let above_b = math::add(on_b, [0.0, 0.0, 0.03]);
        let hold = &grasp.aligned;
        let rests_on_b = xy_dist(a.p, b) < 0.02 && (a.p[2] - on_b[2]).abs() <= 0.004;
        if rests_on_b {
            if finger_width(s) < 0.075 {
                return servo(s, tcp, hold, 1.0, OPEN);
            }
            return servo(s, math::add(a.p, [0.0, 0.0, 0.08]), hold, 0.3, OPEN);
        }
        if holds(s, a.p, grasp.width) {
            if !fingers_resting(s) && a.p[2] < super::pick_cube::CUBE_HALF + 0.005 {
                return servo(s, tcp, hold, 1.0, CLOSE);
            }
            let carry = |target: V3| math::add(tcp, math::sub(target, a.p));
            let over_b = math::norm(math::sub(above_b, a.p)) < 0.008;
            let lowering =
                xy_dist(a.p, b) < 0.012 && a.p[2] < above_b[2] - 0.004 && a.p[2] > on_b[2];
            if over_b || lowering {
                return servo(s, carry(on_b), hold, 0.2, CLOSE);
            }
            return servo(s, carry(above_b), hold, 0.6, CLOSE);
        }
        grasp_action(s, &grasp)
    }
    fn is_state_function(&self) -> bool {
        true
    }
}

/// PegInsertionSide: turn the hand across the peg, grasp it behind its centre, lift it in
/// front of the hole with the hole's orientation, then push it in along the hole axis. Every
/// target is recomputed from the peg's current pose in the hand, and the phase is read from
/// the state (held or not, the head's depth and offset in the hole frame, the TCP height),
/// so the script is a function of the state. The PD drives sag under the peg's weight; the
/// servo aims past the target by twice the remaining error near it (a proportional
/// correction, which needs no memory, where an integral would).
#[derive(Default)]
pub struct PegInsertionScript;

/// The TCP height the peg is lifted to before it turns toward the hole.
const PEG_LIFT: f64 = 0.1;

impl ScriptedPolicy for PegInsertionScript {
    fn reset(&mut self) {}
    fn act(&mut self, s: &[f64]) -> Vec<f64> {
        let tcp = tcp_pose(s);
        let peg = pose_at(s, 32);
        let (l, r) = (s[39], s[40]);
        let hole = pose_at(s, 42);
        // Grasp behind the centre so the head and the fingers stay clear of the box.
        let grasp_point = peg.to_world([-(l - 0.015), 0.0, 0.0]);
        // Held: fingers closed on the peg's width with the TCP inside the peg's length, near
        // its axis (the peg may slide along the fingers a little).
        let tcp_in_peg = peg.to_local(tcp.p);
        let along_peg = tcp_in_peg[0].abs() < l + 0.01
            && tcp_in_peg[1].abs() < r + 0.015
            && tcp_in_peg[2].abs() < r + 0.015;
        if !(closed_on(s, 2.0 * r) && along_peg) {
            // TCP x along the peg axis (fingers close across it), the closer of the two signs.
            let yaw = {
                let (px, tx) = (math::column(&peg.r, 0), math::column(&tcp.r, 0));
                let d = px[1].atan2(px[0]) - tx[1].atan2(tx[0]);
                d - std::f64::consts::PI * (d / std::f64::consts::PI).round()
            };
            let g = Grasp {
                point: grasp_point,
                width: 2.0 * r,
                aligned: turned(s, yaw),
                yaw,
                hover: 0.06,
                descent_speed: 0.5,
                reach: 0.004,
            };
            return grasp_action(s, &g);
        }
        // Let the grasp settle before lifting (only on the ground: stopping the arm mid-swing
        // because a finger moved would jerk the peg loose).
        if !fingers_resting(s) && peg.p[2] < r + 0.01 {
            return servo(s, tcp.p, &tcp.r, 1.0, CLOSE);
        }
        // Where the TCP must be for the peg to sit at `depth` along the hole axis (head at the
        // hole centre for depth 0), keeping the grip as it is now.
        let in_hand = peg.inverse().compose(&tcp);
        let tcp_for = |depth: f64| {
            hole.compose(&math::Pose::translation([depth - l, 0.0, 0.0]))
                .compose(&in_hand)
        };
        let head_in_hole = hole.to_local(peg.to_world([l, 0.0, 0.0]));
        let off_axis = (head_in_hole[1].powi(2) + head_in_hole[2].powi(2)).sqrt();
        let tail_in_hole = hole.to_local(peg.to_world([-l, 0.0, 0.0]));
        let tail_off = (tail_in_hole[1].powi(2) + tail_in_hole[2].powi(2)).sqrt();
        let lined_up = off_axis < 0.002 && tail_off < 0.002;
        let pre_depth = -l - 0.04;
        let pre = tcp_for(pre_depth);
        // Insert once lined up at the pre-insertion pose; keep inserting (correcting sideways
        // at a held depth when not lined up) while the head is past it and near the axis.
        let inserting = (lined_up && math::norm(math::sub(pre.p, tcp.p)) < 0.01)
            || (head_in_hole[0] > pre_depth + 0.005 && off_axis < 0.008 && tail_off < 0.008);
        let (target, speed) = if inserting {
            let advance = if lined_up { 0.01 } else { 0.0 };
            (tcp_for((head_in_hole[0] + advance).min(0.02)), 1.0)
        } else {
            // Turn at half rate while swinging over: a fast swing shakes the peg loose.
            let half = math::scale(
                math::rotvec(&math::mat_mul(&math::transpose(&tcp.r), &pre.r)),
                0.5,
            );
            // Lift straight up first: the peg must clear the ground before it turns (a peg
            // still far from the hole's orientation has not swung over yet).
            if tcp.p[2] < PEG_LIFT && math::norm(half) > 0.05 {
                let up = math::add(tcp.p, [0.0, 0.0, 0.05]);
                return servo(s, up, &tcp.r, 0.3, CLOSE);
            }
            if math::norm(half) > 0.05 {
                // Swing 2 cm above the lift height, so the TCP never dips back into the
                // lift zone (it would alternate lifting and turning, and shake the peg).
                let over = [pre.p[0], pre.p[1], pre.p[2].max(PEG_LIFT + 0.02)];
                let gentle = math::Pose::new(over, math::mat_mul(&tcp.r, &math::axis_angle(half)));
                (gentle, 0.3)
            } else {
                (pre, 0.5)
            }
        };
        let error = math::sub(target.p, tcp.p);
        let aim = if math::norm(error) < 0.02 {
            math::add(target.p, math::scale(error, SAG_GAIN))
        } else {
            target.p
        };
        servo(s, aim, &target.r, speed, CLOSE)
    }
    fn is_state_function(&self) -> bool {
        true
    }
}

/// Extra aim past a near target, in units of the remaining error (sag compensation).
const SAG_GAIN: f64 = 2.0;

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
