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
use crate::nets::{init_rng, Linear, Mlp, MlpConfig, Params};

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

/// The collection side every off-policy visual-RL method shares (AAC, DrQ-v2): its image
/// replay, the RNG that draws its warm-up actions and minibatches, and its update schedule
/// ([`crate::schedule`]). Each method adds only its networks and its update.
pub struct OffPolicyImages {
    pub replay: ImageReplay,
    pub rng: rand_chacha::ChaCha8Rng,
    pub schedule: crate::schedule::OffPolicySchedule,
    training_freq: u64,
    learning_starts: u64,
    batch_size: usize,
}

impl OffPolicyImages {
    #[allow(clippy::too_many_arguments)]
    pub fn open(
        pix: &PixelEnvConfig,
        spec: &TaskSpec,
        capacity: usize,
        num_envs: usize,
        rng_seed: u64,
        training_freq: u64,
        learning_starts: u64,
        batch_size: usize,
    ) -> Result<Self, ImageReplayError> {
        use rand::SeedableRng;
        Ok(Self {
            replay: open_image_replay(pix, spec, capacity, num_envs)?,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(rng_seed),
            schedule: crate::schedule::OffPolicySchedule::new(training_freq),
            training_freq,
            learning_starts,
            batch_size,
        })
    }

    /// A vectorised reset: every env starts an episode in the replay.
    pub fn start(&mut self, obs: &BatchStep) -> Result<(), ImageReplayError> {
        self.replay.start_batch(obs)
    }

    /// One vectorised step, stored with the actions taken (as f32, as they were drawn).
    pub fn record(&mut self, actions: &[f64], next: &BatchStep) -> Result<(), ImageReplayError> {
        let taken: Vec<f32> = actions.iter().map(|&x| x as f32).collect();
        self.replay.push_batch(next, &taken, 0)
    }

    /// Uniform random actions for `n` envs while `env_steps` is before `learning_starts`.
    pub fn warmup(&mut self, env_steps: u64, n: usize, spec: &TaskSpec) -> Option<Vec<f64>> {
        (env_steps < self.learning_starts).then(|| {
            crate::schedule::warmup_actions(&mut self.rng, n, &spec.action_low, &spec.action_high)
        })
    }

    /// The update bursts due at `env_steps` (none until a batch is stored).
    pub fn bursts_due(&mut self, env_steps: u64) -> u64 {
        let ready = self.replay.len() >= self.batch_size;
        self.schedule
            .bursts_due(env_steps, self.training_freq, self.learning_starts, ready)
    }

    /// Restores the schedule and the RNG from a checkpoint's counters.
    pub fn restore(
        &mut self,
        next_burst_at: u64,
        bursts: u64,
        rng: &crate::run_loop::RngPosition,
    ) -> anyhow::Result<()> {
        self.schedule = crate::schedule::OffPolicySchedule {
            next_burst_at,
            bursts,
        };
        rng.restore(&mut self.rng)
    }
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
    trunk: Option<Trunk>,
    pub head: Mlp,
    pub params: Params,
    scale: Tensor,
    offset: Tensor,
    /// Whether the head outputs mean and log-std (AAC's Gaussian actor) or the action.
    gaussian: bool,
    action_dim: i64,
    /// Leading state entries concatenated with the encoder's features (0: images only).
    state_inputs: usize,
}

/// What a visual policy is, enough to rebuild it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisualPolicyConfig {
    pub encoder: EncoderKind,
    pub head: MlpConfig,
    /// Whether the head also reads the state the benchmark's visual mode gives beside the
    /// images ([`TaskSpec::visual_state_dim`]: ManiSkill's rgbd-mode agent state, TCP pose and
    /// goal), concatenated with the encoder's features, as ManiSkill's rgbd observations and
    /// the paper's ManiSkill policies have it. Absent in older configs: images only.
    #[serde(default)]
    pub state_input: bool,
    /// DrQ-v2's trunk between the encoder and the head: linear to this many features,
    /// LayerNorm, tanh. Absent (the default): the head reads the encoder's features.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trunk: Option<usize>,
}

/// Linear → LayerNorm → tanh (DrQ-v2's `trunk`, in its actor and in its critic).
pub struct Trunk {
    linear: Linear,
    gain: Tensor,
    bias: Tensor,
    features: i64,
}

impl Trunk {
    pub fn new(
        params: &mut Params,
        name: &str,
        input: usize,
        features: usize,
        rng: &mut rand_chacha::ChaCha8Rng,
        device: Device,
    ) -> Self {
        let linear = Linear::new(
            params,
            &format!("{name}.linear"),
            input,
            features,
            rng,
            device,
        );
        let f = features as i64;
        let gain = Tensor::ones([f], (tch::Kind::Float, device)).set_requires_grad(true);
        let bias = Tensor::zeros([f], (tch::Kind::Float, device)).set_requires_grad(true);
        Self {
            linear,
            gain: params.push(format!("{name}.norm.weight"), gain),
            bias: params.push(format!("{name}.norm.bias"), bias),
            features: f,
        }
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.linear
            .forward(x)
            .layer_norm(
                [self.features],
                Some(&self.gain),
                Some(&self.bias),
                1e-5,
                false,
            )
            .tanh()
    }
}

impl VisualPolicyConfig {
    /// How many leading state entries a policy of this config reads on `spec`'s task; asking
    /// for state input on a task whose visual mode gives none is an error naming `key`.
    pub fn state_inputs(
        &self,
        spec: &TaskSpec,
        key: &str,
    ) -> Result<usize, crate::config::ConfigError> {
        match (self.state_input, spec.visual_state_dim) {
            (false, _) => Ok(0),
            (true, 0) => Err(crate::config::ConfigError::Invalid(format!(
                "{key} = true, but {} gives visual policies no state beside the images \
                 (only the stationary ManiSkill tasks do: their rgbd mode keeps the agent \
                 state and the goal)",
                spec.id
            ))),
            (true, k) => Ok(k),
        }
    }
}

/// What a visual policy reads: the images as network input and, for a policy with state
/// input, the first `state_inputs` entries of each row's state.
pub struct VisualInput {
    pub pixels: Tensor,
    pub state: Option<Tensor>,
}

impl VisualInput {
    /// `pixels` with the first `k` columns of `states` (`[n, state_dim]`, any float kind)
    /// as f32 on the pixels' device; no state tensor when `k` is 0.
    pub fn new(pixels: Tensor, states: &Tensor, k: usize) -> Self {
        let state = (k > 0).then(|| {
            states
                .narrow(1, 0, k as i64)
                .to_kind(tch::Kind::Float)
                .to_device(pixels.device())
        });
        Self { pixels, state }
    }

    /// The network input of a batch step's observations (pixels required). The states are
    /// copied into a tensor only for a policy that reads them (this runs every env step).
    pub fn of_step(step: &BatchStep, state_dim: usize, k: usize, device: Device) -> Self {
        let pixels = step
            .pixels
            .as_ref()
            .expect("a visual policy needs pixel observations");
        Self::of_rows(
            observations_to_input(pixels, device),
            &step.states,
            state_dim,
            k,
        )
    }

    /// The input of replayed rows: their frames and their stored f32 states.
    pub fn of_replay(pixels: Tensor, states: &[f32], state_dim: usize, k: usize) -> Self {
        Self::of_rows(pixels, states, state_dim, k)
    }

    /// `pixels` with the first `k` entries of each `state_dim`-long row of `states`.
    fn of_rows<T: tch::kind::Element>(
        pixels: Tensor,
        states: &[T],
        state_dim: usize,
        k: usize,
    ) -> Self {
        if k == 0 {
            return Self {
                pixels,
                state: None,
            };
        }
        let n = (states.len() / state_dim.max(1)) as i64;
        let rows = Tensor::from_slice(states).reshape([n, state_dim as i64]);
        Self::new(pixels, &rows, k)
    }

    pub fn to_device(&self, device: Device) -> Self {
        Self {
            pixels: self.pixels.to_device(device),
            state: self.state.as_ref().map(|s| s.to_device(device)),
        }
    }
}

impl VisualPolicy {
    /// A policy on `input`-shaped images (C, H, W) and, when `state_inputs` > 0, that many
    /// leading state entries.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        cfg: &VisualPolicyConfig,
        input: (usize, usize, usize),
        state_inputs: usize,
        low: &[f64],
        high: &[f64],
        gaussian: bool,
        seed: u64,
        device: Device,
    ) -> Result<Self, crate::encoders::EncoderShapeError> {
        let mut rng = init_rng(seed, "visual_policy");
        let mut params = Params::default();
        let encoder = Encoder::new(&mut params, cfg.encoder, input, &mut rng, device)?;
        let trunk = cfg.trunk.map(|features| {
            Trunk::new(
                &mut params,
                "trunk",
                encoder.out_dim(),
                features,
                &mut rng,
                device,
            )
        });
        let outputs = if gaussian { 2 * low.len() } else { low.len() };
        let head = Mlp::new(
            &mut params,
            "head",
            cfg.trunk.unwrap_or(encoder.out_dim()) + state_inputs,
            outputs,
            &cfg.head,
            &mut rng,
            device,
        );
        let (scale, offset) = crate::nets::bounds_scale_offset(low, high);
        Ok(Self {
            encoder,
            trunk,
            head,
            params,
            scale: Tensor::from_slice(&scale).to_device(device),
            offset: Tensor::from_slice(&offset).to_device(device),
            gaussian,
            action_dim: low.len() as i64,
            state_inputs,
        })
    }

    /// Leading state entries the head reads beside the encoder's features.
    pub fn state_inputs(&self) -> usize {
        self.state_inputs
    }

    /// Pre-squash head output: the action's pre-tanh value, or (mean, raw log-std).
    pub fn head_output(&self, x: &VisualInput) -> Tensor {
        self.head_output_of_features(&self.encoder.forward(&x.pixels), x.state.as_ref())
    }

    /// [`Self::head_output`] from the encoder's features (DrQ-v2's actor reads them detached,
    /// so that only the critic trains the encoder).
    pub fn head_output_of_features(&self, features: &Tensor, state: Option<&Tensor>) -> Tensor {
        let features = match &self.trunk {
            Some(t) => t.forward(features),
            None => features.shallow_clone(),
        };
        match state {
            Some(s) => {
                assert_eq!(
                    s.size().last().copied(),
                    Some(self.state_inputs as i64),
                    "the policy reads {} state entries",
                    self.state_inputs
                );
                self.head
                    .forward(&Tensor::cat(&[features, s.shallow_clone()], 1))
            }
            None => {
                assert_eq!(self.state_inputs, 0, "the policy needs its state input");
                self.head.forward(&features)
            }
        }
    }

    /// The deterministic action in the task's bounds (tanh of the mean for a Gaussian head).
    pub fn act(&self, x: &VisualInput) -> Tensor {
        self.act_of_head_output(&self.head_output(x))
    }

    /// The deterministic action of a head output.
    pub fn act_of_head_output(&self, out: &Tensor) -> Tensor {
        let pre = if self.gaussian {
            out.narrow(-1, 0, self.action_dim)
        } else {
            out.shallow_clone()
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
            &[
                CheckpointKind::DaggerStudent,
                CheckpointKind::AacActor,
                CheckpointKind::Drqv2Actor,
            ],
            "a visual policy (DAgger student, AAC or DrQ-v2 actor)",
        )?;
        let PolicySpec::Visual {
            pixels,
            policy,
            gaussian,
            state_inputs,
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
            state_inputs,
            &s.action_low,
            &s.action_high,
            gaussian,
            0,
            device,
        )
        .map_err(|e| loaded.corrupt(e.to_string()))?;
        loaded.copy_into(&net.params)?;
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
        let x = VisualInput::of_step(
            batch,
            self.sidecar.state_dim,
            self.policy.state_inputs(),
            self.device,
        );
        tch::no_grad(|| self.policy.act(&x))
    }
}

/// Whether a checkpoint path holds a visual policy (as opposed to a state teacher).
pub fn is_visual_checkpoint(path: &Path) -> bool {
    crate::checkpoint::resolve(path)
        .and_then(|p| crate::checkpoint::read_sidecar(&p))
        .is_ok_and(|s| !s.kind.is_state_policy())
}
