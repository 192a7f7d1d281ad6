//! SAC: the state teacher of stage 1 ([`SacTeacher`], run by [`train`]) and the maths that AAC
//! reuses ([`SacAgent`], generic over [`SacActor`]). `config.rs` is its typed config,
//! `maths.rs` the agent and its update, `train.rs` the collection rule and the `Algorithm`.

mod config;
mod maths;
mod train;

pub use config::*;
pub use maths::*;
pub use train::*;
