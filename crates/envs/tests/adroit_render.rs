//! The default Adroit image (128x128 RGB from camera `fixed`, reference preset) against the
//! frame Gymnasium-Robotics renders of the same state (`tools/adroit/make_fixtures.py`).
//!
//! Rasterisers can differ (llvmpipe vs a GPU driver), so frames are compared by the mean
//! absolute difference per channel value (< 1 of 255) and by the share of pixels with any
//! channel off by more than 48 (< 0.25%, 41 pixels). On this project's CPU machine the frames
//! are bit-identical; moving the randomised object fails both bounds (checked below).

use std::path::PathBuf;

use s2v_envs::adroit::{door::Door, hammer::Hammer, pen::Pen, relocate::Relocate};
use s2v_envs::adroit::{AdroitEnv, AdroitTask, RewardVersion};
use s2v_envs::{Env, PixelConfig};
use s2v_sim::VisualPreset;

const MEAN_ABS_MAX: f64 = 1.0;
const BAD_PIXEL_DIFF: i32 = 48;
const BAD_PIXEL_SHARE_MAX: f64 = 0.0025;

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/adroit")
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn metric(pixels: &s2v_envs::Pixels, reference: &image::RgbImage) -> (f64, f64) {
    assert_eq!(
        (pixels.width, pixels.height, pixels.rgb_channels()),
        (128, 128, 3)
    );
    let plane = 128 * 128;
    let (mut total, mut bad) = (0i64, 0usize);
    for (i, px) in reference.pixels().enumerate() {
        let mut worst = 0;
        for c in 0..3 {
            let d = (pixels.rgb[c * plane + i] as i32 - px.0[c] as i32).abs();
            total += d as i64;
            worst = worst.max(d);
        }
        if worst > BAD_PIXEL_DIFF {
            bad += 1;
        }
    }
    (total as f64 / (3 * plane) as f64, bad as f64 / plane as f64)
}

fn passes((mean, share): (f64, f64)) -> bool {
    mean < MEAN_ABS_MAX && share < BAD_PIXEL_SHARE_MAX
}

/// Renders the fixture's seed-0 reset state and checks it against the reference frame; the
/// same state with the randomised object moved by 5 cm (pen: target flipped) must fail the same metric.
fn check<T: AdroitTask>(task: T) {
    let name = task.name();
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(fixtures().join(format!("{name}_seed0.json"))).unwrap(),
    )
    .unwrap();
    let reference = image::open(fixtures().join(format!("{name}_fixed.png")))
        .unwrap()
        .to_rgb8();
    let id = format!("adroit/{name}-v1");
    let mut env = AdroitEnv::new(
        task,
        &id,
        RewardVersion::DenseV1,
        Some(PixelConfig {
            width: 128,
            height: 128,
            cameras: Vec::new(),
            depth: false,
            preset: VisualPreset::Reference,
        }),
    )
    .unwrap();
    let (qpos, qvel) = (floats(&meta["init_qpos"]), floats(&meta["init_qvel"]));
    env.reset_to(&qpos, &qvel, &meta["task_state"]).unwrap();
    let same = metric(&env.render().unwrap().unwrap(), &reference);
    eprintln!(
        "{name}: mean abs diff {:.3}, share of pixels off by >{BAD_PIXEL_DIFF}: {:.4}",
        same.0, same.1
    );
    assert!(
        passes(same),
        "{name}: rendered frame differs from the reference: {same:?}"
    );

    let mut moved = meta["task_state"].clone();
    let (key, field) = moved.as_object_mut().unwrap().iter_mut().next().unwrap();
    let key = key.clone();
    let values = field.as_array_mut().unwrap();
    if values.len() == 4 {
        // The pen target turned upside down.
        *values = vec![0.0.into(), 1.0.into(), 0.0.into(), 0.0.into()];
    } else {
        values[0] = serde_json::json!(values[0].as_f64().unwrap() + 0.05);
    }
    env.reset_to(&qpos, &qvel, &moved).unwrap();
    let other = metric(&env.render().unwrap().unwrap(), &reference);
    eprintln!("{name}: with {key} moved: {other:?}");
    assert!(
        !passes(other),
        "{name}: the metric cannot tell a moved {key}: {other:?}"
    );
}

#[test]
fn default_images_match_gymnasium_robotics_renders() {
    check(Hammer::default());
    check(Pen::default());
    check(Relocate::default());
    check(Door::default());
}
