//! The mobile Panda, OpenCabinetDrawer and MoveBucket on stand-ins against the spec's facts
//! and formulas (sections 2.2, 3, 9d, 9e).

use std::sync::Arc;

use s2v_envs::maniskill::articulated::Cabinet;
use s2v_envs::maniskill::mobile::MobileEnv;
use s2v_envs::maniskill::move_bucket::{bucket_reward, BucketRewardInputs, MoveBucket};
use s2v_envs::maniskill::open_cabinet_drawer::OpenCabinetDrawer;
use s2v_envs::maniskill::RewardMode;
use s2v_envs::{make, Env};
use s2v_sim::{Data, Model, ObjKind};

fn drawer_env(unified: bool) -> MobileEnv<OpenCabinetDrawer> {
    let id = if unified {
        "maniskill/open-cabinet-drawer-v1"
    } else {
        "maniskill/open-cabinet-drawer-v0"
    };
    MobileEnv::new(OpenCabinetDrawer::new(unified), id, RewardMode::Dense, None)
        .expect("drawer task builds (run `make setup` first)")
}

#[test]
fn layouts_match_the_spec() {
    let mut e = drawer_env(false);
    let ts = e.reset(0).unwrap();
    assert_eq!(ts.obs.state.len(), 75);
    assert_eq!(e.rgbd_state().len(), 47);
    assert_eq!(e.spec().action_dim, 12);
    let cams = &e.spec().default_image;
    assert_eq!((cams.width, cams.height, cams.cameras.len()), (125, 50, 3));
    let mut u = drawer_env(true);
    assert_eq!(u.reset(0).unwrap().obs.state.len(), 51);
    let mut b = make("maniskill/move-bucket-v0").unwrap();
    assert_eq!(b.reset(0).unwrap().obs.state.len(), 98);
    assert_eq!(b.spec().action_dim, 20);
    let mut b1 = make("maniskill/move-bucket-v1").unwrap();
    assert_eq!(b1.reset(0).unwrap().obs.state.len(), 54);
}

#[test]
fn base_velocity_is_ego_centric() {
    let mut e = drawer_env(false);
    e.reset(1).unwrap();
    let r = e.robot().clone();
    let mut st = e.physics_state();
    let yaw = std::f64::consts::FRAC_PI_2;
    st.qpos[r.base_qpos[2]] = yaw;
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    e.set_state(&st.qpos, &st.qvel).unwrap();
    let before = r.base(e.data());
    let mut a = vec![0.0; 12];
    a[0] = 1.0; // forward at 0.5 m/s
    for _ in 0..10 {
        e.step_state_only(&a).unwrap();
    }
    let after = r.base(e.data());
    let (dx, dy) = (after[0] - before[0], after[1] - before[1]);
    // Facing +y, forward is world +y; 0.5 s at up to 0.5 m/s.
    assert!(dy > 0.15 && dy < 0.26, "moved {dy} along y");
    assert!(dx.abs() < 0.02, "moved {dx} along x");
    assert!((after[2] - yaw).abs() < 0.02, "kept its heading");
}

#[test]
fn drawers_slide_within_their_limits() {
    use rand::SeedableRng;
    let path = std::env::temp_dir().join("s2v_cabinet_check.xml");
    for seed in 0..8 {
        let cabinet = Cabinet::random(&mut s2v_envs::TaskRng::seed_from_u64(seed));
        let (bodies, exclude) = cabinet.xml(0.1, 10.0);
        let xml = format!(
            r#"<mujoco><compiler angle="radian"/><option timestep="0.002"/><default><default class="static"/><default class="object"/></default>
<worldbody><geom type="plane" size="3 3 0.1"/>{bodies}</worldbody><contact>{exclude}</contact></mujoco>"#
        );
        let model = Arc::new(Model::from_xml_string(&xml, &path).expect("cabinet compiles"));
        let mut data = Data::new(model.clone());
        for (k, d) in cabinet.drawers.iter().enumerate() {
            let j = model
                .require_id(ObjKind::Joint, &format!("drawer_{k}_joint"))
                .unwrap();
            let (q, v) = (
                model.jnt_qposadr()[j] as usize,
                model.jnt_dofadr()[j] as usize,
            );
            for (force, end) in [(40.0, d.travel), (-40.0, 0.0)] {
                for _ in 0..1500 {
                    data.qfrc_applied_mut()[v] = force;
                    data.step();
                    let x = data.qpos()[q];
                    assert!((-0.005..=d.travel + 0.005).contains(&x), "seed {seed}: {x}");
                }
                let x = data.qpos()[q];
                assert!(
                    (x - end).abs() < 0.005,
                    "seed {seed}: drawer {k} at {x}, limit {end}"
                );
            }
            data.qfrc_applied_mut()[v] = 0.0;
        }
        data.forward();
        // The drawers never touch each other (the carcass is excluded).
        assert_eq!(data.ncon(), 0, "seed {seed}: drawers collide");
    }
}

#[test]
fn drawer_reward_formula_and_success() {
    use std::f64::consts::PI;
    // Far from the handle: distance, SDF and rotation terms with stage −7.
    let r = OpenCabinetDrawer::reward_from([0.3, 0.5], -0.2, PI / 2.0, 0.0, 0.0, 0.3, (0.0, 0.0));
    let want = -0.8 + (0.0 - 1.0) - 3.0 * 0.5 / PI - 7.0;
    assert!((r - want).abs() < 1e-12, "{r} vs {want}");
    // Grasping, drawer half open, opening at 0.2 m/s.
    let r = OpenCabinetDrawer::reward_from([0.005, 0.008], 0.002, 0.0, 0.15, 0.2, 0.3, (0.2, 0.0));
    let sdf = (0.002 + 0.01) / 0.014;
    let want = -0.013 + sdf - 1.0 + 0.5 * 0.5 + 1.5 * (0.3 / 0.6) - 6.5;
    assert!((r - want).abs() < 1e-12, "{r} vs {want}");
    // Open enough and still: stage −7 + 0.5 + 3.5 + 1.
    let r = OpenCabinetDrawer::reward_from([0.005, 0.008], 0.002, 0.0, 0.3, 0.0, 0.3, (0.0, 0.0));
    let want = -0.013 + sdf - 1.0 + 0.5 - 2.0;
    assert!((r - want).abs() < 1e-12, "{r} vs {want}");

    let mut e = drawer_env(false);
    e.reset(4).unwrap();
    assert!(!e.evaluate().success);
    let q = e.task().target_joint_qpos();
    let mut st = e.physics_state();
    st.qpos[q] = e.task().target_qpos + 0.005;
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    e.set_state(&st.qpos, &st.qvel).unwrap();
    assert!(e.evaluate().success, "open and still");
    assert!(
        e.dense_reward() < 0.0,
        "the drawer reward is always negative"
    );
    let ts = e.step_state_only(&[0.0; 12]).unwrap();
    assert!(ts.terminated && ts.success == Some(true));
}

#[test]
fn bucket_reward_is_finite_at_rest_and_follows_the_stages() {
    use std::f64::consts::PI;
    // Everything at rest and coincident: ManiSkill's cosine terms would be NaN here.
    let x = BucketRewardInputs {
        finger_dist: 0.05,
        com_z: 0.3,
        com_z_init: 0.1,
        tilt: 0.01,
        hands_height_diff: 0.0,
        ..Default::default()
    };
    let r = bucket_reward(&x);
    assert!(r.is_finite());
    // d < 0.1, lifted by 0.2 (dh = 0), on the platform, still and upright: all stages.
    let d = 0.05f64;
    let want = -20.0 - d - (d + 1e-5).ln() - 0.2 * (1e-5f64).ln().max(-10.0) - 0.2 * 0.01
        + 2.0 * 1.0
        - (0.01f64 + 1e-5).ln().max(-4.0)
        + 2.0
        + 10.0;
    assert!((r - want).abs() < 1e-9, "{r} vs {want}");
    // Tipped over: stage penalty.
    let tipped = bucket_reward(&BucketRewardInputs {
        finger_dist: 0.5,
        tilt: 0.45 * PI,
        ..Default::default()
    });
    let want = -20.0
        - 0.5
        - (0.5f64 + 1e-5).ln()
        - 0.2 * (1e-5f64).ln().max(-10.0)
        - 0.2 * 0.45 * PI
        - 2.0;
    assert!((tipped - want).abs() < 1e-9, "{tipped} vs {want}");
}

#[test]
fn bucket_success_on_a_constructed_state() {
    let mut e = MobileEnv::new(
        MoveBucket::new(false),
        "maniskill/move-bucket-v0",
        RewardMode::Dense,
        None,
    )
    .unwrap();
    e.reset(3).unwrap();
    assert!(!e.evaluate().success, "starts away from the platform");
    let (bq, ballq) = e.task().free_qpos();
    let mut st = e.physics_state();
    st.qpos[bq..bq + 7].copy_from_slice(&[0.05, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0]);
    let h = 0.2 + 0.05 + 0.01;
    st.qpos[ballq..ballq + 7].copy_from_slice(&[0.05, 0.0, h, 1.0, 0.0, 0.0, 0.0]);
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    e.set_state(&st.qpos, &st.qvel).unwrap();
    let eval = e.evaluate();
    assert!(eval.success, "{:?}", eval.checks);
    assert!(e.dense_reward().is_finite());
}

#[test]
fn random_rollouts_give_finite_rewards() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    for id in [
        "maniskill/open-cabinet-drawer-v0",
        "maniskill/open-cabinet-drawer-v1",
        "maniskill/move-bucket-v0",
        "maniskill/move-bucket-v1",
    ] {
        let mut env = make(id).unwrap();
        for seed in 0..2 {
            env.reset(seed).unwrap();
            for _ in 0..30 {
                let a: Vec<f64> = (0..env.spec().action_dim)
                    .map(|_| rng.gen_range(-1.0..1.0))
                    .collect();
                let ts = env.step_state_only(&a).unwrap();
                assert!(ts.reward.is_finite(), "{id}: {}", ts.reward);
                assert!(ts.obs.state.iter().all(|v| v.is_finite()), "{id}: state");
                if ts.done() {
                    break;
                }
            }
            // Zero action (zero velocities): the NaN case of the bucket reward.
            let ts = env.step_state_only(&vec![0.0; env.spec().action_dim]);
            if let Ok(ts) = ts {
                assert!(ts.reward.is_finite(), "{id}: zero action");
            }
        }
    }
}

#[test]
fn scripted_drawer_opening_solves_most_episodes() {
    let r = s2v_envs::maniskill::scripted::run_scripted("maniskill/open-cabinet-drawer-v1", 6, 200)
        .unwrap();
    assert!(r.successes >= 4, "{r:?}");
}
