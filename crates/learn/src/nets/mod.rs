//! Networks built from plain tensors so that every parameter has a stable name (for
//! safetensors checkpoints) and an explicit, documented initialisation.
//!
//! **Initialisation**: every linear layer draws weight and bias from
//! U(-1/sqrt(fan_in), 1/sqrt(fan_in)), which is PyTorch's `nn.Linear` default (kaiming-uniform
//! with a = sqrt(5)) and therefore what the paper's released code gets. LayerNorm starts at
//! gain 1, bias 0. Numbers come from a ChaCha8 stream seeded by the caller, so the same seed
//! gives the same network on every machine and device. tch's own defaults differ and are not
//! used.

pub mod adam;
pub mod encoders;
pub mod visual;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

/// The state actor and critic MLPs of a SAC agent, and the actor's log-std bounds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    pub actor: MlpConfig,
    pub critic: MlpConfig,
    pub log_std_min: f64,
    pub log_std_max: f64,
}

/// An ordered list of named parameters; the names are the checkpoint's tensor names.
#[derive(Default)]
pub struct Params {
    entries: Vec<(String, Tensor)>,
}

impl Params {
    pub fn push(&mut self, name: String, t: Tensor) -> Tensor {
        let shared = t.shallow_clone();
        self.entries.push((name, t));
        shared
    }
    pub fn tensors(&self) -> Vec<Tensor> {
        self.entries
            .iter()
            .map(|(_, t)| t.shallow_clone())
            .collect()
    }
    pub fn named(&self) -> &[(String, Tensor)] {
        &self.entries
    }
    pub fn extend(&mut self, prefix: &str, other: &Params) {
        for (n, t) in &other.entries {
            self.entries
                .push((format!("{prefix}{n}"), t.shallow_clone()));
        }
    }
    pub fn num_values(&self) -> i64 {
        self.entries.iter().map(|(_, t)| t.numel() as i64).sum()
    }
}

/// Copies `src` into `dst` value by value (same names and shapes, checked by the caller).
pub fn copy_params(dst: &Params, src: &Params) {
    tch::no_grad(|| {
        for ((_, d), (_, s)) in dst.entries.iter().zip(&src.entries) {
            d.shallow_clone().copy_(s);
        }
    });
}

/// Polyak averaging: `target <- target + tau * (online - target)`.
pub fn polyak(target: &Params, online: &Params, tau: f64) {
    tch::no_grad(|| {
        for ((_, t), (_, o)) in target.entries.iter().zip(&online.entries) {
            let _ = t.shallow_clone().lerp_(o, tau);
        }
    });
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    Relu,
    Tanh,
    Elu,
    Gelu,
}

impl Activation {
    fn apply(self, x: &Tensor) -> Tensor {
        match self {
            Activation::Relu => x.relu(),
            Activation::Tanh => x.tanh(),
            Activation::Elu => x.elu(),
            Activation::Gelu => x.gelu("none"),
        }
    }
}

/// Shape of an MLP: hidden widths, activation, LayerNorm after each hidden linear layer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpConfig {
    pub hidden: Vec<usize>,
    pub activation: Activation,
    #[serde(default)]
    pub layer_norm: bool,
}

pub struct Linear {
    pub weight: Tensor,
    pub bias: Tensor,
}

impl Linear {
    pub fn new(
        params: &mut Params,
        name: &str,
        fan_in: usize,
        fan_out: usize,
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> Self {
        let bound = 1.0 / (fan_in as f32).sqrt();
        let mut draw =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.gen_range(-bound..bound)).collect() };
        let w = Tensor::from_slice(&draw(fan_in * fan_out))
            .reshape([fan_out as i64, fan_in as i64])
            .to_device(device)
            .set_requires_grad(true);
        let b = Tensor::from_slice(&draw(fan_out))
            .to_device(device)
            .set_requires_grad(true);
        Self {
            weight: params.push(format!("{name}.weight"), w),
            bias: params.push(format!("{name}.bias"), b),
        }
    }
    pub fn forward(&self, x: &Tensor) -> Tensor {
        x.linear(&self.weight, Some(&self.bias))
    }
}

struct Norm {
    gain: Tensor,
    bias: Tensor,
    width: i64,
}

/// Linear layers with activations between them; the last layer is linear only.
pub struct Mlp {
    layers: Vec<Linear>,
    norms: Vec<Option<Norm>>,
    activation: Activation,
}

impl Mlp {
    pub fn new(
        params: &mut Params,
        name: &str,
        input: usize,
        output: usize,
        cfg: &MlpConfig,
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> Self {
        let mut layers = Vec::new();
        let mut norms = Vec::new();
        let mut width = input;
        for (i, &h) in cfg.hidden.iter().enumerate() {
            layers.push(Linear::new(
                params,
                &format!("{name}.{i}"),
                width,
                h,
                rng,
                device,
            ));
            norms.push(cfg.layer_norm.then(|| {
                let gain = Tensor::ones([h as i64], (Kind::Float, device)).set_requires_grad(true);
                let bias = Tensor::zeros([h as i64], (Kind::Float, device)).set_requires_grad(true);
                Norm {
                    gain: params.push(format!("{name}.{i}.norm.weight"), gain),
                    bias: params.push(format!("{name}.{i}.norm.bias"), bias),
                    width: h as i64,
                }
            }));
            width = h;
        }
        let last = cfg.hidden.len();
        layers.push(Linear::new(
            params,
            &format!("{name}.{last}"),
            width,
            output,
            rng,
            device,
        ));
        Self {
            layers,
            norms,
            activation: cfg.activation,
        }
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.forward(&h);
            if i < last {
                if let Some(n) = &self.norms[i] {
                    h = h.layer_norm([n.width], Some(&n.gain), Some(&n.bias), 1e-5, false);
                }
                h = self.activation.apply(&h);
            }
        }
        h
    }
}

/// A seeded stream for one network, derived from the run seed and a tag.
pub fn init_rng(seed: u64, tag: &str) -> ChaCha8Rng {
    let tag_hash = tag.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    ChaCha8Rng::seed_from_u64(seed ^ tag_hash)
}

/// Half-width and centre of each action dimension: `y ∈ [-1, 1]` maps to `y · scale + offset`.
pub fn bounds_scale_offset(low: &[f64], high: &[f64]) -> (Vec<f32>, Vec<f32>) {
    low.iter()
        .zip(high)
        .map(|(l, h)| (((h - l) / 2.0) as f32, ((h + l) / 2.0) as f32))
        .unzip()
}

/// The tanh-squashed Gaussian on a network's `[mean, raw log-std]` output, scaled to the
/// action bounds. The log-std is squashed into `[log_std_min, log_std_max]` by a tanh, as in
/// the paper's code. Shared by the state actor and AAC's pixel actor (one SAC).
pub struct SquashedGaussian {
    action_dim: i64,
    scale: Tensor,
    offset: Tensor,
    log_scale_sum: f64,
    log_std_min: f64,
    log_std_max: f64,
}

impl SquashedGaussian {
    pub fn new(low: &[f64], high: &[f64], log_std_bounds: (f64, f64), device: Device) -> Self {
        let (scale, offset) = bounds_scale_offset(low, high);
        Self {
            action_dim: low.len() as i64,
            log_scale_sum: scale.iter().map(|s| (*s as f64).ln()).sum(),
            scale: Tensor::from_slice(&scale).to_device(device),
            offset: Tensor::from_slice(&offset).to_device(device),
            log_std_min: log_std_bounds.0,
            log_std_max: log_std_bounds.1,
        }
    }

    /// Mean and log-std of the Gaussian before the tanh.
    pub fn distribution(&self, out: &Tensor) -> (Tensor, Tensor) {
        let parts = out.split(self.action_dim, -1);
        let (mean, raw) = (&parts[0], &parts[1]);
        let log_std =
            (raw.tanh() + 1.0) * (0.5 * (self.log_std_max - self.log_std_min)) + self.log_std_min;
        (mean.shallow_clone(), log_std)
    }

    /// The evaluation action: tanh of the mean, scaled to the bounds.
    pub fn deterministic(&self, out: &Tensor) -> Tensor {
        let (mean, _) = self.distribution(out);
        self.squash(&mean.tanh())
    }

    pub fn squash(&self, y: &Tensor) -> Tensor {
        y * &self.scale + &self.offset
    }

    /// A reparameterised sample and its log-probability (summed over action dims).
    pub fn sample(&self, out: &Tensor) -> ActionSample {
        let (mean, log_std) = self.distribution(out);
        let noise = mean.randn_like();
        let pre = &mean + log_std.exp() * &noise;
        let action = self.squash(&pre.tanh());
        let log_prob =
            gaussian_log_prob(&noise, &log_std) - tanh_log_det(&pre) - self.log_scale_sum;
        ActionSample { action, log_prob }
    }

    /// Log-probability of given pre-tanh values.
    pub fn log_prob_of_pre_tanh(&self, out: &Tensor, pre: &Tensor) -> Tensor {
        let (mean, log_std) = self.distribution(out);
        let noise = (pre - &mean) / log_std.exp();
        gaussian_log_prob(&noise, &log_std) - tanh_log_det(pre) - self.log_scale_sum
    }
}

/// Tanh-squashed Gaussian policy on the state: SAC's actor.
pub struct GaussianActor {
    pub net: Mlp,
    pub params: Params,
    pub head: SquashedGaussian,
}

/// A sampled action with its log-density under the squashed distribution.
pub struct ActionSample {
    pub action: Tensor,
    pub log_prob: Tensor,
}

impl GaussianActor {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        obs_dim: usize,
        low: &[f64],
        high: &[f64],
        cfg: &MlpConfig,
        log_std_bounds: (f64, f64),
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> Self {
        let mut params = Params::default();
        let net = Mlp::new(
            &mut params,
            "actor",
            obs_dim,
            2 * low.len(),
            cfg,
            rng,
            device,
        );
        Self {
            net,
            params,
            head: SquashedGaussian::new(low, high, log_std_bounds, device),
        }
    }

    /// Mean and log-std of the Gaussian before the tanh.
    pub fn distribution(&self, obs: &Tensor) -> (Tensor, Tensor) {
        self.head.distribution(&self.net.forward(obs))
    }

    /// The evaluation action: tanh of the mean, scaled to the bounds.
    pub fn deterministic(&self, obs: &Tensor) -> Tensor {
        self.head.deterministic(&self.net.forward(obs))
    }

    /// A reparameterised sample and its log-probability (summed over action dims).
    pub fn sample(&self, obs: &Tensor) -> ActionSample {
        self.head.sample(&self.net.forward(obs))
    }

    /// Log-probability of given pre-tanh values, for tests against a numeric reference.
    pub fn log_prob_of_pre_tanh(&self, obs: &Tensor, pre: &Tensor) -> Tensor {
        self.head.log_prob_of_pre_tanh(&self.net.forward(obs), pre)
    }
}

/// log N(x; mean, std) summed over the last dim, with `noise = (x - mean) / std`.
pub(crate) fn gaussian_log_prob(noise: &Tensor, log_std: &Tensor) -> Tensor {
    let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
    (noise.square() * -0.5 - log_std - half_log_2pi).sum_dim_intlist(-1, false, Kind::Float)
}

/// sum log(1 - tanh(x)^2), computed stably as 2 (log 2 - x - softplus(-2x)).
pub(crate) fn tanh_log_det(pre: &Tensor) -> Tensor {
    ((-pre - (pre * -2.0).softplus() + std::f64::consts::LN_2) * 2.0).sum_dim_intlist(
        -1,
        false,
        Kind::Float,
    )
}

/// Q(s, a): an MLP on the concatenated state and action.
pub struct QNet {
    pub net: Mlp,
    pub params: Params,
}

impl QNet {
    pub fn new(
        name: &str,
        obs_dim: usize,
        action_dim: usize,
        cfg: &MlpConfig,
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> Self {
        let mut params = Params::default();
        let net = Mlp::new(&mut params, name, obs_dim + action_dim, 1, cfg, rng, device);
        Self { net, params }
    }
    pub fn forward(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        self.net
            .forward(&Tensor::cat(&[obs, action], -1))
            .squeeze_dim(-1)
    }
}

/// Twin critics with their target copies (targets start equal and never get gradients).
pub struct TwinCritic {
    pub q1: QNet,
    pub q2: QNet,
    pub q1_target: QNet,
    pub q2_target: QNet,
}

impl TwinCritic {
    pub fn new(
        obs_dim: usize,
        action_dim: usize,
        cfg: &MlpConfig,
        seed: u64,
        device: Device,
    ) -> Self {
        let mut rng = init_rng(seed, "critic");
        let q1 = QNet::new("q1", obs_dim, action_dim, cfg, &mut rng, device);
        let q2 = QNet::new("q2", obs_dim, action_dim, cfg, &mut rng, device);
        let q1_target = QNet::new("q1", obs_dim, action_dim, cfg, &mut rng, device);
        let q2_target = QNet::new("q2", obs_dim, action_dim, cfg, &mut rng, device);
        for t in q1_target
            .params
            .tensors()
            .iter()
            .chain(&q2_target.params.tensors())
        {
            let _ = t.shallow_clone().set_requires_grad(false);
        }
        copy_params(&q1_target.params, &q1.params);
        copy_params(&q2_target.params, &q2.params);
        Self {
            q1,
            q2,
            q1_target,
            q2_target,
        }
    }

    pub fn online_params(&self) -> Vec<Tensor> {
        let mut v = self.q1.params.tensors();
        v.extend(self.q2.params.tensors());
        v
    }

    pub fn min_target(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        self.q1_target
            .forward(obs, action)
            .minimum(&self.q2_target.forward(obs, action))
    }

    pub fn update_targets(&self, tau: f64) {
        polyak(&self.q1_target.params, &self.q1.params, tau);
        polyak(&self.q2_target.params, &self.q2.params, tau);
    }
}
