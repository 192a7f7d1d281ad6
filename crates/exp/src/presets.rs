//! Per-benchmark SAC presets, chosen from the task id's suite prefix. Values come from the
//! paper's tables and the released code (see each function); anything a preset does not set
//! keeps [`SacConfig::defaults`] (the released Adroit code's SAC).

use s2v_learn::config::SacConfig;
use s2v_learn::nets::{Activation, MlpConfig};

/// The benchmark a task belongs to, from its id prefix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Benchmark {
    Dmc,
    Adroit,
    ManiSkill,
}

impl Benchmark {
    pub fn of(task: &str) -> Result<Self, String> {
        match task.split('/').next() {
            Some("dmc") => Ok(Benchmark::Dmc),
            Some("adroit") => Ok(Benchmark::Adroit),
            Some("maniskill") => Ok(Benchmark::ManiSkill),
            _ => Err(format!(
                "task '{task}' has no known benchmark prefix (dmc/, adroit/, maniskill/)"
            )),
        }
    }
}

/// The stage-1 (state SAC) preset for `task`.
pub fn sac_preset(task: &str) -> Result<SacConfig, String> {
    let mut cfg = SacConfig::defaults(task);
    match Benchmark::of(task)? {
        Benchmark::Adroit => adroit(&mut cfg, task),
        Benchmark::ManiSkill => maniskill(&mut cfg, task),
        Benchmark::Dmc => dmc(&mut cfg),
    }
    Ok(cfg)
}

/// Released Adroit code: gamma 0.95, tau 0.01, batch 1024, learning starts 4000, lr 3e-4,
/// 16 envs, 16 updates per 64 env steps, buffer = all steps, reward scale 0.1, 3x256 ReLU,
/// 20M steps (relocate: 80M and reward scale 1).
fn adroit(cfg: &mut SacConfig, task: &str) {
    cfg.run.total_env_steps = 20_000_000;
    cfg.sac.buffer_size = 20_000_000;
    if task.contains("relocate") {
        cfg.run.total_env_steps = 80_000_000;
        cfg.sac.buffer_size = 80_000_000;
        cfg.sac.reward_scale = 1.0;
    }
    cfg.eval.every = 200_000;
    cfg.run.checkpoint_every = 1_000_000;
}

/// The first author's ManiSkill2 SAC recipe: gamma 0.8 (PegInsertion 0.9, TurnFaucet and
/// OpenCabinetDrawer 0.95), UTD 0.5, batch 1024, 16 envs; the rest as the Adroit code.
fn maniskill(cfg: &mut SacConfig, task: &str) {
    let t = task.to_ascii_lowercase();
    cfg.sac.gamma = if t.contains("peginsertion") || t.contains("peg-insertion") {
        0.9
    } else if t.contains("turnfaucet")
        || t.contains("turn-faucet")
        || t.contains("opencabinetdrawer")
        || t.contains("open-cabinet-drawer")
        || t.contains("opendrawer")
    {
        0.95
    } else {
        0.8
    };
    cfg.sac.utd = 0.5;
    cfg.sac.reward_scale = 1.0;
    cfg.run.total_env_steps = 5_000_000;
    cfg.sac.buffer_size = 1_000_000;
    cfg.eval.every = 100_000;
    cfg.run.checkpoint_every = 500_000;
}

/// DMC: the paper gives DMC's discount (0.99) and UTD (0.25) in its AAC table; the rest
/// follows the SAC literature for DMC states (2x256 MLPs, tau 0.005, batch 256, reward
/// scale 1, the suite's own control step), with the update schedule of the released code
/// (an update burst every 64 env steps). The temperature starts at 0.1 (as pytorch_sac for DMC):
/// DMC rewards are at most 1 per step, and alpha = 1 drowns them in entropy for many updates.
fn dmc(cfg: &mut SacConfig) {
    let mlp = MlpConfig {
        hidden: vec![256, 256],
        activation: Activation::Relu,
        layer_norm: false,
    };
    cfg.network.actor = mlp.clone();
    cfg.network.critic = mlp;
    cfg.sac.gamma = 0.99;
    cfg.sac.tau = 0.005;
    cfg.sac.batch_size = 256;
    cfg.sac.reward_scale = 1.0;
    cfg.sac.utd = 0.25;
    cfg.sac.training_freq = 64;
    cfg.sac.learning_starts = 4_000;
    cfg.sac.buffer_size = 1_000_000;
    cfg.sac.init_alpha = 0.1;
    cfg.env.num_envs = 4;
    cfg.env.action_repeat = 1;
    cfg.run.total_env_steps = 500_000;
    cfg.run.log_every = 5_000;
    cfg.run.checkpoint_every = 20_000;
    cfg.eval.every = 10_000;
    cfg.eval.episodes = 10;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_follow_the_task_prefix() {
        assert_eq!(sac_preset("dmc/cartpole-swingup").unwrap().sac.gamma, 0.99);
        let adroit = sac_preset("adroit/hammer").unwrap();
        assert_eq!((adroit.sac.gamma, adroit.sac.batch_size), (0.95, 1024));
        assert_eq!(adroit.updates_per_burst(), 16);
        assert_eq!(sac_preset("adroit/relocate").unwrap().sac.reward_scale, 1.0);
        assert_eq!(
            sac_preset("maniskill/PegInsertionSide").unwrap().sac.gamma,
            0.9
        );
        assert_eq!(sac_preset("maniskill/PickCube").unwrap().sac.gamma, 0.8);
        assert!(sac_preset("gym/whatever").unwrap_err().contains("prefix"));
    }
}
