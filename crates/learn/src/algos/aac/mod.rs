//! The visual-RL baseline: Asymmetric Actor-Critic on SAC, as an [`Algorithm`] of the shared
//! run loop. It is the same SAC as the teacher's ([`crate::algos::sac::SacAgent`]) with a pixel actor
//! ([`PixelActor`]: encoder + tanh-Gaussian head) and twin critics on the low-dimensional state:
//! the critics' inputs are built from the batch's `states`, the actor's from its pixels, and
//! neither network is ever handed the other's tensors. Entropy is autotuned toward −|A|.
//! Env steps count control steps (agent steps × action repeat), as in every s2v trainer, and
//! so does the update schedule, the shared off-policy one ([`crate::schedule`]): a burst of
//! `round(training_freq × utd)` updates for every `training_freq` boundary crossed, once
//! `learning_starts` env steps and a batch are collected.
//!
//! **Resume** restores networks, optimizers, temperature and counters, with an empty replay
//! (image buffers are not checkpointed), so it is not bit-identical.

use anyhow::Result;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use s2v_envs::{BatchStep, TaskSpec};

use crate::algos::sac::{SacActor, SacAgent, SacBatch, UpdateStats};
use crate::algos::sac::{SacConfig, SacParams};
use crate::checkpoint::{CheckpointKind, Loaded, PolicySpec};
use crate::config::{ConfigError, EvalConfig, RunConfig};
use crate::config::{PixelEnvConfig, VisualEnvConfig};
use crate::data::image_replay::ImageBatch;
use crate::data::off_policy::OffPolicyImages;
use crate::nets::encoders::{pixels_to_input, EncoderKind};
use crate::nets::visual::{VisualInput, VisualPolicy, VisualPolicyConfig};
use crate::nets::{ActionSample, Activation, MlpConfig, Params, SquashedGaussian, TwinCritic};
use crate::record::{Method, MetricsRow, RunMeta};
use crate::run_loop::{
    AlgoState, Algorithm, BuildCtx, RngPosition, RunOptions, RunSummary, StepCtx, TrainConfig,
};
use crate::toml_config::TomlConfig;

/// Every hyperparameter of an AAC run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AacConfig {
    pub task: String,
    pub run: RunConfig,
    pub env: VisualEnvConfig,
    pub sac: SacParams,
    pub actor: VisualPolicyConfig,
    pub critic: MlpConfig,
    pub log_std_min: f64,
    pub log_std_max: f64,
    pub eval: EvalConfig,
}

impl AacConfig {
    /// Generic defaults (the paper's Adroit AAC column); presets in `s2v-exp` refine them.
    pub fn defaults(spec: &TaskSpec) -> Self {
        let base = SacConfig::defaults(&spec.id);
        let mut run = base.run;
        run.save_buffer = false;
        let mut sac = base.sac;
        sac.gamma = 0.95;
        sac.batch_size = 512;
        sac.buffer_size = 500_000;
        sac.utd = 0.125;
        sac.reward_scale = 1.0;
        Self {
            task: spec.id.clone(),
            run,
            env: VisualEnvConfig {
                num_envs: 8,
                pixels: PixelEnvConfig::for_task(spec),
            },
            sac,
            actor: VisualPolicyConfig {
                encoder: EncoderKind::Adroit128,
                head: MlpConfig {
                    hidden: vec![256, 256],
                    activation: Activation::Relu,
                    layer_norm: false,
                },
                state_input: false,
                trunk: None,
            },
            critic: MlpConfig {
                hidden: vec![256, 256, 256],
                activation: Activation::Relu,
                layer_norm: false,
            },
            log_std_min: -5.0,
            log_std_max: 2.0,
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

impl TomlConfig for AacConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::Invalid(m.to_string()));
        self.run.validate()?;
        self.eval.validate()?;
        self.env.validate()?;
        self.sac.validate()?;
        if self.log_std_min >= self.log_std_max {
            return bad("log_std_min must be below log_std_max");
        }
        Ok(())
    }
}

impl TrainConfig for AacConfig {
    const METHOD: Method = Method::Aac;
    crate::config_accessors!();
    crate::visual_env_accessors!();
}

/// AAC's actor: a visual policy whose head outputs the tanh-Gaussian's mean and log-std.
pub struct PixelActor {
    pub policy: VisualPolicy,
    head: SquashedGaussian,
}

impl PixelActor {
    pub fn new(cfg: &AacConfig, spec: &TaskSpec, device: Device) -> Result<Self> {
        let policy = VisualPolicy::new(
            &cfg.actor,
            cfg.env.pixels.input_shape(spec),
            cfg.actor.state_inputs(spec, "actor.state_input")?,
            &spec.action_low,
            &spec.action_high,
            true,
            cfg.run.seed,
            device,
        )?;
        let head = SquashedGaussian::new(
            &spec.action_low,
            &spec.action_high,
            (cfg.log_std_min, cfg.log_std_max),
            device,
        );
        Ok(Self { policy, head })
    }
}

impl SacActor for PixelActor {
    type Obs = VisualInput;
    fn sample(&self, x: &VisualInput) -> ActionSample {
        self.head.sample(&self.policy.head_output(x))
    }
    fn deterministic(&self, x: &VisualInput) -> Tensor {
        self.head.deterministic(&self.policy.head_output(x))
    }
    fn params(&self) -> &Params {
        &self.policy.params
    }
}

/// A replay batch as tensors on the training device: pixels (and, with state input, the
/// visual state) for the actor, states for the critics.
pub struct Tensors {
    pub pixels: VisualInput,
    pub next_pixels: VisualInput,
    pub states: Tensor,
    pub next_states: Tensor,
    pub actions: Tensor,
    pub rewards: Tensor,
    pub terminated: Tensor,
}

impl Tensors {
    /// `state_inputs`: the leading state entries the actor reads (0: images only).
    #[allow(clippy::too_many_arguments)]
    pub fn from_batch(
        b: &ImageBatch,
        n: usize,
        pix: &PixelEnvConfig,
        state_dim: usize,
        state_inputs: usize,
        action_dim: usize,
        device: Device,
    ) -> Self {
        let f = |v: &[f32], cols: usize| {
            Tensor::from_slice(v)
                .reshape([n as i64, cols as i64])
                .to_device(device)
        };
        let states = f(&b.states, state_dim);
        let next_states = f(&b.next_states, state_dim);
        Self {
            pixels: VisualInput::new(
                pixels_to_input(&b.obs_rgb, &b.obs_depth_m, n, pix.height, pix.width, device),
                &states,
                state_inputs,
            ),
            next_pixels: VisualInput::new(
                pixels_to_input(
                    &b.next_obs_rgb,
                    &b.next_obs_depth_m,
                    n,
                    pix.height,
                    pix.width,
                    device,
                ),
                &next_states,
                state_inputs,
            ),
            states,
            next_states,
            actions: f(&b.actions, action_dim),
            rewards: Tensor::from_slice(&b.rewards).to_device(device),
            terminated: Tensor::from_slice(&b.terminated).to_device(device),
        }
    }

    pub fn as_sac(&self) -> SacBatch<'_, VisualInput> {
        SacBatch {
            actor_obs: &self.pixels,
            next_actor_obs: &self.next_pixels,
            critic_obs: &self.states,
            next_critic_obs: &self.next_states,
            actions: &self.actions,
            rewards: &self.rewards,
            terminated: &self.terminated,
        }
    }
}

/// SAC with a pixel actor and state critics, its image replay and its schedule.
pub struct Aac {
    cfg: AacConfig,
    pub agent: SacAgent<PixelActor>,
    data: OffPolicyImages,
    spec: TaskSpec,
    pub last: UpdateStats,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AacState {
    next_burst_at: u64,
    /// Absent in checkpoints written before the shared schedule (it was not counted).
    #[serde(default)]
    bursts: u64,
    /// The sampling RNG's position.
    rng: RngPosition,
    last: UpdateStats,
}

impl Aac {
    /// The agent alone (for tests of what each network sees).
    pub fn agent(cfg: &AacConfig, spec: &TaskSpec, device: Device) -> Result<SacAgent<PixelActor>> {
        let actor = PixelActor::new(cfg, spec, device)?;
        let critic = TwinCritic::new(
            spec.state_dim,
            spec.action_dim,
            &cfg.critic,
            cfg.run.seed,
            device,
        );
        Ok(SacAgent::from_parts(
            actor,
            critic,
            &cfg.sac,
            spec.action_dim,
            device,
        ))
    }
}

impl Algorithm for Aac {
    type Config = AacConfig;
    const KIND: CheckpointKind = CheckpointKind::AacActor;

    fn build(cfg: &AacConfig, ctx: &BuildCtx) -> Result<Self> {
        let s = &cfg.sac;
        let data = OffPolicyImages::open(
            &cfg.env.pixels,
            ctx.spec,
            s.buffer_size,
            cfg.env.num_envs,
            cfg.run.seed ^ 0xAAC0,
            s.training_freq,
            s.learning_starts,
            s.batch_size,
        )?;
        Ok(Self {
            agent: Self::agent(cfg, ctx.spec, ctx.device)?,
            data,
            spec: ctx.spec.clone(),
            last: UpdateStats::default(),
            cfg: cfg.clone(),
        })
    }

    fn on_reset(&mut self, obs: &BatchStep) -> Result<()> {
        Ok(self.data.start(obs)?)
    }

    fn act(&mut self, obs: &BatchStep, ctx: &StepCtx) -> Result<Vec<f64>> {
        let n = obs.states.len() / self.spec.state_dim;
        if let Some(random) = self.data.warmup(ctx.env_steps, n, &self.spec) {
            return Ok(random);
        }
        anyhow::ensure!(obs.pixels.is_some(), "AAC needs pixel observations");
        let x = VisualInput::of_step(
            obs,
            self.spec.state_dim,
            self.agent.actor.policy.state_inputs(),
            ctx.device,
        );
        Ok(Vec::try_from(
            self.agent
                .act(&x, false)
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
        let s = &self.cfg.sac;
        let updates = self.data.bursts_due(ctx.env_steps) * s.updates_per_burst();
        for _ in 0..updates {
            let b = self.data.replay.sample(s.batch_size, &mut self.data.rng);
            let t = Tensors::from_batch(
                &b,
                s.batch_size,
                &self.cfg.env.pixels,
                self.spec.state_dim,
                self.agent.actor.policy.state_inputs(),
                self.spec.action_dim,
                ctx.device,
            );
            self.last = self.agent.update(&t.as_sac(), &self.last);
        }
        Ok(updates)
    }

    fn eval_action(&self, obs: &BatchStep) -> Tensor {
        let x = VisualInput::of_step(
            obs,
            self.spec.state_dim,
            self.agent.actor.policy.state_inputs(),
            self.agent.device,
        );
        self.agent.act(&x, true)
    }

    fn fill_row(&mut self, row: &mut MetricsRow) {
        // No losses before the first update: absent, not zeros that never happened.
        if self.agent.updates > 0 {
            self.last.fill_row(row);
        }
    }

    fn policy_spec(&self) -> PolicySpec {
        PolicySpec::Visual {
            pixels: self.cfg.env.pixels.clone(),
            policy: self.cfg.actor.clone(),
            gaussian: true,
            state_inputs: self.agent.actor.policy.state_inputs(),
        }
    }

    fn save(&self, _save_replay: bool) -> AlgoState {
        AlgoState {
            tensors: self.agent.state_tensors(),
            replay: None,
            state: serde_json::to_value(AacState {
                next_burst_at: self.data.schedule.next_burst_at,
                bursts: self.data.schedule.bursts,
                rng: RngPosition::of(&self.data.rng),
                last: self.last,
            })
            .expect("serialisable"),
        }
    }

    fn restore(&mut self, loaded: &Loaded, state: &serde_json::Value) -> Result<()> {
        self.agent
            .load_state(&|n, s| loaded.get(n, s))
            .map_err(|r| loaded.corrupt(r))?;
        let s: AacState = serde_json::from_value(state.clone())?;
        self.data.restore(s.next_burst_at, s.bursts, &s.rng)?;
        self.last = s.last;
        Ok(())
    }

    fn describe(&self, meta: &mut RunMeta) {
        meta.replay_bytes = self.data.replay.allocated_bytes();
    }
}

/// Trains AAC: `run_loop::run::<Aac>`.
pub fn train_aac(opts: RunOptions<AacConfig>) -> Result<(RunSummary, UpdateStats)> {
    let (summary, aac) = crate::run_loop::run::<Aac>(opts)?;
    Ok((summary, aac.last))
}
