//! Learning for s2v on libtorch (through `tch`): networks, replay, SAC, evaluation, checkpoints,
//! typed run records and the one training loop ([`run_loop`]) that every trainer shares.
//!
//! Tasks are known only through the `s2v-envs` API ([`s2v_envs::Env`], [`s2v_envs::VecEnv`],
//! [`s2v_envs::TaskSpec`]). Each algorithm is one file implementing [`run_loop::Algorithm`]:
//! [`train`] (state SAC teacher), [`ppo_teacher`] (state PPO teacher), [`dagger`] (S2V stage
//! 2), [`aac`] and [`drqv2`] (the visual-RL baselines).

pub mod aac;
pub mod adam;
pub mod augment;
pub mod checkpoint;
pub mod config;
pub mod dagger;
pub mod drqv2;
pub mod encoders;
pub mod eval;
pub mod fsutil;
pub mod image_replay;
pub mod nets;
pub mod policy;
pub mod ppo;
pub mod ppo_teacher;
pub mod progress;
pub mod record;
pub mod replay;
pub mod run_dir;
pub mod run_loop;
pub mod runtime;
pub mod sac;
pub mod schedule;
pub mod tensorboard;
pub mod toml_config;
pub mod train;
pub mod visual;

pub use checkpoint::CheckpointError;
pub use config::{ConfigError, SacConfig};
pub use policy::PolicyCheckpoint;
pub use runtime::{Runtime, VERSIONS};
pub use toml_config::TomlConfig;
