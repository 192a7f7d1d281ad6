//! StackCube: observation layout, rewards on constructed states against the spec's formulas,
//! success and termination, and the scripted solution.

use s2v_envs::maniskill::math;
use s2v_envs::maniskill::scripted::run_scripted;
use s2v_envs::maniskill::stack_cube::StackCube;
use s2v_envs::maniskill::{ManiSkillEnv, ManiSkillOptions, RewardMode, RewardVersion};
use s2v_envs::Env;

fn env(version: RewardVersion) -> ManiSkillEnv<StackCube> {
    ManiSkillEnv::new(
        StackCube::new(),
        s2v_envs::maniskill::id_of("stack-cube", version).unwrap(),
        version,
        ManiSkillOptions::default(),
    )
    .expect("stack-cube builds (run `make setup` first)")
}

/// Places cube A and B (yaw 0, at rest) and zeroes all velocities.
fn place(e: &mut ManiSkillEnv<StackCube>, a: [f64; 3], b: [f64; 3]) {
    e.reset(3).unwrap();
    let mut st = e.physics_state();
    for (cube, p) in [(e.task().cube_a().qpos, a), (e.task().cube_b().qpos, b)] {
        st.qpos[cube..cube + 3].copy_from_slice(&p);
        st.qpos[cube + 3..cube + 7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
    }
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    e.set_state(&st.qpos, &st.qvel).unwrap();
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b}");
}

#[test]
fn observation_has_the_reference_layout() {
    let mut e = env(RewardVersion::V0);
    let obs = e.reset(0).unwrap().obs.state;
    assert_eq!(obs.len(), 55);
    assert_eq!(e.rgbd_state().len(), 32);
    let a = &obs[32..35];
    let b = &obs[39..42];
    for k in 0..3 {
        close(obs[52 + k], b[k] - a[k], 1e-12, "cubeA_to_cubeB");
    }
    // Cubes start on the ground, apart (sampler radius 0.0293, so > 5.8 cm between centres).
    close(a[2], 0.02, 1e-3, "cube A height");
    let gap = math::norm(math::sub([a[0], a[1], 0.0], [b[0], b[1], 0.0]));
    assert!(gap > 0.058, "cubes {gap} m apart");
}

#[test]
fn rewards_off_the_stack_follow_the_formulas() {
    let (a, b) = ([0.05, 0.1, 0.02], [-0.05, -0.1, 0.02]);
    let mut e = env(RewardVersion::V0);
    place(&mut e, a, b);
    let tcp = e.robot().tcp_pose(e.data());
    let d = math::norm(math::sub(tcp.p, a));
    // TCP rotation in A's frame (A has identity rotation): loss tanh(‖G − R‖²/8), best G.
    let r = tcp.r;
    let g = [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0];
    let fro2: f64 = g.iter().zip(&r).map(|(x, y)| (x - y) * (x - y)).sum();
    let want = 1.0 - (fro2 / 8.0).tanh() + 1.0 - (3.0 * d).tanh();
    close(
        e.reward_of(RewardMode::Dense, RewardVersion::V0),
        want,
        1e-9,
        "v0 reach + rotation",
    );
    close(
        e.reward_of(RewardMode::NormalizedDense, RewardVersion::V0),
        want / 15.0,
        1e-9,
        "v0 normalised",
    );
    let want_v1 = 2.0 + 1.0 - (5.0 * d).tanh();
    close(
        e.reward_of(RewardMode::Dense, RewardVersion::V1),
        want_v1,
        1e-9,
        "v1 reach",
    );
}

#[test]
fn a_resting_on_b_is_success_and_terminates() {
    for (version, bonus) in [(RewardVersion::V0, 15.0), (RewardVersion::V1, 8.0)] {
        let mut e = env(version);
        let b = [0.0, 0.1, 0.02];
        place(&mut e, [0.0, 0.1, 0.06], b);
        assert!(e.evaluate().success, "{:?}", e.evaluate());
        let ts = e.step_state_only(&[0.0, 0.0, 0.0, 1.0]).unwrap();
        assert_eq!(ts.success, Some(true), "{:?}", e.evaluate());
        assert!(ts.terminated && !ts.truncated);
        close(ts.reward, bonus, 0.0, "success reward");
    }
    // Offset by 4 cm sideways: not on B, no success.
    let mut e = env(RewardVersion::V0);
    place(&mut e, [0.04, 0.1, 0.02], [0.0, 0.1, 0.02]);
    assert!(!e.evaluate().success);
}

#[test]
fn scripted_solution_solves_stack_cube() {
    let report = run_scripted("maniskill/stack-cube-v1", 10, 200).unwrap();
    assert!(report.successes >= 9, "{report:?}");
}
