//! ManiSkill2's Panda controllers (`agents/controllers/pd_ee_pose.py`, `pd_joint_pos.py`):
//! each control step turns a normalised action into joint targets for the PD drives, which
//! then hold them for the 25 physics substeps.

use std::sync::Arc;

use s2v_sim::{Data, Model};
use serde::{Deserialize, Serialize};

use super::math::{self, Pose};
use super::robot::Panda;

/// Per-step translation bound (m) and rotation bound (rad) of the end-effector controllers,
/// and the per-step joint bound (rad) of `pd_joint_delta_pos`.
pub const POS_BOUND: f64 = 0.1;
pub const ROT_BOUND: f64 = 0.1;
pub const JOINT_DELTA_BOUND: f64 = 0.1;
/// Gripper target = 0.015 + 0.025·g, i.e. [−0.01, 0.04] m (below 0 so a closed hand squeezes).
pub const GRIPPER_LOW: f64 = -0.01;
pub const GRIPPER_HIGH: f64 = 0.04;

/// Arm control mode; every mode ends with the one-number mimic gripper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlMode {
    /// `[dx, dy, dz, g]`: TCP translation in the current TCP frame.
    PdEeDeltaPos,
    /// `[dx, dy, dz, rx, ry, rz, g]`: TCP translation and axis-angle rotation, TCP frame.
    PdEeDeltaPose,
    /// `[dq1..dq7, g]`: arm joint deltas from the current joint positions.
    PdJointDeltaPos,
}

impl ControlMode {
    pub fn action_dim(self) -> usize {
        match self {
            ControlMode::PdEeDeltaPos => 4,
            ControlMode::PdEeDeltaPose => 7,
            ControlMode::PdJointDeltaPos => 8,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            ControlMode::PdEeDeltaPos => "pd_ee_delta_pos",
            ControlMode::PdEeDeltaPose => "pd_ee_delta_pose",
            ControlMode::PdJointDeltaPos => "pd_joint_delta_pos",
        }
    }
}

impl std::str::FromStr for ControlMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "pd_ee_delta_pos" => Ok(Self::PdEeDeltaPos),
            "pd_ee_delta_pose" => Ok(Self::PdEeDeltaPose),
            "pd_joint_delta_pos" => Ok(Self::PdJointDeltaPos),
            other => Err(format!(
                "unknown control mode '{other}' (expected pd_ee_delta_pos, pd_ee_delta_pose or pd_joint_delta_pos)"
            )),
        }
    }
}

/// Damped least-squares inverse kinematics of the TCP over the 7 arm joints, on a private
/// copy of the state so the simulation is never disturbed.
pub struct Ik {
    scratch: Data,
    jacp: Vec<f64>,
    jacr: Vec<f64>,
}

/// IK stops when the 6-D pose error (m, rad) falls below this norm (Pinocchio CLIK's `eps`).
pub const IK_TOLERANCE: f64 = 1e-4;
pub const IK_MAX_ITERATIONS: usize = 100;
const IK_DAMPING: f64 = 1e-6;

impl Ik {
    pub fn new(model: Arc<Model>) -> Self {
        let nv = model.nv();
        Self {
            scratch: Data::new(model),
            jacp: vec![0.0; 3 * nv],
            jacr: vec![0.0; 3 * nv],
        }
    }

    /// Arm joint positions that put the TCP at `target` (world frame), starting from the
    /// current qpos and respecting joint limits; `None` if it does not converge.
    pub fn solve(&mut self, robot: &Panda, data: &Data, target: &Pose) -> Option<[f64; 7]> {
        self.scratch.qpos_mut().copy_from_slice(data.qpos());
        let mut q: [f64; 7] = std::array::from_fn(|k| data.qpos()[robot.arm_qpos[k]]);
        for _ in 0..IK_MAX_ITERATIONS {
            self.scratch.kinematics();
            let pose = robot.tcp_pose(&self.scratch);
            let ep = math::sub(target.p, pose.p);
            let er = math::rotvec(&math::mat_mul(&target.r, &math::transpose(&pose.r)));
            let err = [ep[0], ep[1], ep[2], er[0], er[1], er[2]];
            if err.iter().map(|e| e * e).sum::<f64>().sqrt() < IK_TOLERANCE {
                return Some(q);
            }
            self.scratch
                .jac_site(robot.tcp_site, &mut self.jacp, &mut self.jacr);
            let nv = data.model().nv();
            // J: 6 x 7 over the arm dofs.
            let mut j = [[0.0; 7]; 6];
            for (c, &dof) in robot.arm_dof.iter().enumerate() {
                for r in 0..3 {
                    j[r][c] = self.jacp[r * nv + dof];
                    j[r + 3][c] = self.jacr[r * nv + dof];
                }
            }
            // dq = Jᵀ (J Jᵀ + λI)⁻¹ e.
            let mut a = [[0.0; 6]; 6];
            for r in 0..6 {
                for c in 0..6 {
                    a[r][c] = (0..7).map(|k| j[r][k] * j[c][k]).sum();
                }
                a[r][r] += IK_DAMPING;
            }
            let y = solve6(a, err)?;
            for (c, qc) in q.iter_mut().enumerate() {
                let dq: f64 = (0..6).map(|r| j[r][c] * y[r]).sum();
                let (lo, hi) = robot.arm_range[c];
                *qc = (*qc + dq).clamp(lo, hi);
            }
            let qpos = self.scratch.qpos_mut();
            for (k, &v) in q.iter().enumerate() {
                qpos[robot.arm_qpos[k]] = v;
            }
        }
        None
    }
}

/// Gaussian elimination with partial pivoting.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for col in 0..6 {
        let pivot = (col..6).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if a[pivot][col].abs() < 1e-14 {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..6 {
            let f = a[row][col] / a[col][col];
            let pivot_row = a[col];
            for (x, p) in a[row][col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; 6];
    for row in (0..6).rev() {
        let s: f64 = (row + 1..6).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

fn scale_unit(a: f64, low: f64, high: f64) -> f64 {
    let a = a.clamp(-1.0, 1.0);
    low + (a + 1.0) * 0.5 * (high - low)
}

/// A mode plus its IK state: turns actions into the 9 drive targets.
pub struct Controller {
    pub mode: ControlMode,
    ik: Ik,
    /// Drive targets (7 arm + 2 fingers) set by the last action.
    pub targets: [f64; 9],
    /// Whether the last end-effector action found an IK solution.
    pub last_ik_ok: bool,
}

impl Controller {
    pub fn new(mode: ControlMode, model: Arc<Model>) -> Self {
        Self {
            mode,
            ik: Ik::new(model),
            targets: [0.0; 9],
            last_ik_ok: true,
        }
    }

    /// Holds the current joint positions (ManiSkill's controller reset).
    pub fn reset(&mut self, robot: &Panda, data: &Data) {
        self.targets = robot.qpos(data);
        self.last_ik_ok = true;
    }

    /// The TCP target an end-effector action asks for (world frame).
    pub fn ee_target(&self, robot: &Panda, data: &Data, action: &[f64]) -> Pose {
        let tcp = robot.tcp_pose(data);
        let d = [0, 1, 2].map(|k| scale_unit(action[k], -POS_BOUND, POS_BOUND));
        let rot = if self.mode == ControlMode::PdEeDeltaPose {
            let mut r = [action[3], action[4], action[5]].map(|v| v.clamp(-1.0, 1.0));
            let n = math::norm(r);
            if n > 1.0 {
                r = math::scale(r, 1.0 / n);
            }
            math::axis_angle(math::scale(r, ROT_BOUND))
        } else {
            math::axis_angle([0.0; 3])
        };
        tcp.compose(&Pose::new(d, rot))
    }

    /// Sets the drive targets for `action` (already validated for length and finiteness).
    pub fn set_action(&mut self, robot: &Panda, data: &Data, action: &[f64]) {
        let q = robot.qpos(data);
        match self.mode {
            ControlMode::PdEeDeltaPos | ControlMode::PdEeDeltaPose => {
                let target = self.ee_target(robot, data, action);
                let solution = self.ik.solve(robot, data, &target);
                self.last_ik_ok = solution.is_some();
                let arm = solution.unwrap_or_else(|| std::array::from_fn(|k| q[k]));
                self.targets[..7].copy_from_slice(&arm);
            }
            ControlMode::PdJointDeltaPos => {
                for k in 0..7 {
                    self.targets[k] =
                        q[k] + scale_unit(action[k], -JOINT_DELTA_BOUND, JOINT_DELTA_BOUND);
                }
            }
        }
        let g = scale_unit(
            action[self.mode.action_dim() - 1],
            GRIPPER_LOW,
            GRIPPER_HIGH,
        );
        self.targets[7] = g;
        self.targets[8] = g;
    }

    /// Writes the targets into the position actuators.
    pub fn apply(&self, robot: &Panda, data: &mut Data) {
        let ctrl = data.ctrl_mut();
        for (k, &a) in robot.actuators.iter().enumerate() {
            ctrl[a] = self.targets[k];
        }
    }
}
