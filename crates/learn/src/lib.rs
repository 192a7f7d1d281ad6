//! Learning for s2v on libtorch (through `tch`): networks, replay, the algorithms, evaluation,
//! checkpoints, typed run records and the one training loop ([`run_loop`]) that every trainer
//! shares.
//!
//! Tasks are known only through the `s2v-envs` API ([`s2v_envs::Env`], [`s2v_envs::VecEnv`],
//! [`s2v_envs::TaskSpec`]). The crate is four parts:
//!
//! * `core/` (its modules re-exported here: [`run_loop`], [`schedule`], [`run_dir`],
//!   [`record`], [`checkpoint`], [`config`], [`toml_config`], [`eval`], [`runtime`],
//!   [`progress`], [`tensorboard`], [`fsutil`]): what every method shares; it names no method
//!   except in the method table ([`record::METHODS`]).
//! * [`nets`]: MLPs, encoders, the visual policy, Adam.
//! * [`data`]: the state and image replays, augmentation.
//! * [`algos`]: one folder per method, each with its config, maths and
//!   [`run_loop::Algorithm`]: [`algos::sac`] (state SAC teacher), [`algos::ppo`] (state PPO
//!   teacher), [`algos::dagger`] (S2V stage 2), [`algos::aac`] and [`algos::drqv2`] (the
//!   visual-RL baselines).
//!
//! [`policy`] rebuilds an acting policy (state or visual) from a checkpoint.

mod core;

pub mod algos;
pub mod data;
pub mod nets;
pub mod policy;

pub use crate::core::{
    checkpoint, config, eval, fsutil, layering, progress, record, run_dir, run_loop, runtime,
    schedule, tensorboard, toml_config,
};

pub use crate::core::checkpoint::CheckpointError;
pub use crate::core::config::ConfigError;
pub use crate::core::runtime::{Runtime, VERSIONS};
pub use crate::core::toml_config::TomlConfig;
pub use policy::PolicyCheckpoint;
