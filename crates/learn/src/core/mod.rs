//! What every method shares: the run loop and its off-policy schedule, the run directory and
//! its typed records, the checkpoint format, the run-level config and its one validation path,
//! evaluation, the runtime (device, threads) and the progress and TensorBoard outputs. Nothing
//! here names a method except the method table ([`record::METHODS`]).

pub mod checkpoint;
pub mod config;
pub mod eval;
pub mod fsutil;
pub mod layering;
pub mod progress;
pub mod record;
pub mod run_dir;
pub mod run_loop;
pub mod runtime;
pub mod schedule;
pub mod tensorboard;
pub mod toml_config;
