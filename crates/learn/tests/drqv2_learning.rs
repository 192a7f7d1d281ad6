//! A learning check of DrQ-v2 that can fail (issue 29): a tiny DrQ-v2 run on the toy pixel
//! task `test/reach-pixels` (`common/reach_pixels.rs`), on fixed seeds, must end well above a
//! random policy. Unlike AAC, nothing but the 16×16 image reaches either network, so the
//! critic must learn x from the column's place through the encoder. With `drq.lr` set to
//! (nearly) 0 it fails. Its own test binary: libtorch's RNG is process-global.
//!
//! The random shift is 1 pixel here, not DrQ-v2's 4: on this task the column's place *is*
//! the state, and a shift of ±4 of 16 columns would hide half of it.

mod common;

use common::reach_pixels::{factory, random_return, spec};
use s2v_learn::algos::drqv2::{train_drqv2, DrqV2Config};
use s2v_learn::nets::encoders::EncoderKind;
use s2v_learn::run_loop::RunOptions;

fn config(seed: u64) -> DrqV2Config {
    let mut cfg = DrqV2Config::defaults(&spec());
    cfg.run.seed = seed;
    cfg.run.total_env_steps = 3_000;
    cfg.run.threads = 1;
    cfg.run.env_threads = 1;
    cfg.run.progress = false;
    cfg.run.checkpoint_every = 0;
    cfg.run.log_every = 1_000;
    cfg.env.num_envs = 4;
    cfg.env.pixels.frame_stack = 1;
    cfg.env.pixels.action_repeat = 1;
    cfg.actor.encoder = EncoderKind::Tiny;
    cfg.actor.trunk = Some(32);
    cfg.actor.head.hidden = vec![64];
    cfg.critic_features = 32;
    cfg.critic.hidden = vec![64, 64];
    let d = &mut cfg.drq;
    d.gamma = 0.9;
    d.batch_size = 64;
    d.buffer_size = 5_000;
    d.learning_starts = 256;
    d.training_freq = 4;
    d.utd = 0.5;
    d.lr = 1e-3;
    d.std_schedule_env_steps = 1_500;
    d.augment_pad = 1;
    cfg.eval.every = 0;
    cfg.eval.episodes = 16;
    cfg
}

fn final_return(cfg: DrqV2Config) -> f64 {
    let tmp = tempfile::tempdir().unwrap();
    let mut o = RunOptions::new(cfg, tmp.path().join("drqv2"));
    o.factory = Some(factory());
    let (summary, _) = train_drqv2(o).unwrap();
    summary.last_eval.expect("a final evaluation").mean_return
}

#[test]
fn drqv2_learns_a_toy_pixel_task_well_above_random() {
    tch::set_num_threads(1);
    let random = random_return(16);
    let margin = 3.0;
    for seed in [0, 1] {
        let learned = final_return(config(seed));
        eprintln!("seed {seed}: DrQ-v2 {learned:.2} vs random {random:.2}");
        assert!(
            learned > random + margin,
            "seed {seed}: DrQ-v2's final return {learned:.2} is not above random {random:.2} + {margin}"
        );
    }
}
