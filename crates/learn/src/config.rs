//! Every hyperparameter of a SAC run, as one typed TOML document. Presets per benchmark live
//! in `s2v-exp`; a file (`--config`) and `--set key=value` overrides are applied on top.

use serde::{Deserialize, Serialize};

use crate::nets::{Activation, MlpConfig};
use crate::toml_config::TomlConfig;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("reading config {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("config {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("--set {assignment}: {message}")]
    Override { assignment: String, message: String },
    #[error("config key {key}: {message}")]
    Value { key: String, message: String },
    #[error("invalid config: {0}")]
    Invalid(String),
}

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
pub struct RunConfig {
    pub seed: u64,
    /// Environment control steps (agent steps × action repeat) summed over all training
    /// envs; every schedule (learning starts, bursts, logs, evals) counts these.
    pub total_env_steps: u64,
    /// Also stop (with a final evaluation and checkpoint, as at `total_env_steps`) once the
    /// run's wall-clock reaches this many seconds; 0 = no limit. For budgets set in time
    /// (a wall-clock-matched comparison, or what a machine allows); a run stopped by it is
    /// complete but, unlike a step budget, not reproducible in length.
    #[serde(default)]
    pub max_wall_s: f64,
    /// `cpu`, `cuda`, `cuda:N` (an error when CUDA is not usable) or `auto` (CUDA when usable,
    /// else the CPU, said in the log and `meta.json`).
    pub device: String,
    /// libtorch intra-op threads; 0 = all cores.
    pub threads: usize,
    /// Threads stepping the training envs; 0 = one per core not used by torch (at least 1).
    pub env_threads: usize,
    /// Metrics line every this many env steps (plus one at every evaluation).
    pub log_every: u64,
    /// Checkpoint every this many env steps (and at the end); 0 = only at the end.
    /// Training envs are rebuilt after each checkpoint (see `train`), so a multiple of
    /// `num_envs * episode_len` cuts no episode short.
    pub checkpoint_every: u64,
    /// Save the replay buffer with each checkpoint so `--resume` continues exactly.
    pub save_buffer: bool,
    /// Progress bar on the terminal.
    pub progress: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Parallel training environments.
    pub num_envs: usize,
    /// Agent action repeat (1 = the suite's own control step).
    pub action_repeat: usize,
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

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    pub actor: MlpConfig,
    pub critic: MlpConfig,
    pub log_std_min: f64,
    pub log_std_max: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// Evaluate every this many env steps (and at the end); 0 = only at the end.
    pub every: u64,
    pub episodes: usize,
    /// Eval envs are seeded from `run.seed + seed_offset`, apart from the training envs.
    pub seed_offset: u64,
}

impl RunConfig {
    /// Whether the run has used its budget: all its env steps, or its wall-clock limit.
    pub fn budget_spent(&self, env_steps: u64, wall_s: f64) -> bool {
        env_steps >= self.total_env_steps || (self.max_wall_s > 0.0 && wall_s >= self.max_wall_s)
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.total_env_steps == 0 {
            return Err(ConfigError::Invalid(
                "run.total_env_steps must be at least 1 (a run of 0 env steps does nothing)".into(),
            ));
        }
        if !self.max_wall_s.is_finite() || self.max_wall_s < 0.0 {
            return Err(ConfigError::Invalid(
                "run.max_wall_s must be a non-negative number of seconds (0 = no limit)".into(),
            ));
        }
        crate::runtime::parse_device(&self.device).map_err(ConfigError::Invalid)?;
        Ok(())
    }
}

impl EvalConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.episodes == 0 {
            return Err(ConfigError::Invalid(
                "eval.episodes must be at least 1".into(),
            ));
        }
        Ok(())
    }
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
            run: RunConfig {
                seed: 0,
                total_env_steps: 1_000_000,
                max_wall_s: 0.0,
                device: "cpu".into(),
                threads: 0,
                env_threads: 0,
                log_every: 5_000,
                checkpoint_every: 100_000,
                save_buffer: true,
                progress: true,
            },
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
            eval: EvalConfig {
                every: 20_000,
                episodes: 10,
                seed_offset: 1_000_000,
            },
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
