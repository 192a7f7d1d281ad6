use std::path::{Path, PathBuf};

use crate::SimError;

/// Where a model's MJCF files come from: each is a folder under [`asset_dir`], unpacked from a
/// pinned PyPI wheel by `make setup`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AssetSource {
    /// `dm_control/suite/` of `dm-control==1.0.50`.
    DmControl,
    /// `gymnasium_robotics/envs/assets/` of `gymnasium-robotics==1.2.3`.
    GymnasiumRobotics,
    /// `mani_skill2/assets/descriptions/` of `mani-skill2==0.5.3` (URDF + meshes), as
    /// `descriptions/...`.
    ManiSkill2,
}

impl AssetSource {
    fn folder(self) -> &'static str {
        match self {
            AssetSource::DmControl => "dm_control",
            AssetSource::GymnasiumRobotics => "gymnasium_robotics",
            AssetSource::ManiSkill2 => "mani_skill2",
        }
    }

    /// Absolute path of `relative` inside this source's folder (it may not exist).
    pub fn path(self, relative: impl AsRef<Path>) -> Result<PathBuf, SimError> {
        let root = asset_dir().join(self.folder());
        if !root.is_dir() {
            return Err(SimError::AssetsMissing { path: root });
        }
        Ok(root.join(relative))
    }
}

/// The model files an embedding program ships itself: the Python wheel's package data
/// (`s2v/_assets`), named by the package when it is imported (see [`set_packaged_asset_dir`]).
static PACKAGED_ASSETS: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();

/// Names the folder holding the model files that come with the program (the Python wheel
/// calls it at import, with its package data), so an installed wheel never looks for them in a
/// checkout. `S2V_ASSETS_DIR` and `S2V_DEPS_DIR` still win. Only the first call counts; it
/// returns whether it did.
pub fn set_packaged_asset_dir(dir: PathBuf) -> bool {
    PACKAGED_ASSETS.set(dir).is_ok()
}

/// The dependency folder: `S2V_DEPS_DIR` if set; else, for an installed copy
/// (`make install PREFIX=...`), `<folder of the executable>/../lib/s2v` when it holds the model
/// files, so the install works from wherever it is copied; else the checkout's `.deps`, baked
/// in at build time.
pub fn deps_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("S2V_DEPS_DIR") {
        return PathBuf::from(dir);
    }
    installed_deps_dir().unwrap_or_else(|| PathBuf::from(env!("S2V_DEFAULT_DEPS_DIR")))
}

fn installed_deps_dir() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?.canonicalize().ok()?;
    let dir = exe.parent()?.join("../lib/s2v");
    dir.join("assets").is_dir().then_some(dir)
}

/// Root of the unpacked model files: `S2V_ASSETS_DIR`; else `$S2V_DEPS_DIR/assets`; else the
/// packaged folder ([`set_packaged_asset_dir`]); else `<deps>/assets` ([`deps_dir`]).
pub fn asset_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("S2V_ASSETS_DIR") {
        return PathBuf::from(dir);
    }
    if let Some(dir) = std::env::var_os("S2V_DEPS_DIR") {
        return PathBuf::from(dir).join("assets");
    }
    if let Some(dir) = PACKAGED_ASSETS.get() {
        return dir.clone();
    }
    deps_dir().join("assets")
}
