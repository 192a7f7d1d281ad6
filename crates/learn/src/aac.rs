//! The visual-RL baseline: Asymmetric Actor-Critic on SAC, top to bottom in [`train_aac`].
//!
//! The actor sees only images (through its encoder); the twin critics see only the low-
//! dimensional state and the action. This holds by construction: [`AacAgent::critic_loss`]
//! and the critics' inputs are built from the batch's `states`, the actor's from its pixels,
//! and neither network is ever handed the other's tensors. Entropy is autotuned toward
//! −|A| with the temperature loss written on alpha (not log-alpha), as in the paper's code.
//! Env steps count control steps (agent steps × action repeat), as in every s2v trainer, and
//! so does the update schedule: a burst of `round(training_freq × utd)` updates every
//! `training_freq` env steps once `learning_starts` env steps are collected.
//!
//! **Resume** restores networks, optimizers, temperature, counters and clock, with an empty
//! replay (image buffers are not checkpointed), so it is not bit-identical.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;
use tch::{Device, Kind, Tensor};

use s2v_envs::{TaskSpec, VecEnv};

use crate::adam::Adam;
use crate::config::{ConfigError, EvalConfig, RunConfig, SacParams};
use crate::dagger::save_visual_checkpoint;
use crate::encoders::{pixels_to_input, EncoderKind};
use crate::eval::EvalResult;
use crate::image_replay::ImageBatch;
use crate::nets::{gaussian_log_prob, tanh_log_det, Activation, MlpConfig, TwinCritic};
use crate::run_dir::{git_commit, machine_info, RunDir};
use crate::runtime::{self, VERSIONS};
use crate::toml_config::TomlConfig;
use crate::train::{progress_bar, Timers};
use crate::visual::{
    observations_to_input, open_image_replay, PixelEnvConfig, VisualCheckpoint, VisualEnvConfig,
    VisualPolicy, VisualPolicyConfig,
};
use crate::visual_run::{add_eval, advance, timed, Clock, Counters};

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
        let base = crate::config::SacConfig::defaults(&spec.id);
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
            },
        }
    }
}

impl TomlConfig for AacConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::Invalid(m.to_string()));
        let s = &self.sac;
        self.run.validate()?;
        self.eval.validate()?;
        self.env.validate()?;
        if !(0.0..=1.0).contains(&s.gamma) || !(0.0..=1.0).contains(&s.tau) {
            return bad("sac.gamma and sac.tau must be in [0, 1]");
        }
        if s.batch_size == 0
            || s.buffer_size == 0
            || s.training_freq == 0
            || s.utd.is_nan()
            || s.utd <= 0.0
        {
            return bad(
                "sac.batch_size, sac.buffer_size, sac.training_freq and sac.utd must be positive",
            );
        }
        if self.log_std_min >= self.log_std_max {
            return bad("log_std_min must be below log_std_max");
        }
        Ok(())
    }
}

/// Pixel actor + state critics + temperature.
pub struct AacAgent {
    pub actor: VisualPolicy,
    pub critic: TwinCritic,
    pub log_alpha: Tensor,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    pub alpha_opt: Adam,
    target_entropy: f64,
    log_std: (f64, f64),
    action_dim: i64,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct AacStats {
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub alpha_loss: f64,
    pub alpha: f64,
    pub entropy: f64,
}

/// Sampled action and its log-density, from the actor's pixels only.
pub struct PixelSample {
    pub action: Tensor,
    pub log_prob: Tensor,
}

impl AacAgent {
    pub fn new(cfg: &AacConfig, spec: &TaskSpec, device: Device) -> Result<Self> {
        let input = cfg.env.pixels.input_shape(spec);
        let actor = VisualPolicy::new(
            &cfg.actor,
            input,
            &spec.action_low,
            &spec.action_high,
            true,
            cfg.run.seed,
            device,
        )?;
        let critic = TwinCritic::new(
            spec.state_dim,
            spec.action_dim,
            &cfg.critic,
            cfg.run.seed,
            device,
        );
        let log_alpha = Tensor::from_slice(&[cfg.sac.init_alpha.max(1e-8).ln() as f32])
            .to_device(device)
            .set_requires_grad(true);
        Ok(Self {
            actor_opt: Adam::new(actor.params.tensors(), cfg.sac.lr_actor),
            critic_opt: Adam::new(critic.online_params(), cfg.sac.lr_critic),
            alpha_opt: Adam::new(vec![log_alpha.shallow_clone()], cfg.sac.lr_alpha),
            actor,
            critic,
            log_alpha,
            target_entropy: cfg.sac.target_entropy.unwrap_or(-(spec.action_dim as f64)),
            log_std: (cfg.log_std_min, cfg.log_std_max),
            action_dim: spec.action_dim as i64,
        })
    }

    pub fn alpha(&self) -> f64 {
        self.log_alpha.exp().double_value(&[0])
    }

    /// A reparameterised sample from the tanh-Gaussian on the actor's features of `pixels`.
    pub fn sample(&self, pixels: &Tensor) -> PixelSample {
        let out = self.actor.head_output(pixels);
        let mean = out.narrow(-1, 0, self.action_dim);
        let raw = out.narrow(-1, self.action_dim, self.action_dim);
        let (lo, hi) = self.log_std;
        let log_std = (raw.tanh() + 1.0) * (0.5 * (hi - lo)) + lo;
        let noise = mean.randn_like();
        let pre = &mean + log_std.exp() * &noise;
        let action = self.actor.squash(&pre.tanh());
        // The squash's scale is 1 for [-1, 1] bounds; other bounds add a constant, which the
        // temperature absorbs, as in SAC implementations with bounded actions.
        let log_prob = gaussian_log_prob(&noise, &log_std) - tanh_log_det(&pre);
        PixelSample { action, log_prob }
    }

    /// Critic loss on a batch: states and actions only reach the critics.
    pub fn critic_loss(&self, b: &Tensors, alpha: f64, gamma: f64, reward_scale: f64) -> Tensor {
        let target = tch::no_grad(|| {
            let next = self.sample(&b.next_pixels);
            let q_next =
                self.critic.min_target(&b.next_states, &next.action) - alpha * next.log_prob;
            &b.rewards * reward_scale + (1.0 - &b.terminated) * gamma * q_next
        });
        let q1 = self.critic.q1.forward(&b.states, &b.actions);
        let q2 = self.critic.q2.forward(&b.states, &b.actions);
        (q1 - &target).square().mean(Kind::Float) + (q2 - &target).square().mean(Kind::Float)
    }

    /// One SAC update (critics, actor, temperature, targets).
    pub fn update(&mut self, b: &Tensors, cfg: &SacParams) -> AacStats {
        let alpha = self.alpha();
        let critic_loss = self.critic_loss(b, alpha, cfg.gamma, cfg.reward_scale);
        self.critic_opt.minimize(&critic_loss);
        let s = self.sample(&b.pixels);
        let q = self
            .critic
            .q1
            .forward(&b.states, &s.action)
            .minimum(&self.critic.q2.forward(&b.states, &s.action));
        let actor_loss = (alpha * &s.log_prob - q).mean(Kind::Float);
        self.actor_opt.minimize(&actor_loss);
        let mut alpha_loss = 0.0;
        if cfg.autotune {
            let lp = s.log_prob.detach();
            let loss = -(self.log_alpha.exp() * (lp + self.target_entropy)).mean(Kind::Float);
            self.alpha_opt.minimize(&loss);
            alpha_loss = loss.double_value(&[]);
        }
        self.critic.update_targets(cfg.tau);
        AacStats {
            critic_loss: critic_loss.double_value(&[]),
            actor_loss: actor_loss.double_value(&[]),
            alpha_loss,
            alpha: self.alpha(),
            entropy: -s.log_prob.mean(Kind::Float).double_value(&[]),
        }
    }

    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut t: Vec<(String, Tensor)> = Vec::new();
        for (prefix, q) in [
            ("critic.q1.", &self.critic.q1),
            ("critic.q2.", &self.critic.q2),
            ("critic.q1_target.", &self.critic.q1_target),
            ("critic.q2_target.", &self.critic.q2_target),
        ] {
            t.extend(
                q.params
                    .named()
                    .iter()
                    .map(|(n, x)| (format!("{prefix}{n}"), x.shallow_clone())),
            );
        }
        t.push(("log_alpha".into(), self.log_alpha.shallow_clone()));
        t.extend(self.critic_opt.state("critic_opt"));
        t.extend(self.alpha_opt.state("alpha_opt"));
        t
    }
}

/// A replay batch as tensors on the training device.
pub struct Tensors {
    pub pixels: Tensor,
    pub next_pixels: Tensor,
    pub states: Tensor,
    pub next_states: Tensor,
    pub actions: Tensor,
    pub rewards: Tensor,
    pub terminated: Tensor,
}

impl Tensors {
    pub fn from_batch(
        b: &ImageBatch,
        n: usize,
        pix: &PixelEnvConfig,
        state_dim: usize,
        action_dim: usize,
        device: Device,
    ) -> Self {
        let f = |v: &[f32], cols: usize| {
            Tensor::from_slice(v)
                .reshape([n as i64, cols as i64])
                .to_device(device)
        };
        Self {
            pixels: pixels_to_input(&b.obs_rgb, &b.obs_depth_m, n, pix.height, pix.width, device),
            next_pixels: pixels_to_input(
                &b.next_obs_rgb,
                &b.next_obs_depth_m,
                n,
                pix.height,
                pix.width,
                device,
            ),
            states: f(&b.states, state_dim),
            next_states: f(&b.next_states, state_dim),
            actions: f(&b.actions, action_dim),
            rewards: Tensor::from_slice(&b.rewards).to_device(device),
            terminated: Tensor::from_slice(&b.terminated).to_device(device),
        }
    }
}

pub struct AacOptions {
    pub config: AacConfig,
    pub out_dir: PathBuf,
    pub resume: bool,
    pub stop_after_env_steps: Option<u64>,
}

#[derive(Clone, Debug)]
pub struct AacSummary {
    pub run_dir: PathBuf,
    pub env_steps: u64,
    pub updates: u64,
    pub last_eval: Option<EvalResult>,
    pub timers: Timers,
    pub last_stats: AacStats,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct AacProgress {
    counters: Counters,
    next_burst_at: u64,
    last: AacStats,
}

pub fn train_aac(opts: AacOptions) -> Result<AacSummary> {
    let mut cfg = opts.config.clone();
    let ckpt_dir = opts.out_dir.join("checkpoints");
    let resumed = if opts.resume {
        let ckpt = VisualCheckpoint::load(&ckpt_dir, Device::Cpu).with_context(|| {
            format!("--resume {}: no usable checkpoint", opts.out_dir.display())
        })?;
        cfg = serde_json::from_value(ckpt.sidecar.training["config"].clone())
            .context("checkpoint has no readable config")?;
        Some(ckpt)
    } else {
        None
    };
    cfg.validate()?;
    let (rt, env_threads) = runtime::init_for_run(&cfg.run).map_err(anyhow::Error::msg)?;
    let device = rt.torch_device;
    let pix = cfg.env.pixels.clone();
    let factory = pix.factory(&cfg.task);
    let spec = factory(0).context("building the task")?.spec().clone();
    let mut replay = open_image_replay(&pix, &spec, cfg.sac.buffer_size, cfg.env.num_envs)?;
    runtime::seed_torch(cfg.run.seed, 2, 0);
    let mut agent = AacAgent::new(&cfg, &spec, device)?;
    let mut p = AacProgress {
        counters: Counters::new(cfg.run.log_every, cfg.eval.every, cfg.run.checkpoint_every),
        next_burst_at: cfg.sac.learning_starts.max(cfg.sac.training_freq),
        ..Default::default()
    };
    let mut run = match &resumed {
        Some(ckpt) => {
            ckpt.check_task(&spec)?;
            crate::nets::copy_params(&agent.actor.params, &ckpt.policy.params);
            p = serde_json::from_value(ckpt.sidecar.training["progress"].clone())
                .context("checkpoint has no readable progress")?;
            let weights = ckpt.path.parent().unwrap().join(&ckpt.sidecar.weights);
            let tensors =
                Tensor::read_safetensors(&weights).context("reading checkpoint tensors")?;
            let get = |name: &str, _shape: &[i64]| {
                tensors
                    .iter()
                    .find(|(n, _)| n == name)
                    .map(|(_, t)| t.to_device(device))
                    .ok_or(format!("tensor '{name}' is missing"))
            };
            for (dst, _) in agent.state_tensors().iter().zip(0..) {
                let src = get(&dst.0, &[]).map_err(anyhow::Error::msg)?;
                if !dst.0.contains("_opt") {
                    tch::no_grad(|| dst.1.shallow_clone().copy_(&src));
                }
            }
            agent
                .actor_opt
                .load_state("opt", &get)
                .map_err(anyhow::Error::msg)?;
            agent
                .critic_opt
                .load_state("critic_opt", &get)
                .map_err(anyhow::Error::msg)?;
            agent
                .alpha_opt
                .load_state("alpha_opt", &get)
                .map_err(anyhow::Error::msg)?;
            RunDir::resume(&opts.out_dir, p.counters.env_steps)?
        }
        None => {
            let run = RunDir::create(&opts.out_dir)?;
            run.write_text("config.toml", &cfg.to_toml())?;
            let meta = json!({
                "kind": "aac",
                "task": spec,
                "seed": cfg.run.seed,
                "total_env_steps": cfg.run.total_env_steps,
                "versions": VERSIONS.to_json(),
                "git_commit": git_commit(),
                "machine": machine_info(),
                "real_assets": s2v_envs::maniskill::real_asset_dirs(),
                "runtime": rt,
                "env_threads": env_threads,
                "visual_preset": pix.preset.as_str(),
                "replay_bytes": replay.allocated_bytes(),
            });
            run.write_text("meta.json", &serde_json::to_string_pretty(&meta)?)?;
            run
        }
    };
    let clock = Clock::resume_from(p.counters.timers.wall);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.run.seed ^ 0xAAC0 ^ p.counters.env_steps);
    let n = cfg.env.num_envs;
    let (sd, ad) = (spec.state_dim, spec.action_dim);
    let mut venv = VecEnv::new(
        factory.clone(),
        n,
        env_threads,
        cfg.run.seed.wrapping_add(p.counters.train_episodes),
    )?;
    let mut batch = venv.reset()?;
    replay.start_batch(&batch)?;
    let bar = progress_bar(
        cfg.run.progress,
        cfg.run.total_env_steps,
        p.counters.env_steps,
    );
    let stop_at = opts.stop_after_env_steps.unwrap_or(u64::MAX);
    let per_burst = cfg.sac.updates_per_burst();
    let mut spent = cfg.run.budget_spent(p.counters.env_steps, clock.now());
    while !spent && p.counters.env_steps < stop_at {
        let mut act_wall = 0.0;
        let actions: Vec<f64> = timed(&mut act_wall, || {
            if p.counters.env_steps < cfg.sac.learning_starts {
                (0..n)
                    .flat_map(|_| {
                        spec.action_low
                            .iter()
                            .zip(&spec.action_high)
                            .map(|(&l, &h)| rng.gen_range(l..=h))
                            .collect::<Vec<_>>()
                    })
                    .collect()
            } else {
                tch::no_grad(|| {
                    let x = observations_to_input(batch.pixels.as_ref().unwrap(), device);
                    Vec::try_from(
                        agent
                            .sample(&x)
                            .action
                            .to_kind(Kind::Double)
                            .to_device(Device::Cpu)
                            .flatten(0, -1),
                    )
                    .unwrap()
                })
            }
        });
        let t = std::time::Instant::now();
        let next = venv.step(&actions)?;
        let step_wall = t.elapsed().as_secs_f64();
        let taken: Vec<f32> = actions.iter().map(|&x| x as f32).collect();
        replay.push_batch(&next, &taken, 0)?;
        p.counters
            .record_collect(&next, step_wall, act_wall, n, pix.action_repeat);
        batch = next;

        if p.counters.env_steps >= p.next_burst_at
            && p.counters.env_steps >= cfg.sac.learning_starts
        {
            let mut wall = 0.0;
            timed(&mut wall, || {
                for _ in 0..per_burst {
                    let b = replay.sample(cfg.sac.batch_size, &mut rng);
                    let t = Tensors::from_batch(&b, cfg.sac.batch_size, &pix, sd, ad, device);
                    p.last = agent.update(&t, &cfg.sac);
                    p.counters.updates += 1;
                }
            });
            p.counters.timers.update += wall;
            while p.next_burst_at <= p.counters.env_steps {
                p.next_burst_at += cfg.sac.training_freq;
            }
        }

        let steps = p.counters.env_steps;
        spent = cfg.run.budget_spent(steps, clock.now());
        let final_step = spent || steps >= stop_at;
        let mut eval_now = None;
        if steps >= p.counters.next_eval_at || spent {
            let e = timed(&mut p.counters.timers.eval, || {
                crate::eval::evaluate_with(
                    factory.clone(),
                    cfg.eval.episodes,
                    env_threads,
                    cfg.run.seed + cfg.eval.seed_offset,
                    &|b| {
                        tch::no_grad(|| {
                            agent
                                .actor
                                .act(&observations_to_input(b.pixels.as_ref().unwrap(), device))
                        })
                    },
                )
            })?;
            advance(&mut p.counters.next_eval_at, steps, cfg.eval.every);
            bar.set_message(format!(
                "eval return {:.1} success {:.2}",
                e.mean_return, e.success_rate
            ));
            p.counters.last_eval = Some(e.clone());
            eval_now = Some(e);
        }
        if steps >= p.counters.next_log_at || eval_now.is_some() || final_step {
            p.counters.timers.wall = clock.now();
            let mut line = p.counters.log_line();
            line["critic_loss"] = json!(p.last.critic_loss);
            line["actor_loss"] = json!(p.last.actor_loss);
            line["alpha_loss"] = json!(p.last.alpha_loss);
            line["alpha"] = json!(p.last.alpha);
            line["entropy"] = json!(p.last.entropy);
            if let Some(e) = &eval_now {
                add_eval(&mut line, e);
            }
            run.log(&line)?;
            advance(&mut p.counters.next_log_at, steps, cfg.run.log_every);
        }
        if steps >= p.counters.next_ckpt_at || final_step {
            p.counters.timers.wall = clock.now();
            let mut wall = 0.0;
            let extra = agent.state_tensors();
            timed(&mut wall, || {
                save_visual_checkpoint(
                    &run.checkpoints(),
                    &cfg,
                    &spec,
                    &agent.actor,
                    &agent.actor_opt,
                    &p,
                    "aac_actor",
                    true,
                    &extra,
                )
            })?;
            p.counters.timers.checkpoint += wall;
            advance(
                &mut p.counters.next_ckpt_at,
                steps,
                cfg.run.checkpoint_every,
            );
        }
        bar.set_position(steps);
    }
    bar.finish_and_clear();
    if !spent && opts.stop_after_env_steps.is_none() {
        bail!("run ended before its budget");
    }
    Ok(AacSummary {
        run_dir: run.path.clone(),
        env_steps: p.counters.env_steps,
        updates: p.counters.updates,
        last_eval: p.counters.last_eval.clone(),
        timers: p.counters.timers.clone(),
        last_stats: p.last,
    })
}
