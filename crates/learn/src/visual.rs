//! What the visual learners (DAgger student, AAC actor) share: the pixel environment they
//! see, batching pixels into network inputs, evaluating a pixel policy, and the checkpoint of
//! a visual policy that `s2v eval` can load.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use s2v_envs::maniskill::{ControlMode, ManiSkillOptions};
use s2v_envs::{BatchStep, EnvFactory, EnvOptions, PixelConfig, Pixels, TaskSpec};
use s2v_sim::VisualPreset;

use crate::checkpoint::{CheckpointError, CheckpointKind, Loaded, PolicySpec, Sidecar};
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
    /// ManiSkill only: the arm's control mode; `None`: the task's default. A scripted DAgger
    /// teacher needs `pd_ee_delta_pose`, the mode its scripts act in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_mode: Option<ControlMode>,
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
            control_mode: None,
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
        let (task, options, control) = (task.to_string(), self.env_options(), self.control_mode);
        Arc::new(move |_| match control {
            None => s2v_envs::make_with(&task, &options),
            Some(mode) => {
                let base = s2v_envs::maniskill::make_with_options(
                    &task,
                    ManiSkillOptions {
                        control: Some(mode),
                        pixels: options.pixels.clone(),
                        ..ManiSkillOptions::default()
                    },
                )?;
                s2v_envs::wrap(base, &options)
            }
        })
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
        let (scale, offset) = crate::nets::bounds_scale_offset(low, high);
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

/// A loaded visual policy (DAgger student or AAC actor), ready to act on pixel observations.
pub struct VisualCheckpoint {
    pub sidecar: Sidecar,
    pub path: PathBuf,
    pub policy: VisualPolicy,
    /// The pixels it was trained on.
    pub pixels: PixelEnvConfig,
    pub device: Device,
}

impl VisualCheckpoint {
    /// Loads a visual policy (a state teacher is refused with what it is).
    pub fn load(path: &Path, device: Device) -> Result<Self, CheckpointError> {
        let loaded = Loaded::open_kind(
            path,
            &[CheckpointKind::DaggerStudent, CheckpointKind::AacActor],
            "a visual policy (DAgger student or AAC actor)",
        )?;
        let PolicySpec::Visual {
            pixels,
            policy,
            gaussian,
        } = loaded.sidecar.policy.clone()
        else {
            return Err(loaded.corrupt("a visual policy without a visual policy spec".into()));
        };
        let cams = if pixels.cameras.is_empty() {
            1
        } else {
            pixels.cameras.len()
        };
        let per_frame = 3 * cams + if pixels.depth { cams } else { 0 };
        let input = (per_frame * pixels.frame_stack, pixels.height, pixels.width);
        let s = &loaded.sidecar;
        let net = VisualPolicy::new(
            &policy,
            input,
            &s.action_low,
            &s.action_high,
            gaussian,
            0,
            device,
        )
        .map_err(|e| loaded.corrupt(e.to_string()))?;
        for (name, t) in net.params.named() {
            let src = loaded.get(name, &t.size()).map_err(|r| loaded.corrupt(r))?;
            tch::no_grad(|| t.shallow_clone().copy_(&src.to_device(device)));
        }
        Ok(Self {
            sidecar: loaded.sidecar.clone(),
            path: loaded.sidecar_path.clone(),
            policy: net,
            pixels,
            device,
        })
    }

    /// Refuses a checkpoint made for another task or other dims/bounds.
    pub fn check_task(&self, spec: &TaskSpec) -> Result<(), CheckpointError> {
        self.sidecar.check_task(spec, &self.path)
    }

    pub fn act(&self, batch: &BatchStep) -> Tensor {
        let pixels = batch
            .pixels
            .as_ref()
            .expect("a visual policy needs pixel observations");
        tch::no_grad(|| self.policy.act(&observations_to_input(pixels, self.device)))
    }
}

/// Whether a checkpoint path holds a visual policy (as opposed to a state teacher).
pub fn is_visual_checkpoint(path: &Path) -> bool {
    crate::checkpoint::resolve(path)
        .and_then(|p| crate::checkpoint::read_sidecar(&p))
        .is_ok_and(|s| !s.kind.is_state_policy())
}
