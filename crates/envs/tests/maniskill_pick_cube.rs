//! The Panda port, its controllers and PickCube, against the ManiSkill2 0.5.3 facts and
//! formulas in the spec (hand-computed expectations, not recorded outputs).

use s2v_envs::maniskill::math::{self, Pose};
use s2v_envs::maniskill::pick_cube::PickCube;
use s2v_envs::maniskill::scripted::run_scripted;
use s2v_envs::maniskill::{
    ControlMode, ManiSkillEnv, ManiSkillOptions, RewardMode, RewardVersion, REST_QPOS,
};
use s2v_envs::{make, Env, EnvError};

fn env(control: ControlMode, version: RewardVersion) -> ManiSkillEnv<PickCube> {
    ManiSkillEnv::new(
        PickCube::new(),
        s2v_envs::maniskill::id_of("pick-cube", version).unwrap(),
        version,
        ManiSkillOptions {
            control: Some(control),
            ..ManiSkillOptions::default()
        },
    )
    .expect("pick-cube builds (run `make setup` first)")
}

/// Resets, then puts the robot exactly at the rest pose (no noise) and the cube at `cube`.
fn at_rest(env: &mut ManiSkillEnv<PickCube>, cube: [f64; 3], yaw: f64) -> Vec<f64> {
    env.reset(0).unwrap();
    let mut st = env.physics_state();
    let robot = env.robot().clone();
    for (k, &i) in robot.arm_qpos.iter().chain(&robot.finger_qpos).enumerate() {
        st.qpos[i] = REST_QPOS[k];
    }
    let q = env.task().cube().qpos;
    st.qpos[q..q + 3].copy_from_slice(&cube);
    st.qpos[q + 3..q + 7].copy_from_slice(&math::yaw_quat(yaw));
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    env.set_state(&st.qpos, &st.qvel).unwrap().state
}

fn tcp(env: &ManiSkillEnv<PickCube>) -> Pose {
    env.robot().tcp_pose(env.data())
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tolerance {tol})");
}

#[test]
fn rest_pose_matches_the_reference_forward_kinematics() {
    let mut e = env(ControlMode::PdEeDeltaPos, RewardVersion::V0);
    at_rest(&mut e, [0.05, 0.05, 0.02], 0.0);
    let t = tcp(&e);
    // Spec 2.1: TCP at (0, 0, 0.170), x = world +x, y = world −y, z = world −z.
    for (k, want) in [0.0, 0.0, 0.170].iter().enumerate() {
        close(t.p[k], *want, 0.002, "rest TCP position");
    }
    for (axis, want) in [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
        .iter()
        .enumerate()
    {
        let got = math::column(&t.r, axis);
        assert!(math::dot(got, *want) > 0.999, "TCP axis {axis}: {got:?}");
    }
    // Spec 5.2: the hand camera sits at (0.0465, 0.020, 0.237) looking straight down.
    let model = e.data().model().clone();
    let cam = model
        .id(s2v_sim::ObjKind::Camera, "hand_camera")
        .expect("hand camera");
    let pos = &e.data().cam_xpos()[3 * cam..3 * cam + 3];
    for (k, want) in [0.0465, 0.020, 0.237].iter().enumerate() {
        close(pos[k], *want, 0.002, "hand camera position");
    }
    let xmat = &e.data().cam_xmat()[9 * cam..9 * cam + 9];
    // MuJoCo cameras look along their −z axis.
    close(-xmat[8], -1.0, 1e-3, "hand camera looks down");
}

#[test]
fn ee_delta_pos_moves_five_centimetres_in_the_tcp_frame() {
    for axis in 0..3 {
        let mut e = env(ControlMode::PdEeDeltaPos, RewardVersion::V0);
        at_rest(&mut e, [0.1, 0.1, 0.02], 0.0);
        let start = tcp(&e);
        let mut action = vec![0.0, 0.0, 0.0, 1.0];
        action[axis] = 0.5; // 0.05 m of the ±0.1 m bound
        e.step_state_only(&action).unwrap();
        assert!(e.last_ik_ok(), "IK converged");
        e.hold(30);
        let moved = start.to_local(tcp(&e).p);
        for (k, got) in moved.iter().enumerate() {
            let want = if k == axis { 0.05 } else { 0.0 };
            let what = format!("axis {axis} delta, component {k}");
            close(*got, want, 0.002, &what);
        }
        let turned = math::rotation_angle(&math::mat_mul(&math::transpose(&start.r), &tcp(&e).r));
        assert!(turned < 0.01, "rotation kept: turned {turned} rad");
    }
}

#[test]
fn ee_delta_pose_rotates_as_commanded() {
    let mut e = env(ControlMode::PdEeDeltaPose, RewardVersion::V0);
    at_rest(&mut e, [0.1, 0.1, 0.02], 0.0);
    let start = tcp(&e);
    // Unit rotation about the TCP's own z (and x) axis: 0.1 rad, the rotation bound.
    e.step_state_only(&[0.0, 0.0, 0.0, 0.6, 0.0, 0.8, 1.0])
        .unwrap();
    assert!(e.last_ik_ok());
    e.hold(30);
    let end = tcp(&e);
    let rel = math::rotvec(&math::mat_mul(&math::transpose(&start.r), &end.r));
    for (k, want) in [0.06, 0.0, 0.08].iter().enumerate() {
        close(rel[k], *want, 0.003, "relative rotation vector");
    }
    assert!(
        math::norm(math::sub(end.p, start.p)) < 0.002,
        "TCP stayed in place"
    );
}

#[test]
fn joint_delta_moves_joints() {
    let mut e = env(ControlMode::PdJointDeltaPos, RewardVersion::V0);
    at_rest(&mut e, [0.1, 0.1, 0.02], 0.0);
    let before = e.robot().qpos(e.data());
    e.step_state_only(&[0.5, 0.0, 0.0, -0.5, 0.0, 0.0, 1.0, 1.0])
        .unwrap();
    e.hold(30);
    let after = e.robot().qpos(e.data());
    close(after[0] - before[0], 0.05, 0.003, "joint 1");
    close(after[3] - before[3], -0.05, 0.003, "joint 4");
    close(after[6] - before[6], 0.1, 0.003, "joint 7");
}

/// Lowers the open hand onto a cube under the rest TCP and closes it.
fn grasp_cube(e: &mut ManiSkillEnv<PickCube>) {
    at_rest(e, [0.0, 0.0, 0.02], 0.0);
    for _ in 0..40 {
        let dz = (tcp(e).p[2] - 0.02) / 0.1; // TCP z points down
        e.step_state_only(&[0.0, 0.0, dz.clamp(-1.0, 1.0), 1.0])
            .unwrap();
    }
    for _ in 0..8 {
        e.step_state_only(&[0.0, 0.0, 0.0, -1.0]).unwrap();
    }
}

#[test]
fn gripper_closes_on_the_cube_and_check_grasp_fires() {
    let mut e = env(ControlMode::PdEeDeltaPos, RewardVersion::V0);
    at_rest(&mut e, [0.0, 0.0, 0.02], 0.0);
    let cube = e.task().cube_body();
    assert!(
        !e.robot().check_grasp(e.data(), cube, 85.0),
        "no grasp in the air"
    );
    grasp_cube(&mut e);
    let q = e.robot().qpos(e.data());
    close(q[7], 0.02, 0.003, "left finger rests on the cube face");
    close(q[8], 0.02, 0.003, "right finger rests on the cube face");
    assert!(e.robot().check_grasp(e.data(), cube, 30.0), "grasp (30°)");
    // Lift: the cube comes along.
    for _ in 0..6 {
        e.step_state_only(&[0.0, 0.0, -1.0, -1.0]).unwrap();
    }
    let z = e.task().cube_pose(e.data()).p[2];
    assert!(z > 0.15, "cube lifted to {z}");
    assert!(e.robot().check_grasp(e.data(), cube, 85.0));
}

#[test]
fn dense_rewards_match_the_spec_formulas() {
    for version in [RewardVersion::V0, RewardVersion::V1] {
        let mut e = env(ControlMode::PdEeDeltaPos, version);
        at_rest(&mut e, [0.07, -0.05, 0.02], 0.3);
        e.task_mut().goal = [0.0, 0.05, 0.3];
        let (t, c) = (tcp(&e).p, e.task().cube_pose(e.data()).p);
        let want = 1.0 - (5.0 * math::norm(math::sub(c, t))).tanh();
        close(
            e.reward_of(RewardMode::Dense, version),
            want,
            1e-9,
            "reach only",
        );
        close(
            e.reward_of(RewardMode::NormalizedDense, version),
            want / 5.0,
            1e-9,
            "normalised",
        );
        close(e.reward_of(RewardMode::Sparse, version), 0.0, 0.0, "sparse");

        // Grasped in the air, goal 10 cm away: reach + 1 + place (v1 adds nothing: not placed).
        grasp_cube(&mut e);
        for _ in 0..4 {
            e.step_state_only(&[0.0, 0.0, -0.5, -1.0]).unwrap();
        }
        let c = e.task().cube_pose(e.data()).p;
        e.task_mut().goal = math::add(c, [0.0, 0.1, 0.0]);
        let t = tcp(&e).p;
        let want = 1.0 - (5.0 * math::norm(math::sub(c, t))).tanh() + 1.0 + (1.0 - (0.5f64).tanh());
        close(
            e.reward_of(RewardMode::Dense, version),
            want,
            1e-9,
            "grasped",
        );
        // Goal within 2.5 cm but the arm moving: v1 adds the joint-speed term.
        e.task_mut().goal = math::add(c, [0.0, 0.0, 0.02]);
        let qv = e.robot().qvel(e.data());
        let speed = qv[..7].iter().map(|v| v * v).sum::<f64>().sqrt();
        let base = 1.0 - (5.0 * math::norm(math::sub(c, t))).tanh() + 1.0 + (1.0 - (0.1f64).tanh());
        let want = match version {
            RewardVersion::V0 => base,
            RewardVersion::V1 => base + 1.0 - (5.0 * speed).tanh(),
        };
        if !e.evaluate().success {
            close(
                e.reward_of(RewardMode::Dense, version),
                want,
                1e-9,
                "near goal",
            );
        }
    }
}

#[test]
fn success_terminates_the_episode() {
    let mut e = env(ControlMode::PdEeDeltaPos, RewardVersion::V0);
    at_rest(&mut e, [0.05, 0.0, 0.02], 0.0);
    e.task_mut().goal = [0.05, 0.0, 0.02];
    let ts = e.step_state_only(&[0.0, 0.0, 0.0, 1.0]).unwrap();
    assert_eq!(ts.success, Some(true));
    assert!(ts.terminated && !ts.truncated);
    close(ts.reward, 5.0, 0.0, "success reward");
    assert!(matches!(
        e.step_state_only(&[0.0; 4]),
        Err(EnvError::NotReset { .. })
    ));
}

#[test]
fn episodes_truncate_after_200_steps_and_resets_are_seeded() {
    let mut e = make("maniskill/pick-cube-v1").unwrap();
    let spec = e.spec().clone();
    assert_eq!(spec.state_dim, 51);
    assert_eq!(spec.action_dim, 4);
    assert_eq!(spec.episode_len, 200);
    assert_eq!(spec.substeps, 25);
    assert_eq!(
        spec.default_image.cameras,
        vec!["base_camera", "hand_camera"]
    );
    let a = e.reset(7).unwrap().obs.state;
    let b = e.reset(7).unwrap().obs.state;
    assert_eq!(a, b);
    assert_ne!(a, e.reset(8).unwrap().obs.state);
    let rgbd = e.task_state()["rgbd_state"].as_array().unwrap().len();
    assert_eq!(rgbd, 35);
    let mut steps = 0;
    loop {
        let ts = e.step_state_only(&[0.0, 0.0, 0.0, 1.0]).unwrap();
        steps += 1;
        if ts.done() {
            assert!(ts.truncated && !ts.terminated);
            break;
        }
    }
    assert_eq!(steps, 200);
}

#[test]
fn scripted_solution_solves_pick_cube() {
    let report = run_scripted("maniskill/pick-cube-v0", 10, 100).unwrap();
    assert!(report.successes >= 9, "{report:?}");
}

#[test]
fn bad_actions_are_rejected_with_the_task_named() {
    let mut e = make("maniskill/pick-cube-v0").unwrap();
    e.reset(0).unwrap();
    let err = e.step_state_only(&[0.0; 3]).unwrap_err().to_string();
    assert!(
        err.contains("maniskill/pick-cube-v0") && err.contains("expected 4"),
        "{err}"
    );
}

/// `goal_max_height` (ManiSkill3's PickCube-v1 range, 0.3 m) bounds the goal's height above
/// the resting cube; the default keeps ManiSkill2's 0.5 m; bad values and other tasks are
/// refused by name.
#[test]
fn goal_max_height_bounds_the_goal_and_is_checked() {
    let heights = |max: Option<f64>| -> Vec<f64> {
        let mut e = ManiSkillEnv::new(
            PickCube::with_goal_max_height(
                max.unwrap_or(s2v_envs::maniskill::pick_cube::GOAL_MAX_HEIGHT),
            ),
            "maniskill/pick-cube-v1",
            RewardVersion::V1,
            ManiSkillOptions::default(),
        )
        .unwrap();
        (0..200)
            .map(|seed| {
                e.reset(seed).unwrap();
                e.task().goal[2] - s2v_envs::maniskill::pick_cube::CUBE_HALF
            })
            .collect()
    };
    let top = |h: &[f64]| h.iter().cloned().fold(f64::MIN, f64::max);
    let low = heights(Some(0.3));
    assert!(low.iter().all(|&z| (0.0..0.3).contains(&z)), "{low:?}");
    assert!(top(&low) > 0.25, "0.3 m range reaches high: {}", top(&low));
    let default = heights(None);
    assert!(
        top(&default) > 0.35,
        "default range 0.5 m: {}",
        top(&default)
    );

    // Through the registry, as `s2v train ppo` builds it.
    let with = |id: &str, h: f64| {
        s2v_envs::maniskill::make_with_options(
            id,
            ManiSkillOptions {
                goal_max_height: Some(h),
                ..ManiSkillOptions::default()
            },
        )
    };
    assert!(with("maniskill/pick-cube-v1", 0.3).is_ok());
    for (id, h, word) in [
        ("maniskill/pick-cube-v1", 0.0, "goal_max_height"),
        ("maniskill/pick-cube-v1", f64::NAN, "goal_max_height"),
        ("maniskill/pick-cube-v1", 0.8, "goal_max_height"),
        ("maniskill/stack-cube-v1", 0.3, "pick-cube option"),
    ] {
        let err = with(id, h).err().expect("refused").to_string();
        assert!(err.contains(word), "{id} {h}: {err}");
    }
}

/// The largest non-success reward of scripted pick-cube-v1 episodes (dense reward: below 2
/// unless a grasp is counted) and the successes, with the grasp check asking `min_force`.
fn scripted_grasp_rewards(min_force: Option<f64>) -> (f64, usize) {
    let mut env = s2v_envs::maniskill::make_with_options(
        "maniskill/pick-cube-v1",
        ManiSkillOptions {
            control: Some(ControlMode::PdEeDeltaPose),
            grasp_min_force: min_force,
            ..ManiSkillOptions::default()
        },
    )
    .unwrap();
    let mut policy = s2v_envs::maniskill::scripted::policy_for("maniskill/pick-cube-v1").unwrap();
    let (mut best, mut successes) = (0.0f64, 0);
    for seed in 0..3 {
        let mut ts = env.reset(seed).unwrap();
        policy.reset();
        policy.observe_task(&env.task_state());
        while !ts.done() {
            ts = env.step_state_only(&policy.act(&ts.obs.state)).unwrap();
            if ts.success == Some(true) {
                successes += 1;
            } else {
                best = best.max(ts.reward);
            }
        }
    }
    (best, successes)
}

/// ManiSkill3's grasp check (0.5 N per finger) still counts the script's firm grasp (the
/// fingers' drives squeeze with up to kp 1000 x 3 cm = 30 N), a threshold above what they
/// can squeeze counts none, and success does not depend on the check.
#[test]
fn grasp_min_force_asks_the_fingers_for_a_real_squeeze() {
    let (touch, touch_ok) = scripted_grasp_rewards(None);
    let (firm, firm_ok) = scripted_grasp_rewards(Some(0.5));
    let (never, never_ok) = scripted_grasp_rewards(Some(40.0));
    assert!(touch >= 2.0 && firm >= 2.0, "grasp counted: {touch} {firm}");
    assert!(
        never < 2.0,
        "no grasp reward above the drives' force: {never}"
    );
    assert_eq!(
        (touch_ok, firm_ok, never_ok),
        (3, 3, 3),
        "success is unchanged"
    );
    for f in [0.0, -1.0, 51.0] {
        let err = s2v_envs::maniskill::make_with_options(
            "maniskill/pick-cube-v1",
            ManiSkillOptions {
                grasp_min_force: Some(f),
                ..ManiSkillOptions::default()
            },
        )
        .err()
        .expect("refused")
        .to_string();
        assert!(err.contains("grasp_min_force"), "{f}: {err}");
    }
}
