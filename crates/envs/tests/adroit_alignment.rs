//! Replays episodes recorded from Gymnasium-Robotics (`tools/adroit/make_fixtures.py`) and
//! checks that s2v's Adroit tasks match them step for step: observations within 1e-6,
//! rewards within 1e-8 for the v1, v2 and sparse rewards, identical success flags. Each task
//! has two whole seeded episodes; hammer, relocate and door also a short one started at or
//! near success (random actions never succeed there), so success flags are checked both ways.

use std::path::PathBuf;

use s2v_envs::adroit::{door::Door, hammer::Hammer, pen::Pen, relocate::Relocate};
use s2v_envs::adroit::{AdroitEnv, AdroitTask, RewardVersion};
use s2v_envs::Env;

const OBS_TOL: f64 = 1e-6;
const REWARD_TOL: f64 = 1e-8;

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/adroit")
}

/// The SplitMix64 action stream of the fixture script.
struct Actions {
    state: u64,
    limit: f64,
}

impl Actions {
    fn new(seed: u64, limit: f64) -> Self {
        Self {
            state: seed.wrapping_mul(1_000_003).wrapping_add(12345),
            limit,
        }
    }
    fn next(&mut self, dim: usize) -> Vec<f64> {
        (0..dim)
            .map(|_| {
                self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
                let mut z = self.state;
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                z ^= z >> 31;
                let u = (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
                (2.0 * u - 1.0) * self.limit
            })
            .collect()
    }
}

struct Episode {
    meta: serde_json::Value,
    obs: Vec<Vec<f64>>,
    rewards: [Vec<f64>; 3],
}

fn load(name: &str) -> Episode {
    let dir = fixture_dir();
    let text = std::fs::read_to_string(dir.join(format!("{name}.json")))
        .unwrap_or_else(|e| panic!("fixture {name}.json: {e}"));
    let meta: serde_json::Value = serde_json::from_str(&text).unwrap();
    let bin = std::fs::read(dir.join(meta["bin"].as_str().unwrap())).unwrap();
    let steps = meta["steps"].as_u64().unwrap() as usize;
    let dim = meta["obs_dim"].as_u64().unwrap() as usize;
    let n_obs = (steps + 1) * dim;
    assert_eq!(
        bin.len(),
        4 * n_obs + 3 * 8 * steps,
        "{name}.bin has the wrong size"
    );
    let f32s: Vec<f64> = bin[..4 * n_obs]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
        .collect();
    let f64s: Vec<f64> = bin[4 * n_obs..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    Episode {
        obs: f32s.chunks_exact(dim).map(|c| c.to_vec()).collect(),
        rewards: [
            f64s[..steps].to_vec(),
            f64s[steps..2 * steps].to_vec(),
            f64s[2 * steps..].to_vec(),
        ],
        meta,
    }
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> (f64, usize) {
    assert_eq!(a.len(), b.len(), "observation sizes differ");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .enumerate()
        .fold(
            (0.0, 0),
            |best, (i, d)| if d > best.0 { (d, i) } else { best },
        )
}

fn replay<T: AdroitTask>(make: fn() -> T, name: &str) {
    let ep = load(name);
    let meta = &ep.meta;
    let steps = meta["steps"].as_u64().unwrap() as usize;
    let qpos = floats(&meta["init_qpos"]);
    let qvel = floats(&meta["init_qvel"]);
    let success: Vec<bool> = meta["success"]
        .as_str()
        .unwrap()
        .chars()
        .map(|c| c == '1')
        .collect();
    let versions = [
        RewardVersion::DenseV1,
        RewardVersion::DenseV2,
        RewardVersion::Sparse,
    ];
    for (version, expected_rewards) in versions.into_iter().zip(&ep.rewards) {
        let suffix = match version {
            RewardVersion::DenseV1 => "v1",
            RewardVersion::DenseV2 => "v2",
            RewardVersion::Sparse => "sparse",
        };
        let id = format!("adroit/{name}-{suffix}");
        let mut env = AdroitEnv::new(make(), &id, version, None).unwrap();
        assert_eq!(
            env.spec().state_dim,
            meta["obs_dim"].as_u64().unwrap() as usize
        );
        assert_eq!(
            env.spec().action_dim,
            meta["action_dim"].as_u64().unwrap() as usize
        );
        assert_eq!(
            env.spec().substeps,
            meta["frame_skip"].as_u64().unwrap() as usize
        );
        let obs = env.reset_to(&qpos, &qvel, &meta["task_state"]).unwrap();
        let (d, i) = max_diff(&obs.state, &ep.obs[0]);
        assert!(
            d <= OBS_TOL,
            "{name} {version:?}: reset obs[{i}] off by {d:e}"
        );
        assert_eq!(env.task_state(), meta["task_state"], "{name}: task state");
        let mut actions = Actions::new(
            meta["seed"].as_u64().unwrap(),
            meta["action_limit"].as_f64().unwrap(),
        );
        for t in 0..steps {
            let ts = env.step(&actions.next(env.spec().action_dim)).unwrap();
            let (d, i) = max_diff(&ts.obs.state, &ep.obs[t + 1]);
            assert!(
                d <= OBS_TOL,
                "{name} {version:?} step {}: obs[{i}] off by {d:e}",
                t + 1
            );
            let dr = (ts.reward - expected_rewards[t]).abs();
            assert!(
                dr <= REWARD_TOL,
                "{name} {version:?} step {}: reward {} vs reference {}",
                t + 1,
                ts.reward,
                expected_rewards[t]
            );
            assert_eq!(
                ts.success,
                Some(success[t]),
                "{name} step {}: success",
                t + 1
            );
            assert!(!ts.terminated);
            let truncated_at = meta["truncated_at"].as_u64().map(|n| n as usize);
            assert_eq!(
                ts.truncated,
                Some(t + 1) == truncated_at,
                "{name} step {}",
                t + 1
            );
        }
    }
}

#[test]
fn hammer_matches_gymnasium_robotics() {
    replay(Hammer::default, "hammer_seed0");
    replay(Hammer::default, "hammer_seed1");
    replay(Hammer::default, "hammer_primed");
}

#[test]
fn pen_matches_gymnasium_robotics() {
    replay(Pen::default, "pen_seed0");
    replay(Pen::default, "pen_seed1");
}

#[test]
fn relocate_matches_gymnasium_robotics() {
    replay(Relocate::default, "relocate_seed0");
    replay(Relocate::default, "relocate_seed1");
    replay(Relocate::default, "relocate_primed");
}

#[test]
fn door_matches_gymnasium_robotics() {
    replay(Door::default, "door_seed0");
    replay(Door::default, "door_seed1");
    replay(Door::default, "door_primed");
}
