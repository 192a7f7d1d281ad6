//! Real-model loading for TurnFaucet, OpenCabinetDrawer and MoveBucket (`S2V_PARTNET_DIR`),
//! on small PartNet-Mobility-style folders the tests write: a meta file as in the
//! mani_skill2 wheel, `dataset/<id>/mobility_cvx.urdf` and OBJ meshes with several convex
//! objects per file, as PartNet's decompositions have.

mod common;

use std::path::{Path, PathBuf};

use common::boxes_obj;
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use s2v_envs::maniskill::partnet::{self, Category, Placement};
use s2v_envs::maniskill::turn_faucet::TurnFaucet;
use s2v_envs::maniskill::{make_with_options, ManiSkillEnv, ManiSkillOptions, RewardVersion};
use s2v_envs::{Env, EnvError};
use s2v_sim::{Data, Model, ObjKind};

type V3 = [f64; 3];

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
        (joint.origin.pos[2] - 0.17).abs() < 1e-12,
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
                limit_margin: 0.0,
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
        // Every object of a visual OBJ is drawn (MuJoCo's own reader keeps only the first);
        // the flat three-vertex decal is not a mesh MuJoCo accepts and is left out.
        assert!(model.id(ObjKind::Geom, "faucet_link_1_v0_1").is_some());
        assert!(model.id(ObjKind::Geom, "faucet_link_1_v0_2").is_none());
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
    assert!(env
        .spec()
        .description
        .contains("(PartNet-Mobility faucets)"));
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
    let mut e = ManiSkillEnv::new(
        task,
        "maniskill/turn-faucet-v0",
        RewardVersion::V0,
        ManiSkillOptions::default(),
    )
    .unwrap();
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

/// A cabinet URDF: an open-fronted carcass (front toward −x, bottom at z = −0.2) and drawers
/// sliding along −x, each with a front, a tray and a handle visual; `door` adds a revolute
/// door without a handle (not a target, but a joint of the qpos layout).
fn cabinet_urdf(drawer_zs: &[f64], door: bool) -> String {
    let mut links = String::from(
        r#"<link name="base"/>
  <link name="link_0"><visual name="frame-1"><geometry><mesh filename="cvx/carcass.obj"/></geometry></visual>
    <collision><geometry><mesh filename="cvx/carcass.obj"/></geometry></collision></link>
"#,
    );
    let mut joints = String::from(
        r#"<joint name="joint_0" type="fixed"><parent link="base"/><child link="link_0"/></joint>
"#,
    );
    for (k, z) in drawer_zs.iter().enumerate() {
        let n = k + 1;
        links.push_str(&format!(
            r#"<link name="link_{n}">
    <visual name="drawer_front-{n}"><geometry><mesh filename="cvx/drawer.obj"/></geometry></visual>
    <visual name="handle-{n}"><geometry><mesh filename="textured_objs/handle.obj"/></geometry></visual>
    <collision><geometry><mesh filename="cvx/drawer.obj"/></geometry></collision>
    <collision><geometry><mesh filename="textured_objs/handle.obj"/></geometry></collision></link>
"#
        ));
        joints.push_str(&format!(
            r#"<joint name="joint_{n}" type="prismatic"><origin xyz="-0.25 0 {z}"/><axis xyz="-1 0 0"/>
    <parent link="link_0"/><child link="link_{n}"/><limit lower="0" upper="0.3"/></joint>
"#
        ));
    }
    if door {
        let n = drawer_zs.len() + 1;
        links.push_str(&format!(
            r#"<link name="link_{n}"><collision><origin xyz="0 0.2 0"/><geometry><box size="0.02 0.4 0.1"/></geometry></collision></link>
"#
        ));
        joints.push_str(&format!(
            r#"<joint name="joint_{n}" type="revolute"><origin xyz="-0.27 -0.2 0.3"/><axis xyz="0 0 1"/>
    <parent link="link_0"/><child link="link_{n}"/><limit lower="0" upper="1.5"/></joint>
"#
        ));
    }
    format!("<robot name=\"cabinet\">\n{links}{joints}</robot>\n")
}

/// Cabinet 1001: one drawer with a horizontal bar; 1002: two drawers with vertical bars and a
/// door.
fn cabinet_dir(tag: &str) -> PathBuf {
    let dir = scratch(&format!("cabinet_{tag}"));
    write(
        &dir.join("meta/info_cabinet_drawer_train.json"),
        r#"{"1001": {"num_target_links": 1, "partnet_mobility_id": 1001, "scale": 0.6},
            "1002": {"num_target_links": 2, "partnet_mobility_id": 1002, "scale": 0.6}}"#,
    );
    let carcass = boxes_obj(&[
        ("bottom", [0.0, 0.0, -0.19], [0.25, 0.3, 0.01]),
        ("top", [0.0, 0.0, 0.39], [0.25, 0.3, 0.01]),
        ("left", [0.0, 0.29, 0.1], [0.25, 0.01, 0.28]),
        ("right", [0.0, -0.29, 0.1], [0.25, 0.01, 0.28]),
        ("back", [0.24, 0.0, 0.1], [0.01, 0.28, 0.28]),
    ]);
    // In the drawer frame (origin at the carcass front): a front panel, a tray behind it.
    let drawer = boxes_obj(&[
        ("front", [-0.01, 0.0, 0.0], [0.01, 0.27, 0.08]),
        ("floor", [0.22, 0.0, -0.07], [0.2, 0.26, 0.005]),
        ("rear", [0.41, 0.0, -0.03], [0.01, 0.26, 0.04]),
    ]);
    for (id, zs, door, handle_half) in [
        ("1001", vec![0.0], false, [0.012, 0.1, 0.012]),
        ("1002", vec![0.0, 0.2], true, [0.012, 0.012, 0.06]),
    ] {
        let m = dir.join("dataset").join(id);
        write(&m.join("mobility_cvx.urdf"), &cabinet_urdf(&zs, door));
        write(&m.join("cvx/carcass.obj"), &carcass);
        write(&m.join("cvx/drawer.obj"), &drawer);
        write(
            &m.join("textured_objs/handle.obj"),
            &boxes_obj(&[("bar", [-0.06, 0.0, 0.0], handle_half)]),
        );
    }
    dir
}

#[test]
fn cabinet_drawers_on_real_models_follow_the_spec() {
    use s2v_envs::maniskill::mobile::MobileEnv;
    use s2v_envs::maniskill::open_cabinet_drawer::{HandleShape, OpenCabinetDrawer};
    use s2v_envs::maniskill::RewardMode;
    let dir = cabinet_dir("spec");
    let models = partnet::load_category(&dir, Category::CabinetDrawer).unwrap();
    for (id, dim) in [
        ("maniskill/open-cabinet-drawer-v0", 75),
        ("maniskill/open-cabinet-drawer-v1", 51),
    ] {
        let spec = make_with_options(id, options(&dir)).unwrap().spec().clone();
        assert_eq!(spec.state_dim, dim);
        assert!(
            spec.description.contains("(PartNet-Mobility cabinets)"),
            "{id}"
        );
    }
    let task = OpenCabinetDrawer::with_models(false, models).unwrap();
    let mut e = MobileEnv::new(
        task,
        "maniskill/open-cabinet-drawer-v0",
        RewardMode::Dense,
        None,
    )
    .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut targets = std::collections::BTreeSet::new();
    for seed in 0..8 {
        let ts = e.reset(seed).unwrap();
        let state = e.task_state();
        let id = state["model_id"].as_str().unwrap().to_string();
        targets.insert(format!("{id}/{}", state["target_link"].as_str().unwrap()));
        // Bottom on the ground: the carcass bottom sits 0.2 below the root, scale 0.6.
        assert!((state["root_pos"][2].as_f64().unwrap() - 0.12).abs() < 1e-9);
        // target_qpos = q_min + 0.9 (q_max - q_min), prismatic limits scaled.
        assert!((e.task().target_qpos - 0.9 * 0.3 * 0.6).abs() < 1e-9);
        assert_eq!(state["horizontal"].as_bool().unwrap(), id == "1001", "{id}");
        // The indicator marks the target among all active joints (the door included).
        let indicator = &ts.obs.state[67..75];
        assert_eq!(indicator.iter().sum::<f64>(), 1.0);
        assert_eq!(indicator[e.task().target], 1.0);
        // The handle hull of a box handle is the box: its SDF matches the box formula.
        let h = &e.task().handle;
        let HandleShape::Hull(hull) = &h.shape else {
            panic!("real handles use their hull")
        };
        let (lo, hi) =
            s2v_envs::maniskill::mesh_file::bounds(&[s2v_envs::maniskill::mesh_file::Part {
                vertices: hull.vertices().to_vec(),
                triangles: vec![],
            }])
            .unwrap();
        for _ in 0..50 {
            let p: V3 = std::array::from_fn(|k| rng.gen_range(lo[k] - 0.02..hi[k] + 0.02));
            let want = s2v_envs::maniskill::articulated::box_signed_distance(lo, hi, p);
            let inside_or_face =
                want > 0.0 || (0..3).filter(|&k| p[k] < lo[k] || p[k] > hi[k]).count() == 1;
            if inside_or_face {
                assert!((hull.signed_distance(p) - want).abs() < 1e-9);
            }
        }
        assert_eq!(h.points.len(), 100);
        assert!(h
            .points
            .iter()
            .all(|p| hull.signed_distance(*p).abs() < 1e-9));
        // The drawers stay within their travel under random driving.
        let travel = 0.3 * 0.6;
        for _ in 0..20 {
            let a: Vec<f64> = (0..12).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let ts = e.step_state_only(&a).unwrap();
            assert!(ts.reward.is_finite() && ts.reward < 0.0);
            let q = e.data().qpos()[e.task().target_joint_qpos()];
            assert!((-0.005..=travel + 0.005).contains(&q), "drawer at {q}");
        }
    }
    assert_eq!(targets.len(), 3, "all three drawers get drawn: {targets:?}");
    // Open enough and still is success.
    e.reset(0).unwrap();
    let q = e.task().target_joint_qpos();
    let mut st = e.physics_state();
    st.qpos[q] = e.task().target_qpos + 0.005;
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    e.set_state(&st.qpos, &st.qvel).unwrap();
    assert!(e.evaluate().success, "{:?}", e.evaluate().checks);
}

/// Bucket 4100: a body (floor and four walls, bottom at z = −0.3) fixed under an empty root,
/// and an arched handle hinged about y at the rim.
fn bucket_dir(tag: &str) -> PathBuf {
    let dir = scratch(&format!("bucket_{tag}"));
    write(
        &dir.join("meta/info_bucket_train.json"),
        r#"{"4100": {"partnet_mobility_id": 4100, "scale": 0.3}}"#,
    );
    let m = dir.join("dataset/4100");
    write(
        &m.join("mobility_cvx.urdf"),
        r#"<robot name="bucket">
  <link name="base"/>
  <link name="link_1"><visual name="body-1"><geometry><mesh filename="cvx/body.obj"/></geometry></visual>
    <collision><geometry><mesh filename="cvx/body.obj"/></geometry></collision></link>
  <link name="link_0"><visual name="handle-1"><geometry><mesh filename="cvx/handle.obj"/></geometry></visual>
    <collision><geometry><mesh filename="cvx/handle.obj"/></geometry></collision></link>
  <joint name="joint_1" type="fixed"><parent link="base"/><child link="link_1"/></joint>
  <joint name="joint_0" type="revolute"><origin xyz="0 0 0.35"/><axis xyz="0 1 0"/>
    <parent link="link_1"/><child link="link_0"/><limit lower="-1.5707963" upper="1.5707963"/></joint>
</robot>"#,
    );
    write(
        &m.join("cvx/body.obj"),
        &boxes_obj(&[
            ("floor", [0.0, 0.0, -0.28], [0.3, 0.3, 0.02]),
            ("w1", [0.29, 0.0, 0.0], [0.01, 0.3, 0.3]),
            ("w2", [-0.29, 0.0, 0.0], [0.01, 0.3, 0.3]),
            ("w3", [0.0, 0.29, 0.0], [0.28, 0.01, 0.3]),
            ("w4", [0.0, -0.29, 0.0], [0.28, 0.01, 0.3]),
        ]),
    );
    write(
        &m.join("cvx/handle.obj"),
        &boxes_obj(&[
            ("left", [0.0, 0.33, 0.2], [0.015, 0.015, 0.2]),
            ("right", [0.0, -0.33, 0.2], [0.015, 0.015, 0.2]),
            ("grip", [0.0, 0.0, 0.41], [0.015, 0.345, 0.015]),
        ]),
    );
    dir
}

#[test]
fn buckets_on_real_models_follow_the_spec() {
    use s2v_envs::maniskill::mobile::MobileEnv;
    use s2v_envs::maniskill::move_bucket::MoveBucket;
    use s2v_envs::maniskill::RewardMode;
    let dir = bucket_dir("spec");
    for (id, dim) in [
        ("maniskill/move-bucket-v0", 98),
        ("maniskill/move-bucket-v1", 54),
    ] {
        let spec = make_with_options(id, options(&dir)).unwrap().spec().clone();
        assert_eq!(spec.state_dim, dim);
        assert!(
            spec.description.contains("(PartNet-Mobility buckets)"),
            "{id}"
        );
    }
    let models = partnet::load_category(&dir, Category::Bucket).unwrap();
    let task = MoveBucket::with_models(false, models).unwrap();
    let mut e = MobileEnv::new(task, "maniskill/move-bucket-v0", RewardMode::Dense, None).unwrap();
    let g = e.task().geometry.clone();
    // Bounds: floor bottom −0.3 to the folded-up handle's top; scale 0.3.
    assert!((g.ground_z - 0.09).abs() < 1e-9, "{}", g.ground_z);
    let trim = 0.1 * std::f64::consts::PI;
    assert!(
        (g.handle_range.0 - (-std::f64::consts::FRAC_PI_2 + trim)).abs() < 1e-6,
        "{:?}",
        g.handle_range
    );
    assert_eq!(g.clouds.len(), 2);
    assert!(g.clouds.iter().all(|(_, c)| c.len() == 512));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for seed in 0..3 {
        let ts = e.reset(seed).unwrap();
        assert!(ts.obs.state.iter().all(|x| x.is_finite()));
        // After the settling substeps the bucket stands on the ground.
        let (bq, _) = e.task().free_qpos();
        let z = e.data().qpos()[bq + 2];
        assert!((z - g.ground_z).abs() < 0.01, "root at {z}");
        for _ in 0..20 {
            let a: Vec<f64> = (0..20).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let ts = e.step_state_only(&a).unwrap();
            assert!(ts.reward.is_finite());
            let handle = ts.obs.state[44 + 13 + 13];
            assert!(
                (g.handle_range.0 - 0.02..=g.handle_range.1 + 0.02).contains(&handle),
                "handle at {handle}"
            );
        }
    }
    // On the platform, upright, ball inside, still: success.
    e.reset(5).unwrap();
    let (bq, ballq) = e.task().free_qpos();
    let mut st = e.physics_state();
    st.qpos[bq..bq + 7].copy_from_slice(&[0.05, 0.0, 0.2 + g.ground_z, 1.0, 0.0, 0.0, 0.0]);
    st.qpos[ballq..ballq + 7].copy_from_slice(&[0.05, 0.0, 0.2 + 0.1, 1.0, 0.0, 0.0, 0.0]);
    st.qvel.iter_mut().for_each(|v| *v = 0.0);
    e.set_state(&st.qpos, &st.qvel).unwrap();
    let eval = e.evaluate();
    assert!(eval.success, "{:?}", eval.checks);
    // Beside the platform it is not.
    st.qpos[bq] = 0.6;
    st.qpos[ballq] = 0.6;
    e.set_state(&st.qpos, &st.qvel).unwrap();
    assert!(!e.evaluate().success);
}
