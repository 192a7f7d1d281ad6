//! The one training loop every trainer shares (SB3's `learn()` shape): it owns, once, the run
//! directory (created or refused), the resolved config, `meta.json`, the schedule (logs,
//! evaluations, checkpoints, env-step and wall-clock budgets), the phase timers, the seeding
//! rule, resume, graceful stop on SIGTERM/SIGINT and progress output. An algorithm
//! ([`Algorithm`]) supplies only its maths and its collection rule: act on a batch of
//! observations, observe the transitions, update when its schedule says so, and name the
//! tensors and counters it saves.
//!
//! **One iteration** = the algorithm acts on the current observations of every env, the loop
//! steps the [`VecEnv`], the algorithm observes the transitions, then updates (it decides
//! whether an update is due: SAC and AAC every `training_freq` env steps, DAgger at the end of
//! each collection round, PPO after each rollout). Then the loop evaluates, logs and
//! checkpoints on schedule, and stops at the budget (env steps or wall-clock) or on a signal.
//!
//! **Seeding rule** (documented once, used by every trainer):
//! - training envs are built at env step `s` with base seed `episode_seed(run.seed, MAX, s)`
//!   (from which the VecEnv derives each env's episode seeds), at the start and again after
//!   every checkpoint — in an uninterrupted run too, so a resumed run sees the same episodes.
//!   A checkpoint therefore cuts the running episodes (a time-limit truncation: they bootstrap);
//!   a `checkpoint_every` that is a multiple of `num_envs × episode_len` cuts none;
//! - evaluation envs are seeded `run.seed + eval.seed_offset` at every evaluation: the same
//!   episodes each time, apart from the training envs;
//! - libtorch's noise is reseeded from (run seed, phase, env steps) before every act and
//!   every update call; network initialisation uses `init_rng(run.seed, tag)`;
//! - an algorithm's own RNG (replay sampling, warm-up actions) is seeded from the run seed and
//!   its position saved in the checkpoint.
//!
//! With the replay saved (`run.save_buffer`, state SAC), a resumed run reproduces the
//! uninterrupted run's metrics on the CPU at a fixed thread count. Image replays are not
//! checkpointed (too large): DAgger and AAC resume with an empty replay and continue, not
//! bit-identically.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use s2v_envs::{BatchStep, EnvFactory, TaskSpec, VecEnv};

use crate::checkpoint::{self, CheckpointKind, Loaded, PolicySpec, Sidecar};
use crate::config::{EvalConfig, RunConfig};
use crate::eval::EvalResult;
use crate::progress::{ProgressLine, ProgressReporter};
use crate::record::{Method, MetricsRow, PhaseTimers, RunMeta};
use crate::run_dir::{git_commit, machine_info, RunDir};
use crate::runtime::{self, VERSIONS};
use crate::toml_config::TomlConfig;

const PHASE_ACT: u64 = 1;
const PHASE_UPDATE: u64 = 2;

/// The accessors every trainer config implements the same way, from its `task`, `run` and
/// `eval` fields (use inside `impl TrainConfig for ...`).
#[macro_export]
macro_rules! config_accessors {
    () => {
        fn task(&self) -> &str {
            &self.task
        }
        fn run(&self) -> &$crate::config::RunConfig {
            &self.run
        }
        fn run_mut(&mut self) -> &mut $crate::config::RunConfig {
            &mut self.run
        }
        fn eval(&self) -> &$crate::config::EvalConfig {
            &self.eval
        }
    };
}

/// The env accessors of a visual learner's config (an `env: VisualEnvConfig` field): DAgger's
/// and AAC's (use inside `impl TrainConfig for ...`).
#[macro_export]
macro_rules! visual_env_accessors {
    () => {
        fn num_envs(&self) -> usize {
            self.env.num_envs
        }
        fn action_repeat(&self) -> usize {
            self.env.pixels.action_repeat
        }
        fn factory(&self) -> s2v_envs::EnvFactory {
            self.env.pixels.factory(&self.task)
        }
        fn visual_preset(&self) -> Option<String> {
            Some(self.env.pixels.preset.as_str().to_string())
        }
    };
}

/// What every trainer's config tells the loop.
pub trait TrainConfig: TomlConfig + Clone {
    const METHOD: Method;
    fn task(&self) -> &str;
    fn run(&self) -> &RunConfig;
    fn run_mut(&mut self) -> &mut RunConfig;
    fn eval(&self) -> &EvalConfig;
    fn num_envs(&self) -> usize;
    /// The agent action repeat of the training envs.
    fn action_repeat(&self) -> usize;
    /// Builds the training and evaluation envs.
    fn factory(&self) -> EnvFactory;
    /// The rendering preset, for runs that render.
    fn visual_preset(&self) -> Option<String> {
        None
    }
    /// Whether the run may continue to a new `run.total_env_steps` on `--resume` (a config
    /// whose schedule is tied to its budget refuses; the reason is the error).
    fn check_budget_extension(&self, _total_env_steps: u64) -> Result<(), String> {
        Ok(())
    }
}

/// What an algorithm sees of the loop at each call.
#[derive(Clone, Copy, Debug)]
pub struct StepCtx {
    /// Env steps done so far (after the current vectorised step, for `observe`/`update`).
    pub env_steps: u64,
    /// This is the last iteration of the budget: an algorithm that updates in rounds
    /// trains on its partial last round now.
    pub finishing: bool,
    pub device: Device,
}

/// Where an algorithm is being built.
pub struct BuildCtx<'a> {
    pub device: Device,
    pub spec: &'a TaskSpec,
    pub run_dir: &'a Path,
    /// Whether the run continues from a checkpoint (`restore` follows).
    pub resuming: bool,
}

/// What an algorithm writes into a checkpoint.
pub struct AlgoState {
    pub tensors: Vec<(String, Tensor)>,
    /// Replay tensors, saved when `run.save_buffer` (and the algorithm can).
    pub replay: Option<Vec<(String, Tensor)>>,
    /// Its own counters and RNG positions.
    pub state: serde_json::Value,
}

/// An algorithm the loop can drive. Each implementation is its maths plus its collection rule.
pub trait Algorithm: Sized {
    type Config: TrainConfig;
    const KIND: CheckpointKind;

    fn build(cfg: &Self::Config, ctx: &BuildCtx) -> Result<Self>;
    /// Envs were (re)built: these are the first observations of new episodes.
    fn on_reset(&mut self, _obs: &BatchStep) -> Result<()> {
        Ok(())
    }
    /// Actions (`[num_envs × action_dim]`) for the current observations.
    fn act(&mut self, obs: &BatchStep, ctx: &StepCtx) -> Result<Vec<f64>>;
    /// The transition `obs --actions--> next` the loop just took.
    fn observe(
        &mut self,
        obs: &BatchStep,
        actions: &[f64],
        next: &BatchStep,
        ctx: &StepCtx,
    ) -> Result<()>;
    /// Trains if its schedule says so; returns the gradient updates taken.
    fn update(&mut self, ctx: &StepCtx) -> Result<u64>;
    /// The deterministic evaluation policy's actions.
    fn eval_action(&self, obs: &BatchStep) -> Tensor;
    /// Adds the algorithm's losses to a metrics row.
    fn fill_row(&mut self, row: &mut MetricsRow);
    /// How to rebuild the acting policy (for `eval` and as a teacher).
    fn policy_spec(&self) -> PolicySpec;
    fn save(&self, save_replay: bool) -> AlgoState;
    /// Restores what `save` wrote (the loop has already checked the kind and task).
    fn restore(&mut self, loaded: &Loaded, state: &serde_json::Value) -> Result<()>;
    /// Adds method-specific facts (teacher, replay size) to `meta.json`.
    fn describe(&self, _meta: &mut RunMeta) {}
}

/// How a run was asked to go.
pub struct RunOptions<C> {
    /// The resolved config of a fresh run; `None` on resume (the run's own config is used).
    pub config: Option<C>,
    pub out_dir: PathBuf,
    pub resume: bool,
    /// On resume: a new budget `(run.total_env_steps, run.max_wall_s)` — an explicit,
    /// recorded extension (a smaller step budget is refused).
    pub extend_budget: Option<(u64, f64)>,
    /// Builds the envs instead of the config's factory (tests with hand-made tasks).
    pub factory: Option<EnvFactory>,
    /// Stop as if interrupted (checkpoint, then return) once this many env steps are done.
    pub stop_after_env_steps: Option<u64>,
}

impl<C> RunOptions<C> {
    /// A fresh run of `config` into `out_dir`.
    pub fn new(config: C, out_dir: impl Into<PathBuf>) -> Self {
        Self {
            config: Some(config),
            out_dir: out_dir.into(),
            resume: false,
            extend_budget: None,
            factory: None,
            stop_after_env_steps: None,
        }
    }

    /// Continues the run in `run_dir` from its latest checkpoint, with its own config.
    pub fn resume(run_dir: impl Into<PathBuf>) -> Self {
        Self {
            config: None,
            out_dir: run_dir.into(),
            resume: true,
            extend_budget: None,
            factory: None,
            stop_after_env_steps: None,
        }
    }
}

/// Why a run stopped before its budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interruption {
    /// SIGTERM or SIGINT (the signal number): checkpointed, resumable.
    Signal(i32),
    /// `stop_after_env_steps` (tests).
    StopRequested,
}

#[derive(Clone, Debug)]
pub struct RunSummary {
    pub run_dir: PathBuf,
    pub method: Method,
    pub env_steps: u64,
    pub updates: u64,
    pub last_eval: Option<EvalResult>,
    pub timers: PhaseTimers,
    pub interrupted: Option<Interruption>,
}

impl RunSummary {
    /// The line a stopped run prints.
    pub fn interrupted_message(&self) -> Option<String> {
        self.interrupted.map(|_| {
            format!(
                "interrupted at {} env steps; resume with `s2v train {} --resume {}`",
                self.env_steps,
                self.method,
                self.run_dir.display()
            )
        })
    }
}

/// The loop's counters and schedule positions: what a checkpoint carries to continue exactly.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopProgress {
    pub env_steps: u64,
    pub agent_steps: u64,
    pub updates: u64,
    pub next_log_at: u64,
    pub next_eval_at: u64,
    pub next_ckpt_at: u64,
    pub train_episodes: u64,
    pub pending_returns: Vec<f64>,
    pub pending_lengths: Vec<f64>,
    pub pending_success: Vec<f64>,
    pub last_eval: Option<EvalResult>,
    pub timers: PhaseTimers,
}

impl LoopProgress {
    fn fresh(run: &RunConfig, eval: &EvalConfig) -> Self {
        let at = |every: u64| if every == 0 { u64::MAX } else { every };
        Self {
            next_log_at: run.log_every.max(1),
            next_eval_at: at(eval.every),
            next_ckpt_at: at(run.checkpoint_every),
            ..Default::default()
        }
    }
}

/// The sidecar's `training` part.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrainingState<C> {
    config: C,
    progress: LoopProgress,
    algorithm: serde_json::Value,
}

/// A ChaCha8 generator's position in a checkpoint (a decimal string: the word position is a
/// u128, which JSON numbers cannot hold).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RngPosition(String);

impl RngPosition {
    pub fn of(rng: &rand_chacha::ChaCha8Rng) -> Self {
        Self(rng.get_word_pos().to_string())
    }

    /// Moves `rng` to the saved position.
    pub fn restore(&self, rng: &mut rand_chacha::ChaCha8Rng) -> Result<()> {
        let pos = self
            .0
            .parse()
            .with_context(|| format!("RNG position '{}' in the checkpoint", self.0))?;
        rng.set_word_pos(pos);
        Ok(())
    }
}

/// Moves a schedule point past `steps` in strides of `every` (at least 1).
fn advance(next_at: &mut u64, steps: u64, every: u64) {
    while *next_at <= steps {
        *next_at = next_at.saturating_add(every.max(1));
    }
}

/// Seed of the training envs built at env step `env_steps` (the seeding rule above).
pub fn segment_seed(seed: u64, env_steps: u64) -> u64 {
    s2v_envs::episode_seed(seed, usize::MAX, env_steps)
}

fn stop_flag() -> &'static (Arc<AtomicBool>, AtomicI32) {
    static FLAG: OnceLock<(Arc<AtomicBool>, AtomicI32)> = OnceLock::new();
    FLAG.get_or_init(|| (Arc::new(AtomicBool::new(false)), AtomicI32::new(0)))
}

/// Makes SIGTERM and SIGINT stop training gracefully: the loop finishes its current step,
/// writes a checkpoint and returns [`Interruption::Signal`]. A second signal of the same kind
/// while stopping ends the process at once (exit code 128 + signal). Call once (the CLI does).
pub fn stop_on_signals() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let (flag, _) = stop_flag();
    for sig in [SIGTERM, SIGINT] {
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, flag.clone())?;
        // Record which signal, then raise the flag the loop polls.
        // SAFETY: the handler only stores to atomics, which is async-signal-safe.
        unsafe {
            signal_hook::low_level::register(sig, move || {
                stop_flag().1.store(sig, Ordering::SeqCst);
                stop_flag().0.store(true, Ordering::SeqCst);
            })?;
        }
    }
    Ok(())
}

/// The signal that asked the loop to stop, if any.
fn stop_requested() -> Option<i32> {
    let (flag, sig) = stop_flag();
    flag.load(Ordering::SeqCst)
        .then(|| sig.load(Ordering::SeqCst))
}

/// Reads the config and loop state of the run in `dir` from its latest checkpoint.
fn open_resume<C: Serialize + DeserializeOwned>(
    dir: &Path,
    kind: CheckpointKind,
) -> Result<(Loaded, TrainingState<C>)> {
    let ckpt_dir = dir.join("checkpoints");
    let sidecar_path = checkpoint::resolve(&ckpt_dir)
        .with_context(|| format!("--resume {}: no checkpoint to resume from", dir.display()))?;
    let sidecar = checkpoint::read_sidecar(&sidecar_path)?;
    if sidecar.kind != kind {
        bail!(
            "--resume {}: this run is {}, not {} (use `s2v train {} --resume`)",
            dir.display(),
            sidecar.kind.describe(),
            kind.describe(),
            sidecar.kind.method()
        );
    }
    if sidecar.training.is_null() {
        bail!(
            "--resume {}: its checkpoint {} was written by an older s2v and holds no \
             training state; start a new run",
            dir.display(),
            sidecar_path.display()
        );
    }
    let state: TrainingState<C> =
        serde_json::from_value(sidecar.training.clone()).with_context(|| {
            format!(
                "--resume {}: the training state in {} does not fit this version",
                dir.display(),
                sidecar_path.display()
            )
        })?;
    let loaded = Loaded::open(&sidecar_path)?;
    Ok((loaded, state))
}

/// Runs `A` to its budget (or a signal) and returns what happened and the trained algorithm.
pub fn run<A: Algorithm>(opts: RunOptions<A::Config>) -> Result<(RunSummary, A)>
where
    A::Config: Serialize + DeserializeOwned,
{
    let started = Instant::now();
    let resumed = if opts.resume {
        Some(open_resume::<A::Config>(&opts.out_dir, A::KIND)?)
    } else {
        None
    };
    let mut cfg = match (&resumed, &opts.config) {
        (Some((_, state)), None) => state.config.clone(),
        (None, Some(cfg)) => cfg.clone(),
        (Some(_), Some(_)) => bail!("a resumed run uses its own config; pass none"),
        (None, None) => bail!("a fresh run needs a config"),
    };
    let mut extended = false;
    if let Some((total, wall)) = opts.extend_budget {
        if resumed.is_none() {
            bail!("a budget extension applies only to --resume");
        }
        if total < cfg.run().total_env_steps {
            bail!(
                "--resume {}: run.total_env_steps can only grow (recorded {}, asked {total})",
                opts.out_dir.display(),
                cfg.run().total_env_steps
            );
        }
        cfg.check_budget_extension(total)
            .map_err(|reason| anyhow::anyhow!("--resume {}: {reason}", opts.out_dir.display()))?;
        let run = cfg.run_mut();
        extended = total != run.total_env_steps || wall != run.max_wall_s;
        run.total_env_steps = total;
        run.max_wall_s = wall;
    }
    // The one validation path (ranges, then the config's own cross-field checks), whatever
    // the config came from: a preset, a file, `--set`, or a checkpoint being resumed.
    cfg.check()?;
    if cfg.run().total_env_steps == 0 {
        bail!("run.total_env_steps is 0: nothing to train");
    }

    let (rt, env_threads) = runtime::init_for_run(cfg.run()).map_err(anyhow::Error::msg)?;
    let device = rt.torch_device;
    let factory = opts.factory.clone().unwrap_or_else(|| cfg.factory());
    let spec: TaskSpec = factory(0).context("building the task")?.spec().clone();
    if spec.id != cfg.task() {
        bail!(
            "config is for task '{}' but the env is '{}'",
            cfg.task(),
            spec.id
        );
    }

    // The algorithm is built (teacher loaded, replay sized) before the run directory is
    // touched, so a refused teacher or buffer leaves nothing behind.
    runtime::seed_torch(cfg.run().seed, 0, 0);
    let mut algo = A::build(
        &cfg,
        &BuildCtx {
            device,
            spec: &spec,
            run_dir: &opts.out_dir,
            resuming: resumed.is_some(),
        },
    )?;
    let mut p = LoopProgress::fresh(cfg.run(), cfg.eval());
    let mut run = match &resumed {
        Some((loaded, state)) => {
            loaded.sidecar.check_task(&spec, &loaded.sidecar_path)?;
            p = state.progress.clone();
            RunDir::resume(&opts.out_dir, p.env_steps)?
        }
        None => RunDir::create(&opts.out_dir)?,
    };
    let meta_now = |algo: &A, cfg: &A::Config| {
        let mut meta = RunMeta {
            method: A::Config::METHOD,
            task: spec.clone(),
            seed: cfg.run().seed,
            total_env_steps: cfg.run().total_env_steps,
            max_wall_s: cfg.run().max_wall_s,
            teacher: None,
            versions: VERSIONS.to_json(),
            git_commit: git_commit(),
            machine: machine_info(),
            real_assets: serde_json::to_value(s2v_envs::real_asset_dirs()).unwrap_or_default(),
            runtime: serde_json::to_value(&rt).unwrap_or_default(),
            env_threads,
            visual_preset: cfg.visual_preset(),
            replay_bytes: 0,
            started_unix: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        };
        algo.describe(&mut meta);
        meta
    };
    match &resumed {
        Some((loaded, state)) => {
            algo.restore(loaded, &state.algorithm)
                .with_context(|| format!("restoring {}", loaded.sidecar_path.display()))?;
            if extended {
                // An explicit, recorded budget extension: config and meta say the new budget.
                run.write_text("config.toml", &cfg.to_toml())?;
                let mut meta = RunMeta::read(&run.path)?;
                meta.total_env_steps = cfg.run().total_env_steps;
                meta.max_wall_s = cfg.run().max_wall_s;
                run.write_text("meta.json", &serde_json::to_string_pretty(&meta)?)?;
                eprintln!(
                    "extending {} to {} env steps",
                    run.path.display(),
                    cfg.run().total_env_steps
                );
            }
        }
        None => {
            run.write_text("config.toml", &cfg.to_toml())?;
            let meta = meta_now(&algo, &cfg);
            run.write_text("meta.json", &serde_json::to_string_pretty(&meta)?)?;
        }
    }

    let r = cfg.run().clone();
    let (n, repeat) = (cfg.num_envs(), cfg.action_repeat());
    let wall_before = p.timers.wall;
    let wall_now = || wall_before + started.elapsed().as_secs_f64();
    let mut progress =
        ProgressReporter::new(r.progress, r.total_env_steps, p.env_steps, r.log_every);
    let mut tb = crate::tensorboard::TbWriter::create(&run.path)
        .with_context(|| format!("creating TensorBoard events in {}", run.path.display()))?;
    let build_envs =
        |steps: u64| VecEnv::new(factory.clone(), n, env_threads, segment_seed(r.seed, steps));
    let mut envs = build_envs(p.env_steps)?;
    let mut obs = envs.reset()?;
    algo.on_reset(&obs)?;
    let stop_at = opts.stop_after_env_steps.unwrap_or(u64::MAX);
    let final_points = cfg.eval().final_points_before(r.total_env_steps);
    let mut interrupted = None;
    let mut finished = r.budget_spent(p.env_steps, wall_now());
    let (mut last_train_return, mut last_losses) = (None, Vec::new());
    let background = cfg.eval().background;
    let mut in_flight: Option<BackgroundEval> = None;

    while !finished {
        // Act, step every env, observe.
        let t = Instant::now();
        let ctx = StepCtx {
            env_steps: p.env_steps,
            finishing: false,
            device,
        };
        runtime::seed_torch(r.seed, PHASE_ACT, p.env_steps);
        let actions = algo.act(&obs, &ctx)?;
        let act_s = t.elapsed().as_secs_f64();
        let t_step = Instant::now();
        let next = envs.step(&actions)?;
        let step_s = t_step.elapsed().as_secs_f64();
        let steps_before = p.env_steps;
        p.env_steps += (n * repeat) as u64;
        p.agent_steps += n as u64;
        for e in &next.episodes {
            p.train_episodes += 1;
            p.pending_returns.push(e.episode_return);
            p.pending_lengths.push(e.length as f64);
            p.pending_success.push(e.success as u8 as f64);
        }
        let stop_signal = stop_requested();
        finished = r.budget_spent(p.env_steps, wall_now());
        let ctx = StepCtx {
            env_steps: p.env_steps,
            finishing: finished,
            device,
        };
        let t_obs = Instant::now();
        algo.observe(&obs, &actions, &next, &ctx)?;
        obs = next;
        let render_share = if obs.env_seconds > 0.0 {
            (obs.render_seconds / obs.env_seconds).clamp(0.0, 1.0)
        } else {
            0.0
        };
        p.timers.render += step_s * render_share;
        p.timers.collect += act_s + step_s * (1.0 - render_share) + t_obs.elapsed().as_secs_f64();

        let t = Instant::now();
        runtime::seed_torch(r.seed, PHASE_UPDATE, p.env_steps);
        p.updates += algo.update(&ctx)?;
        p.timers.update += t.elapsed().as_secs_f64();

        let steps = p.env_steps;
        let stopping = stop_signal.is_some() || (steps >= stop_at && !finished);
        let final_point = crate::config::passes_any(&final_points, steps_before, steps);
        if in_flight.as_ref().is_some_and(|b| b.handle.is_finished()) {
            settle(&mut in_flight, &mut p, &mut run, &mut tb)?;
        }
        let eval_due = steps >= p.next_eval_at || final_point || finished;
        if eval_due && background {
            // One evaluation at a time: the previous one ends before the next snapshot.
            settle(&mut in_flight, &mut p, &mut run, &mut tb)?;
            advance(&mut p.next_eval_at, steps, cfg.eval().every);
            in_flight = Some(BackgroundEval::start(
                snapshot(&cfg, &spec, &algo, &p, &run.path),
                spec.clone(),
                factory.clone(),
                cfg.eval().episodes,
                env_threads,
                r.seed.wrapping_add(cfg.eval().seed_offset),
                device,
            )?);
        }
        let eval_now = if eval_due && !background {
            let t = Instant::now();
            let e = crate::eval::evaluate_with(
                factory.clone(),
                cfg.eval().episodes,
                env_threads,
                r.seed.wrapping_add(cfg.eval().seed_offset),
                &|b| algo.eval_action(b),
            )?;
            advance(&mut p.next_eval_at, steps, cfg.eval().every);
            p.timers.eval += t.elapsed().as_secs_f64();
            p.last_eval = Some(e.clone());
            Some(e)
        } else {
            None
        };
        if steps >= p.next_log_at || eval_due || finished || stopping {
            p.timers.wall = wall_now();
            let row = metrics_row(&cfg, &mut p, eval_now.as_ref(), &mut algo);
            if row.train_return.is_some() {
                last_train_return = row.train_return;
            }
            last_losses = row.losses();
            advance(&mut p.next_log_at, steps, r.log_every);
            match &mut in_flight {
                // Held until the evaluation ends, so the file stays in env-step order.
                Some(b) => b.held.push(row),
                None => write_row(&mut run, &mut tb, &row)?,
            }
        }
        // Every iteration: the bar moves; plain lines keep their own `log_every` cadence.
        progress.update(&ProgressLine {
            env_steps: steps,
            updates: p.updates,
            wall_s: wall_now(),
            train_return: last_train_return,
            eval_return: p.last_eval.as_ref().map(|e| e.mean_return),
            eval_success: p.last_eval.as_ref().map(|e| e.success_rate),
            losses: last_losses.clone(),
        });
        if steps >= p.next_ckpt_at || finished || stopping {
            // A checkpoint holds every evaluation up to its step.
            settle(&mut in_flight, &mut p, &mut run, &mut tb)?;
            let t = Instant::now();
            advance(&mut p.next_ckpt_at, steps, r.checkpoint_every);
            p.timers.wall = wall_now();
            save(&run, &cfg, &spec, &algo, &p)?;
            p.timers.checkpoint += t.elapsed().as_secs_f64();
            if stopping {
                interrupted = Some(match stop_signal {
                    Some(sig) => Interruption::Signal(sig),
                    None => Interruption::StopRequested,
                });
                break;
            }
            if !finished {
                // The seeding rule: envs restart after every checkpoint, resumed or not.
                envs = build_envs(steps)?;
                obs = envs.reset()?;
                algo.on_reset(&obs)?;
            }
        }
    }
    progress.finish();
    p.timers.wall = wall_now();
    Ok((
        RunSummary {
            run_dir: run.path.clone(),
            method: A::Config::METHOD,
            env_steps: p.env_steps,
            updates: p.updates,
            last_eval: p.last_eval.clone(),
            timers: p.timers.clone(),
            interrupted,
        },
        algo,
    ))
}

/// Writes a metrics row to `metrics.jsonl` and TensorBoard.
fn write_row(
    run: &mut RunDir,
    tb: &mut crate::tensorboard::TbWriter,
    row: &MetricsRow,
) -> Result<()> {
    run.log(row)?;
    tb.add_scalars(row.env_steps, unix_now(), &tensorboard_scalars(row))
        .with_context(|| format!("writing {}", tb.path().display()))
}

/// An evaluation on its own thread (`eval.background`), with the metrics rows logged since
/// it started, held back until it ends.
struct BackgroundEval {
    handle: std::thread::JoinHandle<Result<(EvalResult, f64)>>,
    /// The row at the evaluation's env step first (it gets the result), then later ones.
    held: Vec<MetricsRow>,
}

impl BackgroundEval {
    /// Evaluates `policy` on `episodes` envs seeded `seed`: the synchronous protocol, on a
    /// copy of the weights, so training and the result are those of an evaluation in line.
    #[allow(clippy::too_many_arguments)]
    fn start(
        policy: Loaded,
        spec: TaskSpec,
        factory: EnvFactory,
        episodes: usize,
        threads: usize,
        seed: u64,
        device: Device,
    ) -> Result<Self> {
        let handle = std::thread::Builder::new()
            .name("s2v-eval".into())
            .spawn(move || {
                let t = Instant::now();
                let acting = crate::policy::ActingPolicy::from_loaded(&policy, &spec, device)?;
                let e = crate::eval::evaluate_with(factory, episodes, threads, seed, &|b| {
                    acting.act(b)
                })?;
                Ok((e, t.elapsed().as_secs_f64()))
            })
            .context("starting the evaluation thread")?;
        Ok(Self {
            handle,
            held: Vec::new(),
        })
    }
}

/// Waits for the evaluation in flight, if any, and writes its row and the rows held behind it.
fn settle(
    in_flight: &mut Option<BackgroundEval>,
    p: &mut LoopProgress,
    run: &mut RunDir,
    tb: &mut crate::tensorboard::TbWriter,
) -> Result<()> {
    let Some(b) = in_flight.take() else {
        return Ok(());
    };
    let (e, secs) = b
        .handle
        .join()
        .map_err(|_| anyhow::anyhow!("the background evaluation thread panicked"))?
        .context("background evaluation")?;
    p.timers.eval += secs;
    let mut rows = b.held;
    if let Some(first) = rows.first_mut() {
        first.set_eval(&e);
    }
    p.last_eval = Some(e);
    for row in &rows {
        write_row(run, tb, row)?;
    }
    Ok(())
}

/// The sidecar of the algorithm's policy as it is now (a checkpoint adds its training state).
fn sidecar_now<A: Algorithm>(
    cfg: &A::Config,
    spec: &TaskSpec,
    algo: &A,
    p: &LoopProgress,
) -> Sidecar {
    let mut sidecar = Sidecar::new(A::KIND, spec, cfg.action_repeat(), algo.policy_spec());
    sidecar.env_steps = p.env_steps;
    sidecar.updates = p.updates;
    sidecar
}

/// The acting policy as it is now, as an in-memory checkpoint with its own copy of the
/// weights (training goes on changing the originals).
fn snapshot<A: Algorithm>(
    cfg: &A::Config,
    spec: &TaskSpec,
    algo: &A,
    p: &LoopProgress,
    run_dir: &Path,
) -> Loaded {
    let state = algo.save(false);
    let sidecar = sidecar_now(cfg, spec, algo, p);
    let tensors = state
        .tensors
        .into_iter()
        .map(|(name, t)| (name, tch::no_grad(|| t.detach().copy())))
        .collect();
    let label = run_dir.join(format!("<policy at env step {}>", p.env_steps));
    Loaded::in_memory(sidecar, label, tensors)
}

fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// A metrics row as TensorBoard scalars (`eval/return`, `train/return`, `loss/<name>`, ...).
fn tensorboard_scalars(row: &MetricsRow) -> Vec<(String, f64)> {
    let mut out = vec![
        ("time/wall_s".to_string(), row.wall_s),
        ("train/updates".to_string(), row.updates as f64),
    ];
    let optional = [
        ("train/return", row.train_return),
        ("train/success", row.train_success),
        ("eval/return", row.eval_return),
        ("eval/success", row.eval_success),
    ];
    out.extend(
        optional
            .iter()
            .filter_map(|(k, v)| v.map(|v| (k.to_string(), v))),
    );
    out.extend(
        row.losses()
            .into_iter()
            .map(|(k, v)| (format!("loss/{k}"), v)),
    );
    out.extend(
        row.phases()
            .into_iter()
            .map(|(k, v)| (format!("time/{k}_s"), v)),
    );
    out
}

fn metrics_row<A: Algorithm>(
    cfg: &A::Config,
    p: &mut LoopProgress,
    eval: Option<&EvalResult>,
    algo: &mut A,
) -> MetricsRow {
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let t = &p.timers;
    let mut row = MetricsRow {
        task: cfg.task().to_string(),
        method: Some(A::Config::METHOD),
        seed: cfg.run().seed,
        env_steps: p.env_steps,
        agent_steps: p.agent_steps,
        updates: p.updates,
        wall_s: t.wall,
        time_collect_s: t.collect,
        time_update_s: t.update,
        time_eval_s: t.eval,
        time_render_s: t.render,
        time_checkpoint_s: t.checkpoint,
        train_episodes: p.train_episodes,
        train_return: mean(&p.pending_returns),
        train_length: mean(&p.pending_lengths),
        train_success: mean(&p.pending_success),
        ..Default::default()
    };
    p.pending_returns.clear();
    p.pending_lengths.clear();
    p.pending_success.clear();
    if let Some(e) = eval {
        row.set_eval(e);
    }
    algo.fill_row(&mut row);
    row
}

fn save<A: Algorithm>(
    run: &RunDir,
    cfg: &A::Config,
    spec: &TaskSpec,
    algo: &A,
    p: &LoopProgress,
) -> Result<()>
where
    A::Config: Serialize,
{
    let state = algo.save(cfg.run().save_buffer);
    let mut sidecar = sidecar_now(cfg, spec, algo, p);
    sidecar.training = serde_json::to_value(TrainingState {
        config: cfg,
        progress: p.clone(),
        algorithm: state.state,
    })?;
    checkpoint::write(
        &run.checkpoints(),
        sidecar,
        &state.tensors,
        state.replay.as_deref(),
    )?;
    Ok(())
}
