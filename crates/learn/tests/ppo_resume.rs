//! A PPO run stopped at a checkpoint and resumed reproduces the uninterrupted run's metrics
//! (observation/reward normalisers, optimiser and counters restored exactly; CPU, one thread).
//! Alone in its test binary: libtorch's generator is process-global.

use s2v_learn::algos::ppo::{PpoConfig, PpoEnvConfig, PpoTeacher};
use s2v_learn::algos::ppo::{PpoNetwork, PpoParams};
use s2v_learn::record::{read_metrics, MetricsRow};
use s2v_learn::run_loop::{self, Interruption, RunOptions};

fn config() -> PpoConfig {
    let task = "dmc/cartpole-balance";
    let mut run = s2v_learn::config::RunConfig::defaults();
    run.total_env_steps = 6 * 512;
    run.checkpoint_every = 2 * 512;
    run.log_every = 256;
    run.threads = 1;
    run.env_threads = 1;
    run.progress = false;
    run.save_buffer = false;
    let mlp = s2v_learn::nets::MlpConfig {
        hidden: vec![16],
        activation: s2v_learn::nets::Activation::Tanh,
        layer_norm: false,
    };
    PpoConfig {
        task: task.into(),
        run,
        env: PpoEnvConfig {
            action_repeat: 4,
            ..PpoEnvConfig::default()
        },
        ppo: PpoParams {
            num_envs: 4,
            rollout_steps: 32,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_coef: 0.2,
            clip_vloss: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            update_epochs: 2,
            num_minibatches: 4,
            lr: 3e-4,
            anneal_lr: true,
            anneal_env_steps: None,
            norm_adv: true,
            norm_obs: true,
            norm_reward: true,
            target_kl: None,
            bootstrap_at_done: s2v_learn::algos::ppo::BootstrapAtDone::Truncated,
            network: PpoNetwork {
                actor: mlp.clone(),
                critic: mlp,
                init_log_std: 0.0,
                actor_out_scale: 0.01,
            },
        },
        eval: s2v_learn::config::EvalConfig {
            every: 1024,
            episodes: 1,
            seed_offset: 1_000_000,
            final_points: 0,
            background: false,
        },
    }
}

fn strip_timing(mut v: MetricsRow) -> MetricsRow {
    v.wall_s = 0.0;
    v.time_collect_s = 0.0;
    v.time_update_s = 0.0;
    v.time_eval_s = 0.0;
    v.time_render_s = 0.0;
    v.time_checkpoint_s = 0.0;
    v
}

fn rows(dir: &std::path::Path) -> Vec<MetricsRow> {
    read_metrics(dir)
        .unwrap()
        .0
        .into_iter()
        .map(strip_timing)
        .collect()
}

#[test]
fn a_resumed_ppo_run_reproduces_the_uninterrupted_one() {
    let full = tempfile::tempdir().unwrap();
    run_loop::run::<PpoTeacher>(RunOptions::new(config(), full.path())).unwrap();
    let split = tempfile::tempdir().unwrap();
    let mut first = RunOptions::new(config(), split.path());
    first.stop_after_env_steps = Some(2 * 512);
    let (s, _) = run_loop::run::<PpoTeacher>(first).unwrap();
    assert_eq!(s.interrupted, Some(Interruption::StopRequested));
    assert_eq!(s.env_steps, 1024);
    run_loop::run::<PpoTeacher>(RunOptions::resume(split.path())).unwrap();
    let (a, b) = (rows(full.path()), rows(split.path()));
    assert!(a.len() >= 10 && a.iter().any(|r| r.eval_return.is_some()));
    assert_eq!(
        a, b,
        "resumed PPO metrics differ from the uninterrupted run"
    );
}

#[test]
fn a_checkpoint_between_rollouts_is_required() {
    let mut cfg = config();
    cfg.run.checkpoint_every = 500;
    let err = s2v_learn::toml_config::TomlConfig::validate(&cfg)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("run.checkpoint_every = 500") && err.contains("512"),
        "{err}"
    );
}
