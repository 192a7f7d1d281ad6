//! PegInsertionSide: per-episode peg and box, observation layout, success and termination
//! on a constructed insertion, and the scripted solution.

use s2v_envs::maniskill::math;
use s2v_envs::maniskill::peg_insertion_side::PegInsertionSide;
use s2v_envs::maniskill::{id_of, ManiSkillEnv, ManiSkillOptions, RewardMode, RewardVersion};
use s2v_envs::Env;

fn env(version: RewardVersion) -> ManiSkillEnv<PegInsertionSide> {
    ManiSkillEnv::new(
        PegInsertionSide::new(),
        id_of("peg-insertion-side", version).unwrap(),
        version,
        ManiSkillOptions::default(),
    )
    .expect("peg-insertion-side builds (run `make setup` first)")
}

#[test]
fn every_reset_draws_a_new_peg_and_box_within_the_ranges() {
    let mut e = env(RewardVersion::V0);
    let mut lengths = Vec::new();
    for seed in 0..5 {
        let obs = e.reset(seed).unwrap().obs.state;
        assert_eq!(obs.len(), 50);
        assert_eq!(e.rgbd_state().len(), 32);
        let (l, r) = (obs[39], obs[40]);
        assert!((0.075..0.125).contains(&l) && (0.015..0.025).contains(&r));
        assert!((obs[49] - (r + 0.003)).abs() < 1e-12, "hole radius");
        // The peg lies on the ground.
        assert!((obs[34] - r).abs() < 2e-3, "peg z {} vs r {r}", obs[34]);
        lengths.push(l);
    }
    lengths.dedup();
    assert_eq!(lengths.len(), 5, "a new peg every episode");
}

#[test]
fn a_peg_in_the_hole_is_success_and_terminates() {
    for (version, bonus) in [(RewardVersion::V0, 25.0), (RewardVersion::V1, 8.25)] {
        let mut e = env(version);
        e.reset(4).unwrap();
        assert!(!e.evaluate().success);
        let goal = e.task().goal_pose(e.data());
        let q = math::mat_to_quat(&goal.r);
        let mut st = e.physics_state();
        let at = e.task().peg().qpos;
        st.qpos[at..at + 3].copy_from_slice(&goal.p);
        st.qpos[at + 3..at + 7].copy_from_slice(&q);
        st.qvel.iter_mut().for_each(|v| *v = 0.0);
        e.set_state(&st.qpos, &st.qvel).unwrap();
        let h = e.task().head_in_hole(e.data());
        assert!(math::norm(h) < 1e-9, "head at the hole centre: {h:?}");
        assert!(e.evaluate().success);
        let ts = e.step_state_only(&[0.0; 7]).unwrap();
        assert_eq!(ts.success, Some(true));
        assert!(ts.terminated && !ts.truncated);
        assert_eq!(ts.reward, bonus);
        assert_eq!(
            e.reward_of(RewardMode::NormalizedDense, RewardVersion::V0),
            1.0
        );
    }
}

#[test]
fn v0_reward_off_the_peg_penalises_height_and_xy_distance() {
    let mut e = env(RewardVersion::V0);
    e.reset(1).unwrap();
    let data = e.data();
    let peg = e.task().peg_pose(data);
    let tcp = e.robot().tcp_pose(data);
    let rel = math::mat_mul(&math::transpose(&peg.r), &tcp.r);
    // θ/π against the nearer of the two top-down grasps, θ from the Frobenius distance.
    let loss = [
        [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0],
        [-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0],
    ]
    .iter()
    .map(|g: &[f64; 9]| {
        let d = math::mat_mul(&math::transpose(g), &rel);
        math::rotation_angle(&d) / std::f64::consts::PI
    })
    .fold(f64::INFINITY, f64::min);
    let target = peg.to_world([-0.06, 0.0, 0.0]);
    let r = e.task().episode.radius;
    let want = if loss < 0.2 {
        let d = math::norm(math::sub(tcp.p, target));
        1.0 - loss + 1.0 - (4.0 * (d - 0.015).max(0.0)).tanh()
    } else {
        1.0 - loss
            - 10.0 * (peg.p[2] + r + 0.01 - tcp.p[2]).max(0.0)
            - 10.0 * ((target[0] - tcp.p[0]).powi(2) + (target[1] - tcp.p[1]).powi(2)).sqrt()
    };
    let got = e.reward_of(RewardMode::Dense, RewardVersion::V0);
    assert!((got - want).abs() < 1e-9, "{got} vs {want}");
}

#[test]
fn scripted_solution_inserts_most_pegs() {
    // 45/50 on seeds 0..50 and 44/50 on seeds 1000..1050 (`s2v scripted`); deterministic.
    let report =
        s2v_envs::maniskill::scripted::run_scripted("maniskill/peg-insertion-side-v1", 10, 0)
            .unwrap();
    assert!(report.successes >= 8, "{report:?}");
}
