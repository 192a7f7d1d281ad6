//! Real-model loading for TurnFaucet, OpenCabinetDrawer and MoveBucket (`S2V_PARTNET_DIR`),
//! on small PartNet-Mobility-style folders the tests write: a meta file as in the
//! mani_skill2 wheel, `dataset/<id>/mobility_cvx.urdf` and OBJ meshes with several convex
//! objects per file, as PartNet's decompositions have.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use s2v_envs::maniskill::partnet::{self, Category, Placement};
use s2v_envs::maniskill::turn_faucet::TurnFaucet;
use s2v_envs::maniskill::{make_with_options, ManiSkillEnv, ManiSkillOptions, RewardVersion};
use s2v_envs::{Env, EnvError};
use s2v_sim::{Data, Model, ObjKind};

type V3 = [f64; 3];

/// An OBJ file holding one box object per `(name, centre, half extents)`.
fn boxes_obj(boxes: &[(&str, V3, V3)]) -> String {
    let mut out = String::new();
    for (k, (name, c, h)) in boxes.iter().enumerate() {
        out.push_str(&format!("o {name}\n"));
        for i in 0..8 {
            let s = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
            out.push_str(&format!(
                "v {} {} {}\n",
                c[0] + s(1) * h[0],
                c[1] + s(2) * h[1],
                c[2] + s(4) * h[2]
            ));
        }
        let b = 8 * k + 1;
        for q in [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ] {
            out.push_str(&format!(
                "f {} {} {} {}\n",
                b + q[0],
                b + q[1],
                b + q[2],
                b + q[3]
            ));
        }
    }
    out
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// A fresh folder under the system temp dir.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("s2v_partnet_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const FAUCET_URDF: &str = r#"<?xml version="1.0"?>
<robot name="faucet">
  <link name="base"/>
  <link name="link_1">
    <visual name="base-1"><geometry><mesh filename="textured_objs/base.obj"/></geometry></visual>
    <collision><geometry><mesh filename="cvx/base.obj"/></geometry></collision>
  </link>
  <link name="link_0">
    <visual name="lever-1"><geometry><mesh filename="textured_objs/lever.obj"/></geometry></visual>
    <collision><geometry><mesh filename="cvx/lever.obj"/></geometry></collision>
  </link>
  <joint name="joint_1" type="fixed"><parent link="base"/><child link="link_1"/></joint>
  <joint name="joint_0" type="revolute"><origin xyz="0 0 0.34"/><axis xyz="0 0 1"/>
    <parent link="link_1"/><child link="link_0"/><limit lower="0" upper="1.5"/></joint>
</robot>
"#;

/// Two faucets: 9001 with the meta file's offset, 9002 with a bbox only (the scale then
/// comes from `0.3 / largest side`) and its own density.
fn faucet_dir(tag: &str) -> PathBuf {
    let dir = scratch(&format!("faucet_{tag}"));
    write(
        &dir.join("meta/info_faucet_train.json"),
        r#"{"9001": {"bbox": {"min": [-0.1, -0.1, 0.0], "max": [0.1, 0.1, 0.36]}, "offset": [0.0, 0.0, 0.0], "scale": 0.5,
                     "semantics": [["link_0", "hinge", "switch"], ["link_1", "free", "faucet_base"]]},
            "9002": {"bbox": {"min": [-0.1, -0.3, 0.0], "max": [0.1, 0.3, 0.36]}, "density": 20000,
                     "semantics": [["link_0", "hinge", "switch"], ["link_1", "free", "faucet_base"]]}}"#,
    );
    let base = boxes_obj(&[
        ("plate", [0.0, 0.0, 0.01], [0.1, 0.1, 0.01]),
        ("pillar", [0.0, 0.0, 0.15], [0.04, 0.04, 0.13]),
    ]);
    let lever = boxes_obj(&[
        ("hub", [0.0, 0.0, 0.0], [0.03, 0.03, 0.02]),
        ("bar", [0.0, -0.13, 0.0], [0.015, 0.1, 0.015]),
    ]);
    for id in ["9001", "9002"] {
        let m = dir.join("dataset").join(id);
        write(&m.join("mobility_cvx.urdf"), FAUCET_URDF);
        write(&m.join("cvx/base.obj"), &base);
        write(&m.join("cvx/lever.obj"), &lever);
        // A visual with a flat decal object too (no volume, as textured PartNet parts have).
        write(
            &m.join("textured_objs/base.obj"),
            &format!(
                "{base}o decal\nv 0.05 -0.05 0.2\nv 0.05 0.05 0.2\nv 0.05 0.05 0.25\nf 17 18 19\n"
            ),
        );
        write(&m.join("textured_objs/lever.obj"), &lever);
    }
    dir
}

fn options(dir: &Path) -> ManiSkillOptions {
    ManiSkillOptions {
        partnet_dir: Some(dir.to_path_buf()),
        ..ManiSkillOptions::default()
    }
}

#[test]
fn faucet_models_load_scaled_with_each_convex_object_apart() {
    let dir = faucet_dir("t1");
    let models = partnet::load_category(&dir, Category::Faucet).unwrap();
    assert_eq!(
        models.iter().map(|m| m.id.as_str()).collect::<Vec<_>>(),
        ["9001", "9002"]
    );
    let m = &models[0];
    let base = m.link_index("link_1").unwrap();
    assert_eq!(
        m.collision[base].len(),
        2,
        "plate and pillar stay separate hulls"
    );
    let top = m.collision[base][1]
        .vertices
        .iter()
        .map(|v| v[2])
        .fold(f64::MIN, f64::max);
    assert!((top - 0.5 * 0.28).abs() < 1e-12, "scaled pillar top {top}");
    let joint = m.urdf.joints.iter().find(|j| j.name == "joint_0").unwrap();
    assert!(
        (joint.origin.p[2] - 0.17).abs() < 1e-12,
        "joint origins scale too"
    );
    assert_eq!(joint.limits, (0.0, 1.5), "revolute limits do not scale");
    // 9002 has no scale: 0.3 over its largest bbox side (0.6).
    assert!((models[1].scale - 0.5).abs() < 1e-12);
}

#[test]
fn faucet_switch_turns_within_its_limits_and_clears_its_base() {
    let dir = faucet_dir("t2");
    let models = partnet::load_category(&dir, Category::Faucet).unwrap();
    for m in models.iter() {
        let xml = m.mjcf(
            &Placement {
                prefix: "faucet",
                pos: [0.0, 0.0, 0.01],
                quat: [1.0, 0.0, 0.0, 0.0],
                free_root: false,
                density: m.info["density"].as_f64().unwrap_or(8000.0),
                no_self_collision: false,
                rgba: [0.7, 0.7, 0.7, 1.0],
            },
            |_| r#"damping="2" frictionloss="0.1""#.to_string(),
        );
        let scene = format!(
            r#"<mujoco><compiler angle="radian"/><option timestep="0.002"/>
<default><default class="static"/><default class="object"/></default>
<asset>{}</asset><worldbody><geom type="plane" size="1 1 0.1"/>{}</worldbody><contact>{}</contact></mujoco>"#,
            xml.assets, xml.bodies, xml.contact
        );
        let path = std::env::temp_dir().join("s2v_partnet_faucet_check.xml");
        let model = Arc::new(Model::from_xml_string(&scene, &path).expect("faucet compiles"));
        assert!(model.id(ObjKind::Geom, "faucet_link_1_c1").is_some());
        let joint = model.require_id(ObjKind::Joint, "faucet_joint_0").unwrap();
        let lever = model.require_id(ObjKind::Body, "faucet_link_0").unwrap();
        // Hub 6x6x4 cm plus bar 3x20x3 cm at half scale, at the model's density.
        let volume = 0.125 * (0.06 * 0.06 * 0.04 + 0.03 * 0.2 * 0.03);
        let density = m.info["density"].as_f64().unwrap_or(8000.0);
        let mass = model.body_mass()[lever];
        assert!(
            (mass - density * volume).abs() < 1e-6 * density,
            "{}: lever mass {mass}, expected {}",
            m.id,
            density * volume
        );
        let mut data = Data::new(model.clone());
        data.forward();
        assert_eq!(
            data.ncon(),
            0,
            "{}: the lever touches its base at rest",
            m.id
        );
        for (torque, end) in [(2.0, 1.5), (-2.0, 0.0)] {
            for _ in 0..2500 {
                data.qfrc_applied_mut()[joint] = torque;
                data.step();
                let q = data.qpos()[joint];
                assert!(
                    (-0.03..=1.53).contains(&q),
                    "{}: {q} outside [0, 1.5]",
                    m.id
                );
            }
            let q = data.qpos()[joint];
            assert!(
                (q - end).abs() < 0.03,
                "{}: rests at {q}, limit {end}",
                m.id
            );
        }
    }
}

#[test]
fn turn_faucet_runs_on_real_models_with_the_specs_targets() {
    let dir = faucet_dir("t3");
    let mut env = make_with_options("maniskill/turn-faucet-v0", options(&dir)).unwrap();
    assert_eq!(env.spec().state_dim, 40);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut seen = std::collections::BTreeSet::new();
    for seed in 0..6 {
        let ts = env.reset(seed).unwrap();
        let state = env.task_state();
        seen.insert(state["model_id"].as_str().unwrap().to_string());
        assert_eq!(state["target_link"], "link_0");
        // init = q_min = 0, target = q_min + 0.9 (q_max - q_min).
        let target = state["target_angle"].as_f64().unwrap();
        assert!((target - 1.35).abs() < 1e-12);
        assert!((ts.obs.state[32] - 1.35).abs() < 1e-12, "target_angle_diff");
        assert!((ts.obs.state[39] - 1.35).abs() < 1e-6, "angle_dist at init");
        let axis: Vec<f64> = ts.obs.state[33..36].to_vec();
        assert!(
            (axis[2] - 1.0).abs() < 1e-9,
            "yawed hinge keeps the world z axis: {axis:?}"
        );
        for _ in 0..30 {
            let a: Vec<f64> = (0..env.spec().action_dim)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect();
            let ts = env.step(&a).unwrap();
            assert!(ts.reward.is_finite() && ts.obs.state.iter().all(|x| x.is_finite()));
        }
    }
    assert_eq!(seen.len(), 2, "episodes draw both models: {seen:?}");
}

#[test]
fn turn_faucet_rewards_follow_the_spec_on_a_real_model() {
    let dir = faucet_dir("t4");
    let models = partnet::load_category(&dir, Category::Faucet).unwrap();
    let task = TurnFaucet::with_models(models).unwrap();
    let mut e = ManiSkillEnv::new(task, RewardVersion::V0, ManiSkillOptions::default()).unwrap();
    e.reset(1).unwrap();
    let q = e.task().joint_qpos();
    let mut st = e.physics_state();
    st.qpos[q] = 1.4;
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    e.set_state(&st.qpos, &st.qvel).unwrap();
    assert!(e.evaluate().success, "past 1.35 is success");
    assert_eq!(
        e.reward_of(s2v_envs::maniskill::RewardMode::Dense, RewardVersion::V0),
        10.0
    );
}

#[test]
fn missing_or_broken_real_models_name_the_file() {
    let empty = scratch("empty");
    let err = |dir: &Path| match make_with_options("maniskill/turn-faucet-v0", options(dir)) {
        Err(EnvError::Assets { reason, .. }) => reason,
        Err(other) => panic!("wrong error: {other}"),
        Ok(_) => panic!("built without models"),
    };
    assert!(err(&empty).contains("info_faucet_train.json"));
    let dir = faucet_dir("t5");
    std::fs::remove_file(dir.join("dataset/9002/mobility_cvx.urdf")).unwrap();
    let reason = err(&dir);
    assert!(
        reason.contains("9002") && reason.contains("mobility_cvx.urdf"),
        "{reason}"
    );
    let dir = faucet_dir("t6");
    write(
        &dir.join("dataset/9001/mobility_cvx.urdf"),
        "<robot name='x'><link name=",
    );
    let reason = err(&dir);
    assert!(reason.contains("9001/mobility_cvx.urdf"), "{reason}");
    let dir = faucet_dir("t7");
    write(&dir.join("dataset/9002/cvx/lever.obj"), "v 1 2\n");
    let reason = err(&dir);
    assert!(
        reason.contains("lever.obj") && reason.contains("line 1"),
        "{reason}"
    );
}
