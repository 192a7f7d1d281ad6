//! What the visual learners (DAgger student, AAC actor) share: the pixel environment they
//! see, batching pixels into network inputs, evaluating a pixel policy, and the checkpoint of
//! a visual policy that `s2v eval` can load.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use s2v_envs::{BatchStep, EnvFactory, EnvOptions, PixelConfig, Pixels, TaskSpec};
use s2v_sim::VisualPreset;

use crate::checkpoint::CheckpointError;
use crate::encoders::{pixels_to_input, Encoder, EncoderKind};
use crate::image_replay::{
    available_memory_bytes, FrameShape, ImageReplay, ImageReplayConfig, ImageReplayError,
};
use crate::nets::{init_rng, Mlp, MlpConfig, Params};

/// The images a visual learner sees. Defaults come from the task's image spec.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PixelEnvConfig {
    pub width: usize,
    pub height: usize,
    /// Camera names; empty = the task's defaults.
    #[serde(default)]
    pub cameras: Vec<String>,
    pub depth: bool,
    pub frame_stack: usize,
    pub action_repeat: usize,
    pub preset: VisualPreset,
}

impl PixelEnvConfig {
    /// The paper's setting for the task (its default image, stack and action repeat).
    pub fn for_task(spec: &TaskSpec) -> Self {
        let img = &spec.default_image;
        Self {
            width: img.width,
            height: img.height,
            cameras: img.cameras.clone(),
            depth: img.depth,
            frame_stack: img.frame_stack.max(1),
            action_repeat: img.action_repeat.max(1),
            preset: VisualPreset::Fast,
        }
    }

    pub fn env_options(&self) -> EnvOptions {
        EnvOptions {
            pixels: Some(PixelConfig {
                width: self.width,
                height: self.height,
                cameras: self.cameras.clone(),
                depth: self.depth,
                preset: self.preset,
            }),
            action_repeat: self.action_repeat,
            frame_stack: self.frame_stack,
        }
    }

    /// Builds pixel environments of `task`.
    pub fn factory(&self, task: &str) -> EnvFactory {
        let (task, options) = (task.to_string(), self.env_options());
        Arc::new(move |_| s2v_envs::make_with(&task, &options))
    }

    /// Cameras actually used (the task's defaults when none are configured).
    pub fn camera_count(&self, spec: &TaskSpec) -> usize {
        if self.cameras.is_empty() {
            spec.default_image.cameras.len().max(1)
        } else {
            self.cameras.len()
        }
    }

    /// One unstacked frame as the replay stores it.
    pub fn frame_shape(&self, spec: &TaskSpec) -> FrameShape {
        let cams = self.camera_count(spec);
        FrameShape {
            rgb_channels: 3 * cams,
            depth_channels: if self.depth { cams } else { 0 },
            height: self.height,
            width: self.width,
        }
    }

    /// `(C, H, W)` of the network input (all stacked RGB channels, then depth).
    pub fn input_shape(&self, spec: &TaskSpec) -> (usize, usize, usize) {
        let f = self.frame_shape(spec);
        (
            (f.rgb_channels + f.depth_channels) * self.frame_stack,
            self.height,
            self.width,
        )
    }
}

/// The training environments of a visual learner (DAgger student or AAC).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisualEnvConfig {
    pub num_envs: usize,
    pub pixels: PixelEnvConfig,
}

impl VisualEnvConfig {
    pub fn validate(&self) -> Result<(), crate::config::ConfigError> {
        if self.num_envs == 0 || self.pixels.frame_stack == 0 || self.pixels.action_repeat == 0 {
            return Err(crate::config::ConfigError::Invalid(
                "env.num_envs, env.pixels.frame_stack and env.pixels.action_repeat must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// Sizes, announces and allocates the image replay for a pixel config (refusing, before any
/// allocation, a capacity that does not fit in memory).
pub fn open_image_replay(
    pix: &PixelEnvConfig,
    spec: &TaskSpec,
    capacity: usize,
    num_envs: usize,
) -> Result<ImageReplay, ImageReplayError> {
    let frame = pix.frame_shape(spec);
    let cfg = ImageReplayConfig {
        capacity,
        stack: pix.frame_stack,
        frame,
        state_dim: spec.state_dim,
        action_dim: spec.action_dim,
        num_envs,
        // `spec` is the wrapped env's: its episode length is already in agent steps.
        episode_len_hint: spec.episode_len.max(1),
    };
    eprintln!(
        "image replay: {:.3} GiB for {} transitions of {}x{}x{} frames (stack {})",
        cfg.required_bytes() as f64 / (1u64 << 30) as f64,
        capacity,
        frame.rgb_channels + frame.depth_channels,
        frame.height,
        frame.width,
        pix.frame_stack
    );
    ImageReplay::new(cfg, available_memory_bytes())
}

/// The replay stores RGB channels of all frames, then depth; a stacked env observation
/// interleaves them per frame only in that RGB and depth live in separate arrays, so the
/// network input is the same either way.
pub fn observations_to_input(pixels: &[Pixels], device: Device) -> Tensor {
    let (h, w) = (pixels[0].height, pixels[0].width);
    let rgb: Vec<u8> = pixels.iter().flat_map(|p| p.rgb.iter().copied()).collect();
    let depth: Vec<f32> = pixels
        .iter()
        .flat_map(|p| p.depth_m.iter().copied())
        .collect();
    pixels_to_input(&rgb, &depth, pixels.len(), h, w, device)
}

/// Encoder + MLP head with a tanh output scaled to the action bounds: the DAgger student,
/// and the deterministic evaluation policy stored for an AAC actor.
pub struct VisualPolicy {
    pub encoder: Encoder,
    pub head: Mlp,
    pub params: Params,
    scale: Tensor,
    offset: Tensor,
    /// Whether the head outputs mean and log-std (AAC's Gaussian actor) or the action.
    gaussian: bool,
    action_dim: i64,
}

/// What a visual policy is, enough to rebuild it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisualPolicyConfig {
    pub encoder: EncoderKind,
    pub head: MlpConfig,
}

impl VisualPolicy {
    pub fn new(
        cfg: &VisualPolicyConfig,
        input: (usize, usize, usize),
        low: &[f64],
        high: &[f64],
        gaussian: bool,
        seed: u64,
        device: Device,
    ) -> Result<Self, crate::encoders::EncoderShapeError> {
        let mut rng = init_rng(seed, "visual_policy");
        let mut params = Params::default();
        let encoder = Encoder::new(&mut params, cfg.encoder, input, &mut rng, device)?;
        let outputs = if gaussian { 2 * low.len() } else { low.len() };
        let head = Mlp::new(
            &mut params,
            "head",
            encoder.out_dim(),
            outputs,
            &cfg.head,
            &mut rng,
            device,
        );
        let scale: Vec<f32> = low
            .iter()
            .zip(high)
            .map(|(l, h)| ((h - l) / 2.0) as f32)
            .collect();
        let offset: Vec<f32> = low
            .iter()
            .zip(high)
            .map(|(l, h)| ((h + l) / 2.0) as f32)
            .collect();
        Ok(Self {
            encoder,
            head,
            params,
            scale: Tensor::from_slice(&scale).to_device(device),
            offset: Tensor::from_slice(&offset).to_device(device),
            gaussian,
            action_dim: low.len() as i64,
        })
    }

    /// Pre-squash head output: the action's pre-tanh value, or (mean, raw log-std).
    pub fn head_output(&self, x: &Tensor) -> Tensor {
        self.head.forward(&self.encoder.forward(x))
    }

    /// The deterministic action in the task's bounds (tanh of the mean for a Gaussian head).
    pub fn act(&self, x: &Tensor) -> Tensor {
        let out = self.head_output(x);
        let pre = if self.gaussian {
            out.narrow(-1, 0, self.action_dim)
        } else {
            out
        };
        self.squash(&pre.tanh())
    }

    pub fn squash(&self, y: &Tensor) -> Tensor {
        y * &self.scale + &self.offset
    }
}

pub const VISUAL_FORMAT: &str = "s2v-visual-policy";
pub const VISUAL_FORMAT_VERSION: u32 = 1;

/// Sidecar of a visual policy checkpoint (pixels in, actions out).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisualSidecar {
    pub format: String,
    pub format_version: u32,
    /// `dagger_student` or `aac_actor`.
    pub kind: String,
    pub task_id: String,
    pub state_dim: usize,
    pub action_dim: usize,
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
    pub pixels: PixelEnvConfig,
    pub policy: VisualPolicyConfig,
    pub gaussian: bool,
    pub env_steps: u64,
    pub updates: u64,
    pub versions: serde_json::Value,
    pub weights: String,
    pub tensors: Vec<(String, Vec<i64>)>,
    pub training: serde_json::Value,
}

/// Writes `<dir>/policy-<steps>.safetensors` + `.json` and `latest.json`, atomically, and
/// removes superseded step files.
pub fn write_visual_checkpoint(
    dir: &Path,
    mut sidecar: VisualSidecar,
    tensors: &[(String, Tensor)],
) -> Result<PathBuf, CheckpointError> {
    let werr = |reason: String| CheckpointError::Write {
        path: dir.display().to_string(),
        reason,
    };
    std::fs::create_dir_all(dir).map_err(|e| werr(e.to_string()))?;
    let steps = sidecar.env_steps;
    sidecar.weights = format!("policy-{steps}.safetensors");
    sidecar.tensors = tensors.iter().map(|(n, t)| (n.clone(), t.size())).collect();
    let cpu: Vec<(String, Tensor)> = tensors
        .iter()
        .map(|(n, t)| (n.clone(), t.detach().to_device(Device::Cpu).contiguous()))
        .collect();
    crate::fsutil::atomic_write_with(&dir.join(&sidecar.weights), |tmp| {
        Tensor::write_safetensors(&cpu, tmp).map_err(std::io::Error::other)
    })
    .map_err(|e| werr(e.to_string()))?;
    let json = serde_json::to_vec_pretty(&sidecar).expect("serialisable");
    let step_sidecar = dir.join(format!("policy-{steps}.json"));
    crate::fsutil::atomic_write(&step_sidecar, &json).map_err(|e| werr(e.to_string()))?;
    crate::fsutil::atomic_write(&dir.join("latest.json"), &json)
        .map_err(|e| werr(e.to_string()))?;
    let keep = [sidecar.weights.clone(), format!("policy-{steps}.json")];
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with("policy-") && !keep.contains(&name) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    Ok(step_sidecar)
}

/// A loaded visual policy, ready to act on pixel observations.
pub struct VisualCheckpoint {
    pub sidecar: VisualSidecar,
    pub path: PathBuf,
    pub policy: VisualPolicy,
    pub device: Device,
}

impl VisualCheckpoint {
    pub fn load(path: &Path, device: Device) -> Result<Self, CheckpointError> {
        let sidecar_path = crate::checkpoint::resolve(path)?;
        let corrupt = |reason: String| CheckpointError::Corrupt {
            path: sidecar_path.display().to_string(),
            reason,
        };
        let text = std::fs::read_to_string(&sidecar_path).map_err(|e| corrupt(e.to_string()))?;
        let sidecar: VisualSidecar =
            serde_json::from_str(&text).map_err(|e| corrupt(format!("sidecar JSON: {e}")))?;
        if sidecar.format != VISUAL_FORMAT || sidecar.format_version != VISUAL_FORMAT_VERSION {
            return Err(corrupt(format!(
                "format '{}' v{}, expected '{VISUAL_FORMAT}' v{VISUAL_FORMAT_VERSION}",
                sidecar.format, sidecar.format_version
            )));
        }
        let weights = sidecar_path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&sidecar.weights);
        let tensors = Tensor::read_safetensors(&weights).map_err(|e| CheckpointError::Corrupt {
            path: weights.display().to_string(),
            reason: e.to_string(),
        })?;
        let pixels = &sidecar.pixels;
        let cams = if pixels.cameras.is_empty() {
            1
        } else {
            pixels.cameras.len()
        };
        let per_frame = 3 * cams + if pixels.depth { cams } else { 0 };
        let input = (per_frame * pixels.frame_stack, pixels.height, pixels.width);
        let policy = VisualPolicy::new(
            &sidecar.policy,
            input,
            &sidecar.action_low,
            &sidecar.action_high,
            sidecar.gaussian,
            0,
            device,
        )
        .map_err(|e| corrupt(e.to_string()))?;
        for (name, t) in policy.params.named() {
            let (_, src) = tensors
                .iter()
                .find(|(n, _)| n == name)
                .ok_or_else(|| corrupt(format!("tensor '{name}' is missing")))?;
            if src.size() != t.size() {
                return Err(corrupt(format!(
                    "tensor '{name}' has shape {:?}, expected {:?}",
                    src.size(),
                    t.size()
                )));
            }
            tch::no_grad(|| t.shallow_clone().copy_(&src.to_device(device)));
        }
        Ok(Self {
            sidecar,
            path: sidecar_path,
            policy,
            device,
        })
    }

    /// Refuses a checkpoint made for another task or other dims/bounds.
    pub fn check_task(&self, spec: &TaskSpec) -> Result<(), CheckpointError> {
        let s = &self.sidecar;
        let mismatch = |reason: String| CheckpointError::Mismatch {
            path: self.path.display().to_string(),
            reason,
        };
        if s.task_id != spec.id {
            return Err(mismatch(format!(
                "it was trained on task '{}', not '{}'",
                s.task_id, spec.id
            )));
        }
        if s.action_dim != spec.action_dim
            || s.action_low != spec.action_low
            || s.action_high != spec.action_high
        {
            return Err(mismatch(format!(
                "its actions ({} dims, {:?}..{:?}) differ from the task's ({} dims)",
                s.action_dim, s.action_low, s.action_high, spec.action_dim
            )));
        }
        Ok(())
    }

    pub fn act(&self, batch: &BatchStep) -> Tensor {
        let pixels = batch
            .pixels
            .as_ref()
            .expect("a visual policy needs pixel observations");
        tch::no_grad(|| self.policy.act(&observations_to_input(pixels, self.device)))
    }
}

/// Whether a checkpoint path holds a visual policy (as opposed to a state SAC checkpoint).
pub fn is_visual_checkpoint(path: &Path) -> bool {
    crate::checkpoint::resolve(path)
        .ok()
        .and_then(|p| std::fs::read_to_string(p).ok())
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["format"] == VISUAL_FORMAT)
}
