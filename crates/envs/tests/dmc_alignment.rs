//! Step-for-step alignment with dm_control 1.0.50 (EnvPool-style), from committed fixtures.
//!
//! `tools/dmc/make_fixtures.py` recorded, for every DMC task and seeds 0 and 1, dm_control's
//! initial physics state (qpos, qvel, act, time, qacc_warmstart) and task randomness, then a
//! whole episode driven by splitmix64-generated actions: every reward, step type and discount,
//! and the flattened observation every 50 steps. Each test loads that state, replays the same
//! actions and requires observations within 1e-6, rewards within 1e-8 and identical step
//! types and discounts.
//!
//! Frames: camera 0 at 84x84, rendered with the `reference` preset at the recorded steps of
//! seed 0, must have a mean absolute difference of at most 1/255 (1.0 on the 0–255 scale)
//! over all pixels and channels against dm_control's `physics.render`; renders of the same
//! scene by the same MuJoCo through the same GL should differ only by rasteriser noise.

use std::io::Read;
use std::path::{Path, PathBuf};

use s2v_envs::dmc::{make_replayable, DmcReplay};
use s2v_envs::{PhysicsState, PixelConfig};
use s2v_sim::VisualPreset;

const OBS_TOLERANCE: f64 = 1e-6;
const REWARD_TOLERANCE: f64 = 1e-8;
const FRAME_MEAN_ABS_LIMIT: f64 = 1.0;
const FIRST: f64 = 0.0;
const MID: f64 = 1.0;
const LAST: f64 = 2.0;

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/dmc")
}

struct Fixture {
    header: serde_json::Value,
    values: Vec<f64>,
}

impl Fixture {
    fn load(task: &str) -> Fixture {
        let name = task.trim_start_matches("dmc/");
        let path = fixture_dir().join(format!("{name}.bin.gz"));
        let file = std::fs::File::open(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (run tools/dmc/make_fixtures.py)", path.display()));
        let mut bytes = Vec::new();
        flate2::read::GzDecoder::new(file)
            .read_to_end(&mut bytes)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let head_len = u32::from_le_bytes(bytes[..4].try_into().unwrap()) as usize;
        let header: serde_json::Value = serde_json::from_slice(&bytes[4..4 + head_len]).unwrap();
        let values = bytes[4 + head_len..]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        Fixture { header, values }
    }

    /// Array `name` as (values, shape).
    fn array(&self, name: &str) -> (&[f64], Vec<usize>) {
        let entry = self.header["arrays"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| a["name"] == name)
            .unwrap_or_else(|| panic!("fixture lacks array {name}"));
        let shape: Vec<usize> = entry["shape"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d.as_u64().unwrap() as usize)
            .collect();
        let offset = entry["offset"].as_u64().unwrap() as usize;
        let len = shape.iter().product::<usize>();
        (&self.values[offset..offset + len], shape)
    }
}

/// The fixture's action stream: splitmix64, `2·((x >> 11)·2⁻⁵³) − 1` per entry.
struct SplitMix(u64);

impl SplitMix {
    fn next_action(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        2.0 * ((z >> 11) as f64 * 2f64.powi(-53)) - 1.0
    }
}

fn decode_png(path: &Path) -> Vec<u8> {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    img.into_raw()
}

/// Mean and max absolute difference between an HWC reference and our CHW frame.
fn frame_difference(reference_hwc: &[u8], chw: &[u8], plane: usize) -> (f64, u8) {
    let mut sum = 0u64;
    let mut max = 0u8;
    for (i, px) in reference_hwc.chunks_exact(3).enumerate() {
        for c in 0..3 {
            let d = px[c].abs_diff(chw[c * plane + i]);
            sum += u64::from(d);
            max = max.max(d);
        }
    }
    (sum as f64 / reference_hwc.len() as f64, max)
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "observation lengths differ");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn check_task(task: &str) {
    let fixture = Fixture::load(task);
    assert_eq!(fixture.header["task"], task);
    let episodes = fixture.header["episodes"].as_array().unwrap().clone();
    assert!(!episodes.is_empty());
    for episode in &episodes {
        let seed = episode["seed"].as_u64().unwrap();
        let arr = |k: &str| fixture.array(&format!("{seed}/{k}"));
        let frames = episode["frames"].as_array().unwrap();
        let probe = make_replayable(task, None).unwrap();
        let pixels = (!frames.is_empty())
            .then(|| PixelConfig::task_default(probe.spec(), VisualPreset::Reference));
        drop(probe);
        let mut env: Box<dyn DmcReplay> = make_replayable(task, pixels).unwrap();
        let spec = env.spec().clone();
        env.reset(seed).unwrap();

        let state = PhysicsState {
            time: arr("time").0[0],
            qpos: arr("qpos").0.to_vec(),
            qvel: arr("qvel").0.to_vec(),
            act: arr("act").0.to_vec(),
        };
        env.set_physics_state(&state).unwrap();
        let mut obs = env.set_task_state(&episode["task_state"]).unwrap().state;
        let warmstart = arr("qacc_warmstart").0;
        let ours = env.data().qacc_warmstart();
        assert!(
            ours == warmstart,
            "{task} seed {seed}: warm start not restored (task_state must carry it): {ours:?} vs {warmstart:?}"
        );

        let steps = episode["steps"].as_u64().unwrap() as usize;
        assert_eq!(steps, spec.episode_len, "{task}: episode length");
        let obs_steps: Vec<usize> = episode["obs_steps"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_u64().unwrap() as usize)
            .collect();
        let (ref_obs, obs_shape) = arr("obs");
        assert_eq!(
            obs_shape,
            vec![obs_steps.len(), spec.state_dim],
            "{task}: obs layout"
        );
        let (rewards, step_types, discounts) =
            (arr("rewards").0, arr("step_types").0, arr("discounts").0);
        assert_eq!(step_types[0], FIRST);

        let mut actions = SplitMix(episode["action_seed"].as_u64().unwrap());
        let first_action: Vec<f64> = (0..spec.action_dim)
            .map(|_| actions.next_action())
            .collect();
        assert_eq!(
            first_action,
            arr("first_action").0,
            "{task}: action stream differs"
        );
        let mut actions = SplitMix(episode["action_seed"].as_u64().unwrap());

        let (mut worst_obs, mut worst_reward) = (0.0f64, 0.0f64);
        let mut next_obs = 0;
        for t in 0..=steps {
            if next_obs < obs_steps.len() && obs_steps[next_obs] == t {
                let expected = &ref_obs[next_obs * spec.state_dim..(next_obs + 1) * spec.state_dim];
                let d = max_abs_diff(&obs, expected);
                assert!(
                    d <= OBS_TOLERANCE,
                    "{task} seed {seed} step {t}: observation off by {d:e}\n ours {obs:?}\n ref  {expected:?}"
                );
                worst_obs = worst_obs.max(d);
                next_obs += 1;
            }
            for frame in frames
                .iter()
                .filter(|f| f["step"].as_u64() == Some(t as u64))
            {
                let pixels = env.render().unwrap().expect("pixels configured");
                let reference = decode_png(&fixture_dir().join(frame["file"].as_str().unwrap()));
                let plane = pixels.width * pixels.height;
                assert_eq!(reference.len(), 3 * plane, "{task}: frame size");
                let (mean, max) = frame_difference(&reference, &pixels.rgb, plane);
                eprintln!("{task} seed {seed} frame t={t}: mean abs diff {mean:.4}, max {max}");
                assert!(
                    mean <= FRAME_MEAN_ABS_LIMIT,
                    "{task} seed {seed} step {t}: frame mean abs difference {mean:.3} > {FRAME_MEAN_ABS_LIMIT}"
                );
            }
            if t == steps {
                break;
            }
            let action: Vec<f64> = (0..spec.action_dim)
                .map(|_| actions.next_action())
                .collect();
            let ts = env.step_state_only(&action).unwrap();
            let d = (ts.reward - rewards[t]).abs();
            assert!(
                d <= REWARD_TOLERANCE,
                "{task} seed {seed} step {}: reward {} vs dm_control {}",
                t + 1,
                ts.reward,
                rewards[t]
            );
            worst_reward = worst_reward.max(d);
            let step_type = if ts.terminated || ts.truncated {
                LAST
            } else {
                MID
            };
            assert_eq!(
                step_type,
                step_types[t + 1],
                "{task} seed {seed} step {}: step type",
                t + 1
            );
            let discount = if ts.terminated { 0.0 } else { 1.0 };
            assert_eq!(
                discount,
                discounts[t],
                "{task} seed {seed} step {}: discount",
                t + 1
            );
            obs = ts.obs.state;
        }
        eprintln!("{task} seed {seed}: max |obs diff| {worst_obs:.3e}, max |reward diff| {worst_reward:.3e}");
    }
}

#[test]
fn every_dmc_task_has_a_fixture() {
    for entry in s2v_envs::dmc::tasks() {
        let name = entry.id.trim_start_matches("dmc/");
        let path = fixture_dir().join(format!("{name}.bin.gz"));
        assert!(
            path.exists(),
            "no alignment fixture for {}: {}",
            entry.id,
            path.display()
        );
    }
}

macro_rules! alignment_tests {
    ($($name:ident => $task:literal,)*) => {
        $(#[test] fn $name() { check_task($task); })*
    };
}

alignment_tests! {
    acrobot_swingup => "dmc/acrobot-swingup",
    ball_in_cup_catch => "dmc/ball_in_cup-catch",
    cartpole_balance => "dmc/cartpole-balance",
    cartpole_swingup => "dmc/cartpole-swingup",
    cheetah_run => "dmc/cheetah-run",
    finger_spin => "dmc/finger-spin",
    hopper_hop => "dmc/hopper-hop",
    hopper_stand => "dmc/hopper-stand",
    humanoid_walk => "dmc/humanoid-walk",
    pendulum_swingup => "dmc/pendulum-swingup",
    point_mass_easy => "dmc/point_mass-easy",
    reacher_easy => "dmc/reacher-easy",
    reacher_hard => "dmc/reacher-hard",
    swimmer_swimmer6 => "dmc/swimmer-swimmer6",
    walker_run => "dmc/walker-run",
    walker_stand => "dmc/walker-stand",
    walker_walk => "dmc/walker-walk",
}
