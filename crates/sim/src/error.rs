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
    #[error("headless rendering is unavailable: {0}. Install the EGL packages with `make setup`")]
    Gl(String),
    /// A bad `S2V_EGL_DEVICE` / `MUJOCO_EGL_DEVICE_ID`: the user's setting, not a missing package.
    #[error("EGL device selection: {0}")]
    EglDevice(String),
    #[error("invalid image size {width}x{height}")]
    BadImageSize { width: usize, height: usize },
    #[error("asset folder {path} is missing; run `make setup` or set S2V_ASSETS_DIR")]
    AssetsMissing { path: PathBuf },
    #[error("buffer of length {got} given for {what}, expected {expected}")]
    BadLength {
        what: &'static str,
        expected: usize,
        got: usize,
    },
}
