//! The visual policy the pixel learners share (DAgger student, AAC and DrQ-v2 actors): what
//! it reads ([`VisualInput`]: images batched into network input, optionally with the leading
//! state entries), its config ([`VisualPolicyConfig`]) and the network ([`VisualPolicy`]:
//! encoder, optional [`Trunk`], MLP head). Loading one from a checkpoint is
//! [`crate::policy::VisualCheckpoint`].

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use s2v_envs::{BatchStep, Pixels, TaskSpec};

use crate::nets::encoders::{pixels_to_input, Encoder, EncoderKind};
use crate::nets::{init_rng, Linear, Mlp, MlpConfig, Params};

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
    ) -> Result<Self, crate::nets::encoders::EncoderShapeError> {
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
