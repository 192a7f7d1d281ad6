//! DeepMind Control Suite tasks with dm_control's exact stepping semantics.
//!
//! A task (one file per domain, as in `dm_control/suite/`) is a few dozen lines: its model,
//! its episode initialisation, its observation and its reward. [`DmcEnv`] supplies what every
//! DMC task shares (`dm_control/rl/control.py` and `mujoco/engine.py`):
//!
//! * `n_sub_steps = round(control_timestep / physics_timestep)`;
//! * dm_control's legacy step: for non-RK4 integrators `mj_step2`, then `mj_step` n−1 times,
//!   then `mj_step1`; for RK4, `mj_step` n times then `mj_step1`;
//! * reset: `mj_resetData` → forward without actuation → the task's randomisation → forward
//!   without actuation; the first observation carries no reward;
//! * episodes of `time_limit / control_timestep` steps (1000 for every suite task) that end in
//!   truncation, never termination (the last step has discount 1);
//! * the agent's actions live in [−1, 1] and map linearly onto the actuators' control range
//!   (every suite task already uses [−1, 1], so dm_control gets the same numbers).
//!
//! Pixel defaults (84x84 RGB, camera 0, frame stack 3) and the action repeat per task follow
//! the visual-RL literature, so results compare with published curves: cartpole 8 (PlaNet,
//! DrQ); reacher, cheetah, ball_in_cup 4 (PlaNet, DrQ); finger and walker 2 (PlaNet, DrQ);
//! every other task 2 (DrQ-v2's uniform choice).
//!
//! Episode randomness beyond qpos/qvel (targets, cheetah's settled warm start) is reported by
//! `task_state()` and can be loaded back with [`DmcEnv::set_task_state`], so a state copied
//! from dm_control (or to it, see `tools/dmc/replay_trace.py`) replays step for step.

pub mod acrobot;
pub mod ball_in_cup;
pub mod cartpole;
pub mod cheetah;
pub mod finger;
pub mod hopper;
pub mod humanoid;
pub mod pendulum;
pub mod point_mass;
pub mod reacher;
pub mod rewards;
pub mod swimmer;
pub mod walker;

use std::path::PathBuf;
use std::sync::Arc;

use s2v_sim::{AssetSource, Data, Model, SimError};

use crate::registry::TaskEntry;
use crate::rng::task_rng;
use crate::{
    validate_action, CameraInfo, Env, EnvError, ImageSpec, Observation, PhysicsState, PixelConfig,
    PixelRenderer, Pixels, TaskRng, TaskSpec, TimeStep,
};
use rand_distr::{Distribution, Uniform};

/// A DMC environment whose state can be loaded from a reference (alignment tests, trace
/// replays): the [`Env`] plus [`DmcEnv`]'s state setters, behind one object type.
pub trait DmcReplay: Env {
    fn set_physics_state(&mut self, state: &PhysicsState) -> Result<Observation, EnvError>;
    fn set_task_state(&mut self, state: &serde_json::Value) -> Result<Observation, EnvError>;
    fn data(&self) -> &Data;
}

impl<T: DmcTask> DmcReplay for DmcEnv<T> {
    fn set_physics_state(&mut self, state: &PhysicsState) -> Result<Observation, EnvError> {
        DmcEnv::set_physics_state(self, state)
    }
    fn set_task_state(&mut self, state: &serde_json::Value) -> Result<Observation, EnvError> {
        DmcEnv::set_task_state(self, state)
    }
    fn data(&self) -> &Data {
        DmcEnv::data(self)
    }
}

fn boxed<T: DmcTask>(
    task: T,
    id: &str,
    pixels: Option<PixelConfig>,
) -> Result<Box<dyn DmcReplay>, EnvError> {
    Ok(Box::new(DmcEnv::new(task, id, pixels)?))
}

macro_rules! dmc_tasks {
    ($($id:literal => $task:expr,)*) => {
        /// The DMC tasks s2v provides, as `dmc/<domain>-<task>`: this suite's one table.
        pub fn tasks() -> Vec<TaskEntry> {
            vec![$(TaskEntry {
                id: $id,
                aliases: &[],
                build: |id, p| Ok(boxed($task, id, p)? as Box<dyn Env>),
                suite: crate::Suite::Dmc,
                name: $id.strip_prefix("dmc/").unwrap_or($id),
                mobile: false,
                with_options: None,
            },)*]
        }

        /// Builds DMC task `id` (or an alias of one) with its state setters exposed.
        pub fn make_replayable(
            id: &str,
            pixels: Option<PixelConfig>,
        ) -> Result<Box<dyn DmcReplay>, EnvError> {
            let canonical = crate::canonical_id(id)?;
            match canonical {
                $($id => boxed($task, canonical, pixels),)*
                other => Err(EnvError::BadOption {
                    task: other.to_string(),
                    reason: "not a DMC task".into(),
                }),
            }
        }
    };
}

dmc_tasks! {
    "dmc/acrobot-swingup" => acrobot::Acrobot::new(false),
    "dmc/ball_in_cup-catch" => ball_in_cup::BallInCup::new(),
    "dmc/cartpole-balance" => cartpole::Cartpole::new(false, false),
    "dmc/cartpole-swingup" => cartpole::Cartpole::new(true, false),
    "dmc/cheetah-run" => cheetah::Cheetah::new(),
    "dmc/finger-spin" => finger::FingerSpin::new(),
    "dmc/hopper-hop" => hopper::Hopper::new(true),
    "dmc/hopper-stand" => hopper::Hopper::new(false),
    "dmc/humanoid-walk" => humanoid::Humanoid::new(humanoid::WALK_SPEED),
    "dmc/pendulum-swingup" => pendulum::Pendulum::new(),
    "dmc/point_mass-easy" => point_mass::PointMass::new(),
    "dmc/reacher-easy" => reacher::Reacher::new(reacher::BIG_TARGET),
    "dmc/reacher-hard" => reacher::Reacher::new(reacher::SMALL_TARGET),
    "dmc/swimmer-swimmer6" => swimmer::Swimmer::new(6),
    "dmc/walker-run" => walker::Walker::new(walker::RUN_SPEED),
    "dmc/walker-stand" => walker::Walker::new(0.0),
    "dmc/walker-walk" => walker::Walker::new(walker::WALK_SPEED),
}

/// What an episode's initialisation may touch: the data, and dm_control's `after_reset`
/// (a forward pass without actuation), which some tasks call while re-sampling.
pub struct EpisodeInit<'a> {
    pub data: &'a mut Data,
    unactuated: &'a Model,
}

impl EpisodeInit<'_> {
    /// dm_control's `physics.after_reset()`.
    pub fn after_reset(&mut self) {
        self.data.forward_with(self.unactuated);
    }
}

/// dm_control's `randomize_limited_and_rotational_joints`: limited hinges and slides uniform in
/// their range, unlimited hinges uniform in [−π, π], free-joint quaternions from four uniform
/// numbers in [0, 1), normalised; ball joints are not used by the suite tasks here.
pub fn randomize_limited_and_rotational_joints(data: &mut Data, rng: &mut TaskRng) {
    let model = data.model().clone();
    let unit = Uniform::new(0.0, 1.0);
    for j in 0..model.njnt() {
        let adr = model.jnt_qposadr()[j] as usize;
        let (lo, hi) = (model.jnt_range()[2 * j], model.jnt_range()[2 * j + 1]);
        let kind = model.jnt_type()[j];
        let limited = model.jnt_limited()[j];
        match (kind, limited) {
            (JOINT_HINGE | JOINT_SLIDE, true) => {
                data.qpos_mut()[adr] = uniform(rng, lo, hi);
            }
            (JOINT_HINGE, false) => {
                data.qpos_mut()[adr] = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
            }
            (JOINT_FREE, false) => {
                let q: [f64; 4] = std::array::from_fn(|_| unit.sample(rng));
                let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                for (dst, x) in data.qpos_mut()[adr + 3..adr + 7].iter_mut().zip(q) {
                    *dst = x / norm;
                }
            }
            _ => {}
        }
    }
}

/// numpy's `uniform(lo, hi)`: `lo + (hi − lo)·u` with `u` in [0, 1).
pub fn uniform(rng: &mut TaskRng, lo: f64, hi: f64) -> f64 {
    let u: f64 = Uniform::new(0.0, 1.0).sample(rng);
    lo + (hi - lo) * u
}

const JOINT_FREE: i32 = 0;
const JOINT_SLIDE: i32 = 2;
const JOINT_HINGE: i32 = 3;

/// A per-episode change to the model (dm_control moves target geoms and lights this way).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModelEdit {
    GeomPos { geom: usize, pos: [f64; 3] },
    LightPos { light: usize, pos: [f64; 3] },
}

impl ModelEdit {
    fn apply(&self, model: &mut Model) {
        match *self {
            ModelEdit::GeomPos { geom, pos } => {
                model.geom_pos_mut()[3 * geom..3 * geom + 3].copy_from_slice(&pos)
            }
            ModelEdit::LightPos { light, pos } => {
                model.light_pos_mut()[3 * light..3 * light + 3].copy_from_slice(&pos)
            }
        }
    }
}

/// Reads `key` of a task-state object as `N` numbers, naming what is wrong otherwise.
pub fn json_array<const N: usize>(
    state: &serde_json::Value,
    key: &str,
) -> Result<[f64; N], String> {
    let values = state
        .get(key)
        .and_then(|v| v.as_array())
        .ok_or_else(|| format!("task state needs an array `{key}`, got {state}"))?;
    if values.len() != N {
        return Err(format!("`{key}` needs {N} numbers, got {}", values.len()));
    }
    let mut out = [0.0; N];
    for (o, v) in out.iter_mut().zip(values) {
        *o = v
            .as_f64()
            .ok_or_else(|| format!("`{key}` holds a non-number {v}"))?;
    }
    Ok(out)
}

/// Where a domain's MJCF comes from.
pub enum ModelSource {
    /// A file in dm_control's `suite/` folder.
    File(&'static str),
    /// Generated text, compiled as if it were this file in `suite/` (so includes resolve).
    Generated {
        virtual_name: &'static str,
        xml: String,
    },
}

/// The per-task part of a DMC environment (dm_control's `Task` plus its `Physics` helpers).
pub trait DmcTask: Send + 'static {
    /// Task name within the suite, e.g. `cartpole-swingup`.
    fn name(&self) -> String;
    fn model(&self) -> Result<ModelSource, SimError>;
    /// Seconds per episode (dm_control's `time_limit`).
    fn time_limit(&self) -> f64;
    /// Seconds per agent step; `None` means one physics step.
    fn control_timestep(&self) -> Option<f64> {
        None
    }
    /// DrQ-style action repeat for visual learning (recorded in the task's image spec).
    fn pixel_action_repeat(&self) -> usize;
    /// Camera used for pixels (dm_control's camera 0 unless noted).
    fn pixel_camera(&self) -> usize {
        0
    }
    /// Looks up ids once the model is compiled.
    fn bind(&mut self, model: &Model) -> Result<(), SimError>;
    /// Fixed model changes dm_control makes in every `initialize_episode` (applied once,
    /// before the model is shared).
    fn configure_model(&self, _model: &mut Model) {}
    /// Randomises the episode (dm_control's `initialize_episode`), after `mj_resetData`.
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng);
    /// Model changes for this episode (moved targets), applied before the final forward pass.
    fn episode_model_edits(&self) -> Vec<ModelEdit> {
        Vec::new()
    }
    /// Loads what [`DmcTask::task_state`] reported (e.g. a reference's target).
    fn set_task_state(
        &mut self,
        _data: &mut Data,
        state: &serde_json::Value,
    ) -> Result<(), String> {
        if state.is_null() || state.as_object().is_some_and(|o| o.is_empty()) {
            Ok(())
        } else {
            Err(format!("this task has no task state, got {state}"))
        }
    }
    /// Appends the flattened observation, in dm_control's dict order.
    fn observation(&self, data: &Data, out: &mut Vec<f64>);
    fn reward(&self, data: &Data) -> f64;
    /// What `initialize_episode` randomised beyond qpos/qvel (targets), as JSON.
    fn task_state(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
}

/// A dm_control task run with dm_control's stepping semantics.
pub struct DmcEnv<T: DmcTask> {
    task: T,
    spec: TaskSpec,
    data: Data,
    unactuated: Model,
    n_sub_steps: usize,
    step_limit: f64,
    steps: usize,
    needs_reset: bool,
    /// `Some((low, high))` for actuators whose range is not already [−1, 1].
    ctrl_map: Option<Vec<(f64, f64)>>,
    pixels: Option<PixelRenderer>,
    obs_buf: Vec<f64>,
}

impl<T: DmcTask> DmcEnv<T> {
    /// Compiles the task's model and builds the environment; pixels only if `pixels` is set.
    /// `id` is the registered id the spec carries.
    pub fn new(mut task: T, id: &str, pixels: Option<PixelConfig>) -> Result<Self, EnvError> {
        let sim = |e: SimError| EnvError::sim(id, e);
        let model = match task.model().map_err(sim)? {
            ModelSource::File(name) => {
                Model::from_xml_file(AssetSource::DmControl.path(name).map_err(sim)?)
            }
            ModelSource::Generated { virtual_name, xml } => {
                let path: PathBuf = AssetSource::DmControl.path(virtual_name).map_err(sim)?;
                Model::from_xml_string(&xml, path)
            }
        }
        .map_err(sim)?;
        let mut model = model;
        task.bind(&model).map_err(sim)?;
        task.configure_model(&mut model);
        let model = Arc::new(model);
        let unactuated = model.without_actuation();
        let physics_dt = model.timestep();
        let control_dt = task.control_timestep().unwrap_or(physics_dt);
        let n_sub_steps = (control_dt / physics_dt).round() as usize;
        if n_sub_steps == 0 || ((n_sub_steps as f64) * physics_dt - control_dt).abs() > 1e-9 {
            return Err(EnvError::BadOption {
                task: id.to_string(),
                reason: format!(
                    "control timestep {control_dt} is not a multiple of the physics timestep {physics_dt}"
                ),
            });
        }
        let step_limit = task.time_limit() / control_dt;

        let ranges = model.actuator_ctrlrange();
        let limited = model.actuator_ctrllimited();
        let nu = model.nu();
        let ctrl_map = (0..nu)
            .any(|i| limited[i] && (ranges[2 * i] != -1.0 || ranges[2 * i + 1] != 1.0))
            .then(|| {
                (0..nu)
                    .map(|i| {
                        if limited[i] {
                            (ranges[2 * i], ranges[2 * i + 1])
                        } else {
                            (-1.0, 1.0)
                        }
                    })
                    .collect()
            });

        let mut data = Data::new(model.clone());
        data.forward();
        let mut obs_buf = Vec::new();
        task.observation(&data, &mut obs_buf);
        let cameras = (0..model.ncam())
            .map(|i| CameraInfo {
                name: model.name_of(s2v_sim::ObjKind::Camera, i),
                index: i,
            })
            .collect::<Vec<_>>();
        let camera = task.pixel_camera();
        let spec = TaskSpec {
            id: id.to_string(),
            state_dim: obs_buf.len(),
            action_dim: nu,
            action_low: vec![-1.0; nu],
            action_high: vec![1.0; nu],
            episode_len: step_limit.ceil() as usize,
            control_timestep: control_dt,
            substeps: n_sub_steps,
            default_image: ImageSpec {
                width: 84,
                height: 84,
                cameras: vec![camera.to_string()],
                depth: false,
                frame_stack: 3,
                action_repeat: task.pixel_action_repeat(),
            },
            cameras,
            reports_success: false,
            visual_state_dim: 0,
            description: format!("DeepMind Control Suite {} (dm_control 1.0.50)", task.name()),
        };
        // The renderer gets its own copy so the data stays the model's sole owner and can take
        // per-episode edits; it draws poses from the data.
        let pixels = pixels
            .map(|cfg| PixelRenderer::new(&spec, Arc::new(model.try_clone()), cfg))
            .transpose()?;
        Ok(Self {
            task,
            spec,
            data,
            unactuated,
            n_sub_steps,
            step_limit,
            steps: 0,
            needs_reset: true,
            ctrl_map,
            pixels,
            obs_buf,
        })
    }

    pub fn task(&self) -> &T {
        &self.task
    }
    pub fn data(&self) -> &Data {
        &self.data
    }
    /// Physics sub-steps per agent step.
    pub fn n_sub_steps(&self) -> usize {
        self.n_sub_steps
    }

    /// Overwrites the physics state (qpos, qvel, act, time), clears the solver warm start (as
    /// `mj_resetData` does at every episode start) and recomputes derived quantities without
    /// actuation. Alignment tests use it to start from the reference's exact state.
    pub fn set_physics_state(&mut self, state: &PhysicsState) -> Result<Observation, EnvError> {
        let check = |what: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(EnvError::BadOption {
                    task: self.spec.id.clone(),
                    reason: format!("{what} has {got} entries, the model has {want}"),
                })
            }
        };
        let m = self.data.model().clone();
        check("qpos", state.qpos.len(), m.nq())?;
        check("qvel", state.qvel.len(), m.nv())?;
        check("act", state.act.len(), m.na())?;
        self.data.qpos_mut().copy_from_slice(&state.qpos);
        self.data.qvel_mut().copy_from_slice(&state.qvel);
        self.data.act_mut().copy_from_slice(&state.act);
        self.data.set_time(state.time);
        self.data.qacc_warmstart_mut().fill(0.0);
        self.data.forward_with(&self.unactuated);
        self.steps = 0;
        self.needs_reset = false;
        Ok(self.observe(None))
    }

    /// Mutable access to the task, e.g. to set a target read from a reference trace.
    pub fn task_mut(&mut self) -> &mut T {
        &mut self.task
    }

    /// Loads task randomness reported by `task_state()` (ours or a reference's), applies its
    /// model edits and recomputes derived quantities; call after [`Self::set_physics_state`].
    pub fn set_task_state(&mut self, state: &serde_json::Value) -> Result<Observation, EnvError> {
        self.task
            .set_task_state(&mut self.data, state)
            .map_err(|reason| EnvError::BadOption {
                task: self.spec.id.clone(),
                reason,
            })?;
        self.apply_episode_edits()?;
        self.data.forward_with(&self.unactuated);
        Ok(self.observe(None))
    }

    fn apply_episode_edits(&mut self) -> Result<(), EnvError> {
        let edits = self.task.episode_model_edits();
        if edits.is_empty() {
            return Ok(());
        }
        let task = self.spec.id.clone();
        let model = self.data.model_mut().ok_or_else(|| EnvError::BadOption {
            task,
            reason: "the model is shared (a clone of physics().model() is alive), so this \
                     episode's target cannot be placed"
                .into(),
        })?;
        for edit in &edits {
            edit.apply(model);
            edit.apply(&mut self.unactuated);
        }
        Ok(())
    }

    fn observe(&mut self, pixels: Option<Pixels>) -> Observation {
        self.obs_buf.clear();
        self.task.observation(&self.data, &mut self.obs_buf);
        Observation {
            state: self.obs_buf.clone(),
            pixels,
        }
    }

    fn write_ctrl(&mut self, action: &[f64]) {
        let ctrl = self.data.ctrl_mut();
        match &self.ctrl_map {
            None => ctrl.copy_from_slice(action),
            Some(map) => {
                for ((c, &a), &(lo, hi)) in ctrl.iter_mut().zip(action).zip(map) {
                    *c = lo + (a + 1.0) * 0.5 * (hi - lo);
                }
            }
        }
    }

    fn physics_step(&mut self) {
        if self.data.model().uses_rk4() {
            for _ in 0..self.n_sub_steps {
                self.data.step();
            }
        } else {
            self.data.step2();
            for _ in 1..self.n_sub_steps {
                self.data.step();
            }
        }
        self.data.step1();
    }
}

impl<T: DmcTask> Env for DmcEnv<T> {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        let mut rng = task_rng(seed);
        self.data.reset();
        self.data.forward_with(&self.unactuated);
        let mut init = EpisodeInit {
            data: &mut self.data,
            unactuated: &self.unactuated,
        };
        self.task.initialize_episode(&mut init, &mut rng);
        self.apply_episode_edits()?;
        self.data.forward_with(&self.unactuated);
        self.steps = 0;
        self.needs_reset = false;
        let pixels = self.render()?;
        Ok(TimeStep {
            obs: self.observe(pixels),
            ..TimeStep::default()
        })
    }

    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        if self.needs_reset {
            return Err(EnvError::NotReset {
                task: self.spec.id.clone(),
            });
        }
        validate_action(&self.spec, action)?;
        self.write_ctrl(action);
        self.physics_step();
        let reward = self.task.reward(&self.data);
        self.steps += 1;
        let truncated = self.steps as f64 >= self.step_limit;
        self.needs_reset = truncated;
        Ok(TimeStep {
            obs: self.observe(None),
            reward,
            terminated: false,
            truncated,
            success: None,
        })
    }

    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        match self.pixels.as_mut() {
            Some(p) => p.render(&mut self.data).map(Some),
            None => Ok(None),
        }
    }

    fn physics_state(&self) -> PhysicsState {
        PhysicsState::of(&self.data)
    }

    fn task_state(&self) -> serde_json::Value {
        self.task.task_state()
    }

    fn physics(&self) -> Option<&Data> {
        Some(&self.data)
    }
}

/// Start of sensor `name`'s readings in `sensordata`.
pub fn sensor_adr(model: &Model, name: &str) -> Result<usize, SimError> {
    let id = model.require_id(s2v_sim::ObjKind::Sensor, name)?;
    Ok(model.sensor_adr()[id] as usize)
}

/// dm_control's `tolerance(x, margin=1, value_at_margin=0, sigmoid='quadratic')` averaged
/// over the controls: the "small control" term several tasks share.
pub fn small_control_mean(ctrl: &[f64]) -> f64 {
    use rewards::{tol, Sigmoid};
    let sum: f64 = ctrl
        .iter()
        .map(|&c| tol(c, (0.0, 0.0), 1.0, Sigmoid::Quadratic, 0.0))
        .sum();
    sum / ctrl.len() as f64
}
