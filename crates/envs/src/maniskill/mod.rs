//! MuJoCo ports of ManiSkill2 0.5.3 tasks (SAPIEN/PhysX in the original).
//!
//! Scenes, randomisation, observation layouts, rewards and success tests follow the
//! `mani-skill2==0.5.3` sources; the robot is generated from the wheel's own Panda URDF. The
//! physics engine differs (MuJoCo soft contacts instead of PhysX), so results are comparable
//! in kind, not digit for digit.
//!
//! [`ManiSkillEnv`] supplies what the tasks share (`envs/sapien_env.py`): 25 substeps of
//! 2 ms per 20 Hz control step, PD joint drives with gravity and Coriolis compensation of the
//! robot, the controllers, episodes of 200 steps that *terminate* on success, and the
//! `base_camera` + `hand_camera` RGB-D images.
//!
//! Task ids carry the reward version: `-v0` is ManiSkill2's own dense reward, `-v1` the
//! ManiSkill_Baselines reward (`env_wrappers/better_rewards.py`) that the paper's teachers most
//! likely used. Scene, observation and success are the same in both.

pub mod articulated;
pub mod controllers;
pub mod math;
pub mod mesh_file;
pub mod mobile;
pub mod move_bucket;
pub mod objects;
pub mod open_cabinet_drawer;
pub mod partnet;
pub mod peg_insertion_side;
pub mod pick_clutter;
pub mod pick_cube;
pub mod pick_single;
pub mod robot;
pub mod scene;
pub mod scripted;
pub mod stack_cube;
pub mod stand_ins;
pub mod turn_faucet;
pub mod urdf;

use std::collections::HashMap;
use std::sync::Arc;

use rand_distr::{Distribution, Normal};
use s2v_sim::{AssetSource, Data, Model, ObjKind, SimError};
use serde::{Deserialize, Serialize};

use crate::registry::TaskEntry;
use crate::rng::task_rng;
use crate::{
    CameraInfo, Env, EnvError, ImageSpec, Observation, PhysicsState, PixelConfig, PixelRenderer,
    Pixels, TaskRng, TaskSpec, TimeStep,
};
pub use controllers::ControlMode;
use math::V3;
use robot::{Panda, PandaVariant};
use scene::TaskObjects;

/// Agent steps per episode (`max_episode_steps` of every task here).
pub const EPISODE_STEPS: usize = 200;
/// Physics substeps per control step (500 Hz sim, 20 Hz control).
pub const SUBSTEPS: usize = 25;
/// Noise added to the 7 arm joints of the initial pose (`robot_init_qpos_noise`).
pub const INIT_QPOS_NOISE: f64 = 0.02;
/// ManiSkill2's "rest" pose, fingers open.
pub const REST_QPOS: [f64; 9] = [
    0.0,
    std::f64::consts::PI / 8.0,
    0.0,
    -5.0 * std::f64::consts::PI / 8.0,
    0.0,
    3.0 * std::f64::consts::PI / 4.0,
    std::f64::consts::PI / 4.0,
    0.04,
    0.04,
];

/// Which reward the task computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RewardVersion {
    /// ManiSkill2 0.5.3's own dense reward.
    V0,
    /// ManiSkill_Baselines' staged reward (`better_rewards.py`).
    V1,
}

/// ManiSkill's `reward_mode`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// `float(success)`.
    Sparse,
    /// The dense reward (what the Baselines train on).
    #[default]
    Dense,
    /// Dense divided by the task's v0 constant (the Baselines do not override it).
    NormalizedDense,
}

/// What `evaluate()` reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Evaluation {
    pub success: bool,
    /// The intermediate checks, by ManiSkill's names.
    pub checks: Vec<(&'static str, bool)>,
}

/// Read-only view of the simulation that observation, reward and success code use.
pub struct Ctx<'a> {
    pub data: &'a Data,
    pub robot: &'a Panda,
}

/// The per-task part of a ManiSkill environment.
pub trait ManiTask: Send + 'static {
    /// Name within the suite, without version, e.g. `pick-cube`.
    fn name(&self) -> &'static str;
    /// The reference environment, e.g. `PickCube-v0`.
    fn reference(&self) -> &'static str;
    fn robot_variant(&self) -> PandaVariant {
        PandaVariant::V2
    }
    /// The control mode the paper uses for this task.
    fn default_control(&self) -> ControlMode;
    /// `base_camera` eye and look-at target.
    fn base_camera(&self) -> (V3, V3);
    /// The task's bodies for the current configuration.
    fn objects(&self) -> TaskObjects;
    /// Draws per-episode model parameters (before any other draw); returns true when they
    /// changed the model, which is then rebuilt.
    fn reconfigure(&mut self, _rng: &mut TaskRng) -> bool {
        false
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError>;
    /// Robot joint positions before noise.
    fn initial_qpos(&self) -> [f64; 9] {
        REST_QPOS
    }
    /// Places the objects and draws the goal (robot already placed).
    fn initialize_episode(&mut self, data: &mut Data, rng: &mut TaskRng);
    /// Appends the task's `extra` observation: the state-mode one if `state_mode`, otherwise
    /// the reduced one the `rgbd` mode keeps.
    fn extra_obs(&self, ctx: &Ctx, state_mode: bool, out: &mut Vec<f64>);
    fn evaluate(&self, ctx: &Ctx) -> Evaluation;
    fn dense_reward(&self, ctx: &Ctx, eval: &Evaluation, version: RewardVersion) -> f64;
    /// Divisor of `normalized_dense`.
    fn reward_scale(&self) -> f64;
    /// What the episode randomised, as JSON.
    fn task_state(&self) -> serde_json::Value;
}

/// Real assets read once per process, by their source, and shared by every environment (a
/// `VecEnv` of 16 reads a folder once).
pub(crate) struct LoadOnce<K, T>(std::sync::OnceLock<std::sync::Mutex<HashMap<K, Arc<T>>>>);

impl<K: Eq + std::hash::Hash, T> LoadOnce<K, T> {
    pub(crate) const fn new() -> Self {
        Self(std::sync::OnceLock::new())
    }

    /// The cached value of `key`, else `load()` (failures are not cached).
    pub(crate) fn get_or_load(
        &self,
        key: K,
        load: impl FnOnce() -> Result<T, String>,
    ) -> Result<Arc<T>, String> {
        let map = self.0.get_or_init(Default::default);
        if let Some(v) = map.lock().unwrap().get(&key) {
            return Ok(v.clone());
        }
        let v = Arc::new(load()?);
        map.lock().unwrap().insert(key, v.clone());
        Ok(v)
    }
}

/// The real-asset folders the environment variables name, for run metadata: a run on real
/// models must say which.
pub fn real_asset_dirs() -> serde_json::Value {
    let var = |name: &str| std::env::var_os(name).map(|v| v.to_string_lossy().into_owned());
    serde_json::json!({
        objects::YCB_DIR_ENV: var(objects::YCB_DIR_ENV),
        partnet::PARTNET_DIR_ENV: var(partnet::PARTNET_DIR_ENV),
    })
}

/// Options beyond the task id.
#[derive(Clone, Debug, Default)]
pub struct ManiSkillOptions {
    /// `None`: the task's default mode.
    pub control: Option<ControlMode>,
    pub reward_mode: RewardMode,
    pub pixels: Option<PixelConfig>,
    /// Real PartNet-Mobility models for the faucet, cabinet and bucket tasks (layout in
    /// [`partnet`]); `None`: the folder named by `S2V_PARTNET_DIR`, else the stand-ins.
    pub partnet_dir: Option<std::path::PathBuf>,
    /// Real YCB meshes for the pick tasks (layout in [`objects`]); `None`: the folder named by
    /// `S2V_YCB_DIR`, else the stand-ins.
    pub ycb_dir: Option<std::path::PathBuf>,
    /// pick-cube only: the goal's height above the resting cube is drawn from [0, this) m;
    /// `None`: the port's ManiSkill2 range, [`pick_cube::GOAL_MAX_HEIGHT`] (0.5 m).
    /// ManiSkill3's PickCube-v1 uses 0.3 m.
    pub goal_max_height: Option<f64>,
    /// pick-cube only: the dense reward's grasp check asks each finger for at least this
    /// many newtons (ManiSkill3's `is_grasping`: 0.5); `None`: ManiSkill2's check, which a
    /// touch on both sides passes. Success does not depend on it.
    pub grasp_min_force: Option<f64>,
}

struct Sim {
    data: Data,
    robot: Panda,
    controller: controllers::Controller,
    pixels: Option<PixelRenderer>,
}

/// A ManiSkill2 task on MuJoCo.
pub struct ManiSkillEnv<T: ManiTask> {
    task: T,
    version: RewardVersion,
    options: ManiSkillOptions,
    control: ControlMode,
    spec: TaskSpec,
    sim: Sim,
    steps: usize,
    needs_reset: bool,
    obs_buf: Vec<f64>,
}

fn build_sim<T: ManiTask>(
    task: &mut T,
    id: &str,
    control: ControlMode,
    spec: Option<&TaskSpec>,
    pixels: Option<&PixelConfig>,
) -> Result<Sim, EnvError> {
    let sim_err = |e: SimError| EnvError::sim(id, e);
    let xml = scene::scene_xml(
        id,
        task.robot_variant(),
        task.base_camera(),
        &task.objects(),
    )
    .map_err(sim_err)?;
    let virtual_path = AssetSource::ManiSkill2
        .path(format!("descriptions/s2v_{}.xml", task.name()))
        .map_err(sim_err)?;
    let model = Model::from_xml_string(&xml, virtual_path).map_err(sim_err)?;
    task.bind(&model).map_err(sim_err)?;
    let robot = Panda::bind(&model).map_err(sim_err)?;
    let model = Arc::new(model);
    let controller = controllers::Controller::new(control, model.clone());
    let pixels = match (spec, pixels) {
        (Some(spec), Some(cfg)) => Some(PixelRenderer::new(spec, model.clone(), cfg.clone())?),
        _ => None,
    };
    let mut data = Data::new(model);
    data.forward();
    Ok(Sim {
        data,
        robot,
        controller,
        pixels,
    })
}

impl<T: ManiTask> ManiSkillEnv<T> {
    /// `id` is the registered id the spec carries (the table in this module passes it).
    pub fn new(
        mut task: T,
        id: &str,
        version: RewardVersion,
        options: ManiSkillOptions,
    ) -> Result<Self, EnvError> {
        let control = options.control.unwrap_or(task.default_control());
        let mut sim = build_sim(&mut task, id, control, None, None)?;
        let mut obs_buf = Vec::new();
        observe_into(&task, &sim, true, &mut obs_buf);
        let mut rgbd_buf = Vec::new();
        observe_into(&task, &sim, false, &mut rgbd_buf);
        let model = sim.data.model().clone();
        let cameras = (0..model.ncam())
            .map(|i| CameraInfo {
                name: model.name_of(ObjKind::Camera, i),
                index: i,
            })
            .collect();
        let spec = TaskSpec {
            id: id.to_string(),
            state_dim: obs_buf.len(),
            action_dim: control.action_dim(),
            action_low: vec![-1.0; control.action_dim()],
            action_high: vec![1.0; control.action_dim()],
            episode_len: EPISODE_STEPS,
            control_timestep: SUBSTEPS as f64 * model.timestep(),
            substeps: SUBSTEPS,
            cameras,
            default_image: ImageSpec {
                width: 64,
                height: 64,
                cameras: vec!["base_camera".into(), "hand_camera".into()],
                depth: true,
                frame_stack: 1,
                action_repeat: 1,
            },
            reports_success: true,
            // The rgbd mode's state is the state mode's with the privileged extras cut off.
            visual_state_dim: rgbd_buf.len(),
            description: format!(
                "MuJoCo port of ManiSkill2 {} ({} reward, {}); contact dynamics differ from PhysX",
                task.reference(),
                match version {
                    RewardVersion::V0 => "ManiSkill2 v0",
                    RewardVersion::V1 => "ManiSkill_Baselines v1",
                },
                control.as_str()
            ),
        };
        if let Some(cfg) = &options.pixels {
            sim.pixels = Some(PixelRenderer::new(&spec, model, cfg.clone())?);
        }
        Ok(Self {
            task,
            version,
            options,
            control,
            spec,
            sim,
            steps: 0,
            needs_reset: true,
            obs_buf,
        })
    }

    pub fn task(&self) -> &T {
        &self.task
    }
    pub fn data(&self) -> &Data {
        &self.sim.data
    }
    pub fn robot(&self) -> &Panda {
        &self.sim.robot
    }
    pub fn control_mode(&self) -> ControlMode {
        self.control
    }
    /// Whether the last end-effector action's IK converged.
    pub fn last_ik_ok(&self) -> bool {
        self.sim.controller.last_ik_ok
    }

    fn ctx(&self) -> Ctx<'_> {
        Ctx {
            data: &self.sim.data,
            robot: &self.sim.robot,
        }
    }

    /// The task's success test and intermediate checks for the current state.
    pub fn evaluate(&self) -> Evaluation {
        self.task.evaluate(&self.ctx())
    }

    /// The reward of the current state in the given mode and version.
    pub fn reward_of(&self, mode: RewardMode, version: RewardVersion) -> f64 {
        let ctx = self.ctx();
        let eval = self.task.evaluate(&ctx);
        match mode {
            RewardMode::Sparse => f64::from(u8::from(eval.success)),
            RewardMode::Dense => self.task.dense_reward(&ctx, &eval, version),
            RewardMode::NormalizedDense => {
                self.task.dense_reward(&ctx, &eval, version) / self.task.reward_scale()
            }
        }
    }

    /// The reduced state that ManiSkill's `rgbd` mode keeps beside the images
    /// (agent + reduced extra), for students that take state and pixels.
    pub fn rgbd_state(&self) -> Vec<f64> {
        let mut out = Vec::new();
        observe_into(&self.task, &self.sim, false, &mut out);
        out
    }

    /// Overwrites positions and velocities (full model layout) and recomputes everything;
    /// tests use it to build states by hand. Drive targets become the new robot pose.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Observation, EnvError> {
        let m = self.sim.data.model().clone();
        if qpos.len() != m.nq() || qvel.len() != m.nv() {
            return Err(EnvError::BadOption {
                task: self.spec.id.clone(),
                reason: format!(
                    "state has {} qpos and {} qvel entries, the model has {} and {}",
                    qpos.len(),
                    qvel.len(),
                    m.nq(),
                    m.nv()
                ),
            });
        }
        self.sim.data.qpos_mut().copy_from_slice(qpos);
        self.sim.data.qvel_mut().copy_from_slice(qvel);
        self.sim.controller.reset(&self.sim.robot, &self.sim.data);
        self.sim
            .controller
            .apply(&self.sim.robot, &mut self.sim.data);
        self.sim.data.forward();
        self.needs_reset = false;
        Ok(self.observe(None))
    }

    /// Runs `control_steps` control steps that keep the last drive targets (no new action),
    /// e.g. to let the drives settle on an IK solution.
    pub fn hold(&mut self, control_steps: usize) {
        for _ in 0..control_steps {
            self.simulate();
        }
    }

    /// Mutable task access (tests set goals by hand).
    pub fn task_mut(&mut self) -> &mut T {
        &mut self.task
    }

    fn observe(&mut self, pixels: Option<Pixels>) -> Observation {
        self.obs_buf.clear();
        observe_into(&self.task, &self.sim, true, &mut self.obs_buf);
        Observation {
            state: self.obs_buf.clone(),
            pixels,
        }
    }

    fn simulate(&mut self) {
        let sim = &mut self.sim;
        for _ in 0..SUBSTEPS {
            sim.data.step1();
            // `compute_passive_force`: cancel gravity and Coriolis forces on the robot joints.
            for &dof in &sim.robot.dofs {
                let bias = sim.data.qfrc_bias()[dof];
                sim.data.qfrc_applied_mut()[dof] = bias;
            }
            sim.data.step2();
        }
        // Positions, contacts and velocities of the new state, for observation and reward.
        sim.data.forward();
    }
}

fn observe_into<T: ManiTask>(task: &T, sim: &Sim, state_mode: bool, out: &mut Vec<f64>) {
    let robot = &sim.robot;
    out.extend_from_slice(&robot.qpos(&sim.data));
    out.extend_from_slice(&robot.qvel(&sim.data));
    out.extend_from_slice(&[robot::BASE_POS[0], robot::BASE_POS[1], robot::BASE_POS[2]]);
    out.extend_from_slice(&[1.0, 0.0, 0.0, 0.0]);
    let ctx = Ctx {
        data: &sim.data,
        robot,
    };
    task.extra_obs(&ctx, state_mode, out);
}

/// What the `Env` impls of the fixed-base ([`ManiSkillEnv`]) and mobile
/// ([`mobile::MobileEnv`]) Pandas share, written once: the step guard, the reward by
/// [`RewardMode`], the episode's end and rendering. Their resets and observations differ (the
/// mobile scene is rebuilt every episode; the robots differ).
pub(crate) mod episode {
    use super::{RewardMode, EPISODE_STEPS};
    use crate::{validate_action, EnvError, PixelRenderer, Pixels, TaskSpec};
    use s2v_sim::Data;

    /// Refuses a step before `reset` (or after the episode ended) and an action that does
    /// not fit `spec`.
    pub(crate) fn check_step(
        needs_reset: bool,
        spec: &TaskSpec,
        action: &[f64],
    ) -> Result<(), EnvError> {
        if needs_reset {
            return Err(EnvError::NotReset {
                task: spec.id.clone(),
            });
        }
        validate_action(spec, action)
    }

    /// A step's reward: success as 0/1, the dense reward, or the dense reward over the task's
    /// constant (`dense` is computed only where the mode uses it).
    pub(crate) fn reward(
        mode: RewardMode,
        success: bool,
        dense: impl FnOnce() -> f64,
        scale: impl FnOnce() -> f64,
    ) -> f64 {
        match mode {
            RewardMode::Sparse => f64::from(u8::from(success)),
            RewardMode::Dense => dense(),
            RewardMode::NormalizedDense => dense() / scale(),
        }
    }

    /// `(terminated, truncated)` after `steps` control steps: success ends the episode, the
    /// time limit truncates one that has not succeeded.
    pub(crate) fn end(success: bool, steps: usize) -> (bool, bool) {
        (success, !success && steps >= EPISODE_STEPS)
    }

    /// The current frame, where the env renders.
    pub(crate) fn render(
        pixels: Option<&mut PixelRenderer>,
        data: &mut Data,
    ) -> Result<Option<Pixels>, EnvError> {
        match pixels {
            Some(p) => p.render(data).map(Some),
            None => Ok(None),
        }
    }
}

impl<T: ManiTask> Env for ManiSkillEnv<T> {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        let mut rng = task_rng(seed);
        if self.task.reconfigure(&mut rng) {
            // Same bodies and geoms, new sizes: the renderer (its GL context) carries over and
            // draws the new model's geometry.
            let pixels = self.sim.pixels.take();
            let old = self.sim.data.model().clone();
            self.sim = build_sim(&mut self.task, &self.spec.id, self.control, None, None)?;
            // Stand-in objects change geom and mesh counts between episodes: those need a
            // renderer for the new model.
            let new = self.sim.data.model().clone();
            let (a, b) = (old.raw(), new.raw());
            let same_geometry = a.ngeom == b.ngeom
                && a.nmesh == b.nmesh
                && a.nmeshvert == b.nmeshvert
                && a.nmeshface == b.nmeshface
                && a.nbuffer == b.nbuffer;
            self.sim.pixels = match pixels {
                Some(p) if !same_geometry => {
                    Some(PixelRenderer::new(&self.spec, new, p.config().clone())?)
                }
                other => other,
            };
        }
        let sim = &mut self.sim;
        sim.data.reset();
        let mut q = self.task.initial_qpos();
        let noise = Normal::new(0.0, INIT_QPOS_NOISE).unwrap();
        for v in &mut q[..7] {
            *v += noise.sample(&mut rng);
        }
        sim.robot.set_qpos(&mut sim.data, &q);
        self.task.initialize_episode(&mut sim.data, &mut rng);
        sim.controller.reset(&sim.robot, &sim.data);
        sim.controller.apply(&sim.robot, &mut sim.data);
        sim.data.forward();
        self.steps = 0;
        self.needs_reset = false;
        let pixels = self.render()?;
        Ok(TimeStep {
            obs: self.observe(pixels),
            success: Some(false),
            ..TimeStep::default()
        })
    }

    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        episode::check_step(self.needs_reset, &self.spec, action)?;
        let sim = &mut self.sim;
        sim.controller.set_action(&sim.robot, &sim.data, action);
        sim.controller.apply(&sim.robot, &mut sim.data);
        self.simulate();
        self.steps += 1;
        let ctx = self.ctx();
        let eval = self.task.evaluate(&ctx);
        let reward = episode::reward(
            self.options.reward_mode,
            eval.success,
            || self.task.dense_reward(&ctx, &eval, self.version),
            || self.task.reward_scale(),
        );
        let (terminated, truncated) = episode::end(eval.success, self.steps);
        self.needs_reset = terminated || truncated;
        Ok(TimeStep {
            obs: self.observe(None),
            reward,
            terminated,
            truncated,
            success: Some(eval.success),
        })
    }

    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        episode::render(self.sim.pixels.as_mut(), &mut self.sim.data)
    }

    fn physics_state(&self) -> PhysicsState {
        PhysicsState::of(&self.sim.data)
    }

    fn task_state(&self) -> serde_json::Value {
        let mut state = self.task.task_state();
        if let serde_json::Value::Object(map) = &mut state {
            map.insert("rgbd_state".into(), self.rgbd_state().into());
            map.insert("control_mode".into(), self.control.as_str().into());
            map.insert("success".into(), self.evaluate().success.into());
        }
        state
    }

    fn physics(&self) -> Option<&Data> {
        Some(&self.sim.data)
    }
}

fn boxed<T: ManiTask>(
    task: T,
    id: &str,
    version: RewardVersion,
    options: ManiSkillOptions,
) -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(ManiSkillEnv::new(task, id, version, options)?))
}

/// Builds one task for one of its ids (canonical, as in [`ManiSkillTask::ids`]).
pub type ManiSkillBuilder =
    fn(&'static str, RewardVersion, ManiSkillOptions) -> Result<Box<dyn Env>, EnvError>;

/// One ManiSkill task and everything s2v knows about it, declared once in [`TASKS`].
pub struct ManiSkillTask {
    /// Name within the suite, e.g. `pick-cube`.
    pub name: &'static str,
    /// Its registered ids, one per reward version it offers.
    pub ids: &'static [(RewardVersion, &'static str)],
    pub build: ManiSkillBuilder,
    /// The scripted (privileged-state) solution, if there is one.
    pub script: Option<fn() -> Box<dyn scripted::ScriptedPolicy>>,
    /// Runs on the mobile Panda, whose only control mode is the MS1 one.
    pub mobile: bool,
}

macro_rules! reward_version {
    (v0) => {
        RewardVersion::V0
    };
    (v1) => {
        RewardVersion::V1
    };
}

macro_rules! maniskill_tasks {
    ($($name:literal [$($v:ident),+] mobile: $mobile:literal, build: $build:expr, script: $script:expr;)*) => {
        /// Every ManiSkill task, in the order `s2v envs` lists them: the suite's one table.
        pub static TASKS: &[ManiSkillTask] = &[$(ManiSkillTask {
            name: $name,
            ids: &[$((reward_version!($v), concat!("maniskill/", $name, "-", stringify!($v)))),+],
            build: $build,
            script: $script,
            mobile: $mobile,
        }),*];
    };
}

maniskill_tasks! {
    "pick-cube" [v0, v1] mobile: false,
        build: |id, v, o| {
            let height = o.goal_max_height.unwrap_or(pick_cube::GOAL_MAX_HEIGHT);
            let mut task = pick_cube::PickCube::with_goal_max_height(height);
            if let Some(f) = o.grasp_min_force {
                task = task.with_grasp_min_force(f);
            }
            boxed(task, id, v, o)
        },
        script: Some(|| Box::new(scripted::PickCubeScript));
    "stack-cube" [v0, v1] mobile: false,
        build: |id, v, o| boxed(stack_cube::StackCube::new(), id, v, o),
        script: Some(|| Box::new(scripted::StackCubeScript));
    "peg-insertion-side" [v0, v1] mobile: false,
        build: |id, v, o| boxed(peg_insertion_side::PegInsertionSide::new(), id, v, o),
        script: Some(|| Box::new(scripted::PegInsertionScript));
    "pick-single" [v0, v1] mobile: false,
        build: stand_ins::pick_single,
        script: Some(|| Box::new(pick_single::PickSingleScript::new(38)));
    "pick-clutter" [v0, v1] mobile: false,
        build: stand_ins::pick_clutter,
        script: Some(|| Box::new(pick_single::PickSingleScript::new(41)));
    "open-cabinet-drawer" [v0, v1] mobile: true,
        build: stand_ins::open_cabinet_drawer,
        script: Some(|| Box::new(open_cabinet_drawer::OpenDrawerScript::default()));
    "move-bucket" [v0, v1] mobile: true,
        build: stand_ins::move_bucket,
        script: None;
    // ManiSkill_Baselines train TurnFaucet-v0 unchanged: one reward only.
    "turn-faucet" [v0] mobile: false,
        build: stand_ins::turn_faucet,
        script: Some(|| Box::new(turn_faucet::TurnFaucetScript::default()));
}

/// The task, reward version and canonical id of a ManiSkill id (or an alias of one).
pub fn lookup(id: &str) -> Result<(&'static ManiSkillTask, RewardVersion, &'static str), EnvError> {
    let canonical = crate::canonical_id(id)?;
    TASKS
        .iter()
        .find_map(|t| {
            t.ids
                .iter()
                .find(|(_, i)| *i == canonical)
                .map(|&(v, i)| (t, v, i))
        })
        .ok_or_else(|| EnvError::BadOption {
            task: canonical.to_string(),
            reason: "not a ManiSkill task".into(),
        })
}

/// The id [`TASKS`] declares for task `name` (e.g. `pick-cube`) with reward `version`.
pub fn id_of(name: &str, version: RewardVersion) -> Option<&'static str> {
    let task = TASKS.iter().find(|t| t.name == name)?;
    task.ids
        .iter()
        .find(|(v, _)| *v == version)
        .map(|&(_, id)| id)
}

/// Whether a task id names a mobile-Panda task (false for ids that are not ManiSkill's).
pub fn is_mobile(id: &str) -> bool {
    lookup(id).is_ok_and(|(t, _, _)| t.mobile)
}

/// Checks one of pick-cube's own options (`goal_max_height` in m, `grasp_min_force` in N):
/// the task must be pick-cube and the value in (0, its limit]. One place for the env and the
/// trainers' configs, which name the key as `env.<name>`.
pub fn check_pick_cube_option(id: &str, name: &str, value: f64) -> Result<(), String> {
    let (limit, unit) = match name {
        "goal_max_height" => (pick_cube::GOAL_MAX_HEIGHT_LIMIT, "m"),
        "grasp_min_force" => (pick_cube::GRASP_MIN_FORCE_LIMIT, "N"),
        other => return Err(format!("{other} is not a pick-cube option")),
    };
    if !id.starts_with("maniskill/pick-cube-") {
        return Err(format!(
            "{name} is a pick-cube option; task {id} is not pick-cube"
        ));
    }
    if !(value.is_finite() && value > 0.0 && value <= limit) {
        return Err(format!(
            "{name} must be in (0, {limit}] {unit}, got {value}"
        ));
    }
    Ok(())
}

/// Builds `maniskill/<task>-v0|v1` with options beyond the registry's (control mode, reward
/// mode).
pub fn make_with_options(id: &str, options: ManiSkillOptions) -> Result<Box<dyn Env>, EnvError> {
    let (task, version, id) = lookup(id)?;
    for (name, value) in [
        ("goal_max_height", options.goal_max_height),
        ("grasp_min_force", options.grasp_min_force),
    ] {
        if let Some(v) = value {
            check_pick_cube_option(id, name, v).map_err(|reason| EnvError::BadOption {
                task: id.to_string(),
                reason,
            })?;
        }
    }
    if task.mobile && options.control.is_some() {
        return Err(EnvError::BadOption {
            task: id.to_string(),
            reason: "mobile tasks have one control mode, base_pd_joint_vel_arm_pd_joint_vel".into(),
        });
    }
    (task.build)(id, version, options)
}

fn entry(id: &'static str, pixels: Option<PixelConfig>) -> Result<Box<dyn Env>, EnvError> {
    make_with_options(
        id,
        ManiSkillOptions {
            pixels,
            ..ManiSkillOptions::default()
        },
    )
}

/// The registry's [`crate::OptionsConstructor`] of this suite: [`make_with_options`] with the
/// task options (an unset reward mode is the task's default, dense).
fn with_task_options(
    id: &'static str,
    pixels: Option<PixelConfig>,
    o: &crate::TaskOptions,
) -> Result<Box<dyn Env>, EnvError> {
    make_with_options(
        id,
        ManiSkillOptions {
            control: o.control,
            reward_mode: o.reward_mode.unwrap_or_default(),
            pixels,
            goal_max_height: o.goal_max_height,
            grasp_min_force: o.grasp_min_force,
            ..ManiSkillOptions::default()
        },
    )
}

/// Registry entries of this suite, from [`TASKS`]: MuJoCo ports of ManiSkill2 tasks (contact
/// dynamics differ from PhysX), each with its ManiSkill2 reward (`-v0`) and, where the
/// Baselines changed it, the ManiSkill_Baselines reward (`-v1`).
pub fn tasks() -> Vec<TaskEntry> {
    TASKS
        .iter()
        .flat_map(|t| t.ids.iter().map(move |&(_, id)| (t, id)))
        .map(|(t, id)| TaskEntry {
            id,
            aliases: &[],
            build: entry,
            suite: crate::Suite::ManiSkill,
            name: t.name,
            mobile: t.mobile,
            with_options: Some(with_task_options),
        })
        .collect()
}

/// Free-joint helpers for task objects.
pub struct FreeBody {
    pub body: usize,
    pub qpos: usize,
    pub dof: usize,
}

impl FreeBody {
    pub fn bind(model: &Model, body_name: &str) -> Result<Self, SimError> {
        let body = model.require_id(ObjKind::Body, body_name)?;
        let joint = model.require_id(ObjKind::Joint, &format!("{body_name}_free"))?;
        Ok(Self {
            body,
            qpos: model.jnt_qposadr()[joint] as usize,
            dof: model.jnt_dofadr()[joint] as usize,
        })
    }
    pub fn set_pose(&self, data: &mut Data, p: V3, q: [f64; 4]) {
        let qpos = data.qpos_mut();
        qpos[self.qpos..self.qpos + 3].copy_from_slice(&p);
        qpos[self.qpos + 3..self.qpos + 7].copy_from_slice(&q);
    }
    pub fn pose(&self, data: &Data) -> math::Pose {
        robot::body_pose(data, self.body)
    }
    /// World linear velocity of the body origin.
    pub fn linvel(&self, data: &Data) -> V3 {
        data.qvel()[self.dof..self.dof + 3].try_into().unwrap()
    }
    /// Angular velocity (its norm is frame-independent).
    pub fn angvel(&self, data: &Data) -> V3 {
        data.qvel()[self.dof + 3..self.dof + 6].try_into().unwrap()
    }
    /// `check_actor_static` with ManiSkill2's default thresholds.
    pub fn is_static(&self, data: &Data, lin: f64, ang: f64) -> bool {
        math::norm(self.linvel(data)) <= lin && math::norm(self.angvel(data)) <= ang
    }
}

/// MJCF of a dynamic box with a free joint named `<name>_free`.
pub fn free_box_xml(name: &str, half: V3, rgba: [f64; 4], density: f64) -> String {
    format!(
        r#"<body name="{name}" pos="0 0 {z}"><freejoint name="{name}_free"/><geom name="{name}" class="object" type="box" size="{} {} {}" rgba="{} {} {} {}" density="{density}"/></body>
"#,
        half[0],
        half[1],
        half[2],
        rgba[0],
        rgba[1],
        rgba[2],
        rgba[3],
        z = half[2],
    )
}
