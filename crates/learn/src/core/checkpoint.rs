//! One checkpoint format for every trainer: tensors in a safetensors file plus a JSON sidecar
//! that says what they are ([`Sidecar`], whose [`CheckpointKind`] names the kind of policy).
//!
//! A run's `checkpoints/` folder holds `ckpt-<steps>.safetensors` (all training tensors, each
//! agent naming its own), optionally `replay-<steps>.safetensors`, the sidecar
//! `ckpt-<steps>.json`, and `latest.json` (a copy of the newest sidecar). Each file is written
//! to a temporary name and renamed; the sidecar goes last, so a sidecar only ever names
//! complete files. The sidecar's file names are plain names inside its own folder; anything
//! else is refused. Loading checks every tensor's shape and that float tensors are finite.
//!
//! Sidecars written before this format (`s2v-sac-checkpoint` v1 and `s2v-visual-policy` v1)
//! still load as policies (for `eval` and as teachers); resuming such a run is refused.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::config::PixelEnvConfig;
use crate::fsutil::atomic_write_with;
use crate::nets::visual::VisualPolicyConfig;
use crate::nets::NetworkConfig;
use crate::record::{Method, MethodInfo, METHODS};
use s2v_envs::TaskSpec;

pub const FORMAT: &str = "s2v-checkpoint";
pub const FORMAT_VERSION: u32 = 2;
const LEGACY_SAC: &str = "s2v-sac-checkpoint";
const LEGACY_VISUAL: &str = "s2v-visual-policy";

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("no checkpoint at {0} (expected a .json sidecar, a .safetensors file with one beside it, or a run directory)")]
    NotFound(String),
    #[error("checkpoint {path} is corrupt or unreadable: {reason}")]
    Corrupt { path: String, reason: String },
    #[error("checkpoint {path} does not fit: {reason}")]
    Mismatch { path: String, reason: String },
    #[error("checkpoint {path} is {found}, not {wanted}")]
    WrongKind {
        path: String,
        found: String,
        wanted: String,
    },
    #[error("writing checkpoint {path}: {reason}")]
    Write { path: String, reason: String },
}

/// What a checkpoint's policy is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckpointKind {
    /// Stage 1: a state SAC agent (its actor is a teacher).
    SacTeacher,
    /// Stage 1: a state PPO agent (its mean action, normalisation applied, is a teacher).
    PpoTeacher,
    /// Stage 2: a DAgger student (a visual policy).
    DaggerStudent,
    /// The visual-RL baseline's actor (a visual policy) with its state critics.
    AacActor,
    /// DrQ-v2's actor (a visual policy) with its encoder and pixel critics.
    Drqv2Actor,
}

impl CheckpointKind {
    /// "a state SAC teacher", "an AAC actor (visual policy)", ... (the method table's).
    pub fn describe(self) -> &'static str {
        self.info().checkpoint_holds
    }
    pub fn method(self) -> Method {
        self.info().method
    }
    /// The method table's row of the method that writes this kind.
    fn info(self) -> &'static MethodInfo {
        METHODS
            .iter()
            .find(|m| m.checkpoint == self)
            .expect("every checkpoint kind has a row in METHODS")
    }
    pub fn is_state_policy(self) -> bool {
        self.method().is_teacher()
    }
}

/// How to rebuild the acting policy from the tensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum PolicySpec {
    /// SAC's tanh-Gaussian MLP on the state (tensors `actor.*`).
    StateSac { network: NetworkConfig },
    /// PPO's Gaussian MLP on the normalised state (its own parameters, as `ppo.rs` names them).
    StatePpo { params: serde_json::Value },
    /// An encoder + head on pixels (tensors `encoder.*`, `head.*`).
    Visual {
        pixels: PixelEnvConfig,
        policy: VisualPolicyConfig,
        /// Whether the head outputs mean and log-std (AAC) or the action (DAgger).
        gaussian: bool,
        /// Leading state entries the head reads beside the images (0: images only, as in
        /// checkpoints written before state input existed).
        #[serde(default)]
        state_inputs: usize,
    },
}

/// What a checkpoint holds, readable without loading any tensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    pub format: String,
    pub format_version: u32,
    pub kind: CheckpointKind,
    pub task_id: String,
    pub state_dim: usize,
    pub action_dim: usize,
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
    /// The agent action repeat the policy acts with (its control interval).
    pub action_repeat: usize,
    pub policy: PolicySpec,
    pub env_steps: u64,
    pub updates: u64,
    pub versions: serde_json::Value,
    /// Weights file: a plain file name in the sidecar's folder.
    pub weights: String,
    /// Replay buffer file (same folder), when saved.
    pub replay: Option<String>,
    /// Tensor names and shapes in `weights`, checked on load.
    pub tensors: Vec<(String, Vec<i64>)>,
    /// What the trainer needs to continue (resolved config, loop progress, algorithm state);
    /// `null` in checkpoints that cannot be resumed (converted older formats).
    pub training: serde_json::Value,
}

impl Sidecar {
    /// A sidecar for `kind` on `spec`; `write` fills in the file names and tensor list.
    pub fn new(
        kind: CheckpointKind,
        spec: &TaskSpec,
        action_repeat: usize,
        policy: PolicySpec,
    ) -> Self {
        Self {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            kind,
            task_id: spec.id.clone(),
            state_dim: spec.state_dim,
            action_dim: spec.action_dim,
            action_low: spec.action_low.clone(),
            action_high: spec.action_high.clone(),
            action_repeat,
            policy,
            env_steps: 0,
            updates: 0,
            versions: crate::runtime::VERSIONS.to_json(),
            weights: String::new(),
            replay: None,
            tensors: Vec::new(),
            training: serde_json::Value::Null,
        }
    }

    /// Refuses a checkpoint made for another task or with other dims or bounds.
    pub fn check_task(&self, spec: &TaskSpec, path: &Path) -> Result<(), CheckpointError> {
        let mismatch = |reason: String| CheckpointError::Mismatch {
            path: path.display().to_string(),
            reason,
        };
        if self.task_id != spec.id {
            return Err(mismatch(format!(
                "it was trained on task '{}', not '{}'",
                self.task_id, spec.id
            )));
        }
        if self.state_dim != spec.state_dim || self.action_dim != spec.action_dim {
            return Err(mismatch(format!(
                "checkpoint has state_dim {} / action_dim {}, task {} has {} / {}",
                self.state_dim, self.action_dim, spec.id, spec.state_dim, spec.action_dim
            )));
        }
        if self.action_low != spec.action_low || self.action_high != spec.action_high {
            return Err(mismatch(format!(
                "checkpoint action bounds {:?}..{:?} differ from task bounds {:?}..{:?}",
                self.action_low, self.action_high, spec.action_low, spec.action_high
            )));
        }
        Ok(())
    }
}

/// Finds the sidecar for a user-given path.
pub fn resolve(path: &Path) -> Result<PathBuf, CheckpointError> {
    let candidates = if path.is_dir() {
        vec![
            path.join("latest.json"),
            path.join("checkpoints/latest.json"),
        ]
    } else if path.extension().is_some_and(|e| e == "safetensors") {
        vec![path.with_extension("json")]
    } else {
        vec![path.to_path_buf()]
    };
    candidates
        .into_iter()
        .find(|p| p.is_file())
        .ok_or_else(|| CheckpointError::NotFound(path.display().to_string()))
}

/// Reads a sidecar (converting the older formats).
pub fn read_sidecar(path: &Path) -> Result<Sidecar, CheckpointError> {
    let corrupt = |reason: String| CheckpointError::Corrupt {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| corrupt(e.to_string()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| corrupt(format!("sidecar JSON: {e}")))?;
    let format = value["format"].as_str().unwrap_or_default().to_string();
    let version = value["format_version"].as_u64().unwrap_or(0);
    let sidecar = match (format.as_str(), version) {
        (FORMAT, v) if v == FORMAT_VERSION as u64 => {
            serde_json::from_value(value).map_err(|e| corrupt(format!("sidecar: {e}")))?
        }
        (LEGACY_SAC, 1) | (LEGACY_VISUAL, 1) => {
            legacy_sidecar(&value, &format).map_err(|e| corrupt(format!("{format} v1: {e}")))?
        }
        _ => {
            return Err(corrupt(format!(
                "format '{format}' v{version}, expected '{FORMAT}' v{FORMAT_VERSION}"
            )))
        }
    };
    for name in std::iter::once(&sidecar.weights).chain(sidecar.replay.as_ref()) {
        if !is_plain_file_name(name) {
            return Err(corrupt(format!(
                "it names the file '{name}', which is not a plain file name in its own folder"
            )));
        }
    }
    Ok(sidecar)
}

fn is_plain_file_name(name: &str) -> bool {
    !name.is_empty()
        && name != "."
        && name != ".."
        && !name.contains('/')
        && !name.contains('\\')
        && !name.contains('\0')
}

/// The v1 sidecars of the SAC and visual trainers, as a policy-only [`Sidecar`].
fn legacy_sidecar(v: &serde_json::Value, format: &str) -> Result<Sidecar, String> {
    #[derive(Deserialize)]
    struct Common {
        task_id: String,
        state_dim: usize,
        action_dim: usize,
        action_low: Vec<f64>,
        action_high: Vec<f64>,
        env_steps: u64,
        updates: u64,
        versions: serde_json::Value,
        weights: String,
        tensors: Vec<(String, Vec<i64>)>,
    }
    let c: Common = serde_json::from_value(v.clone()).map_err(|e| e.to_string())?;
    let (kind, policy, action_repeat) = if format == LEGACY_SAC {
        let network: NetworkConfig =
            serde_json::from_value(v["network"].clone()).map_err(|e| format!("network: {e}"))?;
        let repeat = v["training"]["config"]["env"]["action_repeat"]
            .as_u64()
            .ok_or("training.config.env.action_repeat is missing")?;
        (
            CheckpointKind::SacTeacher,
            PolicySpec::StateSac { network },
            repeat as usize,
        )
    } else {
        let kind = match v["kind"].as_str() {
            Some("dagger_student") => CheckpointKind::DaggerStudent,
            Some("aac_actor") => CheckpointKind::AacActor,
            other => return Err(format!("unknown kind {other:?}")),
        };
        let pixels: PixelEnvConfig =
            serde_json::from_value(v["pixels"].clone()).map_err(|e| format!("pixels: {e}"))?;
        let policy: VisualPolicyConfig =
            serde_json::from_value(v["policy"].clone()).map_err(|e| format!("policy: {e}"))?;
        let gaussian = v["gaussian"].as_bool().ok_or("gaussian is missing")?;
        let repeat = pixels.action_repeat;
        (
            kind,
            PolicySpec::Visual {
                pixels,
                policy,
                gaussian,
                state_inputs: 0,
            },
            repeat,
        )
    };
    Ok(Sidecar {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        kind,
        task_id: c.task_id,
        state_dim: c.state_dim,
        action_dim: c.action_dim,
        action_low: c.action_low,
        action_high: c.action_high,
        action_repeat,
        policy,
        env_steps: c.env_steps,
        updates: c.updates,
        versions: c.versions,
        weights: c.weights,
        replay: None,
        tensors: c.tensors,
        training: serde_json::Value::Null,
    })
}

/// Tensors of a checkpoint, checked against the sidecar's list.
pub struct Loaded {
    pub sidecar: Sidecar,
    pub sidecar_path: PathBuf,
    tensors: Vec<(String, Tensor)>,
}

impl Loaded {
    pub fn open(path: &Path) -> Result<Self, CheckpointError> {
        let sidecar_path = resolve(path)?;
        let sidecar = read_sidecar(&sidecar_path)?;
        let dir = sidecar_path.parent().unwrap_or(Path::new("."));
        let weights = dir.join(&sidecar.weights);
        let tensors = read_tensors(&weights)?;
        let corrupt = |reason: String| CheckpointError::Corrupt {
            path: weights.display().to_string(),
            reason,
        };
        for (name, shape) in &sidecar.tensors {
            match tensors.iter().find(|(n, _)| n == name) {
                None => return Err(corrupt(format!("tensor '{name}' is missing"))),
                Some((_, t)) if &t.size() != shape => {
                    return Err(corrupt(format!(
                        "tensor '{name}' has shape {:?}, the sidecar says {shape:?}",
                        t.size()
                    )))
                }
                _ => {}
            }
        }
        if let Some((_, t)) = tensors.iter().find(|(n, _)| n == "meta.env_steps") {
            let steps = t.int64_value(&[0]) as u64;
            if steps != sidecar.env_steps {
                return Err(corrupt(format!(
                    "weights are from env step {steps}, the sidecar says {}",
                    sidecar.env_steps
                )));
            }
        }
        Ok(Self {
            sidecar,
            sidecar_path,
            tensors,
        })
    }

    /// Tensors held in memory as if read from a checkpoint: a snapshot of a training policy
    /// (`eval.background`). `label` stands in for the sidecar's path in messages.
    pub fn in_memory(sidecar: Sidecar, label: PathBuf, tensors: Vec<(String, Tensor)>) -> Self {
        Self {
            sidecar,
            sidecar_path: label,
            tensors,
        }
    }

    /// Opens a checkpoint that must be one of `wanted` (what the caller needs, in words, for
    /// the message: "a state teacher").
    pub fn open_kind(
        path: &Path,
        wanted: &[CheckpointKind],
        wanted_words: &str,
    ) -> Result<Self, CheckpointError> {
        let sidecar_path = resolve(path)?;
        let sidecar = read_sidecar(&sidecar_path)?;
        if !wanted.contains(&sidecar.kind) {
            return Err(CheckpointError::WrongKind {
                path: sidecar_path.display().to_string(),
                found: sidecar.kind.describe().to_string(),
                wanted: wanted_words.to_string(),
            });
        }
        Self::open(&sidecar_path)
    }

    /// A tensor by name with the expected shape, or a message saying what is wrong.
    pub fn get(&self, name: &str, shape: &[i64]) -> Result<Tensor, String> {
        let (_, t) = self
            .tensors
            .iter()
            .find(|(n, _)| n == name)
            .ok_or_else(|| format!("tensor '{name}' is missing"))?;
        if t.size() != shape {
            return Err(format!(
                "tensor '{name}' has shape {:?}, expected {shape:?}",
                t.size()
            ));
        }
        Ok(t.shallow_clone())
    }

    /// Copies the checkpoint's tensor of each of `params`' names (same shape) into it, on
    /// the parameter's own device: the one weight-loading loop of every policy and resume.
    pub fn copy_into(&self, params: &crate::nets::Params) -> Result<(), CheckpointError> {
        for (name, t) in params.named() {
            let src = self.get(name, &t.size()).map_err(|r| self.corrupt(r))?;
            tch::no_grad(|| t.shallow_clone().copy_(&src.to_device(t.device())));
        }
        Ok(())
    }

    pub fn replay_tensors(&self) -> Result<Option<Vec<(String, Tensor)>>, CheckpointError> {
        let Some(file) = &self.sidecar.replay else {
            return Ok(None);
        };
        let dir = self.sidecar_path.parent().unwrap_or(Path::new("."));
        read_tensors(&dir.join(file)).map(Some)
    }

    pub fn corrupt(&self, reason: String) -> CheckpointError {
        CheckpointError::Corrupt {
            path: self.sidecar_path.display().to_string(),
            reason,
        }
    }
}

/// Reads a safetensors file, refusing NaN or infinite values (naming the tensor).
fn read_tensors(path: &Path) -> Result<Vec<(String, Tensor)>, CheckpointError> {
    let corrupt = |reason: String| CheckpointError::Corrupt {
        path: path.display().to_string(),
        reason,
    };
    if !path.is_file() {
        return Err(corrupt("the file is missing".into()));
    }
    let tensors = Tensor::read_safetensors(path).map_err(|e| corrupt(e.to_string()))?;
    for (name, t) in &tensors {
        if t.is_floating_point() && t.numel() > 0 {
            let finite = t.isfinite().all().int64_value(&[]) != 0;
            if !finite {
                return Err(corrupt(format!(
                    "tensor '{name}' holds NaN or infinite values"
                )));
            }
        }
    }
    Ok(tensors)
}

fn write_tensors(path: &Path, tensors: &[(String, Tensor)]) -> Result<(), CheckpointError> {
    let cpu: Vec<(String, Tensor)> = tensors
        .iter()
        .map(|(n, t)| (n.clone(), t.detach().to_device(Device::Cpu).contiguous()))
        .collect();
    atomic_write_with(path, |tmp| {
        Tensor::write_safetensors(&cpu, tmp).map_err(std::io::Error::other)
    })
    .map_err(|e| CheckpointError::Write {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// Writes a checkpoint into `dir` and makes it the latest; older step files are removed.
pub fn write(
    dir: &Path,
    mut sidecar: Sidecar,
    tensors: &[(String, Tensor)],
    replay: Option<&[(String, Tensor)]>,
) -> Result<PathBuf, CheckpointError> {
    let werr = |reason: String| CheckpointError::Write {
        path: dir.display().to_string(),
        reason,
    };
    std::fs::create_dir_all(dir).map_err(|e| werr(e.to_string()))?;
    let steps = sidecar.env_steps;
    let mut all: Vec<(String, Tensor)> = tensors
        .iter()
        .map(|(n, t)| (n.clone(), t.shallow_clone()))
        .collect();
    all.push(("meta.env_steps".into(), Tensor::from_slice(&[steps as i64])));
    sidecar.weights = format!("ckpt-{steps}.safetensors");
    sidecar.tensors = all.iter().map(|(n, t)| (n.clone(), t.size())).collect();
    write_tensors(&dir.join(&sidecar.weights), &all)?;
    sidecar.replay = match replay {
        Some(r) => {
            let name = format!("replay-{steps}.safetensors");
            write_tensors(&dir.join(&name), r)?;
            Some(name)
        }
        None => None,
    };
    let json = serde_json::to_vec_pretty(&sidecar).expect("serialisable");
    let step_sidecar = dir.join(format!("ckpt-{steps}.json"));
    crate::fsutil::atomic_write(&step_sidecar, &json).map_err(|e| werr(e.to_string()))?;
    crate::fsutil::atomic_write(&dir.join("latest.json"), &json)
        .map_err(|e| werr(e.to_string()))?;
    // Older step files are superseded; keep only the files the latest sidecar names.
    let keep = [
        sidecar.weights.clone(),
        format!("ckpt-{steps}.json"),
        sidecar.replay.clone().unwrap_or_default(),
        "latest.json".to_string(),
    ];
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let ours = name.starts_with("ckpt-") || name.starts_with("replay-");
            if ours && !keep.contains(&name) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    Ok(step_sidecar)
}
