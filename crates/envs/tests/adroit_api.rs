//! Adroit tasks through the public API: ids and sizes, reset randomisation, task-state round
//! trips, truncation, reward variants and clear errors.

use std::sync::Arc;

use s2v_envs::adroit::{hammer::Hammer, AdroitEnv, RewardVersion};
use s2v_envs::{canonical_id, make, registry, Env, EnvError, EnvFactory, VecEnv};

const TASKS: [(&str, usize, usize); 4] = [
    ("hammer", 46, 26),
    ("pen", 45, 24),
    ("relocate", 39, 30),
    ("door", 39, 28),
];

fn array(state: &serde_json::Value, key: &str) -> Vec<f64> {
    state[key]
        .as_array()
        .unwrap_or_else(|| panic!("task state lacks {key}: {state}"))
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

#[test]
fn registry_lists_every_task_and_variant_with_reference_sizes() {
    let ids: Vec<&str> = registry().iter().map(|e| e.id).collect();
    for (task, state_dim, action_dim) in TASKS {
        for suffix in ["-v1", "-v2", "-sparse"] {
            let id = format!("adroit/{task}{suffix}");
            assert!(ids.contains(&id.as_str()), "{id} is not registered");
        }
        // The plain name is an alias of the paper's reward version, not a second task.
        let plain = format!("adroit/{task}");
        assert!(!ids.contains(&plain.as_str()), "{plain} registered twice");
        assert_eq!(canonical_id(&plain).unwrap(), format!("adroit/{task}-v1"));
        let env = make(&format!("adroit/{task}-v1")).unwrap();
        let spec = env.spec();
        assert_eq!(
            (spec.state_dim, spec.action_dim),
            (state_dim, action_dim),
            "{task}"
        );
        assert_eq!(spec.episode_len, 200);
        assert_eq!(spec.substeps, 5);
        assert!((spec.control_timestep - 0.01).abs() < 1e-12);
        assert!(spec.reports_success);
        assert_eq!(spec.action_low, vec![-1.0; action_dim]);
        assert_eq!(spec.action_high, vec![1.0; action_dim]);
        let image = &spec.default_image;
        assert_eq!((image.width, image.height, image.depth), (128, 128, false));
        assert_eq!(image.cameras, vec!["fixed".to_string()]);
        assert_eq!((image.frame_stack, image.action_repeat), (1, 1));
        assert!(spec.cameras.iter().any(|c| c.name == "fixed"));
    }
}

/// (task, task-state key, per-axis bounds).
type RangeCheck = (&'static str, &'static str, &'static [(f64, f64)]);

#[test]
fn reset_randomises_within_the_reference_ranges_and_repeats_per_seed() {
    let ranges: [RangeCheck; 4] = [
        (
            "hammer",
            "board_pos",
            &[(0.05, 0.05), (0.0, 0.0), (0.1, 0.25)],
        ),
        (
            "relocate",
            "obj_pos",
            &[(-0.15, 0.15), (-0.15, 0.3), (0.035, 0.035)],
        ),
        (
            "relocate",
            "target_pos",
            &[(-0.2, 0.2), (-0.2, 0.2), (0.15, 0.35)],
        ),
        (
            "door",
            "door_body_pos",
            &[(-0.3, -0.2), (0.25, 0.35), (0.252, 0.35)],
        ),
    ];
    for (task, key, bounds) in ranges {
        let mut env = make(&format!("adroit/{task}")).unwrap();
        let mut seen = Vec::new();
        for seed in 0..20 {
            env.reset(seed).unwrap();
            let values = array(&env.task_state(), key);
            for (v, (lo, hi)) in values.iter().zip(bounds) {
                assert!(
                    *lo <= *v && *v <= *hi,
                    "{task} {key} {values:?} outside {bounds:?}"
                );
            }
            seen.push(values);
        }
        seen.dedup();
        assert_eq!(seen.len(), 20, "{task}: {key} does not vary with the seed");
        let first = env.reset(3).unwrap();
        let state = env.task_state();
        env.reset(4).unwrap();
        assert_eq!(
            env.reset(3).unwrap(),
            first,
            "{task}: same seed, different reset"
        );
        assert_eq!(env.task_state(), state);
    }
    // Pen: a unit quaternion with Euler z = 0, i.e. x and y drawn in (-1, 1).
    let mut env = make("adroit/pen").unwrap();
    for seed in 0..20 {
        env.reset(seed).unwrap();
        let q = array(&env.task_state(), "desired_orien");
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-12, "{q:?}");
    }
}

#[test]
fn task_state_round_trips_and_environments_do_not_share_models() {
    let mut a = AdroitEnv::new(
        Hammer::default(),
        "adroit/hammer-v1",
        RewardVersion::DenseV1,
        None,
    )
    .unwrap();
    let mut b = AdroitEnv::new(
        Hammer::default(),
        "adroit/hammer-v1",
        RewardVersion::DenseV1,
        None,
    )
    .unwrap();
    let first = a.reset(1).unwrap();
    let state = a.task_state();
    b.reset(2).unwrap();
    assert_ne!(b.task_state(), state);
    assert_eq!(
        a.task_state(),
        state,
        "resetting one env changed another's model"
    );
    let physics = a.physics_state();
    let replayed = b.reset_to(&physics.qpos, &physics.qvel, &state).unwrap();
    assert_eq!(replayed, first.obs);
    let action = vec![0.3; 26];
    assert_eq!(a.step(&action).unwrap(), b.step(&action).unwrap());

    // Someone else holding the model (as `s2v bench env` does) must not see it change.
    let held = a.physics().unwrap().model().clone();
    let before = held.body_pos().to_vec();
    a.reset(5).unwrap();
    assert_eq!(held.body_pos(), &before[..]);
    assert_ne!(a.task_state(), state);
}

#[test]
fn bad_task_state_and_bad_sizes_are_named() {
    let mut env = AdroitEnv::new(
        Hammer::default(),
        "adroit/hammer-v1",
        RewardVersion::DenseV1,
        None,
    )
    .unwrap();
    let q = vec![0.0; 33];
    let err = env
        .reset_to(&q, &q, &serde_json::json!({ "board": [0, 0, 0] }))
        .unwrap_err();
    assert!(err.to_string().contains("board_pos"), "{err}");
    let err = env
        .reset_to(&q, &q, &serde_json::json!({ "board_pos": [0, 0] }))
        .unwrap_err();
    assert!(err.to_string().contains("expected 3"), "{err}");
    let err = env
        .reset_to(
            &q[..5],
            &q,
            &serde_json::json!({ "board_pos": [0, 0, 0.1] }),
        )
        .unwrap_err();
    assert!(err.to_string().contains("qpos"), "{err}");
    let err = env.step(&[0.0; 26]).unwrap_err();
    assert!(matches!(err, EnvError::NotReset { .. }), "{err}");
    env.reset(0).unwrap();
    let err = env.step(&[0.0; 3]).unwrap_err();
    assert!(err.to_string().contains("expected 26"), "{err}");
}

#[test]
fn episodes_truncate_at_200_and_rewards_follow_the_variant() {
    let mut v1 = make("adroit/door-v1").unwrap();
    let mut v2 = make("adroit/door-v2").unwrap();
    let mut sparse = make("adroit/door-sparse").unwrap();
    for env in [&mut v1, &mut v2, &mut sparse] {
        env.reset(7).unwrap();
    }
    let mut lower = 0;
    for t in 1..=200 {
        let action: Vec<f64> = (0..28).map(|i| ((t * 7 + i) as f64 * 0.37).sin()).collect();
        let (a, b, c) = (
            v1.step(&action).unwrap(),
            v2.step(&action).unwrap(),
            sparse.step(&action).unwrap(),
        );
        assert_eq!(a.obs, b.obs);
        assert_eq!(a.obs, c.obs);
        assert_eq!(a.success, c.success);
        // v2 flips the sign of the positive 0.1*|palm - handle| term: always lower.
        if b.reward < a.reward {
            lower += 1;
        }
        let expected = if c.success.unwrap() { 10.0 } else { -0.1 };
        assert_eq!(c.reward, expected);
        assert!(!a.terminated);
        assert_eq!(a.truncated, t == 200);
    }
    assert_eq!(lower, 200);
    assert!(matches!(
        v1.step(&[0.0; 28]),
        Err(EnvError::NotReset { .. })
    ));
}

#[test]
fn vec_env_runs_adroit_on_threads() {
    let factory: EnvFactory = Arc::new(|_| make("adroit/relocate-v1"));
    let mut vec = VecEnv::new(factory, 2, 2, 5).unwrap();
    vec.reset().unwrap();
    let actions = vec![0.1; 2 * 30];
    for _ in 0..3 {
        vec.step(&actions).unwrap();
    }
}
