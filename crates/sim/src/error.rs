use std::path::PathBuf;

/// Errors from loading, simulating or rendering.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("model file {path} does not exist")]
    ModelNotFound { path: PathBuf },
    #[error("MuJoCo could not load model {source_name}: {message}")]
    ModelLoad {
        source_name: String,
        message: String,
    },
    #[error("{kind} named '{name}' does not exist in model {model}")]
    UnknownName {
        kind: &'static str,
        name: String,
        model: String,
    },
    #[error("camera index {index} is out of range: model {model} has {count} cameras")]
    CameraOutOfRange {
        index: usize,
        count: usize,
        model: String,
    },
    /// EGL (libglvnd's libEGL.so.1) or Mesa's EGL driver is missing: system libraries that pip
    /// cannot install, so the message names the packages that bring them.
    #[error(
        "headless rendering is unavailable: {0}. s2v renders through EGL (Mesa's llvmpipe, or \
         an NVIDIA driver's EGL on a GPU node), which pip cannot install. Debian/Ubuntu: \
         `sudo apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri`; conda: `conda install \
         -c conda-forge libglvnd-cos7-x86_64 mesa-libegl-cos7-x86_64 \
         mesa-dri-drivers-cos7-x86_64`; in an s2v checkout `make setup` installs them"
    )]
    Gl(String),
    /// A bad `S2V_EGL_DEVICE` / `MUJOCO_EGL_DEVICE_ID`: the user's setting, not a missing package.
    #[error("EGL device selection: {0}")]
    EglDevice(String),
    #[error("invalid image size {width}x{height}")]
    BadImageSize { width: usize, height: usize },
    #[error(
        "asset folder {path} is missing; run `make setup` in a checkout, reinstall the s2v wheel \
         (it ships the model files in s2v/_assets), or set S2V_ASSETS_DIR"
    )]
    AssetsMissing { path: PathBuf },
    #[error("buffer of length {got} given for {what}, expected {expected}")]
    BadLength {
        what: &'static str,
        expected: usize,
        got: usize,
    },
}
