//! `s2v train {sac,ppo,dagger,aac,drqv2} ...`: resolves the config (preset, file, overrides) and runs
//! the trainer through the shared run loop; `--resume DIR` continues a run with its own
//! config (flags that would change it are refused; `--set run.total_env_steps=N` is the one
//! explicit, recorded change: a budget extension).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use s2v_learn::algos::aac::train_aac;
use s2v_learn::algos::dagger::{train_dagger, DaggerConfig, SCRIPTED_TEACHER};
use s2v_learn::algos::drqv2::train_drqv2;
use s2v_learn::algos::sac::train;
use s2v_learn::algos::sac::SacConfig;
use s2v_learn::run_loop::{Interruption, RunOptions, RunSummary, TrainConfig};
use s2v_learn::toml_config::TomlConfig;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    algo: Algo,
}

#[derive(clap::Subcommand)]
enum Algo {
    /// Stage 1: the state-based SAC teacher.
    Sac(SacArgs),
    /// Stage 2: the visual student, by off-policy DAgger from a stage-1 teacher.
    Dagger(DaggerArgs),
    /// The visual-RL baseline: asymmetric actor-critic (SAC, pixel actor, state critics).
    Aac(SacArgs),
    /// The second visual-RL baseline: DrQ-v2 (DDPG, n-step returns, random-shift
    /// augmentation, pixel critics that train the encoder).
    Drqv2(SacArgs),
    /// Stage 1 by PPO: a state teacher over many parallel envs.
    Ppo(SacArgs),
}

#[derive(clap::Args)]
pub struct DaggerArgs {
    /// The stage-1 checkpoint: a run directory, a sidecar (.json) or a .safetensors file; or
    /// `scripted`, the task's scripted solution (ManiSkill tasks whose script is a function of
    /// the state; the student then acts in pd_ee_delta_pose, the scripts' control mode).
    /// Not needed with --resume (the run records its teacher).
    #[arg(long, required_unless_present = "resume")]
    teacher: Option<PathBuf>,
    #[command(flatten)]
    common: SacArgs,
}

#[derive(clap::Args)]
pub struct SacArgs {
    /// Task id, e.g. dmc/cartpole-swingup; picks the benchmark preset.
    #[arg(long, required_unless_present = "resume")]
    task: Option<String>,
    /// TOML file merged over the preset.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Overrides, applied last, e.g. --set sac.gamma=0.98 --set run.device=cuda. With
    /// --resume only `run.total_env_steps=N` (extends the run's budget; recorded).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Run directory (default: runs/<sac|ppo|dagger|aac|drqv2>/<task>/seed<N>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run seed (training envs, networks, sampling; see the seeding rule in run_loop.rs);
    /// default: the preset's, 0.
    #[arg(long)]
    seed: Option<u64>,
    /// Continue the run in this directory from its latest checkpoint (its own config is used).
    #[arg(long, value_name = "RUN_DIR")]
    resume: Option<PathBuf>,
    /// Print the resolved config and exit.
    #[arg(long)]
    print_config: bool,
}

pub fn run(args: Args) -> Result<()> {
    s2v_learn::run_loop::stop_on_signals().context("installing the SIGTERM/SIGINT handlers")?;
    match args.algo {
        Algo::Sac(a) => sac(a),
        Algo::Dagger(a) => dagger(a),
        Algo::Aac(a) => aac(a),
        Algo::Drqv2(a) => drqv2(a),
        Algo::Ppo(a) => ppo(a),
    }
}

/// Preset for the task, then the file, then `--seed`, then each `--set`.
pub fn resolve_config(
    task: &str,
    file: Option<&PathBuf>,
    seed: Option<u64>,
    sets: &[String],
) -> Result<SacConfig> {
    let task = s2v_envs::canonical_id(task)?;
    let cfg = s2v_exp::presets::sac_preset(task).map_err(anyhow::Error::msg)?;
    Ok(layer(cfg, task, file.map(PathBuf::as_path), seed, sets)?)
}

use s2v_learn::layering::{differences, layer, task_of};

/// The budget keys a `--resume` may change: extending a run is explicit and recorded.
const RESUME_MAY_CHANGE: [&str; 2] = ["run.total_env_steps", "run.max_wall_s"];

/// On `--resume DIR`: the run's own config, checked against every flag given with it. Flags
/// that would change the run are refused (they used to be dropped in silence); the one
/// change allowed is a larger budget (`--set run.total_env_steps=N`, `run.max_wall_s`).
fn resume_config<C: TomlConfig>(a: &SacArgs, kind: &str, dir: &Path) -> Result<(C, PathBuf)> {
    let meta = dir.join("meta.json");
    if let Ok(recorded) = s2v_learn::record::RunMeta::read(dir).map(|m| m.method.to_string()) {
        if recorded != kind {
            bail!(
                "--resume {d}: that is a {recorded} run (see {m}); resume it with \
                 `s2v train {recorded} --resume {d}`",
                d = dir.display(),
                m = meta.display()
            );
        }
    }
    let path = dir.join("config.toml");
    let toml = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "--resume {}: cannot read its config.toml (is it an s2v run directory?)",
            dir.display()
        )
    })?;
    let recorded = C::from_toml(&toml, &path.display().to_string())?;
    let tree = |c: &C| toml::Value::Table(toml::Table::try_from(c).expect("serialisable"));
    let before = tree(&recorded);
    if let Some(t) = &a.task {
        let rt = task_of(&recorded);
        if *t != rt {
            bail!("--resume {}: the run is for task {rt}, not --task {t}; a resumed run keeps its task (use a new --out for {t})", dir.display());
        }
    }
    if let Some(s) = a.seed {
        let rs = before
            .get("run")
            .and_then(|r| r.get("seed"))
            .and_then(|v| v.as_integer());
        if rs != Some(s as i64) {
            bail!(
                "--resume {}: the run has seed {}, not --seed {s}; a resumed run keeps its seed (use a new --out)",
                dir.display(),
                rs.map(|v| v.to_string()).unwrap_or_else(|| "?".into())
            );
        }
    }
    if let Some(o) = &a.out {
        let same = match (o.canonicalize(), dir.canonicalize()) {
            (Ok(x), Ok(y)) => x == y,
            _ => o == dir,
        };
        if !same {
            bail!(
                "--resume {} writes into that directory; --out {} names another one (drop --out, or start a fresh run there without --resume)",
                dir.display(),
                o.display()
            );
        }
    }
    let mut cfg = recorded;
    if let Some(f) = &a.config {
        cfg = cfg.merge_file(f)?;
    }
    for s in &a.set {
        cfg = cfg.set(s)?;
    }
    let mut diffs = Vec::new();
    differences(&before, &tree(&cfg), "", &mut diffs);
    let refused: Vec<String> = diffs
        .iter()
        .filter(|(k, _, _)| !RESUME_MAY_CHANGE.contains(&k.as_str()))
        .map(|(k, old, new)| format!("{k}: recorded {old}, asked {new}"))
        .collect();
    if !refused.is_empty() {
        bail!(
            "--resume {}: a resumed run keeps its recorded config ({}); these would change it: {}. \
             Only the budget may grow (--set run.total_env_steps=N); for anything else start a new run with a new --out",
            dir.display(),
            path.display(),
            refused.join("; ")
        );
    }
    for (k, old, new) in &diffs {
        if k == "run.total_env_steps" && new.parse::<u64>().ok() < old.parse::<u64>().ok() {
            bail!(
                "--resume {}: run.total_env_steps can only grow (recorded {old}, asked {new}); a shorter run is a new run",
                dir.display()
            );
        }
        eprintln!("extending the run's budget: {k} {old} -> {new}");
    }
    Ok((cfg, dir.to_path_buf()))
}

/// The run a `train` subcommand asks for: on `--resume`, the run's own config (checked against
/// the flags, with any budget extension); otherwise `preset(task)` with the file, seed and
/// `--set`s over it. `None` after `--print-config`.
fn options<C>(
    a: &SacArgs,
    kind: &str,
    preset: impl FnOnce(&'static str) -> Result<C>,
    check: impl FnOnce(&C) -> Result<()>,
) -> Result<Option<RunOptions<C>>>
where
    C: TrainConfig,
{
    if let Some(dir) = &a.resume {
        let (cfg, dir) = resume_config::<C>(a, kind, dir)?;
        if a.print_config {
            print!("{}", cfg.to_toml());
            return Ok(None);
        }
        let mut o = RunOptions::resume(dir);
        o.extend_budget = Some((cfg.run().total_env_steps, cfg.run().max_wall_s));
        return Ok(Some(o));
    }
    let task = s2v_envs::canonical_id(a.task.as_deref().expect("clap requires --task"))?;
    let cfg = layer(preset(task)?, task, a.config.as_deref(), a.seed, &a.set)?;
    check(&cfg)?;
    if a.print_config {
        print!("{}", cfg.to_toml());
        return Ok(None);
    }
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "runs/{kind}/{}/seed{}",
            cfg.task().replace('/', "_"),
            cfg.run().seed
        ))
    });
    Ok(Some(RunOptions::new(cfg, out)))
}

/// Resolves the run, announces it, trains it with `train` (which returns the summary and any
/// extra text for the closing line) and prints that line.
/// `check` sees the resolved config of a fresh run (not of a resumed one, which
/// `resume_config` checks) before anything is printed or written.
fn train_cmd<C: TrainConfig>(
    a: &SacArgs,
    kind: &str,
    what: &str,
    preset: impl FnOnce(&'static str) -> Result<C>,
    check: impl FnOnce(&C) -> Result<()>,
    train: impl FnOnce(RunOptions<C>) -> Result<(RunSummary, String)>,
) -> Result<()> {
    let Some(o) = options(a, kind, preset, check)? else {
        return Ok(());
    };
    announce(what, &o);
    let (s, extra) = train(o)?;
    finish(&s, &extra)
}

/// The task's spec, for presets that depend on it (image size, cameras).
fn task_spec(task: &str) -> Result<s2v_envs::TaskSpec> {
    Ok(s2v_envs::make(task)?.spec().clone())
}

fn eval_text(e: Option<&s2v_learn::eval::EvalResult>) -> String {
    e.map(|e| {
        format!(
            "{:.1} (success {:.0}%)",
            e.mean_return,
            100.0 * e.success_rate
        )
    })
    .unwrap_or_else(|| "n/a".into())
}

/// Prints the closing line; a run stopped by a signal exits with 128 + the signal.
fn finish(s: &RunSummary, extra: &str) -> Result<()> {
    if let Some(msg) = s.interrupted_message() {
        eprintln!("{msg}");
        if let Some(Interruption::Signal(sig)) = s.interrupted {
            std::process::exit(128 + sig);
        }
        return Ok(());
    }
    let t = &s.timers;
    println!(
        "done: {} env steps, {} updates{extra}, {:.0} s wall ({:.0} collect, {:.0} render, {:.0} \
         update, {:.0} eval); final eval return {}; run dir {}",
        s.env_steps,
        s.updates,
        t.wall,
        t.collect,
        t.render,
        t.update,
        t.eval,
        eval_text(s.last_eval.as_ref()),
        s.run_dir.display()
    );
    Ok(())
}

fn announce(what: &str, o: &RunOptions<impl TrainConfig>) {
    match &o.config {
        Some(c) => eprintln!(
            "training {what} on {} (seed {}, {} env steps) into {}",
            c.task(),
            c.run().seed,
            c.run().total_env_steps,
            o.out_dir.display()
        ),
        None => eprintln!("resuming {what} in {}", o.out_dir.display()),
    }
}

/// The checkpoint sidecar a `--teacher` path names, as an absolute path; `scripted` stays.
fn teacher_sidecar(path: &Path) -> Result<PathBuf> {
    if path == Path::new(SCRIPTED_TEACHER) {
        return Ok(path.to_path_buf());
    }
    let sidecar = s2v_learn::checkpoint::resolve(path)?;
    sidecar
        .canonicalize()
        .with_context(|| format!("--teacher {}", path.display()))
}

/// The teacher a fresh DAgger run resolved to must be `--teacher`'s: a `--set teacher=B` or a
/// `--config` file's `teacher = "B"` used to replace `--teacher A` without a word. The same
/// teacher named another way (its run directory, sidecar or weights file) is not a conflict.
fn check_teacher(a: &DaggerArgs, cfg: &DaggerConfig) -> Result<()> {
    let Some(flag) = &a.teacher else {
        return Ok(());
    };
    let asked = teacher_sidecar(flag)?;
    let got = Path::new(&cfg.teacher);
    if got == asked || teacher_sidecar(got).is_ok_and(|g| g == asked) {
        return Ok(());
    }
    let is_teacher_key = |s: &String| {
        s.split_once('=')
            .is_some_and(|(k, _)| k.trim() == "teacher")
    };
    let source = match a.common.set.iter().rev().find(|s| is_teacher_key(s)) {
        Some(s) => format!("--set {s}"),
        None => match &a.common.config {
            Some(f) => format!("--config {}", f.display()),
            None => "the config".to_string(),
        },
    };
    bail!(
        "{source} sets teacher = \"{}\" but --teacher is {}; name the teacher once, with \
         --teacher (drop the other)",
        cfg.teacher,
        flag.display()
    )
}

fn dagger(a: DaggerArgs) -> Result<()> {
    let common = &a.common;
    let is_dagger_run = |dir: &Path| {
        s2v_learn::record::RunMeta::read(dir)
            .is_ok_and(|m| m.method == s2v_learn::record::Method::student())
    };
    if let (Some(dir), Some(t)) = (
        common.resume.as_ref().filter(|d| is_dagger_run(d)),
        &a.teacher,
    ) {
        // The run records its teacher; a different one is refused.
        let cfg = DaggerConfig::from_toml(
            &std::fs::read_to_string(dir.join("config.toml"))
                .with_context(|| format!("--resume {}: reading config.toml", dir.display()))?,
            &dir.join("config.toml").display().to_string(),
        )?;
        if Path::new(&cfg.teacher) != teacher_sidecar(t)? {
            bail!(
                "--teacher {}: the run in {} learns from {}; resume it without --teacher",
                t.display(),
                dir.display(),
                cfg.teacher
            );
        }
    }
    train_cmd(
        common,
        "dagger",
        "the DAgger student",
        |task| {
            let teacher = teacher_sidecar(a.teacher.as_deref().expect("clap requires --teacher"))?;
            let mut preset =
                s2v_exp::presets::dagger_preset(&task_spec(task)?).map_err(anyhow::Error::msg)?;
            // The student's control interval follows its teacher's; `--set` still wins.
            preset.set_teacher(&teacher)?;
            Ok(preset)
        },
        |cfg| check_teacher(&a, cfg),
        |o| {
            let (s, stats) = train_dagger(o)?;
            let extra = format!(
                ", {} rounds ({:.1}% of the allowed updates used), final BC loss {}",
                stats.rounds,
                100.0 * stats.mean_update_fraction(),
                stats.last_bc_loss_text()
            );
            Ok((s, extra))
        },
    )
}

fn aac(a: SacArgs) -> Result<()> {
    train_cmd(
        &a,
        "aac",
        "AAC",
        |task| s2v_exp::presets::aac_preset(&task_spec(task)?).map_err(anyhow::Error::msg),
        |_| Ok(()),
        |o| Ok((train_aac(o)?.0, String::new())),
    )
}

fn drqv2(a: SacArgs) -> Result<()> {
    train_cmd(
        &a,
        "drqv2",
        "DrQ-v2",
        |task| s2v_exp::presets::drqv2_preset(&task_spec(task)?).map_err(anyhow::Error::msg),
        |_| Ok(()),
        |o| Ok((train_drqv2(o)?.0, String::new())),
    )
}

fn ppo(a: SacArgs) -> Result<()> {
    train_cmd(
        &a,
        "ppo",
        "PPO",
        |task| s2v_exp::presets::ppo_config(task).map_err(anyhow::Error::msg),
        |_| Ok(()),
        |o| Ok((s2v_learn::algos::ppo::train_ppo(o)?, String::new())),
    )
}

fn sac(a: SacArgs) -> Result<()> {
    train_cmd(
        &a,
        "sac",
        "SAC",
        |task| s2v_exp::presets::sac_preset(task).map_err(anyhow::Error::msg),
        |_| Ok(()),
        |o| Ok((train(o)?, String::new())),
    )
}
