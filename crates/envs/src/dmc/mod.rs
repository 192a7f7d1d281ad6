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
//! * the agent's actions live in [−1, 1] and map linearly onto the actuators' control range.

pub mod cartpole;
pub mod rewards;

use std::path::PathBuf;
use std::sync::Arc;

use s2v_sim::{AssetSource, Data, Model, SimError};

use crate::registry::TaskEntry;
use crate::rng::task_rng;
use crate::{
    validate_action, CameraInfo, Env, EnvError, ImageSpec, Observation, PhysicsState, PixelConfig,
    PixelRenderer, Pixels, TaskRng, TaskSpec, TimeStep,
};

fn entry<T: DmcTask>(task: T, pixels: Option<PixelConfig>) -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(DmcEnv::new(task, pixels)?))
}

/// The DMC tasks s2v provides, as `dmc/<domain>-<task>`.
pub fn tasks() -> Vec<TaskEntry> {
    vec![
        TaskEntry {
            id: "dmc/cartpole-balance",
            build: |p| entry(cartpole::Cartpole::new(false, false), p),
        },
        TaskEntry {
            id: "dmc/cartpole-swingup",
            build: |p| entry(cartpole::Cartpole::new(true, false), p),
        },
    ]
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
    /// Randomises the episode (dm_control's `initialize_episode`), after `mj_resetData`.
    fn initialize_episode(&mut self, data: &mut Data, rng: &mut TaskRng);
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
    pub fn new(mut task: T, pixels: Option<PixelConfig>) -> Result<Self, EnvError> {
        let id = format!("dmc/{}", task.name());
        let sim = |e: SimError| EnvError::sim(&id, e);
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
        task.bind(&model).map_err(sim)?;
        let model = Arc::new(model);
        let unactuated = model.without_actuation();
        let physics_dt = model.timestep();
        let control_dt = task.control_timestep().unwrap_or(physics_dt);
        let n_sub_steps = (control_dt / physics_dt).round() as usize;
        if n_sub_steps == 0 || ((n_sub_steps as f64) * physics_dt - control_dt).abs() > 1e-9 {
            return Err(EnvError::BadOption {
                task: id,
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
            id: id.clone(),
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
            description: format!("DeepMind Control Suite {} (dm_control 1.0.50)", task.name()),
        };
        let pixels = pixels
            .map(|cfg| PixelRenderer::new(&spec, model.clone(), cfg))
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

    /// Overwrites the physics state (qpos, qvel, act, time) and recomputes derived quantities
    /// without actuation. Alignment tests use it to start from the reference's exact state.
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
        self.data.forward_with(&self.unactuated);
        self.steps = 0;
        self.needs_reset = false;
        Ok(self.observe(None))
    }

    /// Mutable access to the task, e.g. to set a target read from a reference trace.
    pub fn task_mut(&mut self) -> &mut T {
        &mut self.task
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
        self.task.initialize_episode(&mut self.data, &mut rng);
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
        PhysicsState {
            time: self.data.time(),
            qpos: self.data.qpos().to_vec(),
            qvel: self.data.qvel().to_vec(),
            act: self.data.act().to_vec(),
        }
    }

    fn task_state(&self) -> serde_json::Value {
        self.task.task_state()
    }

    fn physics(&self) -> Option<&Data> {
        Some(&self.data)
    }
}
