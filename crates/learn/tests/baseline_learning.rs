//! A learning check of the visual-RL baseline that can fail (issue 29 item 4): a tiny AAC run
//! on a toy pixel task, on fixed seeds, must end well above a random policy. "It trains"
//! (finite losses) would not catch an actor that stopped learning; this does — with
//! `sac.lr_actor` set to (nearly) 0 it fails.
//!
//! The task is `test/reach-pixels` (`common/reach_pixels.rs`); AAC's critics see x.

mod common;

use common::reach_pixels::{factory, random_return, spec};
use s2v_learn::algos::aac::{train_aac, AacConfig};
use s2v_learn::nets::encoders::EncoderKind;
use s2v_learn::run_loop::RunOptions;

fn config(seed: u64) -> AacConfig {
    let mut cfg = AacConfig::defaults(&spec());
    cfg.run.seed = seed;
    cfg.run.total_env_steps = 3_000;
    cfg.run.threads = 1;
    cfg.run.env_threads = 1;
    cfg.run.progress = false;
    cfg.run.checkpoint_every = 0;
    cfg.run.log_every = 1_000;
    cfg.env.num_envs = 4;
    cfg.actor.encoder = EncoderKind::Tiny;
    cfg.actor.head.hidden = vec![64];
    cfg.critic.hidden = vec![64, 64];
    cfg.sac.gamma = 0.9;
    cfg.sac.batch_size = 64;
    cfg.sac.buffer_size = 5_000;
    cfg.sac.learning_starts = 256;
    cfg.sac.training_freq = 4;
    cfg.sac.utd = 0.5;
    cfg.sac.lr_actor = 1e-3;
    cfg.sac.lr_critic = 1e-3;
    cfg.eval.every = 0;
    cfg.eval.episodes = 16;
    cfg
}

fn final_return(cfg: AacConfig) -> f64 {
    let tmp = tempfile::tempdir().unwrap();
    let mut o = RunOptions::new(cfg, tmp.path().join("aac"));
    o.factory = Some(factory());
    let (summary, _) = train_aac(o).unwrap();
    summary.last_eval.expect("a final evaluation").mean_return
}

#[test]
fn aac_learns_a_toy_pixel_task_well_above_random() {
    tch::set_num_threads(1);
    let random = random_return(16);
    // Reaching the centre in 2-4 steps and staying there scores about 12-13 of 16.
    let margin = 3.0;
    for seed in [0, 1] {
        let learned = final_return(config(seed));
        eprintln!("seed {seed}: AAC {learned:.2} vs random {random:.2}");
        assert!(
            learned > random + margin,
            "seed {seed}: AAC's final return {learned:.2} is not above random {random:.2} + {margin}"
        );
    }
}
