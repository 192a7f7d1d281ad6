//! Checkpoints: tensors in a safetensors file plus a JSON sidecar that says what they are.
//!
//! A run's `checkpoints/` folder holds `ckpt-<steps>.safetensors` (all training tensors),
//! optionally `replay-<steps>.safetensors`, the sidecar `ckpt-<steps>.json`, and `latest.json`
//! (a copy of the newest sidecar). Each file is written to a temporary name and renamed; the
//! sidecar goes last, so a sidecar only ever names complete files.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::config::NetworkConfig;
use crate::fsutil::atomic_write_with;
use crate::nets::{init_rng, GaussianActor};
use s2v_envs::TaskSpec;

pub const FORMAT: &str = "s2v-sac-checkpoint";
pub const FORMAT_VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("no checkpoint at {0} (expected a .json sidecar, a .safetensors file with one beside it, or a run directory)")]
    NotFound(String),
    #[error("checkpoint {path} is corrupt or unreadable: {reason}")]
    Corrupt { path: String, reason: String },
    #[error("checkpoint {path} does not fit: {reason}")]
    Mismatch { path: String, reason: String },
    #[error("writing checkpoint {path}: {reason}")]
    Write { path: String, reason: String },
}

/// What a checkpoint holds, readable without loading any tensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sidecar {
    pub format: String,
    pub format_version: u32,
    pub task_id: String,
    pub state_dim: usize,
    pub action_dim: usize,
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
    pub network: NetworkConfig,
    pub env_steps: u64,
    pub updates: u64,
    pub versions: serde_json::Value,
    /// Weights file, relative to the sidecar's folder.
    pub weights: String,
    /// Replay buffer file, when saved.
    pub replay: Option<String>,
    /// Tensor names and shapes in `weights`, checked on load.
    pub tensors: Vec<(String, Vec<i64>)>,
    /// Whatever the trainer needs to continue (config, counters, RNG positions, timers).
    pub training: serde_json::Value,
}

impl Sidecar {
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

pub fn read_sidecar(path: &Path) -> Result<Sidecar, CheckpointError> {
    let corrupt = |reason: String| CheckpointError::Corrupt {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| corrupt(e.to_string()))?;
    let sidecar: Sidecar =
        serde_json::from_str(&text).map_err(|e| corrupt(format!("sidecar JSON: {e}")))?;
    if sidecar.format != FORMAT || sidecar.format_version != FORMAT_VERSION {
        return Err(corrupt(format!(
            "format '{}' v{}, expected '{FORMAT}' v{FORMAT_VERSION}",
            sidecar.format, sidecar.format_version
        )));
    }
    Ok(sidecar)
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
        let corrupt = |reason: String| CheckpointError::Corrupt {
            path: weights.display().to_string(),
            reason,
        };
        if !weights.is_file() {
            return Err(corrupt("weights file is missing".into()));
        }
        let tensors = Tensor::read_safetensors(&weights).map_err(|e| corrupt(e.to_string()))?;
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

    pub fn replay_tensors(&self) -> Result<Option<Vec<(String, Tensor)>>, CheckpointError> {
        let Some(file) = &self.sidecar.replay else {
            return Ok(None);
        };
        let dir = self.sidecar_path.parent().unwrap_or(Path::new("."));
        let path = dir.join(file);
        Tensor::read_safetensors(&path)
            .map(Some)
            .map_err(|e| CheckpointError::Corrupt {
                path: path.display().to_string(),
                reason: e.to_string(),
            })
    }

    pub fn corrupt(&self, reason: String) -> CheckpointError {
        CheckpointError::Corrupt {
            path: self.sidecar_path.display().to_string(),
            reason,
        }
    }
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

/// A trained policy, ready to act: what `s2v eval` and a DAgger teacher load.
pub struct PolicyCheckpoint {
    pub sidecar: Sidecar,
    pub path: PathBuf,
    pub actor: GaussianActor,
    pub device: Device,
}

impl PolicyCheckpoint {
    pub fn load(path: &Path, device: Device) -> Result<Self, CheckpointError> {
        let loaded = Loaded::open(path)?;
        let s = &loaded.sidecar;
        if s.action_low.len() != s.action_dim || s.action_high.len() != s.action_dim {
            return Err(loaded.corrupt("action bounds do not match action_dim".into()));
        }
        let mut rng = init_rng(0, "actor");
        let actor = GaussianActor::new(
            s.state_dim,
            &s.action_low,
            &s.action_high,
            &s.network.actor,
            (s.network.log_std_min, s.network.log_std_max),
            &mut rng,
            device,
        );
        for (name, t) in actor.params.named() {
            let src = loaded.get(name, &t.size()).map_err(|r| loaded.corrupt(r))?;
            tch::no_grad(|| t.shallow_clone().copy_(&src));
        }
        Ok(Self {
            sidecar: loaded.sidecar.clone(),
            path: loaded.sidecar_path.clone(),
            actor,
            device,
        })
    }

    /// Deterministic actions (tanh of the mean) for `[n, state_dim]` states.
    pub fn act(&self, states: &Tensor) -> Tensor {
        tch::no_grad(|| self.actor.deterministic(&states.to_device(self.device)))
    }

    pub fn check_task(&self, spec: &TaskSpec) -> Result<(), CheckpointError> {
        self.sidecar.check_task(spec, &self.path)
    }
}
