//! Every hyperparameter of a SAC run (the state teacher; AAC reuses [`SacParams`]), as one
//! typed TOML document.

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, EnvConfig, EvalConfig, RunConfig};
use crate::nets::{Activation, MlpConfig, NetworkConfig};
use crate::toml_config::TomlConfig;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SacConfig {
    /// Task id, e.g. `dmc/cartpole-swingup`.
    pub task: String,
    pub run: RunConfig,
    pub env: EnvConfig,
    pub sac: SacParams,
    pub network: NetworkConfig,
    pub eval: EvalConfig,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SacParams {
    pub gamma: f64,
    /// Polyak rate of the target critics.
    pub tau: f64,
    pub batch_size: usize,
    pub buffer_size: usize,
    pub lr_actor: f64,
    pub lr_critic: f64,
    pub lr_alpha: f64,
    /// Rewards are multiplied by this before entering the critic target.
    pub reward_scale: f64,
    /// Env steps of uniform random actions before any update.
    pub learning_starts: u64,
    /// Env steps (summed over envs) between update bursts.
    pub training_freq: u64,
    /// Updates per env step: a burst is `round(training_freq * utd)` updates.
    pub utd: f64,
    /// Learn the temperature toward `target_entropy`.
    pub autotune: bool,
    pub init_alpha: f64,
    /// Target entropy; absent = -|A|.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_entropy: Option<f64>,
    /// Actor and temperature updates every this many critic updates.
    pub actor_update_every: u64,
    /// Polyak updates every this many critic updates.
    pub target_update_every: u64,
}

impl SacParams {
    /// Every number finite and in its range, and the counts that a schedule divides by at
    /// least 1 (shared by SAC and AAC: one place, so neither can skip a check).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let at_least_one = [
            ("sac.batch_size", self.batch_size as u64),
            ("sac.buffer_size", self.buffer_size as u64),
            ("sac.training_freq", self.training_freq),
            // 0 would never be a multiple of the update count: no actor (or target) update
            // after the first.
            ("sac.actor_update_every", self.actor_update_every),
            ("sac.target_update_every", self.target_update_every),
        ];
        for (key, v) in at_least_one {
            if v == 0 {
                return Err(ConfigError::Value {
                    key: key.into(),
                    message: "0 must be at least 1".into(),
                });
            }
        }
        if self.autotune && self.init_alpha == 0.0 {
            return Err(ConfigError::Value {
                key: "sac.init_alpha".into(),
                message: "0 cannot be tuned (sac.autotune learns log(alpha), and log(0) is \
                          -inf): give a positive start, or set sac.autotune = false for no \
                          entropy term"
                    .into(),
            });
        }
        let positive = [
            ("sac.lr_actor", self.lr_actor),
            ("sac.lr_critic", self.lr_critic),
            ("sac.lr_alpha", self.lr_alpha),
            ("sac.reward_scale", self.reward_scale),
            ("sac.utd", self.utd),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::Value {
                    key: key.into(),
                    message: format!("{v} must be a positive finite number"),
                });
            }
        }
        if !(self.init_alpha.is_finite() && self.init_alpha >= 0.0) {
            return Err(ConfigError::Value {
                key: "sac.init_alpha".into(),
                message: format!(
                    "{} must be a non-negative finite number (0 with autotune off: no entropy term)",
                    self.init_alpha
                ),
            });
        }
        for (key, v) in [("sac.gamma", self.gamma), ("sac.tau", self.tau)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(ConfigError::Value {
                    key: key.into(),
                    message: format!("{v} must be in [0, 1]"),
                });
            }
        }
        if let Some(t) = self.target_entropy.filter(|t| !t.is_finite()) {
            return Err(ConfigError::Value {
                key: "sac.target_entropy".into(),
                message: format!("{t} is not a finite number"),
            });
        }
        Ok(())
    }

    /// Updates in one burst of `training_freq` env steps.
    pub fn updates_per_burst(&self) -> u64 {
        ((self.training_freq as f64 * self.utd).round() as u64).max(1)
    }
}

impl SacConfig {
    /// Generic defaults (the released Adroit code's SAC) for a task; presets refine them.
    pub fn defaults(task: &str) -> Self {
        let mlp = MlpConfig {
            hidden: vec![256, 256, 256],
            activation: Activation::Relu,
            layer_norm: false,
        };
        Self {
            task: task.to_string(),
            run: RunConfig::defaults(),
            env: EnvConfig {
                num_envs: 16,
                action_repeat: 1,
            },
            sac: SacParams {
                gamma: 0.95,
                tau: 0.01,
                batch_size: 1024,
                buffer_size: 1_000_000,
                lr_actor: 3e-4,
                lr_critic: 3e-4,
                lr_alpha: 3e-4,
                reward_scale: 0.1,
                learning_starts: 4_000,
                training_freq: 64,
                utd: 0.25,
                autotune: true,
                init_alpha: 1.0,
                target_entropy: None,
                actor_update_every: 1,
                target_update_every: 1,
            },
            network: NetworkConfig {
                actor: mlp.clone(),
                critic: mlp,
                log_std_min: -5.0,
                log_std_max: 2.0,
            },
            eval: EvalConfig::defaults(),
        }
    }
}

impl TomlConfig for SacConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::Invalid(m.to_string()));
        let s = &self.sac;
        self.run.validate()?;
        self.eval.validate()?;
        if self.env.num_envs == 0 {
            return bad("env.num_envs must be at least 1");
        }
        if self.env.action_repeat == 0 {
            return bad("env.action_repeat must be at least 1");
        }
        s.validate()?;
        if !self.network.log_std_min.is_finite()
            || !self.network.log_std_max.is_finite()
            || self.network.log_std_min >= self.network.log_std_max
        {
            return bad("network.log_std_min must be below network.log_std_max");
        }
        Ok(())
    }
}
