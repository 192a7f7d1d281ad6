use std::sync::Arc;

use s2v_sim::{AssetSource, Camera, Data, Model, ObjKind, Renderer, SimError, VisualPreset};

fn cartpole() -> Arc<Model> {
    let path = AssetSource::DmControl.path("cartpole.xml").unwrap();
    Arc::new(Model::from_xml_file(path).unwrap())
}

/// A 4x4 m plane at z = 0 seen by a camera 2 m above it, looking straight down.
const PLANE_XML: &str = r#"
<mujoco>
  <visual><global offwidth="64" offheight="48"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom type="plane" size="2 2 0.1" rgba="0.8 0.3 0.2 1"/>
    <camera name="down" pos="0 0 2"/>
    <body pos="0 0 0.5"><freejoint/><geom type="box" size="0.05 0.05 0.05"/></body>
  </worldbody>
</mujoco>"#;

#[test]
fn missing_model_file_names_the_path() {
    let err = Model::from_xml_file("/nonexistent/model.xml").unwrap_err();
    assert!(matches!(err, SimError::ModelNotFound { .. }));
    assert!(err.to_string().contains("/nonexistent/model.xml"), "{err}");
}

#[test]
fn malformed_model_reports_mujocos_message() {
    let err = Model::from_xml_string(
        "<mujoco><worldbody><geom type='nope'/></worldbody></mujoco>",
        "/tmp/bad.xml",
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("/tmp/bad.xml") && text.to_lowercase().contains("nope"),
        "{text}"
    );
}

#[test]
fn loads_dm_control_model_with_includes_and_names() {
    let model = cartpole();
    assert_eq!((model.nq(), model.nv(), model.nu()), (2, 2, 1));
    assert!(model.id(ObjKind::Joint, "slider").is_some());
    assert!(model.id(ObjKind::Joint, "no_such_joint").is_none());
    let err = model
        .require_id(ObjKind::Body, "ghost")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("ghost") && err.contains("cartpole.xml"),
        "{err}"
    );
    assert!(model.uses_rk4());
}

#[test]
fn generated_xml_resolves_includes_against_its_virtual_folder() {
    let dir = AssetSource::DmControl.path("").unwrap();
    let xml = std::fs::read_to_string(dir.join("cartpole.xml")).unwrap();
    let model = Model::from_xml_string(&xml, dir.join("generated_cartpole.xml")).unwrap();
    assert_eq!(model.nq(), 2);
}

#[test]
fn stepping_changes_state_and_time() {
    let model = cartpole();
    let mut data = Data::new(model.clone());
    data.qpos_mut()[1] = 0.3;
    data.ctrl_mut()[0] = 0.5;
    for _ in 0..10 {
        data.step();
    }
    assert!((data.time() - 10.0 * model.timestep()).abs() < 1e-12);
    assert_ne!(data.qpos()[0], 0.0);
    data.reset();
    assert_eq!(data.qpos(), &[0.0, 0.0]);
}

#[test]
fn one_model_many_threads_give_identical_trajectories() {
    let model = cartpole();
    let run = |model: Arc<Model>| {
        let mut data = Data::new(model);
        data.qpos_mut()[1] = 0.1;
        for i in 0..200 {
            data.ctrl_mut()[0] = ((i as f64) * 0.1).sin();
            data.step();
        }
        data.qpos().to_vec()
    };
    let handles: Vec<_> = (0..2)
        .map(|_| {
            let m = model.clone();
            std::thread::spawn(move || run(m))
        })
        .collect();
    let results: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert_eq!(results[0], results[1]);
    assert_eq!(results[0], run(model));
}

#[test]
fn forward_without_actuation_ignores_bias_forces() {
    // A position actuator pulls even at ctrl = 0 through its bias term.
    let xml = r#"<mujoco><worldbody><body><joint name="j" type="slide" axis="1 0 0"/>
        <geom type="sphere" size="0.1" mass="1"/></body></worldbody>
        <actuator><position joint="j" kp="10"/></actuator></mujoco>"#;
    let model = Arc::new(Model::from_xml_string(xml, "/tmp/pos.xml").unwrap());
    let twin = model.without_actuation();
    let mut data = Data::new(model.clone());
    data.qpos_mut()[0] = 1.0;
    data.forward();
    assert!(
        (data.qacc()[0] + 10.0).abs() < 1e-6,
        "actuated qacc {}",
        data.qacc()[0]
    );
    data.forward_with(&twin);
    assert!(
        data.qacc()[0].abs() < 1e-9,
        "unactuated qacc {}",
        data.qacc()[0]
    );
}

#[test]
fn renders_non_blank_frames_at_any_size() {
    let model = cartpole();
    let mut data = Data::new(model.clone());
    data.forward();
    let mut renderer = Renderer::new(model, VisualPreset::Fast).unwrap();
    for (w, h) in [(32, 24), (84, 84), (200, 120)] {
        let frame = renderer
            .render(&mut data, &Camera::Index(0), w, h, false)
            .unwrap();
        assert_eq!(frame.rgb.len(), w * h * 3);
        let min = *frame.rgb.iter().min().unwrap();
        let max = *frame.rgb.iter().max().unwrap();
        assert!(max - min > 50, "frame {w}x{h} looks blank ({min}..{max})");
    }
    let named = renderer.render(&mut data, &Camera::Name("fixed".into()), 16, 16, false);
    assert!(named.is_ok());
    let err = renderer
        .render(&mut data, &Camera::Name("nope".into()), 16, 16, false)
        .unwrap_err();
    assert!(err.to_string().contains("nope"));
    let err = renderer
        .render(&mut data, &Camera::Index(99), 16, 16, false)
        .unwrap_err();
    assert!(matches!(err, SimError::CameraOutOfRange { .. }));
}

#[test]
fn depth_is_metric_z_distance() {
    let model = Arc::new(Model::from_xml_string(PLANE_XML, "/tmp/plane.xml").unwrap());
    let mut data = Data::new(model.clone());
    // Move the box out of view so the camera sees only the plane.
    data.qpos_mut()[0] = 50.0;
    data.forward();
    for preset in [VisualPreset::Fast, VisualPreset::Reference] {
        let mut renderer = Renderer::new(model.clone(), preset).unwrap();
        let frame = renderer
            .render(&mut data, &Camera::Name("down".into()), 64, 48, true)
            .unwrap();
        let depth = frame.depth_m.unwrap();
        // A plane perpendicular to the optical axis has the same z-depth everywhere.
        for &d in &depth {
            assert!(
                (d - 2.0).abs() < 2e-3,
                "{preset:?}: depth {d} m, expected 2 m"
            );
        }
    }
    // With the box 0.5 m up (top face at 0.55 m), the centre pixel sees it 1.45 m away.
    data.qpos_mut()[0] = 0.0;
    data.forward();
    let mut renderer = Renderer::new(model, VisualPreset::Fast).unwrap();
    let frame = renderer
        .render(&mut data, &Camera::Name("down".into()), 64, 48, true)
        .unwrap();
    let centre = frame.depth_m.unwrap()[24 * 64 + 32];
    assert!((centre - 1.45).abs() < 2e-3, "centre depth {centre}");
}

#[test]
fn same_state_gives_identical_pixels_and_threads_render_independently() {
    let model = cartpole();
    let render_once = |model: Arc<Model>| {
        let mut data = Data::new(model.clone());
        data.qpos_mut()[1] = 0.7;
        data.forward();
        let mut renderer = Renderer::new(model, VisualPreset::Reference).unwrap();
        renderer
            .render(&mut data, &Camera::Index(0), 48, 48, false)
            .unwrap()
            .rgb
    };
    let a = render_once(model.clone());
    let b = render_once(model.clone());
    assert_eq!(a, b);
    let m = model.clone();
    let c = std::thread::spawn(move || render_once(m)).join().unwrap();
    assert_eq!(a, c);
}

#[test]
fn fast_aa_is_closer_to_a_supersampled_frame_than_fast() {
    let model = cartpole();
    let mut data = Data::new(model.clone());
    data.qpos_mut()[1] = 0.3;
    data.forward();
    let mut render = |preset: VisualPreset, size: usize| {
        Renderer::new(model.clone(), preset)
            .unwrap()
            .render(&mut data, &Camera::Index(0), size, size, false)
            .unwrap()
            .rgb
    };
    let (n, k) = (48usize, 4usize);
    // Box-filtered 4x supersampling stands in for the ideal anti-aliased frame.
    let hi = render(VisualPreset::Fast, n * k);
    let mut ideal = vec![0f64; n * n * 3];
    for y in 0..n * k {
        for x in 0..n * k {
            for c in 0..3 {
                ideal[((y / k) * n + x / k) * 3 + c] += hi[(y * n * k + x) * 3 + c] as f64;
            }
        }
    }
    ideal.iter_mut().for_each(|v| *v /= (k * k) as f64);
    let error = |rgb: &[u8]| {
        rgb.iter()
            .zip(&ideal)
            .map(|(&a, &b)| (a as f64 - b).powi(2))
            .sum::<f64>()
            / ideal.len() as f64
    };
    let (fast, aa) = (
        error(&render(VisualPreset::Fast, n)),
        error(&render(VisualPreset::FastAa, n)),
    );
    assert!(
        aa < fast,
        "fast-aa error {aa:.2} should be below fast's {fast:.2}"
    );
    assert_eq!("fast-aa".parse::<VisualPreset>(), Ok(VisualPreset::FastAa));
    assert!("blurry"
        .parse::<VisualPreset>()
        .unwrap_err()
        .contains("fast-aa"));
}

/// Issue 33: the offscreen buffer now starts at the frame's size instead of the model's
/// `offwidth` x `offheight`. The pixels (and depth) must be the same as with the model's
/// buffer, the way s2v rendered before, for every preset, size and camera, including after
/// the buffer grew for a larger frame.
#[test]
fn frames_are_the_same_at_any_offscreen_buffer_size() {
    let model = cartpole();
    let (w0, h0) = (
        model.raw().vis.global.offwidth as usize,
        model.raw().vis.global.offheight as usize,
    );
    let mut data = Data::new(model.clone());
    data.qpos_mut()[0] = 0.2;
    data.qpos_mut()[1] = 0.7;
    data.forward();
    for preset in VisualPreset::ALL {
        let mut sized = Renderer::new(model.clone(), preset).unwrap();
        let mut old = Renderer::with_offscreen_buffer(model.clone(), preset, w0, h0).unwrap();
        for (w, h) in [(48, 48), (64, 64), (84, 84), (100, 60), (48, 48)] {
            for camera in [Camera::Index(0), Camera::Name("lookatcart".into())] {
                let a = sized.render(&mut data, &camera, w, h, true).unwrap();
                let b = old.render(&mut data, &camera, w, h, true).unwrap();
                assert!(
                    a == b,
                    "{preset:?} {w}x{h} {camera:?}: frames differ with the buffer's size"
                );
            }
        }
    }
}

/// `fast-aa-noshadow` is a preset of its own: the frames differ from `fast-aa`'s (cartpole's
/// light casts shadows, and MuJoCo lights a scene without its shadow pass a little
/// differently) and still show the scene.
#[test]
fn fast_aa_noshadow_drops_the_shadows_only() {
    let model = cartpole();
    let mut data = Data::new(model.clone());
    data.qpos_mut()[1] = 0.4;
    data.forward();
    let camera = Camera::Name("lookatcart".into());
    let mut render = |preset| {
        Renderer::new(model.clone(), preset)
            .unwrap()
            .render(&mut data, &camera, 64, 64, false)
            .unwrap()
            .rgb
    };
    let (aa, flat) = (
        render(VisualPreset::FastAa),
        render(VisualPreset::FastAaNoShadow),
    );
    assert_ne!(aa, flat, "no pixel changed without shadows");
    let (min, max) = (flat.iter().min().unwrap(), flat.iter().max().unwrap());
    assert!(
        max - min > 50,
        "the frame without shadows looks blank ({min}..{max})"
    );
    assert_eq!(
        "fast-aa-noshadow".parse::<VisualPreset>(),
        Ok(VisualPreset::FastAaNoShadow)
    );
}
