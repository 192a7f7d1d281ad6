//! DrQ-v2 (Yarats, Fergus, Lazaric, Pinto 2021, "Mastering Visual Continuous Control:
//! Improved Data-Augmented Reinforcement Learning"; code: facebookresearch/drqv2), the second
//! visual-RL method, as an [`Algorithm`] of the shared run loop:
//! - **DDPG** with a deterministic actor `tanh(μ)`, exploration noise `N(0, σ(t))` where σ
//!   falls linearly from `std_init` to `std_final` over `std_schedule_env_steps`, and target
//!   policy smoothing with the same σ, its noise clipped to ±`std_clip`;
//! - **twin critics** with a clipped double-Q target over **n-step returns**
//!   ([`ImageReplay::sample_n_step`]), target critics by Polyak averaging (`tau`);
//! - **random-shift augmentation** ([`crate::data::augment::random_shift`]) of every replayed
//!   observation and next observation;
//! - a conv **encoder trained by the critic loss only**: the actor reads detached features.
//!   Actor and critics each have their own trunk (linear → LayerNorm → tanh).
//!
//! The critics see only pixels (no state): DrQ-v2 is the symmetric visual-RL baseline, where
//! AAC ([`crate::algos::aac`]) gives its critics the privileged state.
//!
//! Where s2v differs from the official code, on purpose: weights start from PyTorch's default
//! uniform init (as every s2v network), not orthogonal init; the actor and the critic's
//! optimiser steps come from one schedule shared with SAC and AAC ([`crate::schedule`]), in
//! env steps (the official `update_every_steps = 2` agent steps at action repeat 2 is
//! `training_freq = 4`, `utd = 0.25`); actions are mapped from [-1, 1] to the task's bounds
//! (the identity on DMC).
//!
//! **Resume** restores networks, optimisers and counters with an empty replay (image buffers
//! are not checkpointed), so, as AAC's, it is not bit-identical.

use anyhow::Result;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Reduction, Tensor};

use s2v_envs::{BatchStep, TaskSpec};

use crate::checkpoint::{CheckpointKind, Loaded, PolicySpec};
use crate::config::{ConfigError, EvalConfig, RunConfig};
use crate::config::{PixelEnvConfig, VisualEnvConfig};
use crate::data::augment::random_shift;
use crate::data::image_replay::ImageBatch;
use crate::data::off_policy::OffPolicyImages;
use crate::nets::adam::{Adam, TensorLookup};
use crate::nets::encoders::{pixels_to_input, EncoderKind};
use crate::nets::visual::{Trunk, VisualInput, VisualPolicy, VisualPolicyConfig};
use crate::nets::{copy_params, init_rng, polyak, Activation, Mlp, MlpConfig, Params};
use crate::record::{Method, MetricsRow, RunMeta};
use crate::run_loop::{
    AlgoState, Algorithm, BuildCtx, RngPosition, RunOptions, RunSummary, StepCtx, TrainConfig,
};
use crate::toml_config::TomlConfig;

/// DrQ-v2's learning hyperparameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrqParams {
    pub gamma: f64,
    /// Polyak rate of the target critics (`critic_target_tau`).
    pub tau: f64,
    /// Adam's learning rate for encoder, actor and critics.
    pub lr: f64,
    pub batch_size: usize,
    pub buffer_size: usize,
    /// Env steps of uniform random actions before the first update (`num_seed_frames`).
    pub learning_starts: u64,
    /// A burst of `round(training_freq × utd)` updates every `training_freq` env steps.
    pub training_freq: u64,
    pub utd: f64,
    /// n of the n-step returns.
    pub n_step: usize,
    /// Exploration σ: linear from `std_init` to `std_final` over this many env steps.
    pub std_init: f64,
    pub std_final: f64,
    pub std_schedule_env_steps: u64,
    /// Target-policy smoothing noise is clipped to ±this.
    pub std_clip: f64,
    /// Random-shift padding in pixels (0: no augmentation).
    pub augment_pad: usize,
}

impl DrqParams {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::Invalid(format!("drq.{m}")));
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma must be in [0, 1]");
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad("tau must be in (0, 1]");
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return bad("lr must be positive");
        }
        if self.batch_size == 0 || self.buffer_size < self.batch_size {
            return bad("batch_size must be at least 1 and at most buffer_size");
        }
        if self.training_freq == 0 {
            return bad("training_freq must be at least 1");
        }
        if !(self.utd > 0.0 && self.utd.is_finite())
            || (self.training_freq as f64 * self.utd).round() < 1.0
        {
            return bad("utd must give at least one update per burst (training_freq × utd ≥ 0.5)");
        }
        if self.n_step == 0 {
            return bad("n_step must be at least 1");
        }
        if !(self.std_init > 0.0 && self.std_final > 0.0 && self.std_clip > 0.0) {
            return bad("std_init, std_final and std_clip must be positive");
        }
        Ok(())
    }

    /// Updates per burst of the shared schedule.
    pub fn updates_per_burst(&self) -> u64 {
        (self.training_freq as f64 * self.utd).round() as u64
    }

    /// σ(t) at `env_steps` (DrQ-v2's `linear(init, final, duration)`).
    pub fn explore_std(&self, env_steps: u64) -> f64 {
        let frac = if self.std_schedule_env_steps == 0 {
            1.0
        } else {
            (env_steps as f64 / self.std_schedule_env_steps as f64).min(1.0)
        };
        self.std_init + (self.std_final - self.std_init) * frac
    }
}

/// Every hyperparameter of a DrQ-v2 run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrqV2Config {
    pub task: String,
    pub run: RunConfig,
    pub env: VisualEnvConfig,
    pub drq: DrqParams,
    /// The actor: the shared encoder, the actor's trunk and its head.
    pub actor: VisualPolicyConfig,
    /// Width of the critics' trunk (DrQ-v2's `feature_dim`, as the actor's trunk).
    pub critic_features: usize,
    pub critic: MlpConfig,
    pub eval: EvalConfig,
}

impl DrqV2Config {
    /// DrQ-v2's published DMC settings (facebookresearch/drqv2 `cfgs/config.yaml` and
    /// `cfgs/task/medium.yaml`; the paper's Table 1), at the task's own frame settings.
    /// Presets in `s2v-exp` refine them per benchmark and for the CPU.
    pub fn defaults(spec: &TaskSpec) -> Self {
        let mut run = RunConfig::defaults();
        run.save_buffer = false;
        let mut pixels = PixelEnvConfig::for_task(spec);
        pixels.frame_stack = 3;
        pixels.action_repeat = 2;
        Self {
            task: spec.id.clone(),
            run,
            env: VisualEnvConfig {
                num_envs: 1,
                pixels,
            },
            drq: DrqParams {
                gamma: 0.99,
                tau: 0.01,
                lr: 1e-4,
                batch_size: 256,
                buffer_size: 1_000_000,
                learning_starts: 4000,
                training_freq: 4,
                utd: 0.25,
                n_step: 3,
                std_init: 1.0,
                std_final: 0.1,
                // medium.yaml: linear(1.0, 0.1, 500000) over agent steps, × action repeat 2.
                std_schedule_env_steps: 1_000_000,
                std_clip: 0.3,
                augment_pad: 4,
            },
            actor: VisualPolicyConfig {
                encoder: EncoderKind::Drqv2,
                head: MlpConfig {
                    hidden: vec![1024, 1024],
                    activation: Activation::Relu,
                    layer_norm: false,
                },
                state_input: false,
                trunk: Some(50),
            },
            critic_features: 50,
            critic: MlpConfig {
                hidden: vec![1024, 1024],
                activation: Activation::Relu,
                layer_norm: false,
            },
            eval: EvalConfig {
                every: 20_000,
                episodes: 10,
                seed_offset: 1_000_000,
                final_points: 0,
                background: false,
            },
        }
    }
}

impl TomlConfig for DrqV2Config {
    fn validate(&self) -> Result<(), ConfigError> {
        self.run.validate()?;
        self.eval.validate()?;
        self.env.validate()?;
        self.drq.validate()?;
        if self.actor.state_input {
            return Err(ConfigError::Invalid(
                "actor.state_input = true: DrQ-v2 learns from pixels alone (AAC is the \
                 method whose networks read the state)"
                    .into(),
            ));
        }
        if self.critic_features == 0 || self.actor.trunk == Some(0) {
            return Err(ConfigError::Invalid(
                "critic_features and actor.trunk must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

impl TrainConfig for DrqV2Config {
    const METHOD: Method = Method::Drqv2;
    crate::config_accessors!();
    crate::visual_env_accessors!();
}

/// DrQ-v2's critics: a trunk on the encoder's features, then two Q heads on (trunk, action).
struct DrqCritic {
    trunk: Trunk,
    q1: Mlp,
    q2: Mlp,
    params: Params,
}

impl DrqCritic {
    fn new(cfg: &DrqV2Config, repr: usize, action_dim: usize, device: Device) -> Self {
        let mut rng = init_rng(cfg.run.seed, "drqv2_critic");
        let mut params = Params::default();
        let f = cfg.critic_features;
        let trunk = Trunk::new(&mut params, "critic.trunk", repr, f, &mut rng, device);
        let mut q = |name: &str| {
            Mlp::new(
                &mut params,
                name,
                f + action_dim,
                1,
                &cfg.critic,
                &mut rng,
                device,
            )
        };
        let (q1, q2) = (q("critic.q1"), q("critic.q2"));
        Self {
            trunk,
            q1,
            q2,
            params,
        }
    }

    fn forward(&self, features: &Tensor, action: &Tensor) -> (Tensor, Tensor) {
        let x = Tensor::cat(&[self.trunk.forward(features), action.shallow_clone()], -1);
        (
            self.q1.forward(&x).squeeze_dim(-1),
            self.q2.forward(&x).squeeze_dim(-1),
        )
    }
}

/// Losses and statistics of the latest update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DrqStats {
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub q_mean: f64,
    pub explore_std: f64,
    /// Mean |pre-tanh| of the actor's mean on the batch (a saturation gauge).
    #[serde(default)]
    pub actor_pre_tanh: f64,
}

/// DrQ-v2: actor (encoder + trunk + head), critics and targets, optimisers, replay, schedule.
pub struct DrqV2 {
    cfg: DrqV2Config,
    pub actor: VisualPolicy,
    critic: DrqCritic,
    critic_target: DrqCritic,
    /// The encoder and the critics (the critic loss trains both; DrQ-v2 has one Adam for
    /// each, with one learning rate, which is the same update).
    critic_opt: Adam,
    /// The actor's trunk and head (its loss never reaches the encoder).
    actor_opt: Adam,
    data: OffPolicyImages,
    spec: TaskSpec,
    pub updates: u64,
    pub last: DrqStats,
    device: Device,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DrqState {
    next_burst_at: u64,
    bursts: u64,
    rng: RngPosition,
    last: DrqStats,
}

/// Clamps to [-1, 1] in the forward pass with the unclamped gradient (DrQ-v2's
/// `TruncatedNormal._clamp`, a straight-through estimator).
fn clamp_straight_through(x: &Tensor) -> Tensor {
    let eps = 1e-6;
    x - x.detach() + x.detach().clamp(-1.0 + eps, 1.0 - eps)
}

impl DrqV2 {
    fn new(
        cfg: &DrqV2Config,
        spec: &TaskSpec,
        data: OffPolicyImages,
        device: Device,
    ) -> Result<Self> {
        let actor = VisualPolicy::new(
            &cfg.actor,
            cfg.env.pixels.input_shape(spec),
            0,
            &spec.action_low,
            &spec.action_high,
            false,
            cfg.run.seed,
            device,
        )?;
        let repr = actor.encoder.out_dim();
        let critic = DrqCritic::new(cfg, repr, spec.action_dim, device);
        let critic_target = DrqCritic::new(cfg, repr, spec.action_dim, device);
        for t in critic_target.params.tensors() {
            let _ = t.set_requires_grad(false);
        }
        copy_params(&critic_target.params, &critic.params);
        let (encoder, head): (Vec<_>, Vec<_>) = actor
            .params
            .named()
            .iter()
            .partition(|(name, _)| name.starts_with("encoder."));
        let mut critic_params: Vec<Tensor> =
            encoder.iter().map(|(_, t)| t.shallow_clone()).collect();
        critic_params.extend(critic.params.tensors());
        Ok(Self {
            critic_opt: Adam::new(critic_params, cfg.drq.lr),
            actor_opt: Adam::new(
                head.iter().map(|(_, t)| t.shallow_clone()).collect(),
                cfg.drq.lr,
            ),
            actor,
            critic,
            critic_target,
            data,
            spec: spec.clone(),
            updates: 0,
            last: DrqStats::default(),
            cfg: cfg.clone(),
            device,
        })
    }

    /// The actor's `tanh(μ)` in [-1, 1] from encoder features.
    fn mean_action(&self, features: &Tensor) -> Tensor {
        self.actor.head_output_of_features(features, None).tanh()
    }

    /// [-1, 1] actions into the task's bounds.
    fn to_bounds(&self, a: &Tensor) -> Tensor {
        self.actor.squash(a)
    }

    /// One update on an n-step minibatch at exploration σ `std`: critics and encoder, then the
    /// actor, then the target critics.
    fn update_once(&mut self, b: &ImageBatch, discounts: &[f32], std: f64) -> DrqStats {
        let (n, pix, d) = (b.rewards.len(), &self.cfg.env.pixels, self.device);
        let pad = self.cfg.drq.augment_pad;
        let obs = pixels_to_input(&b.obs_rgb, &b.obs_depth_m, n, pix.height, pix.width, d);
        let next = pixels_to_input(
            &b.next_obs_rgb,
            &b.next_obs_depth_m,
            n,
            pix.height,
            pix.width,
            d,
        );
        let obs = random_shift(&obs, pad, &mut self.data.rng);
        let next = random_shift(&next, pad, &mut self.data.rng);
        let ad = self.spec.action_dim as i64;
        let actions = Tensor::from_slice(&b.actions)
            .reshape([n as i64, ad])
            .to_device(d);
        let rewards = Tensor::from_slice(&b.rewards).to_device(d);
        let discounts = Tensor::from_slice(discounts).to_device(d);
        let clip = self.cfg.drq.std_clip;

        let features = self.actor.encoder.forward(&obs);
        let target = tch::no_grad(|| {
            let next_features = self.actor.encoder.forward(&next);
            let mu = self.mean_action(&next_features);
            let noise = (mu.randn_like() * std).clamp(-clip, clip);
            let next_action = self.to_bounds(&(mu + noise).clamp(-1.0 + 1e-6, 1.0 - 1e-6));
            let (t1, t2) = self.critic_target.forward(&next_features, &next_action);
            rewards + discounts * t1.minimum(&t2)
        });
        let (q1, q2) = self.critic.forward(&features, &actions);
        let critic_loss =
            q1.mse_loss(&target, Reduction::Mean) + q2.mse_loss(&target, Reduction::Mean);
        self.critic_opt.minimize(&critic_loss);

        let detached = features.detach();
        let pre_tanh = self.actor.head_output_of_features(&detached, None);
        let mu = pre_tanh.tanh();
        let noise = tch::no_grad(|| (mu.randn_like() * std).clamp(-clip, clip));
        let action = self.to_bounds(&clamp_straight_through(&(mu + noise)));
        let (a1, a2) = self.critic.forward(&detached, &action);
        let actor_loss = -a1.minimum(&a2).mean(Kind::Float);
        self.actor_opt.minimize(&actor_loss);

        polyak(
            &self.critic_target.params,
            &self.critic.params,
            self.cfg.drq.tau,
        );
        self.updates += 1;
        DrqStats {
            critic_loss: critic_loss.double_value(&[]),
            actor_loss: actor_loss.double_value(&[]),
            q_mean: tch::no_grad(|| q1.mean(Kind::Float).double_value(&[])),
            explore_std: std,
            actor_pre_tanh: tch::no_grad(|| pre_tanh.abs().mean(Kind::Float).double_value(&[])),
        }
    }

    fn networks(&self) -> Params {
        let mut all = Params::default();
        all.extend("", &self.actor.params);
        all.extend("", &self.critic.params);
        all.extend("target.", &self.critic_target.params);
        all
    }

    fn load_state(&mut self, get: &TensorLookup) -> Result<(), String> {
        for (name, t) in self.networks().named() {
            let src = get(name, &t.size())?;
            tch::no_grad(|| t.shallow_clone().copy_(&src.to_device(self.device)));
        }
        self.critic_opt.load_state("opt.critic", get)?;
        self.actor_opt.load_state("opt.actor", get)?;
        self.updates = get("updates", &[1])?.int64_value(&[0]) as u64;
        Ok(())
    }
}

impl Algorithm for DrqV2 {
    type Config = DrqV2Config;
    const KIND: CheckpointKind = CheckpointKind::Drqv2Actor;

    fn build(cfg: &DrqV2Config, ctx: &BuildCtx) -> Result<Self> {
        let d = &cfg.drq;
        let data = OffPolicyImages::open(
            &cfg.env.pixels,
            ctx.spec,
            d.buffer_size,
            cfg.env.num_envs,
            cfg.run.seed ^ 0xD12C_0002,
            d.training_freq,
            d.learning_starts,
            d.batch_size,
        )?;
        Self::new(cfg, ctx.spec, data, ctx.device)
    }

    fn on_reset(&mut self, obs: &BatchStep) -> Result<()> {
        Ok(self.data.start(obs)?)
    }

    fn act(&mut self, obs: &BatchStep, ctx: &StepCtx) -> Result<Vec<f64>> {
        let n = obs.states.len() / self.spec.state_dim;
        if let Some(random) = self.data.warmup(ctx.env_steps, n, &self.spec) {
            return Ok(random);
        }
        anyhow::ensure!(obs.pixels.is_some(), "DrQ-v2 needs pixel observations");
        let x = VisualInput::of_step(obs, self.spec.state_dim, 0, ctx.device);
        let std = self.cfg.drq.explore_std(ctx.env_steps);
        let action = tch::no_grad(|| {
            let mu = self.mean_action(&self.actor.encoder.forward(&x.pixels));
            let noisy = (&mu + mu.randn_like() * std).clamp(-1.0 + 1e-6, 1.0 - 1e-6);
            self.to_bounds(&noisy)
        });
        Ok(Vec::try_from(
            action
                .to_kind(Kind::Double)
                .to_device(Device::Cpu)
                .flatten(0, -1),
        )?)
    }

    fn observe(
        &mut self,
        _obs: &BatchStep,
        actions: &[f64],
        next: &BatchStep,
        _: &StepCtx,
    ) -> Result<()> {
        Ok(self.data.record(actions, next)?)
    }

    fn update(&mut self, ctx: &StepCtx) -> Result<u64> {
        let p = self.cfg.drq.clone();
        let updates = self.data.bursts_due(ctx.env_steps) * p.updates_per_burst();
        let std = p.explore_std(ctx.env_steps);
        for _ in 0..updates {
            let nb =
                self.data
                    .replay
                    .sample_n_step(p.batch_size, p.n_step, p.gamma, &mut self.data.rng);
            self.last = self.update_once(&nb.batch, &nb.discounts, std);
        }
        Ok(updates)
    }

    fn eval_action(&self, obs: &BatchStep) -> Tensor {
        let x = VisualInput::of_step(obs, self.spec.state_dim, 0, self.device);
        tch::no_grad(|| self.actor.act(&x))
    }

    fn fill_row(&mut self, row: &mut MetricsRow) {
        // No losses before the first update: absent, not zeros that never happened.
        if self.updates > 0 {
            row.critic_loss = Some(self.last.critic_loss);
            row.actor_loss = Some(self.last.actor_loss);
            row.q_mean = Some(self.last.q_mean);
            row.explore_std = Some(self.last.explore_std);
            row.actor_pre_tanh = Some(self.last.actor_pre_tanh);
        }
    }

    fn policy_spec(&self) -> PolicySpec {
        PolicySpec::Visual {
            pixels: self.cfg.env.pixels.clone(),
            policy: self.cfg.actor.clone(),
            gaussian: false,
            state_inputs: 0,
        }
    }

    fn save(&self, _save_replay: bool) -> AlgoState {
        let mut tensors: Vec<(String, Tensor)> = self
            .networks()
            .named()
            .iter()
            .map(|(n, t)| (n.clone(), t.shallow_clone()))
            .collect();
        tensors.extend(self.critic_opt.state("opt.critic"));
        tensors.extend(self.actor_opt.state("opt.actor"));
        tensors.push(("updates".into(), Tensor::from_slice(&[self.updates as i64])));
        AlgoState {
            tensors,
            replay: None,
            state: serde_json::to_value(DrqState {
                next_burst_at: self.data.schedule.next_burst_at,
                bursts: self.data.schedule.bursts,
                rng: RngPosition::of(&self.data.rng),
                last: self.last,
            })
            .expect("serialisable"),
        }
    }

    fn restore(&mut self, loaded: &Loaded, state: &serde_json::Value) -> Result<()> {
        self.load_state(&|n, s| loaded.get(n, s))
            .map_err(|r| loaded.corrupt(r))?;
        let s: DrqState = serde_json::from_value(state.clone())?;
        self.data.restore(s.next_burst_at, s.bursts, &s.rng)?;
        self.last = s.last;
        Ok(())
    }

    fn describe(&self, meta: &mut RunMeta) {
        meta.replay_bytes = self.data.replay.allocated_bytes();
    }
}

/// Trains DrQ-v2: `run_loop::run::<DrqV2>`.
pub fn train_drqv2(opts: RunOptions<DrqV2Config>) -> Result<(RunSummary, DrqStats)> {
    let (summary, agent) = crate::run_loop::run::<DrqV2>(opts)?;
    Ok((summary, agent.last))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exploration_std_falls_linearly_then_stays() {
        let spec = s2v_envs::make("dmc/cartpole-swingup")
            .unwrap()
            .spec()
            .clone();
        let mut p = DrqV2Config::defaults(&spec).drq;
        p.std_schedule_env_steps = 1000;
        assert_eq!(p.explore_std(0), 1.0);
        assert!((p.explore_std(500) - 0.55).abs() < 1e-12);
        assert!((p.explore_std(1000) - 0.1).abs() < 1e-12);
        assert!((p.explore_std(10_000) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn the_straight_through_clamp_bounds_values_and_keeps_the_gradient() {
        let x = Tensor::from_slice(&[-3.0f32, 0.5, 2.0]).set_requires_grad(true);
        let y = clamp_straight_through(&x);
        let v: Vec<f32> = Vec::try_from(&y.detach()).unwrap();
        assert!(v[0] > -1.0 && v[0] < -0.99 && v[1] == 0.5 && v[2] < 1.0 && v[2] > 0.99);
        y.sum(Kind::Float).backward();
        let g: Vec<f32> = Vec::try_from(&x.grad()).unwrap();
        assert_eq!(g, [1.0, 1.0, 1.0]);
    }
}
