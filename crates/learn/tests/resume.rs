//! A run interrupted at a checkpoint and resumed reproduces the uninterrupted run's metrics
//! (CPU, one thread). Alone in its test binary: libtorch's generator is process-global.

mod common;

use common::tiny_config;
use s2v_learn::algos::sac::train;
use s2v_learn::record::{read_metrics, MetricsRow};
use s2v_learn::run_loop::{Interruption, RunOptions};

fn strip_timing(mut v: MetricsRow) -> MetricsRow {
    v.wall_s = 0.0;
    v.time_collect_s = 0.0;
    v.time_update_s = 0.0;
    v.time_eval_s = 0.0;
    v.time_render_s = 0.0;
    v.time_checkpoint_s = 0.0;
    v
}

#[test]
fn resume_reproduces_the_uninterrupted_run() {
    let mut cfg = tiny_config("dmc/cartpole-swingup");
    cfg.run.total_env_steps = 1200;
    cfg.run.checkpoint_every = 400;
    cfg.run.log_every = 200;
    cfg.eval.every = 400;
    cfg.eval.episodes = 1;
    cfg.sac.learning_starts = 200;
    let opts = |dir: &std::path::Path, resume: bool, stop: Option<u64>| {
        let mut o = if resume {
            RunOptions::resume(dir)
        } else {
            RunOptions::new(cfg.clone(), dir)
        };
        o.stop_after_env_steps = stop;
        o
    };
    let full = tempfile::tempdir().unwrap();
    train(opts(full.path(), false, None)).unwrap();
    let split = tempfile::tempdir().unwrap();
    let first = train(opts(split.path(), false, Some(800))).unwrap();
    assert!(first.interrupted == Some(Interruption::StopRequested) && first.env_steps == 800);
    // Lines logged after the checkpoint would be dropped and logged again on resume.
    let second = train(opts(split.path(), true, None)).unwrap();
    assert_eq!(second.env_steps, 1200);

    let a: Vec<_> = read_metrics(full.path())
        .unwrap()
        .0
        .into_iter()
        .map(strip_timing)
        .collect();
    let b: Vec<_> = read_metrics(split.path())
        .unwrap()
        .0
        .into_iter()
        .map(strip_timing)
        .collect();
    assert!(a.len() >= 6, "too few metrics lines: {}", a.len());
    assert!(a.iter().any(|l| l.eval_return.is_some()));
    assert_eq!(a, b, "resumed metrics differ from the uninterrupted run");

    // A fresh run refuses a folder that already holds one.
    let err = train(opts(full.path(), false, None))
        .unwrap_err()
        .to_string();
    assert!(err.contains("--resume"), "{err}");
}
