//! Stand-in objects, PickSingle and PickClutter against the spec's formulas (sections 8, 9a,
//! 10).

mod common;

use s2v_envs::maniskill::math;
use s2v_envs::maniskill::objects::{GraspObject, MAX_GRASP_WIDTH, MAX_MASS, MIN_MASS};
use s2v_envs::maniskill::pick_clutter::PickClutter;
use s2v_envs::maniskill::pick_single::PickSingle;
use s2v_envs::maniskill::{ManiSkillEnv, ManiSkillOptions, ManiTask, RewardMode, RewardVersion};
use s2v_envs::{make, Env};
use s2v_sim::{Data, Model, ObjKind};

fn object_scene(object: &GraspObject) -> String {
    format!(
        r#"<mujoco><option timestep="0.002" cone="elliptic" impratio="10"/>
<default><default class="object"><geom friction="1 0.005 0.0001" condim="4" solref="0.004 1" solimp="0.95 0.99 0.001"/></default></default>
<asset>{}</asset><worldbody><geom type="plane" size="1 1 0.1"/>{}</worldbody></mujoco>"#,
        object.asset_xml("obj"),
        object.body_xml("obj", [0.0, 0.0, object.rest_height() + 0.001])
    )
}

#[test]
fn every_generated_object_is_valid_and_rests_still() {
    let path = std::env::temp_dir().join("s2v_object_check.xml");
    let mut kinds = std::collections::BTreeSet::new();
    for seed in 0..40 {
        let mut rng = <s2v_envs::TaskRng as rand::SeedableRng>::seed_from_u64(seed);
        let object = GraspObject::random(&mut rng, "check");
        kinds.insert(
            format!("{:?}", object.shape)
                .chars()
                .take(4)
                .collect::<String>(),
        );
        assert!((MIN_MASS..=MAX_MASS).contains(&object.mass), "{object:?}");
        let size = object.bbox_size();
        assert!(
            size[0].min(size[1]) <= MAX_GRASP_WIDTH + 1e-9,
            "graspable: {size:?}"
        );
        let model = std::sync::Arc::new(
            Model::from_xml_string(&object_scene(&object), &path).expect("object compiles"),
        );
        let body = model.require_id(ObjKind::Body, "obj").unwrap();
        let mass = model.body_mass()[body];
        assert!(
            (mass - object.mass).abs() < 1e-9 * object.mass.max(1.0),
            "mass {mass}"
        );
        let inertia = &model.body_inertia()[3 * body..3 * body + 3];
        assert!(inertia.iter().all(|&i| i > 0.0), "inertia {inertia:?}");
        // Placed upright at its rest height, the object neither sinks into the ground nor
        // moves: its geometry and rest height agree.
        let mut data = Data::new(model.clone());
        data.forward();
        let start = data.body_xpos(body);
        for _ in 0..500 {
            data.step();
        }
        let end = data.body_xpos(body);
        let speed = math::norm(data.qvel()[0..3].try_into().unwrap());
        assert!(speed < 0.02, "seed {seed}: still moving at {speed} m/s");
        assert!(
            math::norm(math::sub(end, start)) < 0.01,
            "seed {seed}: drifted from {start:?} to {end:?} ({:?})",
            object.shape
        );
        data.forward();
        for i in 0..data.ncon() {
            // SAFETY: i < ncon.
            let depth = unsafe { (*data.raw().contact.add(i)).dist };
            assert!(depth > -0.003, "seed {seed}: penetration {depth}");
        }
    }
    assert!(kinds.len() >= 5, "all shape kinds drawn: {kinds:?}");
}

fn single(version: RewardVersion) -> ManiSkillEnv<PickSingle> {
    ManiSkillEnv::new(
        PickSingle::new(),
        s2v_envs::maniskill::id_of("pick-single", version).unwrap(),
        version,
        ManiSkillOptions::default(),
    )
    .expect("pick-single builds (run `make setup` first)")
}

/// Moves the object so its centre of mass sits at `at`, everything at rest.
fn put_com<T: ManiTask>(env: &mut ManiSkillEnv<T>, qadr: usize, com_now: [f64; 3], at: [f64; 3]) {
    let mut st = env.physics_state();
    for k in 0..3 {
        st.qpos[qadr + k] += at[k] - com_now[k];
    }
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    env.set_state(&st.qpos, &st.qvel).unwrap();
}

#[test]
fn pick_single_rewards_and_success_follow_the_spec() {
    let mut e = single(RewardVersion::V0);
    let ts = e.reset(3).unwrap();
    assert_eq!(ts.obs.state.len(), 51);
    assert_eq!(e.rgbd_state().len(), 35);
    let goal = e.task().goal;
    let qadr = e.task().bound().free.qpos;
    let com = e.task().obj_pose(e.data()).p;
    // Away from the goal, nothing grasped: the reach term only.
    let tcp = e.robot().tcp_pose(e.data()).p;
    let diag = math::norm(e.task().object.bbox_size());
    let want = 1.0 - (3.0 * (math::norm(math::sub(tcp, com)) - diag).max(0.0)).tanh();
    let got = e.reward_of(RewardMode::Dense, RewardVersion::V0);
    assert!((got - want).abs() < 1e-9, "v0 reach {got} vs {want}");
    let origin = e.task().bound().free.pose(e.data()).p;
    let want_v1 = 1.0 + 1.0 - (5.0 * math::norm(math::sub(origin, tcp))).tanh();
    let got = e.reward_of(RewardMode::Dense, RewardVersion::V1);
    assert!((got - want_v1).abs() < 1e-9, "v1 reach {got} vs {want_v1}");
    assert!(!e.evaluate().success);
    // Centre of mass 2 cm from the goal, robot still: success, dense 10, normalised 1.
    put_com(&mut e, qadr, com, math::add(goal, [0.02, 0.0, 0.0]));
    assert!(e.evaluate().success);
    assert_eq!(e.reward_of(RewardMode::Dense, RewardVersion::V0), 10.0);
    assert_eq!(
        e.reward_of(RewardMode::NormalizedDense, RewardVersion::V0),
        1.0
    );
    // 3 cm away: not placed.
    let com = e.task().obj_pose(e.data()).p;
    put_com(&mut e, qadr, com, math::add(goal, [0.03, 0.0, 0.0]));
    assert!(!e.evaluate().success);
}

#[test]
fn pick_single_terminates_on_success() {
    let mut e = single(RewardVersion::V1);
    e.reset(5).unwrap();
    let qadr = e.task().bound().free.qpos;
    let com = e.task().obj_pose(e.data()).p;
    // The object floats at the goal for one step (gravity pulls it < 1 cm in 50 ms).
    let goal = e.task().goal;
    put_com(&mut e, qadr, com, goal);
    let ts = e.step_state_only(&[0.0, 0.0, 0.0, 1.0]).unwrap();
    assert!(ts.success == Some(true) && ts.terminated && !ts.truncated);
}

#[test]
fn pick_clutter_layout_and_success() {
    let mut e = ManiSkillEnv::new(
        PickClutter::new(),
        "maniskill/pick-clutter-v0",
        RewardVersion::V0,
        ManiSkillOptions::default(),
    )
    .unwrap();
    for seed in 0..3 {
        let ts = e.reset(seed).unwrap();
        assert_eq!(ts.obs.state.len(), 54);
        assert_eq!(e.rgbd_state().len(), 38);
        let n = e.task().objects.len();
        assert!((4..=8).contains(&n), "{n} objects");
        // The objects were scattered without overlap and settled: none fell far.
        let goal = e.task().goal;
        assert!((0.35..=0.45).contains(&goal[2]));
    }
    let qadr = e.task().target_object().free.qpos;
    let com = e.task().obj_pose(e.data()).p;
    let goal = e.task().goal;
    put_com(&mut e, qadr, com, goal);
    assert!(e.evaluate().success);
    assert_eq!(e.reward_of(RewardMode::Dense, RewardVersion::V0), 10.0);
    assert_eq!(e.reward_of(RewardMode::Dense, RewardVersion::V1), 12.0);
}

#[test]
fn random_rollouts_give_finite_rewards() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for id in ["maniskill/pick-single-v0", "maniskill/pick-clutter-v1"] {
        let mut env = make(id).unwrap();
        for seed in 0..2 {
            env.reset(seed).unwrap();
            for _ in 0..40 {
                let a: Vec<f64> = (0..env.spec().action_dim)
                    .map(|_| rng.gen_range(-1.0..1.0))
                    .collect();
                let ts = env.step_state_only(&a).unwrap();
                assert!(ts.reward.is_finite(), "{id}: reward {}", ts.reward);
                assert!(ts.obs.state.iter().all(|v| v.is_finite()), "{id}: state");
                if ts.done() {
                    break;
                }
            }
        }
    }
}

#[test]
fn scripted_pick_single_solves_most_episodes() {
    let r =
        s2v_envs::maniskill::scripted::run_scripted("maniskill/pick-single-v0", 10, 100).unwrap();
    assert!(r.successes >= 7, "{r:?}");
}

#[test]
fn registry_lists_the_stand_in_tasks_as_stand_ins() {
    let ids: Vec<&str> = s2v_envs::registry().iter().map(|e| e.id).collect();
    for id in [
        "maniskill/pick-single-v0",
        "maniskill/pick-single-v1",
        "maniskill/pick-clutter-v0",
        "maniskill/pick-clutter-v1",
        "maniskill/turn-faucet-v0",
        "maniskill/open-cabinet-drawer-v0",
        "maniskill/open-cabinet-drawer-v1",
        "maniskill/move-bucket-v0",
        "maniskill/move-bucket-v1",
    ] {
        assert!(ids.contains(&id), "{id} registered");
        let env = make(id).unwrap();
        let text = &env.spec().description;
        assert!(
            text.contains("stand-in") && text.contains("MuJoCo port"),
            "{id}: {text}"
        );
    }
    // Mobile tasks refuse Panda control modes by name.
    let err = s2v_envs::maniskill::make_with_options(
        "maniskill/move-bucket-v0",
        ManiSkillOptions {
            control: Some(s2v_envs::maniskill::ControlMode::PdEeDeltaPose),
            ..ManiSkillOptions::default()
        },
    )
    .err()
    .expect("refused");
    assert!(
        err.to_string()
            .contains("base_pd_joint_vel_arm_pd_joint_vel"),
        "{err}"
    );
}

#[test]
fn real_ycb_meshes_load_from_a_folder() {
    use s2v_envs::maniskill::objects::{real_models, Shape};
    let dir = std::env::temp_dir().join(format!("s2v_ycb_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    assert!(real_models(&dir).is_err(), "a missing folder is an error");
    std::fs::create_dir_all(dir.join("002_master_chef_can")).unwrap();
    std::fs::create_dir_all(dir.join("001_empty")).unwrap();
    assert!(real_models(&dir).unwrap_err().contains("collision.obj|stl"));
    // A 6 x 6 x 10 cm box as two OBJ objects (two halves).
    let obj = common::boxes_obj(&[
        ("lower", [0.0, 0.0, 0.025], [0.03, 0.03, 0.025]),
        ("upper", [0.0, 0.0, 0.075], [0.03, 0.03, 0.025]),
    ]);
    std::fs::write(dir.join("002_master_chef_can/collision.obj"), obj).unwrap();
    let models = real_models(&dir).unwrap();
    assert_eq!(models.len(), 1, "folders without a mesh are skipped");
    assert_eq!(
        (models[0].scales.clone(), models[0].density),
        (vec![1.0], 1000.0)
    );
    let m = &models[0].object;
    assert_eq!(m.model_id, "002_master_chef_can");
    assert!(matches!(m.shape, Shape::Mesh { .. }));
    assert_eq!(m.surface_points().len(), 16, "both parts' vertices");
    let size = m.bbox_size();
    assert!(
        (size[0] - 0.06).abs() < 1e-12 && (size[2] - 0.1).abs() < 1e-12,
        "{size:?}"
    );
    assert!(m.rest_height().abs() < 1e-12, "resting on z = 0");
    // Two 6 x 6 x 5 cm parts at 1000 kg/m³.
    assert!(
        (m.mass - 1000.0 * 0.06 * 0.06 * 0.1).abs() < 1e-9,
        "{}",
        m.mass
    );
    let Shape::Mesh { parts, .. } = &m.shape else {
        unreachable!()
    };
    assert_eq!(parts.len(), 2, "each OBJ object is its own convex part");
    let xml = format!(
        r#"<mujoco><asset>{}</asset><worldbody>{}</worldbody></mujoco>"#,
        m.asset_xml("obj"),
        m.body_xml("obj", [0.0, 0.0, 0.1])
    )
    .replace(r#"class="object" "#, "");
    let model = s2v_sim::Model::from_xml_string(&xml, std::env::temp_dir().join("s2v_ycb.xml"))
        .expect("two convex parts compile");
    assert_eq!(model.ngeom(), 2);
    let body = model.require_id(s2v_sim::ObjKind::Body, "obj").unwrap();
    assert!((model.body_mass()[body] - m.mass).abs() < 1e-9);

    // The tasks take the folder as an option; a bad one fails when the env is made.
    use s2v_envs::maniskill::{make_with_options, ManiSkillOptions};
    let with = |dir: &std::path::Path| ManiSkillOptions {
        ycb_dir: Some(dir.to_path_buf()),
        ..ManiSkillOptions::default()
    };
    for task in ["maniskill/pick-single-v0", "maniskill/pick-clutter-v1"] {
        let mut env = make_with_options(task, with(&dir)).unwrap();
        assert!(env.spec().description.contains("(YCB models)"), "{task}");
        env.reset(0).unwrap();
        let state = env.task_state().to_string();
        assert!(state.contains("002_master_chef_can"), "{task}: {state}");
        assert!(!state.contains("stand-in"), "{task} drew a stand-in");
        match make_with_options(task, with(&dir.join("nope"))) {
            Err(s2v_envs::EnvError::Assets { reason, .. }) => assert!(reason.contains("nope")),
            Err(e) => panic!("{task}: wrong error {e}"),
            Ok(_) => panic!("{task}: a missing folder fell back to stand-ins"),
        }
    }
    // ManiSkill's own layout: info_pick_v0.json lists the models, their scales and density.
    let ms = dir.join("mani_skill2_ycb");
    std::fs::create_dir_all(ms.join("models")).unwrap();
    std::fs::rename(
        dir.join("002_master_chef_can"),
        ms.join("models/002_master_chef_can"),
    )
    .unwrap();
    std::fs::write(
        ms.join("info_pick_v0.json"),
        r#"{"002_master_chef_can": {"scales": [0.5], "density": 500}}"#,
    )
    .unwrap();
    let models = real_models(&ms).unwrap();
    let mut rng = <s2v_envs::TaskRng as rand::SeedableRng>::seed_from_u64(0);
    let drawn = s2v_envs::maniskill::objects::draw_object(&mut rng, "x", Some(&models));
    assert!(
        (drawn.mass - 500.0 * 0.06 * 0.06 * 0.1 * 0.125).abs() < 1e-12,
        "{}",
        drawn.mass
    );
    assert!((drawn.bbox_size()[2] - 0.05).abs() < 1e-12, "scaled bbox");
    std::fs::write(
        ms.join("info_pick_v0.json"),
        r#"{"002_master_chef_can": {}, "003_cracker_box": {}}"#,
    )
    .unwrap();
    let err = real_models(&ms).unwrap_err();
    assert!(
        err.contains("003_cracker_box"),
        "a listed model that is missing: {err}"
    );
}

#[test]
fn pick_clutter_replays_maniskill_episode_files() {
    use s2v_envs::maniskill::pick_clutter::SHIFT_X;
    use s2v_envs::maniskill::{make_with_options, ManiSkillOptions};
    use std::io::Write;
    let root = std::env::temp_dir().join(format!("s2v_clutter_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let ycb = root.join("mani_skill2_ycb");
    for (id, half) in [
        ("011_banana", [0.03, 0.05, 0.02]),
        ("077_rubiks_cube", [0.03; 3]),
    ] {
        std::fs::create_dir_all(ycb.join("models").join(id)).unwrap();
        std::fs::write(
            ycb.join("models").join(id).join("collision.obj"),
            common::boxes_obj(&[("part", [0.0, 0.0, half[2]], half)]),
        )
        .unwrap();
    }
    std::fs::write(
        ycb.join("info_pick_v0.json"),
        r#"{"011_banana": {}, "077_rubiks_cube": {"scales": [0.8]}}"#,
    )
    .unwrap();
    let episodes = r#"[{"actors": [
        {"model_id": "011_banana", "scale": 1.0, "pose": [0.0, 0.0, 0.0, 1, 0, 0, 0], "rep_pts": [[0.0, 0.0, 0.04], [0.01, 0.0, 0.04]]},
        {"model_id": "077_rubiks_cube", "scale": 0.8, "pose": [0.1, 0.1, 0.0, 1, 0, 0, 0], "rep_pts": null}]}]"#;
    let write_episodes = |text: &str| {
        std::fs::create_dir_all(root.join("pick_clutter")).unwrap();
        let file = std::fs::File::create(root.join("pick_clutter/ycb_train_5k.json.gz")).unwrap();
        let mut gz = flate2::write::GzEncoder::new(file, flate2::Compression::default());
        gz.write_all(text.as_bytes()).unwrap();
        gz.finish().unwrap();
    };
    write_episodes(episodes);
    let options = ManiSkillOptions {
        ycb_dir: Some(ycb.clone()),
        ..ManiSkillOptions::default()
    };
    let mut env = make_with_options("maniskill/pick-clutter-v0", options.clone()).unwrap();
    assert!(env.spec().description.contains("episode file"));
    for seed in 0..3 {
        let ts = env.reset(seed).unwrap();
        let state = env.task_state();
        assert_eq!(state["target"], 0, "the only visible object is the target");
        let start: Vec<f64> = ts.obs.state[35..38].to_vec();
        let on_rep_pt = [[0.0, 0.0, 0.04], [0.01, 0.0, 0.04]].iter().any(|p| {
            (start[0] - (p[0] + SHIFT_X)).abs() < 1e-12 && (start[1] - p[1]).abs() < 1e-12
        });
        assert!(on_rep_pt, "obj_start_pos {start:?} is a shifted rep_pt");
        let objects = state["objects"].as_array().unwrap();
        assert_eq!(objects.len(), 2);
        assert_eq!(objects[1]["model_id"], "077_rubiks_cube");
        // The banana's COM stays where the episode put it (+ the shift) after settling.
        let com = &ts.obs.state[41..44];
        assert!(
            (com[0] - SHIFT_X).abs() < 0.005 && com[1].abs() < 0.005,
            "{com:?}"
        );
    }
    // An episode naming a model the folder lacks is an error that names it.
    write_episodes(&episodes.replace("077_rubiks_cube\", \"scale", "999_ghost\", \"scale"));
    let root2 = root.join("copy");
    std::fs::create_dir_all(&root2).unwrap();
    std::fs::rename(root.join("pick_clutter"), root2.join("pick_clutter")).unwrap();
    std::fs::rename(&ycb, root2.join("mani_skill2_ycb")).unwrap();
    let options = ManiSkillOptions {
        ycb_dir: Some(root2.join("mani_skill2_ycb")),
        ..ManiSkillOptions::default()
    };
    match make_with_options("maniskill/pick-clutter-v0", options) {
        Err(s2v_envs::EnvError::Assets { reason, .. }) => {
            assert!(reason.contains("999_ghost"), "{reason}")
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("an unknown model in the episode file was accepted"),
    }
}
