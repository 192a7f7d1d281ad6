//! The off-policy schedule is one piece (`s2v_learn::schedule`): SAC and AAC take the same
//! number of updates per env step, also when one loop iteration (`num_envs × action_repeat`
//! env steps) crosses several `training_freq` boundaries. AAC used to run one burst per
//! iteration there, a quarter of its configured updates-to-data ratio in this setting.

use s2v_learn::algos::aac::{train_aac, AacConfig};
use s2v_learn::algos::sac::train;
use s2v_learn::algos::sac::SacConfig;
use s2v_learn::nets::encoders::EncoderKind;
use s2v_learn::run_loop::RunOptions;

const TASK: &str = "dmc/cartpole-swingup";
const TOTAL: u64 = 256;
const LEARNING_STARTS: u64 = 64;
/// 4 envs × action repeat 2 = 8 env steps per loop iteration = 4 × `TRAINING_FREQ`.
const NUM_ENVS: usize = 4;
const ACTION_REPEAT: usize = 2;
const TRAINING_FREQ: u64 = 2;
const UTD: f64 = 0.5;

fn sac_config() -> SacConfig {
    let mut cfg = SacConfig::defaults(TASK);
    cfg.run.total_env_steps = TOTAL;
    cfg.run.threads = 1;
    cfg.run.env_threads = 1;
    cfg.run.progress = false;
    cfg.run.checkpoint_every = 0;
    cfg.run.log_every = 16;
    cfg.env.num_envs = NUM_ENVS;
    cfg.env.action_repeat = ACTION_REPEAT;
    cfg.network.actor.hidden = vec![16];
    cfg.network.critic.hidden = vec![16];
    cfg.sac.batch_size = 16;
    cfg.sac.buffer_size = 1000;
    cfg.sac.learning_starts = LEARNING_STARTS;
    cfg.sac.training_freq = TRAINING_FREQ;
    cfg.sac.utd = UTD;
    cfg.eval.every = 0;
    cfg.eval.episodes = 1;
    cfg
}

fn aac_config() -> AacConfig {
    let spec = s2v_envs::make(TASK).unwrap().spec().clone();
    let sac = sac_config();
    let mut cfg = AacConfig::defaults(&spec);
    cfg.run = sac.run.clone();
    cfg.sac = sac.sac.clone();
    cfg.env.num_envs = NUM_ENVS;
    cfg.env.pixels.action_repeat = ACTION_REPEAT;
    cfg.env.pixels.width = 16;
    cfg.env.pixels.height = 16;
    cfg.env.pixels.frame_stack = 1;
    cfg.actor.encoder = EncoderKind::Tiny;
    cfg.actor.head.hidden = vec![16];
    cfg.critic.hidden = vec![16];
    cfg.eval = sac.eval.clone();
    cfg
}

#[test]
fn sac_and_aac_take_the_same_updates_per_env_step_when_an_iteration_spans_four_bursts() {
    let tmp = tempfile::tempdir().unwrap();
    let sac = train(RunOptions::new(sac_config(), tmp.path().join("sac"))).unwrap();
    let (aac, _) = train_aac(RunOptions::new(aac_config(), tmp.path().join("aac"))).unwrap();
    assert_eq!(sac.env_steps, TOTAL);
    assert_eq!(aac.env_steps, TOTAL);
    // Every boundary after the last iteration before learning starts (env step 56) is a
    // burst of round(2 × 0.5) = 1 update: (256 − 56) / 2 = 100, i.e. utd × env steps.
    let expected = (TOTAL - (LEARNING_STARTS - 8)) / TRAINING_FREQ;
    assert_eq!(sac.updates, expected, "SAC's updates");
    assert_eq!(aac.updates, expected, "AAC's updates");
}

/// Issue 32 item 7: rows logged before the first update carry no losses and no alpha (they
/// used to read `alpha 0.0` and zero losses that never happened); rows after it carry them.
#[test]
fn metrics_rows_before_the_first_update_have_no_losses() {
    let tmp = tempfile::tempdir().unwrap();
    train(RunOptions::new(sac_config(), tmp.path().join("sac"))).unwrap();
    train_aac(RunOptions::new(aac_config(), tmp.path().join("aac"))).unwrap();
    for method in ["sac", "aac"] {
        let (rows, _) = s2v_learn::record::read_metrics(&tmp.path().join(method)).unwrap();
        let (before, after): (Vec<_>, Vec<_>) = rows.iter().partition(|r| r.updates == 0);
        assert!(
            !before.is_empty() && !after.is_empty(),
            "{method}: {rows:?}"
        );
        for r in before {
            assert!(
                r.alpha.is_none() && r.critic_loss.is_none() && r.actor_loss.is_none(),
                "{method} row at {} env steps, before any update: {r:?}",
                r.env_steps
            );
        }
        for r in after {
            assert!(
                r.alpha.is_some_and(|a| a > 0.0) && r.critic_loss.is_some(),
                "{method} row at {} env steps: {r:?}",
                r.env_steps
            );
        }
    }
}
