//! Learning for s2v on libtorch (through `tch`): networks, replay, SAC, evaluation, checkpoints
//! and the training loop with its run directory.
//!
//! Tasks are known only through the `s2v-envs` API ([`s2v_envs::Env`], [`s2v_envs::VecEnv`],
//! [`s2v_envs::TaskSpec`]), so later stages (DAgger, asymmetric actor-critic) reuse the same
//! pieces: [`nets`] for heads and critics, [`checkpoint`] to load a teacher, [`eval`] for the
//! evaluation protocol, [`run_dir`] for metrics.

pub mod aac;
pub mod adam;
pub mod checkpoint;
pub mod config;
pub mod dagger;
pub mod encoders;
pub mod eval;
pub mod fsutil;
pub mod image_replay;
pub mod nets;
pub mod ppo;
pub mod replay;
pub mod run_dir;
pub mod runtime;
pub mod sac;
pub mod toml_config;
pub mod train;
pub mod visual;
pub mod visual_run;

pub use checkpoint::{CheckpointError, PolicyCheckpoint};
pub use config::{ConfigError, SacConfig};
pub use runtime::{Runtime, VERSIONS};
pub use toml_config::TomlConfig;
