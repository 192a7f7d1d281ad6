//! Simulation and rendering for s2v: safe handles over MuJoCo's model and data, the asset
//! folder that `make setup` fills, and a headless renderer (EGL on Mesa llvmpipe or a GPU).
//!
//! This crate knows nothing of tasks. One [`Model`] is shared read-only across threads
//! (`Arc<Model>`); every thread owns its own [`Data`] and its own [`Renderer`].

mod assets;
mod error;
mod log;
mod model;
mod render;

pub use assets::{asset_dir, deps_dir, set_packaged_asset_dir, AssetSource};
pub use error::SimError;
pub use log::{queue_warnings, route_mujoco_messages, take_queued_warnings};
pub use model::{Data, Model, ObjKind};
pub use render::{Camera, Frame, Renderer, VisualPreset};

/// Version string of the MuJoCo library actually loaded at run time.
pub fn mujoco_version() -> String {
    // SAFETY: returns a pointer to a static NUL-terminated string.
    unsafe { std::ffi::CStr::from_ptr(mujoco_rs::mujoco_c::mj_versionString()) }
        .to_string_lossy()
        .into_owned()
}
