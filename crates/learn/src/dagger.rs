//! Stage 2 of S2V: a visual student trained by off-policy DAgger from a state teacher
//! (Algorithm 1 of the paper), top to bottom in one function, [`train_dagger`].
//!
//! Each round the student acts deterministically for `n_collect` env steps; the teacher labels
//! every visited state with its deterministic action (tanh of the mean; the teacher is never
//! executed, β = 0); the (image, label) pairs go into the replay; then the student takes up to
//! `n_collect × utd` Adam steps on the MSE, stopping as soon as a minibatch loss is below
//! `bc_threshold` (at least one step per round). Ablations: `buffer = "on_policy"` trains only
//! on the latest round; `early_stop = false` always takes the full number of updates.
//!
//! Env steps are counted as the environment's control steps (agent steps × action repeat).
//! The student's action repeat defaults to the teacher's, so that every label is the action
//! the teacher would have taken for exactly that control interval.
//!
//! **Resume** continues from the latest checkpoint's student weights, Adam moments, counters
//! and clock with an empty replay (image buffers are too large to checkpoint); the run goes on
//! but is not bit-identical to an uninterrupted one.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;
use tch::{Kind, Tensor};

use s2v_envs::{TaskSpec, VecEnv};

use crate::adam::Adam;
use crate::checkpoint::PolicyCheckpoint;
use crate::config::{ConfigError, EvalConfig, RunConfig};
use crate::encoders::{pixels_to_input, EncoderKind};
use crate::eval::EvalResult;
use crate::nets::{Activation, MlpConfig};
use crate::run_dir::{git_commit, machine_info, RunDir};
use crate::runtime::{self, VERSIONS};
use crate::toml_config::TomlConfig;
use crate::train::{progress_bar, Timers};
use crate::visual::{
    observations_to_input, open_image_replay, write_visual_checkpoint, PixelEnvConfig,
    VisualCheckpoint, VisualEnvConfig, VisualPolicy, VisualPolicyConfig, VisualSidecar,
    VISUAL_FORMAT, VISUAL_FORMAT_VERSION,
};
use crate::visual_run::{add_eval, advance, timed, Clock, Counters};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BufferMode {
    /// Keep every round in a replay buffer (the paper's choice).
    OffPolicy,
    /// Train only on the latest round (the paper's ablation).
    OnPolicy,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaggerParams {
    pub buffer_size: usize,
    pub lr: f64,
    /// Env steps (summed over envs) collected per round.
    pub n_collect: u64,
    pub batch_size: usize,
    /// Updates allowed per collected env step: a round allows `n_collect × utd` updates.
    pub utd: f64,
    /// Stop a round's updates once a minibatch MSE is below this.
    pub bc_threshold: f64,
    /// Env steps collected before the first update.
    pub learning_starts: u64,
    pub buffer: BufferMode,
    pub early_stop: bool,
}

/// Every hyperparameter of a DAgger run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaggerConfig {
    pub task: String,
    pub run: RunConfig,
    pub env: VisualEnvConfig,
    pub dagger: DaggerParams,
    pub student: VisualPolicyConfig,
    pub eval: EvalConfig,
}

impl DaggerConfig {
    /// Generic defaults (the paper's Adroit column); presets in `s2v-exp` refine them.
    pub fn defaults(spec: &TaskSpec) -> Self {
        let mut run = crate::config::SacConfig::defaults(&spec.id).run;
        run.total_env_steps = 1_000_000;
        run.save_buffer = false;
        Self {
            task: spec.id.clone(),
            run,
            env: VisualEnvConfig {
                num_envs: 8,
                pixels: PixelEnvConfig::for_task(spec),
            },
            dagger: DaggerParams {
                buffer_size: 500_000,
                lr: 3e-4,
                n_collect: 64,
                batch_size: 512,
                utd: 0.5,
                bc_threshold: 0.1,
                learning_starts: 4_000,
                buffer: BufferMode::OffPolicy,
                early_stop: true,
            },
            student: VisualPolicyConfig {
                encoder: EncoderKind::Adroit128,
                head: MlpConfig {
                    hidden: vec![256, 256],
                    activation: Activation::Relu,
                    layer_norm: false,
                },
            },
            eval: EvalConfig {
                every: 20_000,
                episodes: 10,
                seed_offset: 1_000_000,
            },
        }
    }

    /// Updates allowed in one round.
    pub fn max_updates_per_round(&self) -> u64 {
        ((self.dagger.n_collect as f64 * self.dagger.utd).round() as u64).max(1)
    }
}

impl TomlConfig for DaggerConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::Invalid(m.to_string()));
        let d = &self.dagger;
        self.run.validate()?;
        self.eval.validate()?;
        self.env.validate()?;
        if d.buffer_size == 0 || d.batch_size == 0 || d.n_collect == 0 {
            return bad(
                "dagger.buffer_size, dagger.batch_size and dagger.n_collect must be positive",
            );
        }
        if !d.utd.is_finite()
            || d.utd <= 0.0
            || d.lr.is_nan()
            || d.lr <= 0.0
            || d.bc_threshold < 0.0
        {
            return bad(
                "dagger.utd and dagger.lr must be positive and dagger.bc_threshold non-negative",
            );
        }
        Ok(())
    }
}

pub struct DaggerOptions {
    pub config: DaggerConfig,
    /// The stage-1 checkpoint (file, sidecar or run directory).
    pub teacher: PathBuf,
    pub out_dir: PathBuf,
    pub resume: bool,
    /// Stop (as if killed) once this many env steps are done; for tests.
    pub stop_after_env_steps: Option<u64>,
}

#[derive(Clone, Debug)]
pub struct DaggerSummary {
    pub run_dir: PathBuf,
    pub env_steps: u64,
    pub updates: u64,
    pub rounds: u64,
    pub last_eval: Option<EvalResult>,
    pub timers: Timers,
    pub last_bc_loss: f64,
    /// Mean fraction of the allowed updates that rounds used.
    pub mean_update_fraction: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct DaggerProgress {
    counters: Counters,
    rounds: u64,
    last_bc_loss: f64,
    fraction_sum: f64,
    trained_rounds: u64,
}

/// The teacher run's own totals (env steps, wall-clock), from its run directory if found.
pub fn teacher_totals(teacher: &PolicyCheckpoint) -> (u64, f64) {
    let run = teacher.path.parent().and_then(Path::parent);
    let last = run
        .and_then(|r| crate::run_dir::read_metrics(r).ok())
        .and_then(|lines| lines.into_iter().rev().find(|l| l["env_steps"].is_u64()));
    match last {
        Some(l) => (
            l["env_steps"].as_u64().unwrap_or(teacher.sidecar.env_steps),
            l["wall_s"].as_f64().unwrap_or(0.0),
        ),
        None => (teacher.sidecar.env_steps, 0.0),
    }
}

/// Runs stage 2 and returns what it did.
pub fn train_dagger(opts: DaggerOptions) -> Result<DaggerSummary> {
    let mut cfg = opts.config.clone();
    let ckpt_dir = opts.out_dir.join("checkpoints");
    let resumed = if opts.resume {
        let ckpt = VisualCheckpoint::load(&ckpt_dir, tch::Device::Cpu).with_context(|| {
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

    let teacher = PolicyCheckpoint::load(&opts.teacher, device)
        .with_context(|| format!("loading the teacher {}", opts.teacher.display()))?;
    let pix = cfg.env.pixels.clone();
    let factory = pix.factory(&cfg.task);
    let spec = factory(0).context("building the task")?.spec().clone();
    teacher
        .check_task(&spec)
        .context("the teacher does not fit this task")?;
    let (teacher_steps, teacher_wall) = teacher_totals(&teacher);

    let mut replay = open_image_replay(&pix, &spec, cfg.dagger.buffer_size, cfg.env.num_envs)?;
    let student = VisualPolicy::new(
        &cfg.student,
        pix.input_shape(&spec),
        &spec.action_low,
        &spec.action_high,
        false,
        cfg.run.seed,
        device,
    )?;
    let mut opt = Adam::new(student.params.tensors(), cfg.dagger.lr);
    let mut p = DaggerProgress {
        counters: Counters::new(cfg.run.log_every, cfg.eval.every, cfg.run.checkpoint_every),
        ..Default::default()
    };

    let mut run = match &resumed {
        Some(ckpt) => {
            ckpt.check_task(&spec)?;
            crate::nets::copy_params(&student.params, &ckpt.policy.params);
            p = serde_json::from_value(ckpt.sidecar.training["progress"].clone())
                .context("checkpoint has no readable progress")?;
            let weights = ckpt.path.parent().unwrap().join(&ckpt.sidecar.weights);
            let tensors = Tensor::read_safetensors(&weights).context("reading optimizer state")?;
            let get = |name: &str, _shape: &[i64]| {
                tensors
                    .iter()
                    .find(|(n, _)| n == name)
                    .map(|(_, t)| t.to_device(device))
                    .ok_or(format!("tensor '{name}' is missing"))
            };
            opt.load_state("opt", &get).map_err(anyhow::Error::msg)?;
            RunDir::resume(&opts.out_dir, p.counters.env_steps)?
        }
        None => {
            let run = RunDir::create(&opts.out_dir)?;
            run.write_text("config.toml", &cfg.to_toml())?;
            let meta = json!({
                "kind": "dagger",
                "task": spec,
                "seed": cfg.run.seed,
                "total_env_steps": cfg.run.total_env_steps,
                "teacher": {"checkpoint": teacher.path, "env_steps": teacher_steps, "wall_s": teacher_wall, "task": teacher.sidecar.task_id},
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
    let mut rounds_log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(run.path.join("rounds.jsonl"))?;

    let clock = Clock::resume_from(p.counters.timers.wall);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.run.seed ^ p.counters.env_steps);
    // Episodes restart on resume: the env seeds move on so no episode is replayed.
    let mut venv = VecEnv::new(
        factory.clone(),
        cfg.env.num_envs,
        env_threads,
        cfg.run.seed.wrapping_add(p.rounds),
    )?;
    let mut batch = venv.reset()?;
    replay.start_batch(&batch)?;
    let n = cfg.env.num_envs;
    let sd = spec.state_dim;
    let bar = progress_bar(
        cfg.run.progress,
        cfg.run.total_env_steps,
        p.counters.env_steps,
    );
    let max_updates = cfg.max_updates_per_round();
    // `n_collect` counts env (control) steps: each vectorised step adds num_envs × repeat.
    let per_vec_step = (n * pix.action_repeat) as u64;
    let vec_steps_per_round = cfg.dagger.n_collect.div_ceil(per_vec_step).max(1);
    let stop_at = opts.stop_after_env_steps.unwrap_or(u64::MAX);
    let (mut since_log_loss, mut since_log_taken, mut since_log_rounds) = (0.0, 0u64, 0u64);

    let mut spent = cfg.run.budget_spent(p.counters.env_steps, clock.now());
    while !spent && p.counters.env_steps < stop_at {
        p.rounds += 1;
        let round = p.rounds as u32;
        for _ in 0..vec_steps_per_round {
            let mut act_wall = 0.0;
            let (actions, labels) = timed(&mut act_wall, || {
                tch::no_grad(|| {
                    let x = observations_to_input(batch.pixels.as_ref().unwrap(), device);
                    let actions: Vec<f64> = Vec::try_from(
                        student
                            .act(&x)
                            .to_kind(Kind::Double)
                            .to_device(tch::Device::Cpu)
                            .flatten(0, -1),
                    )
                    .unwrap();
                    let states = Tensor::from_slice(&batch.states).reshape([n as i64, sd as i64]);
                    let labels: Vec<f32> = Vec::try_from(
                        teacher
                            .act(&states)
                            .to_kind(Kind::Float)
                            .to_device(tch::Device::Cpu)
                            .flatten(0, -1),
                    )
                    .unwrap();
                    (actions, labels)
                })
            });
            let t = std::time::Instant::now();
            let next = venv.step(&actions)?;
            let step_wall = t.elapsed().as_secs_f64();
            replay.push_batch(&next, &labels, round)?;
            p.counters
                .record_collect(&next, step_wall, act_wall, n, pix.action_repeat);
            batch = next;
        }

        if p.counters.env_steps >= cfg.dagger.learning_starts && !replay.is_empty() {
            let mut taken = 0;
            let mut loss_value = f64::NAN;
            let mut update_wall = 0.0;
            timed(&mut update_wall, || {
                for _ in 0..max_updates {
                    let b = match cfg.dagger.buffer {
                        BufferMode::OffPolicy => replay.sample(cfg.dagger.batch_size, &mut rng),
                        BufferMode::OnPolicy => {
                            replay.sample_round(cfg.dagger.batch_size, round, &mut rng)
                        }
                    };
                    let x = pixels_to_input(
                        &b.obs_rgb,
                        &b.obs_depth_m,
                        cfg.dagger.batch_size,
                        pix.height,
                        pix.width,
                        device,
                    );
                    let target = Tensor::from_slice(&b.actions)
                        .reshape([cfg.dagger.batch_size as i64, spec.action_dim as i64])
                        .to_device(device);
                    let loss = (student.act(&x) - target).square().mean(Kind::Float);
                    opt.minimize(&loss);
                    taken += 1;
                    loss_value = loss.double_value(&[]);
                    if cfg.dagger.early_stop && loss_value < cfg.dagger.bc_threshold {
                        break;
                    }
                }
            });
            p.counters.timers.update += update_wall;
            p.counters.updates += taken;
            p.last_bc_loss = loss_value;
            let fraction = taken as f64 / max_updates as f64;
            p.fraction_sum += fraction;
            p.trained_rounds += 1;
            since_log_loss += loss_value;
            since_log_taken += taken;
            since_log_rounds += 1;
            use std::io::Write;
            writeln!(
                rounds_log,
                "{}",
                json!({"round": p.rounds, "env_steps": p.counters.env_steps, "bc_loss": loss_value, "updates_taken": taken, "updates_allowed": max_updates, "fraction_used": fraction})
            )?;
        }

        let steps = p.counters.env_steps;
        spent = cfg.run.budget_spent(steps, clock.now());
        let final_round = spent || steps >= stop_at;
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
                            student.act(&observations_to_input(b.pixels.as_ref().unwrap(), device))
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
        if steps >= p.counters.next_log_at || eval_now.is_some() || final_round {
            p.counters.timers.wall = clock.now();
            let mut line = p.counters.log_line();
            line["rounds"] = json!(p.rounds);
            if since_log_rounds > 0 {
                line["bc_loss"] = json!(since_log_loss / since_log_rounds as f64);
                line["updates_per_round"] = json!(since_log_taken as f64 / since_log_rounds as f64);
                line["update_fraction_used"] =
                    json!(since_log_taken as f64 / (since_log_rounds * max_updates) as f64);
            }
            (since_log_loss, since_log_taken, since_log_rounds) = (0.0, 0, 0);
            if let Some(e) = &eval_now {
                add_eval(&mut line, e);
            }
            line["teacher_env_steps"] = json!(teacher_steps);
            line["s2v_total_env_steps"] = json!(teacher_steps + steps);
            line["s2v_total_wall_s"] = json!(teacher_wall + p.counters.timers.wall);
            run.log(&line)?;
            advance(&mut p.counters.next_log_at, steps, cfg.run.log_every);
        }
        if steps >= p.counters.next_ckpt_at || final_round {
            let mut ckpt_wall = 0.0;
            p.counters.timers.wall = clock.now();
            timed(&mut ckpt_wall, || {
                save_visual_checkpoint(
                    &run.checkpoints(),
                    &cfg,
                    &spec,
                    &student,
                    &opt,
                    &p,
                    "dagger_student",
                    false,
                    &[],
                )
            })?;
            p.counters.timers.checkpoint += ckpt_wall;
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
    Ok(DaggerSummary {
        run_dir: run.path.clone(),
        env_steps: p.counters.env_steps,
        updates: p.counters.updates,
        rounds: p.rounds,
        last_eval: p.counters.last_eval.clone(),
        timers: p.counters.timers.clone(),
        last_bc_loss: p.last_bc_loss,
        mean_update_fraction: if p.trained_rounds > 0 {
            p.fraction_sum / p.trained_rounds as f64
        } else {
            0.0
        },
    })
}

/// Writes a visual policy checkpoint (weights + Adam moments + everything needed to resume).
#[allow(clippy::too_many_arguments)]
pub(crate) fn save_visual_checkpoint<C: Serialize, P: Serialize>(
    dir: &Path,
    cfg: &C,
    spec: &TaskSpec,
    policy: &VisualPolicy,
    opt: &Adam,
    progress: &P,
    kind: &str,
    gaussian: bool,
    extra: &[(String, Tensor)],
) -> Result<()> {
    let config = serde_json::to_value(cfg)?;
    let pixels: PixelEnvConfig = serde_json::from_value(config["env"]["pixels"].clone())?;
    let policy_cfg: VisualPolicyConfig = serde_json::from_value(
        config[if kind == "aac_actor" {
            "actor"
        } else {
            "student"
        }]
        .clone(),
    )?;
    let mut tensors: Vec<(String, Tensor)> = policy
        .params
        .named()
        .iter()
        .map(|(n, t)| (n.clone(), t.shallow_clone()))
        .collect();
    tensors.extend(opt.state("opt"));
    tensors.extend(extra.iter().map(|(n, t)| (n.clone(), t.shallow_clone())));
    let steps = serde_json::to_value(progress)?["counters"]["env_steps"]
        .as_u64()
        .unwrap_or(0);
    let updates = serde_json::to_value(progress)?["counters"]["updates"]
        .as_u64()
        .unwrap_or(0);
    let sidecar = VisualSidecar {
        format: VISUAL_FORMAT.into(),
        format_version: VISUAL_FORMAT_VERSION,
        kind: kind.into(),
        task_id: spec.id.clone(),
        state_dim: spec.state_dim,
        action_dim: spec.action_dim,
        action_low: spec.action_low.clone(),
        action_high: spec.action_high.clone(),
        pixels,
        policy: policy_cfg,
        gaussian,
        env_steps: steps,
        updates,
        versions: VERSIONS.to_json(),
        weights: String::new(),
        tensors: Vec::new(),
        training: json!({"config": config, "progress": progress}),
    };
    write_visual_checkpoint(dir, sidecar, &tensors)?;
    Ok(())
}
