//! `s2v._native`: the native half of the `s2v` Python package (python/s2v).
//!
//! It exposes exactly two environment objects — one env ([`NativeEnv`]) and the threaded
//! [`VecEnv`] ([`NativeVecEnv`]) — plus the registry, and leaves every Gymnasium concern
//! (spaces, info dicts, seeding rules, registration) to the Python layer, so the Gymnasium
//! API can follow Gymnasium without touching Rust.
//!
//! Observations leave Rust as numpy arrays that own the Rust buffers (no copy on the way out,
//! none in Python): state `float32 [D]` (`[N, D]` batched), images `uint8 [C, H, W]` channel-major
//! as the envs render them, depth `float32 [C, H, W]` in metres. Stepping and resetting run
//! with the GIL released, so Python threads keep running while the env threads step.

use numpy::ndarray::{Array1, Array2, Array3, Array4};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyReadonlyArray1};
use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use s2v_envs::{BatchStep, Env, EnvError, EnvFactory, EnvOptions, Observation, Pixels, VecEnv};
use std::sync::Arc;

/// Moves a value into `Python::detach` (which wants `Send`). Sound because `detach` runs the
/// closure on the calling thread: the non-`Send` env never changes thread.
struct OnThisThread<T>(T);
// SAFETY: see above; the value is only used on the thread that created it.
unsafe impl<T> Send for OnThisThread<T> {}

/// Bad input (unknown id, wrong action, bad option) is a `ValueError`; anything the simulator
/// or a worker thread reports is a `RuntimeError`. The message is the envs crate's own.
fn py_err(e: EnvError) -> PyErr {
    match e {
        EnvError::UnknownTask { .. }
        | EnvError::InvalidAction { .. }
        | EnvError::BadOption { .. }
        | EnvError::NotReset { .. } => PyValueError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

fn parse_options(options_json: &str) -> PyResult<EnvOptions> {
    serde_json::from_str(options_json)
        .map_err(|e| PyValueError::new_err(format!("env options {options_json}: {e}")))
}

type Images<'py> = (
    Option<Bound<'py, PyArray3<u8>>>,
    Option<Bound<'py, PyArray3<f32>>>,
);

/// One env's images as `[C, H, W]` arrays that take over the buffers.
fn image_arrays<'py>(py: Python<'py>, pixels: Option<Pixels>) -> PyResult<Images<'py>> {
    let Some(p) = pixels else {
        return Ok((None, None));
    };
    let (h, w) = (p.height, p.width);
    let shape_err = |e: numpy::ndarray::ShapeError| PyRuntimeError::new_err(e.to_string());
    let rgb = Array3::from_shape_vec((p.rgb_channels(), h, w), p.rgb).map_err(shape_err)?;
    let depth = if p.depth_m.is_empty() {
        None
    } else {
        let d = Array3::from_shape_vec((p.depth_m.len() / (h * w).max(1), h, w), p.depth_m)
            .map_err(shape_err)?;
        Some(d.into_pyarray(py))
    };
    Ok((Some(rgb.into_pyarray(py)), depth))
}

type ObsTuple<'py> = (
    Bound<'py, PyArray1<f32>>,
    Option<Bound<'py, PyArray3<u8>>>,
    Option<Bound<'py, PyArray3<f32>>>,
);

/// `(state float32 [D], rgb or None, depth or None)` of one observation.
fn obs_tuple<'py>(py: Python<'py>, obs: Observation) -> PyResult<ObsTuple<'py>> {
    let state: Vec<f32> = obs.state.iter().map(|&x| x as f32).collect();
    let (rgb, depth) = image_arrays(py, obs.pixels)?;
    Ok((Array1::from_vec(state).into_pyarray(py), rgb, depth))
}

/// `success` as -1 (the task does not report it), 0 or 1.
fn success_code(s: Option<bool>) -> i8 {
    s.map_or(-1, i8::from)
}

/// One environment, stepped on the caller's thread (it stays there: renderers are bound to
/// their thread, hence `unsendable`).
#[pyclass(unsendable, module = "s2v._native")]
struct NativeEnv {
    env: Box<dyn Env>,
    reset_once: bool,
}

type StepTuple<'py> = (ObsTuple<'py>, f64, bool, bool, i8);

#[pymethods]
impl NativeEnv {
    /// `options_json`: the envs crate's `EnvOptions` (pixels, action_repeat, frame_stack).
    #[new]
    fn new(task: &str, options_json: &str) -> PyResult<Self> {
        let options = parse_options(options_json)?;
        let env = s2v_envs::make_with(task, &options).map_err(py_err)?;
        Ok(Self {
            env,
            reset_once: false,
        })
    }

    /// The task spec as JSON (the envs crate's `TaskSpec`, wrappers applied).
    fn spec_json(&self) -> String {
        serde_json::to_string(self.env.spec()).expect("a spec serialises")
    }

    /// Starts an episode from exactly this seed.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<ObsTuple<'py>> {
        let env = OnThisThread(&mut self.env);
        let ts = py.detach(move || {
            let env = env;
            env.0.reset(seed)
        });
        let ts = ts.map_err(py_err)?;
        self.reset_once = true;
        obs_tuple(py, ts.obs)
    }

    /// One agent step: `(obs, reward, terminated, truncated, success code)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<StepTuple<'py>> {
        if !self.reset_once {
            return Err(py_err(EnvError::NotReset {
                task: self.env.spec().id.clone(),
            }));
        }
        let action = action
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("action: {e}")))?;
        let env = OnThisThread(&mut self.env);
        let ts = py.detach(move || {
            let env = env;
            env.0.step(action)
        });
        let ts = ts.map_err(py_err)?;
        Ok((
            obs_tuple(py, ts.obs)?,
            ts.reward,
            ts.terminated,
            ts.truncated,
            success_code(ts.success),
        ))
    }

    /// The physics state (time, qpos, qvel, act) after the last reset/step, as JSON.
    fn physics_state_json(&self) -> String {
        serde_json::to_string(&self.env.physics_state()).expect("a physics state serialises")
    }

    /// What the task randomised at reset, as JSON.
    fn task_state_json(&self) -> String {
        self.env.task_state().to_string()
    }
}

/// The shapes every batch of a vector env has, fixed at construction.
#[derive(Clone, Copy)]
struct BatchShape {
    num_envs: usize,
    state_dim: usize,
    /// `(rgb channels, depth channels, height, width)` when pixels are on.
    images: Option<(usize, usize, usize, usize)>,
}

/// `num_envs` envs of one task on the envs crate's thread pool, auto-resetting in the same
/// step (the episode's last observation is returned separately).
#[pyclass(unsendable, module = "s2v._native")]
struct NativeVecEnv {
    venv: VecEnv,
    shape: BatchShape,
    /// The canonical id, for messages.
    task: String,
}

type BatchObs<'py> = (
    Bound<'py, PyArray2<f32>>,
    Option<Bound<'py, PyArray4<u8>>>,
    Option<Bound<'py, PyArray4<f32>>>,
);

/// A finished episode: `(env index, return, length, success at the end, success at any step)`.
type Episode = (usize, f64, usize, bool, bool);
/// The last observation of a finished episode: `(env index, state, rgb, depth)`.
type FinalObs<'py> = (
    usize,
    Bound<'py, PyArray1<f32>>,
    Option<Bound<'py, PyArray3<u8>>>,
    Option<Bound<'py, PyArray3<f32>>>,
);

type VecStepTuple<'py> = (
    BatchObs<'py>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i8>>,
    Vec<FinalObs<'py>>,
    Vec<Episode>,
);

/// A batch's observation arrays, gathered (the one copy, of images only) before the GIL is
/// taken back.
struct Gathered {
    states: Vec<f32>,
    rgb: Option<Vec<u8>>,
    depth: Option<Vec<f32>>,
}

fn gather(batch: &mut BatchStep, shape: BatchShape, task: &str) -> Result<Gathered, EnvError> {
    let states = std::mem::take(&mut batch.states);
    let Some((rgb_c, depth_c, h, w)) = shape.images else {
        return Ok(Gathered {
            states,
            rgb: None,
            depth: None,
        });
    };
    let pixels = batch.pixels.take().ok_or_else(|| EnvError::BadOption {
        task: task.to_string(),
        reason: "a pixel env returned a batch without pixels".into(),
    })?;
    let plane = h * w;
    let mut rgb = Vec::with_capacity(shape.num_envs * rgb_c * plane);
    let mut depth = Vec::with_capacity(shape.num_envs * depth_c * plane);
    for p in &pixels {
        rgb.extend_from_slice(&p.rgb);
        depth.extend_from_slice(&p.depth_m);
    }
    Ok(Gathered {
        states,
        rgb: Some(rgb),
        depth: (depth_c > 0).then_some(depth),
    })
}

fn batch_arrays<'py>(py: Python<'py>, g: Gathered, shape: BatchShape) -> PyResult<BatchObs<'py>> {
    let err = |e: numpy::ndarray::ShapeError| PyRuntimeError::new_err(e.to_string());
    let n = shape.num_envs;
    let states = Array2::from_shape_vec((n, shape.state_dim), g.states).map_err(err)?;
    let (rgb, depth) = match shape.images {
        None => (None, None),
        Some((rgb_c, depth_c, h, w)) => {
            let rgb = g
                .rgb
                .map(|v| Array4::from_shape_vec((n, rgb_c, h, w), v))
                .transpose()
                .map_err(err)?;
            let depth = g
                .depth
                .map(|v| Array4::from_shape_vec((n, depth_c, h, w), v))
                .transpose()
                .map_err(err)?;
            (
                rgb.map(|a| a.into_pyarray(py)),
                depth.map(|a| a.into_pyarray(py)),
            )
        }
    };
    Ok((states.into_pyarray(py), rgb, depth))
}

impl NativeVecEnv {
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        actions: Option<&[f64]>,
    ) -> PyResult<(BatchStep, BatchObs<'py>)> {
        let (shape, task) = (self.shape, self.task.as_str());
        let venv = OnThisThread(&mut self.venv);
        let result = py.detach(move || {
            let venv = venv;
            let mut batch = match actions {
                None => venv.0.reset()?,
                Some(a) => venv.0.step(a)?,
            };
            let gathered = gather(&mut batch, shape, task)?;
            Ok::<_, EnvError>((batch, gathered))
        });
        let (batch, gathered) = result.map_err(py_err)?;
        let obs = batch_arrays(py, gathered, shape)?;
        Ok((batch, obs))
    }
}

#[pymethods]
impl NativeVecEnv {
    /// Env `i` runs episode `e` from seed `episode_seed(seed, i, e)` whatever `threads` is.
    #[new]
    fn new(
        task: &str,
        options_json: &str,
        num_envs: usize,
        threads: usize,
        seed: u64,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let options = parse_options(options_json)?;
        let (task, opts) = (task.to_string(), options.clone());
        let factory: EnvFactory = Arc::new(move |_| s2v_envs::make_with(&task, &opts));
        let venv = VecEnv::new(factory, num_envs, threads.max(1), seed).map_err(py_err)?;
        let spec = venv.spec();
        let images = match &options.pixels {
            None => None,
            Some(p) => {
                let cams = if p.cameras.is_empty() {
                    spec.default_image.cameras.len().max(1)
                } else {
                    p.cameras.len()
                };
                let stack = options.frame_stack.max(1);
                let depth = if p.depth { cams * stack } else { 0 };
                Some((3 * cams * stack, depth, p.height, p.width))
            }
        };
        let shape = BatchShape {
            num_envs,
            state_dim: spec.state_dim,
            images,
        };
        let task = spec.id.clone();
        Ok(Self { venv, shape, task })
    }

    fn spec_json(&self) -> String {
        serde_json::to_string(self.venv.spec()).expect("a spec serialises")
    }

    /// Threads stepping envs (the caller's among them).
    fn threads(&self) -> usize {
        self.venv.threads()
    }

    /// Resets every env: `(states [N, D], rgb [N, C, H, W] or None, depth or None)`.
    fn reset<'py>(&mut self, py: Python<'py>) -> PyResult<BatchObs<'py>> {
        Ok(self.run(py, None)?.1)
    }

    /// Steps every env with `actions [N, action_dim]`: `(obs, rewards, terminated, truncated,
    /// success codes, final observations of the envs whose episode ended, their episodes)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<VecStepTuple<'py>> {
        let dim = self.venv.spec().action_dim;
        let (n, d) = (actions.shape()[0], actions.shape()[1]);
        if n != self.shape.num_envs || d != dim {
            return Err(PyValueError::new_err(format!(
                "task {}: actions of shape ({n}, {d}), expected ({}, {dim})",
                self.venv.spec().id,
                self.shape.num_envs
            )));
        }
        let actions = actions
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("actions: {e}")))?;
        let (batch, obs) = self.run(py, Some(actions))?;
        let success: Vec<i8> = batch.success.iter().map(|&s| success_code(s)).collect();
        let mut finals = Vec::new();
        for (i, f) in batch.final_obs.into_iter().enumerate() {
            if let Some(o) = f {
                let (state, rgb, depth) = obs_tuple(py, o)?;
                finals.push((i, state, rgb, depth));
            }
        }
        let episodes = batch
            .episodes
            .iter()
            .map(|e| {
                (
                    e.env_index,
                    e.episode_return,
                    e.length,
                    e.success,
                    e.success_any,
                )
            })
            .collect();
        Ok((
            obs,
            PyArray1::from_vec(py, batch.rewards),
            PyArray1::from_vec(py, batch.terminated),
            PyArray1::from_vec(py, batch.truncated),
            PyArray1::from_vec(py, success),
            finals,
            episodes,
        ))
    }
}

/// The method table (`s2v_learn::record::METHODS`) as JSON, in table order:
/// `[{name, label, role, checkpoint_kind, checkpoint_holds}]`. `load_policy` dispatches on it
/// (and on the sidecar's policy type) instead of naming methods.
#[pyfunction]
fn methods_json() -> String {
    use s2v_learn::record::{Role, METHODS};
    let rows: Vec<serde_json::Value> = METHODS
        .iter()
        .map(|m| {
            let role = match m.role {
                Role::Teacher => "teacher",
                Role::Student => "student",
                Role::VisualRl => "visual_rl",
            };
            serde_json::json!({
                "name": m.name,
                "label": m.label,
                "role": role,
                "checkpoint_kind": m.checkpoint,
                "checkpoint_holds": m.checkpoint_holds,
            })
        })
        .collect();
    serde_json::Value::Array(rows).to_string()
}

/// The visual presets' names, in `VisualPreset::ALL` order (Python validates against them).
#[pyfunction]
fn visual_presets() -> Vec<&'static str> {
    s2v_sim::VisualPreset::ALL
        .iter()
        .map(|p| p.as_str())
        .collect()
}

/// Every registered task as JSON: `[{id, aliases, spec}]`, in `s2v envs` order. Builds each
/// task once (state only) to read its spec.
#[pyfunction]
fn tasks_json(py: Python<'_>) -> PyResult<String> {
    let list = py.detach(|| {
        s2v_envs::registry()
            .iter()
            .map(|e| {
                let env = s2v_envs::make(e.id)?;
                Ok(serde_json::json!({
                    "id": e.id,
                    "aliases": e.aliases,
                    "spec": env.spec(),
                }))
            })
            .collect::<Result<Vec<_>, EnvError>>()
    });
    Ok(serde_json::Value::Array(list.map_err(py_err)?).to_string())
}

/// Every registered id with its aliases as JSON: `[{id, aliases}]`, without building a task.
#[pyfunction]
fn registry_json() -> String {
    let list: Vec<_> = s2v_envs::registry()
        .iter()
        .map(|e| serde_json::json!({"id": e.id, "aliases": e.aliases}))
        .collect();
    serde_json::Value::Array(list).to_string()
}

/// The canonical id of an id or alias (a `ValueError` with a suggestion for an unknown one).
#[pyfunction]
fn canonical_id(id: &str) -> PyResult<&'static str> {
    s2v_envs::canonical_id(id).map_err(py_err)
}

/// The seed of episode `episode` of env `env_index` in a set seeded `base`, as `VecEnv`,
/// `s2v rollout` and `s2v eval` use it.
#[pyfunction]
fn episode_seed(base: u64, env_index: usize, episode: u64) -> u64 {
    s2v_envs::episode_seed(base, env_index, episode)
}

/// Seconds the Rust `VecEnv` alone takes for `steps` batched steps of `actions` (`[K, N, A]`,
/// used in turn), with no Python in the loop: the baseline that `tools/bench_python.py`
/// compares `make_vec` against to measure what the Python layer costs.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn bench_rust_vec_env(
    py: Python<'_>,
    task: &str,
    options_json: &str,
    num_envs: usize,
    threads: usize,
    seed: u64,
    steps: usize,
    actions: PyReadonlyArray2<'_, f64>,
) -> PyResult<f64> {
    let options = parse_options(options_json)?;
    let actions = actions
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("actions: {e}")))?;
    let task = task.to_string();
    let factory: EnvFactory = Arc::new(move |_| s2v_envs::make_with(&task, &options));
    let mut venv = VecEnv::new(factory, num_envs, threads.max(1), seed).map_err(py_err)?;
    let row = num_envs * venv.spec().action_dim;
    if row == 0 || actions.len() % row != 0 {
        return Err(PyValueError::new_err(format!(
            "actions hold {} numbers, not a multiple of num_envs x action_dim = {row}",
            actions.len()
        )));
    }
    let batches: Vec<&[f64]> = actions.chunks_exact(row).collect();
    let venv_ref = OnThisThread(&mut venv);
    let seconds = py.detach(move || {
        let venv = venv_ref;
        venv.0.reset()?;
        let start = std::time::Instant::now();
        for t in 0..steps {
            venv.0.step(batches[t % batches.len()])?;
        }
        Ok::<_, EnvError>(start.elapsed().as_secs_f64())
    });
    seconds.map_err(py_err)
}

#[pyfunction]
fn mujoco_version() -> String {
    s2v_sim::mujoco_version().to_string()
}

/// Runs the s2v CLI on `argv` (program name first) with the GIL released, and returns its
/// exit status: the wheel's `s2v` console script (python/s2v/_cli.py). `exe` names the command
/// that starts child runs (`compare`'s trainers), since this process's executable is Python.
#[pyfunction]
#[pyo3(signature = (argv, exe=None))]
fn cli_main(py: Python<'_>, argv: Vec<std::ffi::OsString>, exe: Option<std::path::PathBuf>) -> u8 {
    if let Some(exe) = exe {
        s2v_cli::set_self_exe(exe);
    }
    // The CLI prints MuJoCo's warnings to stderr, as the `s2v` binary does.
    s2v_sim::queue_warnings(false);
    py.detach(move || s2v_cli::run_main(argv))
}

/// Names the wheel's packaged model files (`s2v/_assets`); `S2V_ASSETS_DIR` and
/// `S2V_DEPS_DIR` still win. Returns whether this call set it (only the first one does).
#[pyfunction]
fn set_packaged_asset_dir(dir: std::path::PathBuf) -> bool {
    s2v_sim::set_packaged_asset_dir(dir)
}

/// Where the envs read the model files from now (for error messages and tests).
#[pyfunction]
fn asset_dir() -> std::path::PathBuf {
    s2v_sim::asset_dir()
}

/// MuJoCo's warnings since the last call (the package re-raises them as `s2v.MuJoCoWarning`).
#[pyfunction]
fn take_mujoco_warnings() -> Vec<String> {
    s2v_sim::take_queued_warnings()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // In Python, MuJoCo's warnings become Python warnings (envs.py), not stderr lines.
    s2v_sim::queue_warnings(true);
    m.add_function(wrap_pyfunction!(take_mujoco_warnings, m)?)?;
    m.add_class::<NativeEnv>()?;
    m.add_class::<NativeVecEnv>()?;
    m.add_function(wrap_pyfunction!(tasks_json, m)?)?;
    m.add_function(wrap_pyfunction!(visual_presets, m)?)?;
    m.add_function(wrap_pyfunction!(methods_json, m)?)?;
    m.add_function(wrap_pyfunction!(registry_json, m)?)?;
    m.add_function(wrap_pyfunction!(canonical_id, m)?)?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(mujoco_version, m)?)?;
    m.add_function(wrap_pyfunction!(bench_rust_vec_env, m)?)?;
    m.add_function(wrap_pyfunction!(cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(set_packaged_asset_dir, m)?)?;
    m.add_function(wrap_pyfunction!(asset_dir, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
