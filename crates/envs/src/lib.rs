//! Environments for s2v: the [`Env`] contract every suite implements, the wrappers (action
//! repeat, frame stacking), the threaded [`VecEnv`], and the task suites themselves.
//!
//! Data flow: a task computes its state observation, reward and termination from the physics;
//! a suite's env applies its stepping semantics; pixels are rendered only when a
//! [`PixelConfig`] was given, once per agent step, after any action repeat.
//!
//! This crate knows nothing of learning.

pub mod adroit;
pub mod dmc;
mod env;
mod error;
pub mod maniskill;
mod obs;
mod pixels;
mod registry;
mod rng;
mod spec;
mod vec_env;
mod wrappers;

pub use env::{validate_action, Env};
pub use error::EnvError;
pub use maniskill::scripted::{policy_for as scripted_policy, ScriptedPolicy};
pub use maniskill::{real_asset_dirs, ControlMode, RewardMode};
pub use obs::{Observation, PhysicsState, Pixels, TimeStep};
pub use pixels::{render_seconds_on_this_thread, PixelRenderer};
pub use registry::{
    canonical_id, check_task_option, lookup, make, make_with, make_with_task_options, registry,
    suite_label, suite_of, takes_task_options, wrap, Constructor, EnvOptions, OptionsConstructor,
    TaskEntry, TaskOptions,
};
pub use rng::{episode_seed, TaskRng};
pub use spec::{CameraInfo, ImageSpec, PixelConfig, Suite, TaskSpec};
pub use vec_env::{BatchStep, EnvFactory, EpisodeStats, VecEnv};
pub use wrappers::{ActionRepeat, FrameStack, TimeLimit};
