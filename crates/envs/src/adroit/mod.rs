//! Adroit hand tasks (Gymnasium-Robotics 1.2.3, ids `AdroitHand*-v1`), step for step equal to
//! the reference.
//!
//! [`AdroitEnv`] supplies what the four tasks share (Gymnasium's `MujocoEnv` plus the code
//! every `adroit_*.py` repeats):
//!
//! * the model file with the wheel's `adroit_assets.xml` inlined minus `<option apirate>`, an
//!   attribute MuJoCo 3 rejects and that never affected simulation (upstream dropped it too);
//! * the actuator gain overrides (wrist gain 10, finger gain 1, matching bias terms), applied
//!   by every task, not only hammer; 1.2.3's XML already holds these values, so they only
//!   guard against asset versions that differ;
//! * actions clipped to [−1, 1] and mapped to `act_mean + a·act_rng` of the control ranges;
//! * `do_simulation`: `frame_skip` (5) `mj_step` calls, no forward pass after them, so sites
//!   and bodies in the observation lag the joint positions by one physics step, as upstream;
//! * reset: `mj_resetData`, the task's randomisation of model fields, `qpos0`/zero velocity,
//!   `mj_forward`; the reset observation carries no reward;
//! * 200-step episodes ending in truncation, never termination; `success` every step.
//!
//! Reset randomises *model* fields (`body_pos`, `body_quat`, `site_pos`). A model shared across
//! threads must not change, and none of these edits has an exact equivalent in `mjData` (the
//! hammer board and the door frame have no joints), so every environment compiles and owns
//! its model (moving to a private copy if someone else holds it); its renderer draws from a
//! copy that differs only in those poses.
//!
//! Rewards: `-v1` is the reference's (the paper's numbers), whose hand-to-object term
//! `+0.1·|palm − x|` has the wrong sign in hammer, relocate and door; `-v2` is upstream's fix
//! (Gymnasium-Robotics PR #220, `−0.1·|palm − x|`; pen is unaffected and equals v1);
//! `-sparse` is the reference's `AdroitHand*Sparse-v1`: 10 on success, −0.1 otherwise.

pub mod door;
pub mod hammer;
pub mod pen;
pub mod relocate;

use std::sync::Arc;

use rand_distr::{Distribution, Uniform};
use s2v_sim::{AssetSource, Data, Model, ObjKind, SimError};

use crate::registry::TaskEntry;
use crate::rng::task_rng;
use crate::{
    validate_action, CameraInfo, Env, EnvError, ImageSpec, Observation, PhysicsState, PixelConfig,
    PixelRenderer, Pixels, TaskRng, TaskSpec, TimeStep,
};

/// Agent steps per episode (the reference registers `max_episode_steps=200`).
pub const EPISODE_LEN: usize = 200;
/// Physics steps per agent step (`frame_skip`).
pub const FRAME_SKIP: usize = 5;

/// Which reward the environment returns; success is the same for all three.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RewardVersion {
    /// The reference's dense reward, sign bug included (the paper's setting).
    DenseV1,
    /// Upstream's corrected dense reward.
    DenseV2,
    /// 10 on success, −0.1 otherwise.
    Sparse,
}

/// The per-task part of an Adroit environment (one `adroit_<task>.py`).
pub trait AdroitTask: Send + 'static {
    /// `hammer`, `pen`, `relocate` or `door`.
    fn name(&self) -> &'static str;
    /// Looks up ids once the model is compiled.
    fn bind(&mut self, model: &Model) -> Result<(), SimError>;
    /// `reset_model`'s randomisation of model fields.
    fn randomize(&mut self, model: &mut Model, rng: &mut TaskRng);
    /// Runs after the reset state is set and forwarded (pen measures its pen lengths here).
    fn after_reset(&mut self, _data: &Data) {}
    /// The randomised model fields, named as in the reference's `set_env_state`.
    fn task_state(&self, model: &Model) -> serde_json::Value;
    /// Writes fields produced by [`AdroitTask::task_state`] back into the model.
    fn set_task_state(
        &mut self,
        model: &mut Model,
        state: &serde_json::Value,
    ) -> Result<(), String>;
    /// Appends the observation in the reference's `_get_obs` order.
    fn observation(&self, data: &Data, out: &mut Vec<f64>);
    /// Dense reward (`DenseV1` or `DenseV2`) and success of the current state.
    fn dense_reward(&self, data: &Data, version: RewardVersion) -> (f64, bool);
}

fn entry<T: AdroitTask>(
    task: T,
    id: &str,
    version: RewardVersion,
    pixels: Option<PixelConfig>,
) -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(AdroitEnv::new(task, id, version, pixels)?))
}

macro_rules! adroit_entries {
    ($($task:literal => $ctor:expr),* $(,)?) => {
        vec![$(
            TaskEntry {
                id: concat!("adroit/", $task, "-v1"),
                aliases: &[concat!("adroit/", $task)],
                build: |id, p| entry($ctor, id, RewardVersion::DenseV1, p),
                suite: crate::Suite::Adroit,
                name: $task,
                mobile: false,
                with_options: None,
            },
            TaskEntry {
                id: concat!("adroit/", $task, "-v2"),
                aliases: &[],
                build: |id, p| entry($ctor, id, RewardVersion::DenseV2, p),
                suite: crate::Suite::Adroit,
                name: $task,
                mobile: false,
                with_options: None,
            },
            TaskEntry {
                id: concat!("adroit/", $task, "-sparse"),
                aliases: &[],
                build: |id, p| entry($ctor, id, RewardVersion::Sparse, p),
                suite: crate::Suite::Adroit,
                name: $task,
                mobile: false,
                with_options: None,
            },
        )*]
    };
}

/// The Adroit tasks, this suite's one table: `adroit/<task>-v1` (alias `adroit/<task>`), `-v2`
/// and `-sparse`.
pub fn tasks() -> Vec<TaskEntry> {
    adroit_entries! {
        "hammer" => hammer::Hammer::default(),
        "pen" => pen::Pen::default(),
        "relocate" => relocate::Relocate::default(),
        "door" => door::Door::default(),
    }
}

/// Compiles `adroit_<task>.xml` from the wheel's assets as the reference loads it.
pub fn load_model(task: &str) -> Result<Model, SimError> {
    let file = AssetSource::GymnasiumRobotics.path(format!("adroit_hand/adroit_{task}.xml"))?;
    let assets = AssetSource::GymnasiumRobotics.path("adroit_hand/adroit_assets.xml")?;
    let read = |path: &std::path::Path| {
        std::fs::read_to_string(path).map_err(|e| SimError::ModelLoad {
            source_name: path.display().to_string(),
            message: e.to_string(),
        })
    };
    let main = read(&file)?;
    let included = read(&assets)?;
    let inner = included
        .split_once("<mujocoinclude>")
        .and_then(|(_, rest)| rest.rsplit_once("</mujocoinclude>"))
        .map(|(inner, _)| inner)
        .ok_or_else(|| SimError::ModelLoad {
            source_name: assets.display().to_string(),
            message: "no <mujocoinclude> element".into(),
        })?;
    let inner = remove_attribute(inner, "apirate");
    let include = "<include file='adroit_assets.xml'/>";
    if !main.contains(include) {
        return Err(SimError::ModelLoad {
            source_name: file.display().to_string(),
            message: format!("expected {include}"),
        });
    }
    let xml = main.replacen(include, &inner, 1);
    // A name beside the real file, so includes and mesh folders resolve the same way.
    Model::from_xml_string(&xml, file.with_file_name(format!("s2v_adroit_{task}.xml")))
}

/// Drops every `name="..."` (or single-quoted) attribute from MJCF text.
fn remove_attribute(xml: &str, name: &str) -> String {
    let mut out = String::with_capacity(xml.len());
    let mut rest = xml;
    let key = format!(" {name}=");
    while let Some(at) = rest.find(&key) {
        out.push_str(&rest[..at]);
        let value = &rest[at + key.len()..];
        let Some(quote) = value.chars().next().filter(|c| *c == '"' || *c == '\'') else {
            out.push_str(&key);
            rest = value;
            continue;
        };
        match value[1..].find(quote) {
            Some(end) => rest = &value[end + 2..],
            None => {
                rest = value;
                out.push_str(&key);
            }
        }
    }
    out.push_str(rest);
    out
}

/// Every task's `__init__`: wrist actuators get gain 10, finger actuators gain 1 (position
/// servos: gain k, bias −k).
fn override_actuator_gains(model: &mut Model) -> Result<(), SimError> {
    let span = |model: &Model,
                first: &str,
                last: &str|
     -> Result<std::ops::RangeInclusive<usize>, SimError> {
        Ok(model.require_id(ObjKind::Actuator, first)?
            ..=model.require_id(ObjKind::Actuator, last)?)
    };
    let wrist = span(model, "A_WRJ1", "A_WRJ0")?;
    let fingers = span(model, "A_FFJ3", "A_THJ0")?;
    for (range, gain) in [(wrist, 10.0), (fingers, 1.0)] {
        for i in range {
            model.actuator_gainprm_mut()[10 * i..10 * i + 3].copy_from_slice(&[gain, 0.0, 0.0]);
            model.actuator_biasprm_mut()[10 * i..10 * i + 3].copy_from_slice(&[0.0, -gain, 0.0]);
        }
    }
    Ok(())
}

/// The environment's own model for reset edits. If someone holds it (a benchmark building
/// its own `Data` from [`Env::physics`]), the env moves to a private copy first, so their
/// model never changes under them. The fresh data is in `mj_resetData`'s state.
fn sole_model(data: &mut Data) -> &mut Model {
    if data.model_mut().is_none() {
        *data = Data::new(Arc::new(data.model().try_clone()));
    }
    data.model_mut()
        .expect("a freshly copied model has one owner")
}

/// An Adroit task with Gymnasium's `MujocoEnv` semantics.
pub struct AdroitEnv<T: AdroitTask> {
    task: T,
    version: RewardVersion,
    spec: TaskSpec,
    /// Sole owner of its model (see the module notes).
    data: Data,
    init_qpos: Vec<f64>,
    init_qvel: Vec<f64>,
    act_mean: Vec<f64>,
    act_rng: Vec<f64>,
    steps: usize,
    needs_reset: bool,
    pixels: Option<PixelRenderer>,
    obs_buf: Vec<f64>,
}

impl<T: AdroitTask> AdroitEnv<T> {
    /// `id` is the registered id the spec carries (the registry passes it).
    pub fn new(
        mut task: T,
        id: &str,
        version: RewardVersion,
        pixels: Option<PixelConfig>,
    ) -> Result<Self, EnvError> {
        let sim = |e: SimError| EnvError::sim(id, e);
        let mut model = load_model(task.name()).map_err(sim)?;
        override_actuator_gains(&mut model).map_err(sim)?;
        task.bind(&model).map_err(sim)?;
        let nu = model.nu();
        let range = model.actuator_ctrlrange();
        let act_mean = (0..nu)
            .map(|i| (range[2 * i] + range[2 * i + 1]) / 2.0)
            .collect();
        let act_rng = (0..nu)
            .map(|i| 0.5 * (range[2 * i + 1] - range[2 * i]))
            .collect();
        let cameras = (0..model.ncam())
            .map(|i| CameraInfo {
                name: model.name_of(ObjKind::Camera, i),
                index: i,
            })
            .collect::<Vec<_>>();
        let render_model = Arc::new(model.try_clone());
        let mut data = Data::new(Arc::new(model));
        let init_qpos = data.qpos().to_vec();
        let init_qvel = data.qvel().to_vec();
        data.forward();
        task.after_reset(&data);
        let mut obs_buf = Vec::new();
        task.observation(&data, &mut obs_buf);
        let control_timestep = data.model().timestep() * FRAME_SKIP as f64;
        let spec = TaskSpec {
            id: id.to_string(),
            state_dim: obs_buf.len(),
            action_dim: nu,
            action_low: vec![-1.0; nu],
            action_high: vec![1.0; nu],
            episode_len: EPISODE_LEN,
            control_timestep,
            substeps: FRAME_SKIP,
            cameras,
            default_image: ImageSpec {
                width: 128,
                height: 128,
                cameras: vec!["fixed".into()],
                depth: false,
                frame_stack: 1,
                action_repeat: 1,
            },
            reports_success: true,
            visual_state_dim: 0,
            description: format!(
                "Adroit {} ({} reward; gymnasium-robotics 1.2.3 AdroitHand*-v1)",
                task.name(),
                match version {
                    RewardVersion::DenseV1 => "dense v1",
                    RewardVersion::DenseV2 if task.name() == "pen" => "dense v2, same as v1",
                    RewardVersion::DenseV2 => "dense v2, sign-fixed",
                    RewardVersion::Sparse => "sparse",
                }
            ),
        };
        let pixels = pixels
            .map(|cfg| PixelRenderer::new(&spec, render_model, cfg))
            .transpose()?;
        Ok(Self {
            task,
            version,
            spec,
            data,
            init_qpos,
            init_qvel,
            act_mean,
            act_rng,
            steps: 0,
            needs_reset: true,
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
    pub fn reward_version(&self) -> RewardVersion {
        self.version
    }

    /// Starts an episode from a given state, as the reference's
    /// `reset(options={"initial_state_dict": ...})`: the model fields of `task_state` (as
    /// [`Env::task_state`] reports them), then qpos/qvel and a forward pass. Alignment tests
    /// replay reference episodes from here.
    pub fn reset_to(
        &mut self,
        qpos: &[f64],
        qvel: &[f64],
        task_state: &serde_json::Value,
    ) -> Result<Observation, EnvError> {
        let (nq, nv) = (self.data.model().nq(), self.data.model().nv());
        let bad = |reason: String| EnvError::BadOption {
            task: self.spec.id.clone(),
            reason,
        };
        if qpos.len() != nq || qvel.len() != nv {
            return Err(bad(format!(
                "state has {} qpos and {} qvel entries, the model has {nq} and {nv}",
                qpos.len(),
                qvel.len()
            )));
        }
        self.data.reset();
        let result = self
            .task
            .set_task_state(sole_model(&mut self.data), task_state);
        result.map_err(|e| EnvError::BadOption {
            task: self.spec.id.clone(),
            reason: format!("task state: {e}"),
        })?;
        self.set_state(qpos, qvel);
        Ok(self.observe(None))
    }

    /// `MujocoEnv.set_state`: qpos, qvel, then `mj_forward`.
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) {
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.task.after_reset(&self.data);
        self.steps = 0;
        self.needs_reset = false;
    }

    fn observe(&mut self, pixels: Option<Pixels>) -> Observation {
        self.obs_buf.clear();
        self.task.observation(&self.data, &mut self.obs_buf);
        Observation {
            state: self.obs_buf.clone(),
            pixels,
        }
    }
}

impl<T: AdroitTask> Env for AdroitEnv<T> {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        let mut rng = task_rng(seed);
        self.data.reset();
        self.task.randomize(sole_model(&mut self.data), &mut rng);
        let (qpos, qvel) = (self.init_qpos.clone(), self.init_qvel.clone());
        self.set_state(&qpos, &qvel);
        let pixels = self.render()?;
        // The reference reports no success at reset; the state's own flag is the honest value.
        let (_, success) = self.task.dense_reward(&self.data, RewardVersion::DenseV1);
        Ok(TimeStep {
            obs: self.observe(pixels),
            success: Some(success),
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
        let ctrl = self.data.ctrl_mut();
        for (i, (c, &a)) in ctrl.iter_mut().zip(action).enumerate() {
            *c = self.act_mean[i] + a.clamp(-1.0, 1.0) * self.act_rng[i];
        }
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
        let (dense, success) = match self.version {
            RewardVersion::Sparse => self.task.dense_reward(&self.data, RewardVersion::DenseV1),
            v => self.task.dense_reward(&self.data, v),
        };
        let reward = match self.version {
            RewardVersion::Sparse => {
                if success {
                    10.0
                } else {
                    -0.1
                }
            }
            _ => dense,
        };
        self.steps += 1;
        let truncated = self.steps >= EPISODE_LEN;
        self.needs_reset = truncated;
        Ok(TimeStep {
            obs: self.observe(None),
            reward,
            terminated: false,
            truncated,
            success: Some(success),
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
        self.task.task_state(self.data.model())
    }

    fn physics(&self) -> Option<&Data> {
        Some(&self.data)
    }
}

/// Shared helpers for the task files.
pub(crate) mod util {
    use super::*;

    pub fn uniform(rng: &mut TaskRng, low: f64, high: f64) -> f64 {
        Uniform::new(low, high).sample(rng)
    }

    pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }

    /// `np.linalg.norm` of a 3-vector.
    pub fn norm(v: [f64; 3]) -> f64 {
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }

    /// `np.linalg.norm` of a vector.
    pub fn norm_n(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    pub fn site_pos(data: &Data, site: usize) -> [f64; 3] {
        data.site_xpos()[3 * site..3 * site + 3].try_into().unwrap()
    }

    /// Reads `key` of a task-state object as `N` numbers.
    pub fn read_array<const N: usize>(
        state: &serde_json::Value,
        key: &str,
    ) -> Result<[f64; N], String> {
        let values = state
            .get(key)
            .and_then(|v| v.as_array())
            .ok_or_else(|| format!("missing array '{key}'"))?;
        if values.len() != N {
            return Err(format!(
                "'{key}' has {} numbers, expected {N}",
                values.len()
            ));
        }
        let mut out = [0.0; N];
        for (o, v) in out.iter_mut().zip(values) {
            *o = v
                .as_f64()
                .ok_or_else(|| format!("'{key}' holds a non-number"))?;
        }
        Ok(out)
    }

    /// `gymnasium_robotics.utils.rotations.quat2euler` (via its `quat2mat` and `mat2euler`).
    pub fn quat2euler(q: [f64; 4]) -> [f64; 3] {
        let [w, x, y, z] = q;
        let nq = w * w + x * x + y * y + z * z;
        let m = if nq > f64::EPSILON {
            let s = 2.0 / nq;
            let (xs, ys, zs) = (x * s, y * s, z * s);
            let (wx, wy, wz) = (w * xs, w * ys, w * zs);
            let (xx, xy, xz) = (x * xs, x * ys, x * zs);
            let (yy, yz, zz) = (y * ys, y * zs, z * zs);
            [
                [1.0 - (yy + zz), xy - wz, xz + wy],
                [xy + wz, 1.0 - (xx + zz), yz - wx],
                [xz - wy, yz + wx, 1.0 - (xx + yy)],
            ]
        } else {
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        };
        let cy = (m[2][2] * m[2][2] + m[1][2] * m[1][2]).sqrt();
        if cy > 4.0 * f64::EPSILON {
            [
                -m[1][2].atan2(m[2][2]),
                -(-m[0][2]).atan2(cy),
                -m[0][1].atan2(m[0][0]),
            ]
        } else {
            [0.0, -(-m[0][2]).atan2(cy), -(-m[1][0]).atan2(m[1][1])]
        }
    }

    /// `gymnasium_robotics.utils.rotations.euler2quat`.
    pub fn euler2quat(e: [f64; 3]) -> [f64; 4] {
        let (ai, aj, ak) = (e[2] / 2.0, -e[1] / 2.0, e[0] / 2.0);
        let (si, sj, sk) = (ai.sin(), aj.sin(), ak.sin());
        let (ci, cj, ck) = (ai.cos(), aj.cos(), ak.cos());
        let (cc, cs) = (ci * ck, ci * sk);
        let (sc, ss) = (si * ck, si * sk);
        [
            cj * cc + sj * ss,
            cj * cs - sj * sc,
            -(cj * ss + sj * cc),
            cj * sc - sj * cs,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::remove_attribute;

    #[test]
    fn removes_the_attribute_in_either_quote_style_and_keeps_the_rest() {
        assert_eq!(
            remove_attribute(r#"<option apirate="200" iterations="20"/>"#, "apirate"),
            r#"<option iterations="20"/>"#
        );
        assert_eq!(
            remove_attribute("<option apirate='5'/><x apirate='6' a='1'/>", "apirate"),
            "<option/><x a='1'/>"
        );
        assert_eq!(
            remove_attribute(r#"<option xapirate="1"/>"#, "apirate"),
            r#"<option xapirate="1"/>"#
        );
    }
}
