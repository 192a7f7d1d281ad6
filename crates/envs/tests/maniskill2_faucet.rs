//! TurnFaucet on stand-in faucets against the spec's formulas (section 9c).

use std::sync::Arc;

use s2v_envs::maniskill::articulated::Faucet;
use s2v_envs::maniskill::turn_faucet::TurnFaucet;
use s2v_envs::maniskill::{ManiSkillEnv, ManiSkillOptions, RewardMode, RewardVersion};
use s2v_envs::{make, Env};
use s2v_sim::{Data, Model, ObjKind};

fn faucet() -> ManiSkillEnv<TurnFaucet> {
    ManiSkillEnv::new(
        TurnFaucet::new(),
        "maniskill/turn-faucet-v0",
        RewardVersion::V0,
        ManiSkillOptions::default(),
    )
    .expect("turn-faucet builds (run `make setup` first)")
}

fn set_angle(e: &mut ManiSkillEnv<TurnFaucet>, angle: f64, speed: f64) {
    let mut st = e.physics_state();
    let q = e.task().joint_qpos();
    st.qpos[q] = angle;
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    // Hinges only (no free joints): qpos and dof indices coincide.
    st.qvel[q] = speed;
    e.set_state(&st.qpos, &st.qvel).unwrap();
}

#[test]
fn switch_moves_within_its_limits() {
    use rand::SeedableRng;
    let path = std::env::temp_dir().join("s2v_faucet_check.xml");
    for seed in 0..12 {
        let mut rng = s2v_envs::TaskRng::seed_from_u64(seed);
        let faucet = Faucet::random(&mut rng);
        let xml = format!(
            r#"<mujoco><compiler angle="radian"/><option timestep="0.002"/><default><default class="static"/><default class="object"/></default>
<worldbody><geom type="plane" size="1 1 0.1"/>{}</worldbody></mujoco>"#,
            faucet.body_xml([0.0, 0.0, 0.01], 0.1)
        );
        let model = Arc::new(Model::from_xml_string(&xml, &path).expect("faucet compiles"));
        let joint = model
            .require_id(ObjKind::Joint, "faucet_switch_joint")
            .unwrap();
        let body = model.require_id(ObjKind::Body, "faucet_switch").unwrap();
        assert!(model.body_mass()[body] > 0.0);
        let mut data = Data::new(model.clone());
        let hi = faucet.range_max;
        // A steady torque either way drives the switch to its limit and no further.
        for (torque, end) in [(2.0, hi), (-2.0, 0.0)] {
            for _ in 0..2500 {
                data.qfrc_applied_mut()[joint] = torque;
                data.step();
                let q = data.qpos()[joint];
                assert!(
                    (-0.03..=hi + 0.03).contains(&q),
                    "seed {seed}: {q} outside [0, {hi}]"
                );
            }
            let q = data.qpos()[joint];
            assert!(
                (q - end).abs() < 0.03,
                "seed {seed}: rests at {q}, limit {end}"
            );
        }
        // The pillar never touches the switch at rest.
        data.qfrc_applied_mut()[joint] = 0.0;
        data.forward();
        assert_eq!(data.ncon(), 0, "seed {seed}: switch collides with its base");
    }
}

#[test]
fn reward_and_success_follow_the_spec() {
    let mut e = faucet();
    let ts = e.reset(2).unwrap();
    assert_eq!(ts.obs.state.len(), 40);
    assert_eq!(e.rgbd_state().len(), 39);
    let target = e.task().target_angle;
    assert!((target - 0.9 * e.task().faucet.range_max).abs() < 1e-12);
    // State: target_angle_diff, then angle_dist = target − current (0 at start).
    assert!((ts.obs.state[32] - target).abs() < 1e-12);
    assert!((ts.obs.state[39] - target).abs() < 1e-9);

    // Turned halfway, memory synced: no turning term.
    set_angle(&mut e, 0.5 * target, 0.0);
    e.task().sync_angle_memory(e.data());
    let d = e.task().finger_distance(e.data());
    assert!(d > 0.05, "fingers start away from the switch: {d}");
    let diff = 0.5 * target;
    let want = 1.0 - (5.0 * d).tanh() + 3.0 * (1.0 - (2.0 * diff).tanh());
    let got = e.reward_of(RewardMode::Dense, RewardVersion::V0);
    assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    // Turned 0.1 rad further since the last reward: + 5·tanh(0.2).
    set_angle(&mut e, 0.5 * target + 0.1, 0.0);
    let d = e.task().finger_distance(e.data());
    let want =
        1.0 - (5.0 * d).tanh() + 3.0 * (1.0 - (2.0 * (diff - 0.1)).tanh()) + 5.0 * (0.2f64).tanh();
    let got = e.reward_of(RewardMode::Dense, RewardVersion::V0);
    assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    assert!(!e.evaluate().success);

    // Past the target: success, 10, and the step terminates.
    set_angle(&mut e, target + 0.02, 0.0);
    assert!(e.evaluate().success);
    assert_eq!(e.reward_of(RewardMode::Dense, RewardVersion::V0), 10.0);
    let ts = e
        .step_state_only(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])
        .unwrap();
    assert!(ts.terminated && ts.success == Some(true));
}

#[test]
fn random_rollouts_give_finite_rewards() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let mut env = make("maniskill/turn-faucet-v0").unwrap();
    for seed in 0..3 {
        env.reset(seed).unwrap();
        for _ in 0..40 {
            let a: Vec<f64> = (0..env.spec().action_dim)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect();
            let ts = env.step_state_only(&a).unwrap();
            assert!(ts.reward.is_finite() && ts.obs.state.iter().all(|v| v.is_finite()));
        }
    }
}

#[test]
fn scripted_turn_solves_most_episodes() {
    let r =
        s2v_envs::maniskill::scripted::run_scripted("maniskill/turn-faucet-v0", 10, 100).unwrap();
    assert!(r.successes >= 7, "{r:?}");
}
