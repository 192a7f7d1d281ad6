//! The `TimeLimit` wrapper (PPO's `env.time_limit`): episodes are cut after the limit, marked
//! truncated (not terminated, so learners bootstrap), the count restarts at reset, and a limit
//! the task cannot honour is refused with the task named.

use s2v_envs::{make, Env, TimeLimit};

#[test]
fn time_limit_truncates_and_restarts_at_reset() {
    let base = make("maniskill/pick-cube-v1").unwrap();
    assert_eq!(base.spec().episode_len, 200);
    let mut env = TimeLimit::new(base, 5).unwrap();
    assert_eq!(env.spec().episode_len, 5);
    let zero = vec![0.0; env.spec().action_dim];
    for episode in 0..2 {
        env.reset(episode).unwrap();
        for t in 1..=5 {
            let ts = env.step_state_only(&zero).unwrap();
            assert!(!ts.terminated, "episode {episode} step {t}");
            assert_eq!(ts.truncated, t == 5, "episode {episode} step {t}");
        }
    }
}

#[test]
fn a_limit_longer_than_the_task_or_zero_is_refused() {
    for limit in [0, 201] {
        let err = TimeLimit::new(make("maniskill/pick-cube-v1").unwrap(), limit)
            .err()
            .expect("refused")
            .to_string();
        assert!(err.contains("maniskill/pick-cube-v1"), "{err}");
    }
}
