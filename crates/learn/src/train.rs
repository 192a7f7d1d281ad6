//! The SAC training loop over a [`VecEnv`], with evaluation, metrics, checkpoints and resume.
//!
//! **Resume**: a checkpoint stores every tensor of the agent (networks, targets, temperature,
//! Adam moments), the replay buffer (when `run.save_buffer`, the default), the sampling RNG's
//! position, the counters and timers. The environments cannot be snapshotted mid-episode, so
//! the training envs are rebuilt after *every* checkpoint (in the uninterrupted run too) with
//! a seed derived from the run seed and the env step; a checkpoint therefore truncates the
//! running episodes (a time-limit cut: they bootstrap). With `checkpoint_every` a multiple of
//! `num_envs * episode_len` nothing is cut for fixed-length tasks. Libtorch's noise is reseeded
//! from (seed, phase, counter) before each action and update burst. Together this makes a
//! resumed run reproduce the uninterrupted run's metrics on the CPU. Without a saved buffer,
//! a resumed run starts from an empty buffer (and differs).

use crate::toml_config::TomlConfig;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;
use tch::Tensor;

use s2v_envs::{EnvFactory, EnvOptions, TaskSpec, VecEnv};

use crate::checkpoint::{self, Loaded, Sidecar};
use crate::config::SacConfig;
use crate::eval::{evaluate, EvalResult};
use crate::replay::ReplayBuffer;
use crate::run_dir::{git_commit, machine_info, RunDir};
use crate::runtime::{self, VERSIONS};
use crate::sac::{AgentShape, SacAgent, UpdateStats};

const PHASE_ACT: u64 = 1;
const PHASE_UPDATE: u64 = 2;

pub struct TrainOptions {
    pub config: SacConfig,
    pub out_dir: PathBuf,
    /// Continue the run in `out_dir` from its latest checkpoint.
    pub resume: bool,
    /// Builds training/eval envs; `None` = the registry's task with `env.action_repeat`.
    pub factory: Option<EnvFactory>,
    /// Stop (as if killed) once this many env steps are done; for tests of resume.
    pub stop_after_env_steps: Option<u64>,
    /// Recorded in `meta.json` for runs that render.
    pub visual_preset: Option<String>,
}

/// Non-overlapping wall-clock per phase, seconds.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Timers {
    pub collect: f64,
    pub update: f64,
    pub eval: f64,
    pub render: f64,
    pub checkpoint: f64,
    /// Wall-clock of the whole run so far, across resumes.
    pub wall: f64,
}

/// Counters and positions a checkpoint must carry to continue exactly.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Progress {
    env_steps: u64,
    bursts: u64,
    next_burst_at: u64,
    next_log_at: u64,
    next_eval_at: u64,
    next_ckpt_at: u64,
    /// ChaCha8 word position of the sampling RNG (as a decimal string: it is a u128).
    rng_word_pos: String,
    pending_returns: Vec<f64>,
    pending_lengths: Vec<f64>,
    train_episodes: u64,
    last_eval: Option<EvalResult>,
    last_stats: [f64; 6],
    timers: Timers,
}

#[derive(Clone, Debug)]
pub struct TrainSummary {
    pub run_dir: PathBuf,
    pub env_steps: u64,
    pub updates: u64,
    pub last_eval: Option<EvalResult>,
    pub timers: Timers,
    /// Set when the run stopped early on `stop_after_env_steps`.
    pub interrupted: bool,
}

fn stats_to_array(s: &UpdateStats) -> [f64; 6] {
    [
        s.critic_loss,
        s.actor_loss,
        s.alpha_loss,
        s.alpha,
        s.entropy,
        s.q_mean,
    ]
}
fn stats_from_array(a: [f64; 6]) -> UpdateStats {
    UpdateStats {
        critic_loss: a[0],
        actor_loss: a[1],
        alpha_loss: a[2],
        alpha: a[3],
        entropy: a[4],
        q_mean: a[5],
    }
}

/// The registry's task with the configured action repeat, state only.
pub fn registry_factory(task: &str, action_repeat: usize) -> EnvFactory {
    let task = task.to_string();
    Arc::new(move |_| {
        s2v_envs::make_with(
            &task,
            &EnvOptions {
                pixels: None,
                action_repeat,
                frame_stack: 1,
            },
        )
    })
}

/// Seed of the training envs built at env step `env_steps`.
fn segment_seed(seed: u64, env_steps: u64) -> u64 {
    s2v_envs::episode_seed(seed, usize::MAX, env_steps)
}

pub fn train(opts: TrainOptions) -> Result<TrainSummary> {
    let started = Instant::now();
    let mut cfg = opts.config.clone();
    let factory = opts
        .factory
        .clone()
        .unwrap_or_else(|| registry_factory(&cfg.task, cfg.env.action_repeat));

    // On resume, the run's own resolved config wins over whatever was passed.
    let resumed: Option<Loaded> = if opts.resume {
        let ckpt_dir = opts.out_dir.join("checkpoints");
        let loaded = Loaded::open(&ckpt_dir).with_context(|| {
            format!("--resume {}: no usable checkpoint", opts.out_dir.display())
        })?;
        cfg = serde_json::from_value(loaded.sidecar.training["config"].clone())
            .context("checkpoint sidecar has no readable config")?;
        Some(loaded)
    } else {
        None
    };
    cfg.validate()?;

    let (rt, env_threads) = runtime::init_for_run(&cfg.run).map_err(anyhow::Error::msg)?;
    let device = rt.torch_device;

    let probe = factory(0).context("building the task")?;
    let spec: TaskSpec = probe.spec().clone();
    drop(probe);
    if spec.id != cfg.task {
        bail!(
            "config is for task '{}' but the env is '{}'",
            cfg.task,
            spec.id
        );
    }
    let shape = AgentShape {
        obs_dim: spec.state_dim,
        action_low: spec.action_low.clone(),
        action_high: spec.action_high.clone(),
    };
    let mut agent = SacAgent::new(&shape, &cfg, device);
    let mut buffer = ReplayBuffer::new(cfg.sac.buffer_size, spec.state_dim, spec.action_dim)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.run.seed);
    let per_burst = cfg.sac.updates_per_burst();
    let mut p = Progress {
        next_burst_at: cfg.sac.training_freq,
        next_log_at: cfg.run.log_every.max(1),
        next_eval_at: if cfg.eval.every == 0 {
            u64::MAX
        } else {
            cfg.eval.every
        },
        next_ckpt_at: if cfg.run.checkpoint_every == 0 {
            u64::MAX
        } else {
            cfg.run.checkpoint_every
        },
        ..Default::default()
    };
    let mut last = UpdateStats::default();

    let mut run = if let Some(loaded) = &resumed {
        loaded.sidecar.check_task(&spec, &loaded.sidecar_path)?;
        agent
            .load_state(&|n, s| loaded.get(n, s))
            .map_err(|r| loaded.corrupt(r))?;
        if let Some(tensors) = loaded.replay_tensors()? {
            buffer
                .load_tensors(&tensors)
                .map_err(|r| loaded.corrupt(r))?;
        }
        p = serde_json::from_value(loaded.sidecar.training["progress"].clone())
            .context("checkpoint sidecar has no readable progress")?;
        rng.set_word_pos(p.rng_word_pos.parse().context("rng position")?);
        last = stats_from_array(p.last_stats);
        RunDir::resume(&opts.out_dir, p.env_steps)?
    } else {
        let run = RunDir::create(&opts.out_dir)?;
        run.write_text("config.toml", &cfg.to_toml())?;
        let meta = json!({
            "kind": "sac",
            "task": spec,
            "seed": cfg.run.seed,
            "versions": VERSIONS.to_json(),
            "git_commit": git_commit(),
            "machine": machine_info(),
                "real_assets": s2v_envs::maniskill::real_asset_dirs(),
            "runtime": rt,
            "env_threads": env_threads,
            "visual_preset": opts.visual_preset,
            "replay_bytes": buffer.bytes(),
            "started_unix": std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        });
        run.write_text("meta.json", &serde_json::to_string_pretty(&meta)?)?;
        run
    };
    let wall_before = p.timers.wall;

    let bar = progress_bar(cfg.run.progress, cfg.run.total_env_steps, p.env_steps);
    let n = cfg.env.num_envs;
    let (adim, sdim) = (spec.action_dim, spec.state_dim);
    let mut envs = VecEnv::new(
        factory.clone(),
        n,
        env_threads,
        segment_seed(cfg.run.seed, p.env_steps),
    )?;
    let mut obs = envs.reset()?.states;
    let mut interrupted = false;

    let wall_now = || wall_before + started.elapsed().as_secs_f64();
    let mut finished = cfg.run.budget_spent(p.env_steps, wall_now());
    while !finished {
        // Collect one step of every env.
        let t = Instant::now();
        let actions: Vec<f32> = if p.env_steps < cfg.sac.learning_starts {
            (0..n)
                .flat_map(|_| {
                    (0..adim)
                        .map(|j| rng.gen_range(shape.action_low[j]..=shape.action_high[j]) as f32)
                        .collect::<Vec<_>>()
                })
                .collect()
        } else {
            runtime::seed_torch(cfg.run.seed, PHASE_ACT, p.env_steps);
            let s = Tensor::from_slice(&obs).reshape([n as i64, sdim as i64]);
            Vec::try_from(
                agent
                    .act(&s, false)
                    .to_device(tch::Device::Cpu)
                    .flatten(0, -1),
            )?
        };
        let actions_f64: Vec<f64> = actions.iter().map(|&a| a as f64).collect();
        let step = envs.step(&actions_f64)?;
        for i in 0..n {
            let next_row: Vec<f32>;
            let next = match &step.final_obs[i] {
                Some(o) => {
                    next_row = o.state.iter().map(|&x| x as f32).collect();
                    &next_row[..]
                }
                None => &step.states[i * sdim..(i + 1) * sdim],
            };
            buffer.push(
                &obs[i * sdim..(i + 1) * sdim],
                &actions[i * adim..(i + 1) * adim],
                step.rewards[i] as f32,
                next,
                step.terminated[i],
                step.truncated[i],
            );
        }
        for ep in &step.episodes {
            p.pending_returns.push(ep.episode_return);
            p.pending_lengths.push(ep.length as f64);
            p.train_episodes += 1;
        }
        obs = step.states;
        // Env steps are control steps: each agent step of each env covers `action_repeat`.
        p.env_steps += n as u64 * cfg.env.action_repeat as u64;
        p.timers.collect += t.elapsed().as_secs_f64();

        // Update bursts due at this many env steps.
        let t = Instant::now();
        while p.env_steps >= p.next_burst_at {
            p.next_burst_at += cfg.sac.training_freq;
            if p.env_steps < cfg.sac.learning_starts || buffer.len() < cfg.sac.batch_size {
                continue;
            }
            runtime::seed_torch(cfg.run.seed, PHASE_UPDATE, p.bursts);
            for _ in 0..per_burst {
                let batch = buffer.sample(cfg.sac.batch_size, &mut rng, device);
                last = agent.update(&batch, &last);
            }
            p.bursts += 1;
        }
        p.timers.update += t.elapsed().as_secs_f64();

        finished = cfg.run.budget_spent(p.env_steps, wall_now());
        let eval_due = p.env_steps >= p.next_eval_at || finished;
        let log_due = eval_due || p.env_steps >= p.next_log_at;
        if eval_due {
            let t = Instant::now();
            while p.next_eval_at <= p.env_steps {
                p.next_eval_at = p.next_eval_at.saturating_add(cfg.eval.every.max(1));
            }
            let policy = |s: &Tensor| agent.act(s, true);
            let result = evaluate(
                factory.clone(),
                cfg.eval.episodes,
                env_threads,
                cfg.run.seed.wrapping_add(cfg.eval.seed_offset),
                &policy,
            )?;
            p.timers.eval += t.elapsed().as_secs_f64();
            p.last_eval = Some(result);
        }
        if log_due {
            while p.next_log_at <= p.env_steps {
                p.next_log_at += cfg.run.log_every.max(1);
            }
            p.timers.wall = wall_before + started.elapsed().as_secs_f64();
            let line = metrics_line(&p, &agent, &last, eval_due);
            run.log(&line)?;
            p.pending_returns.clear();
            p.pending_lengths.clear();
            if let Some(e) = &p.last_eval {
                bar.set_message(format!("eval return {:.1}", e.mean_return));
            }
        }
        bar.set_position(p.env_steps);

        let ckpt_due = p.env_steps >= p.next_ckpt_at || finished;
        if ckpt_due {
            let t = Instant::now();
            while p.next_ckpt_at <= p.env_steps {
                p.next_ckpt_at = p
                    .next_ckpt_at
                    .saturating_add(cfg.run.checkpoint_every.max(1));
            }
            p.last_stats = stats_to_array(&last);
            p.rng_word_pos = rng.get_word_pos().to_string();
            p.timers.checkpoint += t.elapsed().as_secs_f64();
            p.timers.wall = wall_before + started.elapsed().as_secs_f64();
            save_checkpoint(&run, &cfg, &spec, &agent, &buffer, &p)?;
            p.timers.checkpoint += t.elapsed().as_secs_f64();
            if !finished {
                // See the module docs: envs restart after every checkpoint, resumed or not.
                envs = VecEnv::new(
                    factory.clone(),
                    n,
                    env_threads,
                    segment_seed(cfg.run.seed, p.env_steps),
                )?;
                obs = envs.reset()?.states;
            }
            if opts.stop_after_env_steps.is_some_and(|s| p.env_steps >= s) && !finished {
                interrupted = true;
                break;
            }
        }
    }
    bar.finish_and_clear();
    p.timers.wall = wall_before + started.elapsed().as_secs_f64();
    Ok(TrainSummary {
        run_dir: run.path.clone(),
        env_steps: p.env_steps,
        updates: agent.updates,
        last_eval: p.last_eval.clone(),
        timers: p.timers.clone(),
        interrupted,
    })
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn metrics_line(
    p: &Progress,
    agent: &SacAgent,
    s: &UpdateStats,
    with_eval: bool,
) -> serde_json::Value {
    let t = &p.timers;
    let mut line = json!({
        "env_steps": p.env_steps,
        "updates": agent.updates,
        "wall_s": t.wall,
        "time_collect_s": t.collect,
        "time_update_s": t.update,
        "time_eval_s": t.eval,
        "time_render_s": t.render,
        "time_checkpoint_s": t.checkpoint,
        "critic_loss": s.critic_loss,
        "actor_loss": s.actor_loss,
        "alpha_loss": s.alpha_loss,
        "alpha": s.alpha,
        "entropy": s.entropy,
        "q_mean": s.q_mean,
        "train_return": mean(&p.pending_returns),
        "train_length": mean(&p.pending_lengths),
        "train_episodes": p.train_episodes,
    });
    if with_eval {
        if let Some(e) = &p.last_eval {
            line["eval_return"] = json!(e.mean_return);
            line["eval_return_std"] = json!(e.std_return);
            line["eval_success"] = json!(e.success_rate);
            line["eval_success_any"] = json!(e.success_any_rate);
            line["eval_length"] = json!(e.mean_length);
            line["eval_episodes"] = json!(e.episodes);
        }
    }
    line
}

fn save_checkpoint(
    run: &RunDir,
    cfg: &SacConfig,
    spec: &TaskSpec,
    agent: &SacAgent,
    buffer: &ReplayBuffer,
    p: &Progress,
) -> Result<()> {
    let replay = cfg.run.save_buffer.then_some(buffer);
    let training = json!({"config": cfg, "progress": p});
    write_agent_checkpoint(&run.checkpoints(), cfg, spec, agent, replay, training)?;
    Ok(())
}

/// Writes `agent` (all training tensors) as the latest checkpoint in `dir`.
pub fn write_agent_checkpoint(
    dir: &std::path::Path,
    cfg: &SacConfig,
    spec: &TaskSpec,
    agent: &SacAgent,
    replay: Option<&ReplayBuffer>,
    training: serde_json::Value,
) -> Result<PathBuf, checkpoint::CheckpointError> {
    let sidecar = Sidecar {
        format: checkpoint::FORMAT.into(),
        format_version: checkpoint::FORMAT_VERSION,
        task_id: spec.id.clone(),
        state_dim: spec.state_dim,
        action_dim: spec.action_dim,
        action_low: spec.action_low.clone(),
        action_high: spec.action_high.clone(),
        network: cfg.network.clone(),
        env_steps: 0,
        updates: agent.updates,
        versions: VERSIONS.to_json(),
        weights: String::new(),
        replay: None,
        tensors: Vec::new(),
        training,
    };
    let sidecar = Sidecar {
        env_steps: sidecar.training["progress"]["env_steps"]
            .as_u64()
            .unwrap_or(0),
        ..sidecar
    };
    let replay = replay.map(ReplayBuffer::to_tensors);
    checkpoint::write(dir, sidecar, &agent.state_tensors(), replay.as_deref())
}

pub fn progress_bar(enabled: bool, total: u64, at: u64) -> indicatif::ProgressBar {
    if !enabled {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} env steps ({per_sec}) {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_position(at);
    bar.reset_eta();
    bar
}
