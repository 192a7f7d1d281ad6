//! Stage 2 of S2V: a visual student trained by off-policy DAgger from a state teacher
//! (Algorithm 1 of the paper), as an [`Algorithm`] of the shared run loop ([`Dagger`];
//! [`train_dagger`] runs it).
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
//! Rounds count env steps: a round ends once `n_collect` env steps are collected, and the last
//! round is cut short at the run's budget (so a budget not a multiple of `n_collect` is kept,
//! not rounded up). Each round's updates are logged to `rounds.jsonl`, once.
//!
//! **Resume** (through the shared run loop) continues from the latest checkpoint's student
//! weights, Adam moments and counters with the teacher recorded in the run's own config
//! (checked to be the same checkpoint), and an empty replay (image buffers are too large to
//! checkpoint); the run goes on but is not bit-identical to an uninterrupted one.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use s2v_envs::{BatchStep, TaskSpec};
use s2v_envs::{ControlMode, ScriptedPolicy, Suite};

use crate::checkpoint::{CheckpointKind, Loaded, PolicySpec};
use crate::config::{ConfigError, EvalConfig, RunConfig};
use crate::config::{PixelEnvConfig, VisualEnvConfig};
use crate::data::image_replay::ImageReplay;
use crate::data::off_policy::open_image_replay;
use crate::nets::adam::Adam;
use crate::nets::encoders::{pixels_to_input, EncoderKind};
use crate::nets::visual::{VisualInput, VisualPolicy, VisualPolicyConfig};
use crate::nets::{Activation, MlpConfig};
use crate::policy::StatePolicy;
use crate::record::{Method, MetricsRow, RunMeta, TeacherInfo};
use crate::run_loop::{
    AlgoState, Algorithm, BuildCtx, RngPosition, RunOptions, RunSummary, StepCtx, TrainConfig,
};
use crate::toml_config::TomlConfig;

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
    /// The stage-1 teacher: its checkpoint sidecar (`s2v train dagger --teacher` sets it; a
    /// resumed run reads it from here).
    #[serde(default)]
    pub teacher: String,
    pub run: RunConfig,
    pub env: VisualEnvConfig,
    pub dagger: DaggerParams,
    pub student: VisualPolicyConfig,
    pub eval: EvalConfig,
}

impl DaggerConfig {
    /// Generic defaults (the paper's Adroit column); presets in `s2v-exp` refine them.
    pub fn defaults(spec: &TaskSpec) -> Self {
        let mut run = RunConfig::defaults();
        run.total_env_steps = 1_000_000;
        run.save_buffer = false;
        Self {
            task: spec.id.clone(),
            teacher: String::new(),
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
                state_input: false,
                trunk: None,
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

    /// Updates allowed in one round.
    pub fn max_updates_per_round(&self) -> u64 {
        ((self.dagger.n_collect as f64 * self.dagger.utd).round() as u64).max(1)
    }

    /// The one rule for the student's control interval (used by `s2v train dagger` and
    /// `s2v compare`, before their `--set`s, which still win): with a teacher acting at
    /// `Some(action_repeat)`, the student repeats each action as long, so that every label is
    /// the teacher's action for exactly that control interval; with a scripted teacher
    /// (`None`), it acts at the env's own control step, in the scripts' control mode
    /// (`pd_ee_delta_pose` on ManiSkill).
    pub fn follow_teacher(&mut self, teacher_action_repeat: Option<usize>) {
        match teacher_action_repeat {
            Some(repeat) => self.env.pixels.action_repeat = repeat,
            None => {
                if s2v_envs::lookup(&self.task).is_ok_and(|e| e.suite == Suite::ManiSkill) {
                    self.env.pixels.control_mode = Some(ControlMode::PdEeDeltaPose);
                }
                self.env.pixels.action_repeat = 1;
            }
        }
    }

    /// Sets `teacher` (a checkpoint sidecar, or [`SCRIPTED_TEACHER`]) and the student's
    /// control interval from it ([`Self::follow_teacher`]: the sidecar's action repeat).
    pub fn set_teacher(&mut self, teacher: &Path) -> Result<(), crate::CheckpointError> {
        let repeat = if teacher == Path::new(SCRIPTED_TEACHER) {
            None
        } else {
            Some(crate::checkpoint::read_sidecar(teacher)?.action_repeat)
        };
        self.follow_teacher(repeat);
        self.teacher = teacher.display().to_string();
        Ok(())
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

impl TrainConfig for DaggerConfig {
    const METHOD: Method = Method::Dagger;
    crate::config_accessors!();
    crate::visual_env_accessors!();
}

/// `--teacher scripted`: the task's scripted solution labels the student's states.
pub const SCRIPTED_TEACHER: &str = "scripted";

/// What labels the student's states: a stage-1 state policy's deterministic action (SAC or
/// PPO; the checkpoint's kind decides), or the task's scripted solution.
pub struct Teacher {
    pub policy: TeacherPolicy,
    /// The teacher run's own env steps and wall-clock (stage-1 cost; zero for a script).
    pub info: TeacherInfo,
}

/// The labelling rule of a [`Teacher`].
pub enum TeacherPolicy {
    State(Box<StatePolicy>),
    /// A script that is a function of the state ([`ScriptedPolicy::is_state_function`]).
    Scripted(Box<dyn ScriptedPolicy>),
}

impl Teacher {
    /// Loads the teacher `path` names for `spec`: [`SCRIPTED_TEACHER`], or a checkpoint
    /// (file, sidecar or run directory).
    pub fn load(path: &Path, spec: &TaskSpec, device: tch::Device) -> Result<Self> {
        if path == Path::new(SCRIPTED_TEACHER) {
            return Self::scripted(spec);
        }
        let policy = StatePolicy::load(path, device)
            .with_context(|| format!("loading the teacher {}", path.display()))?;
        policy
            .check_task(spec)
            .context("the teacher does not fit this task")?;
        let (env_steps, wall_s) = teacher_totals(&policy)?;
        let info = TeacherInfo {
            checkpoint: policy.path.display().to_string(),
            method: Some(policy.sidecar.kind.method()),
            task: policy.sidecar.task_id.clone(),
            env_steps,
            wall_s,
        };
        Ok(Self {
            policy: TeacherPolicy::State(Box::new(policy)),
            info,
        })
    }

    /// The scripted solution of `spec`'s task as a teacher. Refused where the task has none,
    /// where the script keeps phase memory (its label for a state the student reached by a
    /// detour would be the label of a phase the script only remembers), and where the
    /// student's env does not act in the scripts' `pd_ee_delta_pose`.
    pub fn scripted(spec: &TaskSpec) -> Result<Self> {
        let task = &spec.id;
        let script = s2v_envs::scripted_policy(task)
            .with_context(|| format!("--teacher scripted: task {task} has no scripted solution"))?;
        if !script.is_state_function() {
            bail!(
                "--teacher scripted: the scripted solution of {task} keeps phase memory (it is not a function of the state), so it cannot label the states a student visits; state-function scripts exist for {}",
                state_function_tasks().join(", ")
            );
        }
        let want = ControlMode::PdEeDeltaPose.action_dim();
        if spec.action_dim != want {
            bail!(
                "--teacher scripted: the scripts of {task} act in pd_ee_delta_pose ({want} action dims), but the student's env has {} (set env.pixels.control_mode = \"pd_ee_delta_pose\")",
                spec.action_dim
            );
        }
        Ok(Self {
            policy: TeacherPolicy::Scripted(script),
            info: TeacherInfo {
                checkpoint: SCRIPTED_TEACHER.into(),
                method: None,
                task: task.clone(),
                env_steps: 0,
                wall_s: 0.0,
            },
        })
    }

    /// Labels for `[n, state_dim]` states.
    pub fn label(&mut self, states: &Tensor) -> Result<Tensor> {
        match &mut self.policy {
            TeacherPolicy::State(p) => Ok(p.act(states)),
            TeacherPolicy::Scripted(script) => {
                let dim = states.size()[1] as usize;
                let flat: Vec<f64> = Vec::try_from(states.to_kind(Kind::Double).flatten(0, -1))?;
                let labels = script_labels(script.as_mut(), &flat, dim);
                let n = labels.len() / ControlMode::PdEeDeltaPose.action_dim();
                Ok(Tensor::from_slice(&labels)
                    .reshape([n as i64, -1])
                    .to_device(states.device()))
            }
        }
    }
}

/// The labels a state-function script gives each of the `dim`-wide states in `states`, one
/// after another (rows concatenated). Each state is labelled on its own: the script is reset
/// before each, so nothing carries over from the previous row.
pub fn script_labels(script: &mut dyn ScriptedPolicy, states: &[f64], dim: usize) -> Vec<f64> {
    states
        .chunks(dim)
        .flat_map(|s| {
            script.reset();
            script.act(s)
        })
        .collect()
}

/// Tasks whose scripted solution can be a DAgger teacher.
pub fn state_function_tasks() -> Vec<&'static str> {
    s2v_envs::registry()
        .iter()
        .map(|e| e.id)
        .filter(|id| s2v_envs::scripted_policy(id).is_some_and(|p| p.is_state_function()))
        .collect()
}

/// The teacher run's own totals (env steps, wall-clock), from the last row of its run
/// directory's `metrics.jsonl`; a bare checkpoint (no run around it) costs its sidecar's env
/// steps and, said on stderr, no wall-clock.
pub fn teacher_totals(teacher: &StatePolicy) -> Result<(u64, f64)> {
    let run = teacher.path.parent().and_then(Path::parent);
    match run.filter(|r| crate::record::metrics_path(r).is_file()) {
        Some(r) => {
            let (rows, _) = crate::record::read_metrics(r)?;
            let last = rows
                .last()
                .with_context(|| format!("the teacher run {} has no metrics rows", r.display()))?;
            Ok((last.env_steps, last.wall_s))
        }
        None => {
            eprintln!(
                "note: the teacher {} has no run directory with metrics; stage 1 counts its \
                 {} env steps and 0 s",
                teacher.path.display(),
                teacher.sidecar.env_steps
            );
            Ok((teacher.sidecar.env_steps, 0.0))
        }
    }
}

/// The DAgger student, its replay and its round bookkeeping.
pub struct Dagger {
    cfg: DaggerConfig,
    pub student: VisualPolicy,
    opt: Adam,
    pub teacher: Teacher,
    replay: ImageReplay,
    rng: ChaCha8Rng,
    rounds_path: PathBuf,
    spec: TaskSpec,
    device: tch::Device,
    labels: Vec<f32>,
    /// Env steps collected in the current round.
    collected: u64,
    pub stats: DaggerStats,
    since_log: (f64, u64, u64),
}

/// DAgger's counters (checkpointed).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaggerStats {
    /// Rounds finished.
    pub rounds: u64,
    /// The last trained round's final minibatch MSE; `None` until a round has trained.
    pub last_bc_loss: Option<f64>,
    fraction_sum: f64,
    trained_rounds: u64,
    /// The sampling RNG's position.
    rng: RngPosition,
    /// The teacher's env steps when the run started (a resumed run checks it is the same).
    teacher_env_steps: u64,
}

impl DaggerStats {
    /// The last BC loss for a summary line ("none" before any update, never a made-up 0).
    pub fn last_bc_loss_text(&self) -> String {
        match self.last_bc_loss {
            Some(loss) => format!("{loss:.4}"),
            None => "none (no update taken)".into(),
        }
    }

    /// Mean fraction of the allowed updates that the trained rounds used.
    pub fn mean_update_fraction(&self) -> f64 {
        if self.trained_rounds > 0 {
            self.fraction_sum / self.trained_rounds as f64
        } else {
            0.0
        }
    }
}

/// One line of `rounds.jsonl`.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoundRow {
    pub round: u64,
    pub env_steps: u64,
    pub bc_loss: f64,
    pub updates_taken: u64,
    pub updates_allowed: u64,
    pub fraction_used: f64,
}

impl Dagger {
    /// One round's updates: up to `n_collect × utd` MSE steps, stopping under the threshold.
    fn train_round(&mut self, env_steps: u64) -> Result<u64> {
        let (d, pix) = (&self.cfg.dagger, &self.cfg.env.pixels);
        let max_updates = self.cfg.max_updates_per_round();
        let round = (self.stats.rounds + 1) as u32;
        let (mut taken, mut loss_value) = (0u64, f64::NAN);
        for _ in 0..max_updates {
            let b = match d.buffer {
                BufferMode::OffPolicy => self.replay.sample(d.batch_size, &mut self.rng),
                BufferMode::OnPolicy => {
                    self.replay.sample_round(d.batch_size, round, &mut self.rng)
                }
            };
            let device = self.device;
            let x = VisualInput::of_replay(
                pixels_to_input(
                    &b.obs_rgb,
                    &b.obs_depth_m,
                    d.batch_size,
                    pix.height,
                    pix.width,
                    device,
                ),
                &b.states,
                self.spec.state_dim,
                self.student.state_inputs(),
            );
            let target = Tensor::from_slice(&b.actions)
                .reshape([d.batch_size as i64, self.spec.action_dim as i64])
                .to_device(device);
            let loss = (self.student.act(&x) - target).square().mean(Kind::Float);
            self.opt.minimize(&loss);
            taken += 1;
            loss_value = loss.double_value(&[]);
            if !loss_value.is_finite() {
                bail!("the imitation loss is {loss_value} at env step {env_steps} (round {round})");
            }
            if d.early_stop && loss_value < d.bc_threshold {
                break;
            }
        }
        let fraction = taken as f64 / max_updates as f64;
        self.stats.last_bc_loss = Some(loss_value);
        self.stats.fraction_sum += fraction;
        self.stats.trained_rounds += 1;
        self.since_log.0 += loss_value;
        self.since_log.1 += taken;
        self.since_log.2 += 1;
        let row = RoundRow {
            round: round as u64,
            env_steps,
            bc_loss: loss_value,
            updates_taken: taken,
            updates_allowed: max_updates,
            fraction_used: fraction,
        };
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.rounds_path)
            .with_context(|| format!("opening {}", self.rounds_path.display()))?;
        writeln!(f, "{}", serde_json::to_string(&row)?)
            .with_context(|| format!("writing {}", self.rounds_path.display()))?;
        Ok(taken)
    }
}

impl Algorithm for Dagger {
    type Config = DaggerConfig;
    const KIND: CheckpointKind = CheckpointKind::DaggerStudent;

    fn build(cfg: &DaggerConfig, ctx: &BuildCtx) -> Result<Self> {
        if cfg.teacher.is_empty() {
            bail!("no teacher: pass --teacher RUN_DIR (a stage-1 run or checkpoint) or --teacher scripted");
        }
        let teacher = Teacher::load(Path::new(&cfg.teacher), ctx.spec, ctx.device)?;
        let pix = &cfg.env.pixels;
        let replay = open_image_replay(pix, ctx.spec, cfg.dagger.buffer_size, cfg.env.num_envs)?;
        let student = VisualPolicy::new(
            &cfg.student,
            pix.input_shape(ctx.spec),
            cfg.student.state_inputs(ctx.spec, "student.state_input")?,
            &ctx.spec.action_low,
            &ctx.spec.action_high,
            false,
            cfg.run.seed,
            ctx.device,
        )?;
        let opt = Adam::new(student.params.tensors(), cfg.dagger.lr);
        Ok(Self {
            stats: DaggerStats {
                teacher_env_steps: teacher.info.env_steps,
                ..Default::default()
            },
            cfg: cfg.clone(),
            student,
            opt,
            teacher,
            replay,
            rng: ChaCha8Rng::seed_from_u64(cfg.run.seed),
            rounds_path: ctx.run_dir.join("rounds.jsonl"),
            spec: ctx.spec.clone(),
            device: ctx.device,
            labels: Vec::new(),
            collected: 0,
            since_log: (0.0, 0, 0),
        })
    }

    fn on_reset(&mut self, obs: &BatchStep) -> Result<()> {
        self.replay.start_batch(obs)?;
        Ok(())
    }

    fn act(&mut self, obs: &BatchStep, ctx: &StepCtx) -> Result<Vec<f64>> {
        let n = obs.states.len() / self.spec.state_dim;
        tch::no_grad(|| {
            anyhow::ensure!(obs.pixels.is_some(), "DAgger needs pixel observations");
            let x = VisualInput::of_step(
                obs,
                self.spec.state_dim,
                self.student.state_inputs(),
                ctx.device,
            );
            let actions: Vec<f64> = Vec::try_from(
                self.student
                    .act(&x)
                    .to_kind(Kind::Double)
                    .to_device(tch::Device::Cpu)
                    .flatten(0, -1),
            )?;
            let states =
                Tensor::from_slice(&obs.states).reshape([n as i64, self.spec.state_dim as i64]);
            self.labels = Vec::try_from(
                self.teacher
                    .label(&states)?
                    .to_kind(Kind::Float)
                    .to_device(tch::Device::Cpu)
                    .flatten(0, -1),
            )?;
            Ok(actions)
        })
    }

    fn observe(
        &mut self,
        _obs: &BatchStep,
        _a: &[f64],
        next: &BatchStep,
        _: &StepCtx,
    ) -> Result<()> {
        let round = (self.stats.rounds + 1) as u32;
        self.replay.push_batch(next, &self.labels, round)?;
        let n = next.states.len() / self.spec.state_dim;
        self.collected += (n * self.cfg.env.pixels.action_repeat) as u64;
        Ok(())
    }

    fn update(&mut self, ctx: &StepCtx) -> Result<u64> {
        let round_done = self.collected >= self.cfg.dagger.n_collect;
        if !(round_done || (ctx.finishing && self.collected > 0)) {
            return Ok(0);
        }
        let mut taken = 0;
        if ctx.env_steps >= self.cfg.dagger.learning_starts && !self.replay.is_empty() {
            taken = self.train_round(ctx.env_steps)?;
        }
        self.stats.rounds += 1;
        self.collected = 0;
        Ok(taken)
    }

    fn eval_action(&self, obs: &BatchStep) -> Tensor {
        let device = self.device;
        let x = VisualInput::of_step(
            obs,
            self.spec.state_dim,
            self.student.state_inputs(),
            device,
        );
        tch::no_grad(|| self.student.act(&x))
    }

    fn fill_row(&mut self, row: &mut MetricsRow) {
        row.rounds = Some(self.stats.rounds);
        let (loss, taken, rounds) = self.since_log;
        if rounds > 0 {
            row.bc_loss = Some(loss / rounds as f64);
            row.updates_per_round = Some(taken as f64 / rounds as f64);
            row.update_fraction_used =
                Some(taken as f64 / (rounds * self.cfg.max_updates_per_round()) as f64);
        }
        self.since_log = (0.0, 0, 0);
        let t = &self.teacher.info;
        row.teacher_env_steps = Some(t.env_steps);
        row.s2v_total_env_steps = Some(t.env_steps + row.env_steps);
        row.s2v_total_wall_s = Some(t.wall_s + row.wall_s);
    }

    fn policy_spec(&self) -> PolicySpec {
        PolicySpec::Visual {
            pixels: self.cfg.env.pixels.clone(),
            policy: self.cfg.student.clone(),
            gaussian: false,
            state_inputs: self.student.state_inputs(),
        }
    }

    fn save(&self, _save_replay: bool) -> AlgoState {
        let mut tensors: Vec<(String, Tensor)> = self
            .student
            .params
            .named()
            .iter()
            .map(|(n, t)| (n.clone(), t.shallow_clone()))
            .collect();
        tensors.extend(self.opt.state("opt"));
        let mut stats = self.stats.clone();
        stats.rng = RngPosition::of(&self.rng);
        AlgoState {
            tensors,
            replay: None,
            state: serde_json::json!({"stats": stats, "collected": self.collected}),
        }
    }

    fn restore(&mut self, loaded: &Loaded, state: &serde_json::Value) -> Result<()> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Saved {
            stats: DaggerStats,
            collected: u64,
        }
        let saved: Saved = serde_json::from_value(state.clone())?;
        if saved.stats.teacher_env_steps != self.teacher.info.env_steps {
            bail!(
                "the teacher {} is now at {} env steps, but this run learnt from it at {}; \
                 resume needs the same teacher",
                self.teacher.info.checkpoint,
                self.teacher.info.env_steps,
                saved.stats.teacher_env_steps
            );
        }
        loaded.copy_into(&self.student.params)?;
        self.opt
            .load_state("opt", &|n, s| loaded.get(n, s))
            .map_err(|r| loaded.corrupt(r))?;
        saved.stats.rng.restore(&mut self.rng)?;
        self.stats = saved.stats;
        self.collected = saved.collected;
        // Rounds after the checkpoint are trained (and logged) again.
        crate::record::retain_jsonl_until(&self.rounds_path, loaded.sidecar.env_steps)?;
        Ok(())
    }

    fn describe(&self, meta: &mut RunMeta) {
        meta.teacher = Some(self.teacher.info.clone());
        meta.replay_bytes = self.replay.allocated_bytes();
    }
}

/// Runs stage 2: `run_loop::run::<Dagger>`; also returns DAgger's own counters.
pub fn train_dagger(opts: RunOptions<DaggerConfig>) -> Result<(RunSummary, DaggerStats)> {
    let (summary, dagger) = crate::run_loop::run::<Dagger>(opts)?;
    Ok((summary, dagger.stats))
}

#[cfg(test)]
mod tests {
    use super::DaggerStats;

    /// Issue 32 item 7: a run that took no update has no BC loss to print (it printed 0.0000).
    #[test]
    fn no_bc_loss_before_any_update() {
        let mut stats = DaggerStats::default();
        assert_eq!(stats.last_bc_loss, None);
        assert_eq!(stats.last_bc_loss_text(), "none (no update taken)");
        stats.last_bc_loss = Some(0.01234);
        assert_eq!(stats.last_bc_loss_text(), "0.0123");
    }
}
