//! `s2v train {sac,dagger,aac} ...`: resolves the config (preset, file, overrides) and runs
//! the trainer.

use s2v_learn::toml_config::TomlConfig;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use s2v_learn::aac::{train_aac, AacConfig, AacOptions};
use s2v_learn::config::SacConfig;
use s2v_learn::dagger::{train_dagger, DaggerConfig, DaggerOptions};
use s2v_learn::train::{train, TrainOptions};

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
}

#[derive(clap::Args)]
pub struct DaggerArgs {
    /// The stage-1 checkpoint: a run directory, a sidecar (.json) or a .safetensors file.
    #[arg(long)]
    teacher: PathBuf,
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
    /// Overrides, applied last, e.g. --set sac.gamma=0.98 --set run.device=cuda.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Run directory (default: runs/sac/<task>/seed<N>).
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    seed: Option<u64>,
    /// Continue the run in this directory from its latest checkpoint (its own config is used).
    #[arg(long, value_name = "RUN_DIR")]
    resume: Option<PathBuf>,
    /// Print the resolved config and exit.
    #[arg(long)]
    print_config: bool,
}

/// Preset for the task, then the file, then `--seed`, then each `--set`.
pub fn resolve_config(
    task: &str,
    file: Option<&PathBuf>,
    seed: Option<u64>,
    sets: &[String],
) -> Result<SacConfig> {
    let cfg = s2v_exp::presets::sac_preset(task).map_err(anyhow::Error::msg)?;
    layer(cfg, task, file, seed, sets, |c, s| c.run.seed = s)
}

/// A config's task, from its TOML tree (every config has a top-level `task`).
fn task_of<C: TomlConfig>(cfg: &C) -> String {
    toml::Table::try_from(cfg)
        .ok()
        .and_then(|t| t.get("task").and_then(|v| v.as_str()).map(str::to_string))
        .unwrap_or_default()
}

/// The file over the preset, then the seed, then the `--set`s; a task named by the file or
/// by `--set task=...` must be `--task`'s (the preset was chosen for it).
pub fn layer<C: TomlConfig>(
    mut cfg: C,
    task: &str,
    file: Option<&PathBuf>,
    seed: Option<u64>,
    sets: &[String],
    set_seed: impl FnOnce(&mut C, u64),
) -> Result<C> {
    if let Some(f) = file {
        cfg = cfg.merge_file(f)?;
        let file_task = task_of(&cfg);
        if file_task != task {
            bail!(
                "--config {} sets task = \"{file_task}\" but --task is {task}; the preset, action \
                 repeat and budget follow --task, so make them agree (or drop the file's task line)",
                f.display()
            );
        }
    }
    if let Some(s) = seed {
        set_seed(&mut cfg, s);
    }
    for s in sets {
        cfg = cfg.set(s)?;
        let set_task = task_of(&cfg);
        if set_task != task {
            s2v_envs::make(&set_task).with_context(|| format!("--set {s}"))?;
            bail!(
                "--set {s} names task {set_task} but --task is {task}; pass --task {set_task} \
                 instead (the preset depends on the task)"
            );
        }
    }
    Ok(cfg)
}

/// The budget keys a `--resume` may change: extending a run is explicit and recorded.
const RESUME_MAY_CHANGE: [&str; 2] = ["run.total_env_steps", "run.max_wall_s"];

/// Dotted keys whose values differ between two TOML trees, with both values.
pub fn differences(
    a: &toml::Value,
    b: &toml::Value,
    path: &str,
    out: &mut Vec<(String, String, String)>,
) {
    match (a, b) {
        (toml::Value::Table(x), toml::Value::Table(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => differences(u, v, &p, out),
                    (u, v) => out.push((
                        p,
                        u.map(|u| u.to_string()).unwrap_or_else(|| "(unset)".into()),
                        v.map(|v| v.to_string()).unwrap_or_else(|| "(unset)".into()),
                    )),
                }
            }
        }
        (x, y) if x != y => out.push((path.to_string(), x.to_string(), y.to_string())),
        _ => {}
    }
}

/// On `--resume DIR`: the run's own config, checked against every flag given with it. Flags
/// that would change the run are refused (they used to be dropped in silence); the one
/// change allowed is a larger budget (`--set run.total_env_steps=N`, `run.max_wall_s`).
fn resume_config<C: TomlConfig>(a: &SacArgs, kind: &str, dir: &Path) -> Result<(C, PathBuf)> {
    let meta = dir.join("meta.json");
    if let Some(recorded) = std::fs::read_to_string(&meta)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|m| m["kind"].as_str().map(str::to_string))
    {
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

pub fn run(args: Args) -> Result<()> {
    match args.algo {
        Algo::Sac(a) => sac(a),
        Algo::Dagger(a) => dagger(a),
        Algo::Aac(a) => aac(a),
    }
}

/// The task's spec, for presets that depend on it (image size, cameras).
fn task_spec(task: &str) -> Result<s2v_envs::TaskSpec> {
    Ok(s2v_envs::make(task)?.spec().clone())
}

/// Preset, file, seed, `--set`s for a visual config; or, on resume, the run's own config.
fn visual_config<C: TomlConfig>(
    a: &SacArgs,
    kind: &str,
    preset: impl FnOnce(&s2v_envs::TaskSpec) -> Result<C, String>,
    seed_of: impl Fn(&C) -> u64,
    set_seed: impl FnOnce(&mut C, u64),
) -> Result<(C, PathBuf, bool)> {
    if let Some(dir) = &a.resume {
        let (cfg, dir) = resume_config(a, kind, dir)?;
        return Ok((cfg, dir, true));
    }
    let task = a.task.as_deref().expect("clap requires --task");
    let cfg = preset(&task_spec(task)?).map_err(anyhow::Error::msg)?;
    let cfg = layer(cfg, task, a.config.as_ref(), a.seed, &a.set, set_seed)?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "runs/{kind}/{}/seed{}",
            task.replace('/', "_"),
            seed_of(&cfg)
        ))
    });
    Ok((cfg, out, false))
}

/// A run that returns before the budget it was given (and not by its wall-clock limit) did
/// not do what was asked: that is an error, never exit code 0.
fn check_budget_reached(
    asked: &s2v_learn::config::RunConfig,
    env_steps: u64,
    wall_s: f64,
    dir: &Path,
) -> Result<()> {
    if asked.budget_spent(env_steps, wall_s) {
        return Ok(());
    }
    bail!(
        "the run in {} stopped at {env_steps} env steps, before the {} asked for; its checkpoint \
         is kept (this s2v's trainer may not support extending a run's budget yet)",
        dir.display(),
        asked.total_env_steps
    )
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

/// The action repeat a stage-1 checkpoint was trained with.
fn teacher_action_repeat(teacher: &std::path::Path) -> Result<usize> {
    let sidecar = s2v_learn::checkpoint::read_sidecar(&s2v_learn::checkpoint::resolve(teacher)?)?;
    Ok(sidecar.training["config"]["env"]["action_repeat"]
        .as_u64()
        .unwrap_or(1) as usize)
}

fn dagger(a: DaggerArgs) -> Result<()> {
    // The student repeats each action as long as the teacher did, so that every label is the
    // teacher's action for exactly that control interval; `--set env.pixels.action_repeat`
    // still wins.
    let repeat = teacher_action_repeat(&a.teacher)?;
    let preset = |spec: &s2v_envs::TaskSpec| {
        s2v_exp::presets::dagger_preset(spec).map(|mut c| {
            c.env.pixels.action_repeat = repeat;
            c
        })
    };
    let (config, out, resume) = visual_config(
        &a.common,
        "dagger",
        preset,
        |c: &DaggerConfig| c.run.seed,
        |c, s| c.run.seed = s,
    )?;
    if a.common.print_config {
        print!("{}", config.to_toml());
        return Ok(());
    }
    eprintln!(
        "training the DAgger student on {} (seed {}, {} env steps) into {}",
        config.task,
        config.run.seed,
        config.run.total_env_steps,
        out.display()
    );
    let budget = config.run.clone();
    let s = train_dagger(DaggerOptions {
        config,
        teacher: a.teacher,
        out_dir: out,
        resume,
        stop_after_env_steps: None,
    })?;
    check_budget_reached(&budget, s.env_steps, s.timers.wall, &s.run_dir)?;
    let t = &s.timers;
    println!(
        "done: {} env steps, {} rounds, {} updates ({:.1}% of those allowed), final BC loss {:.4}, {:.0} s wall \
         ({:.0} collect, {:.0} render, {:.0} update, {:.0} eval); final eval return {}; run dir {}",
        s.env_steps, s.rounds, s.updates, 100.0 * s.mean_update_fraction, s.last_bc_loss, t.wall, t.collect, t.render, t.update, t.eval,
        eval_text(s.last_eval.as_ref()), s.run_dir.display()
    );
    Ok(())
}

fn aac(a: SacArgs) -> Result<()> {
    let (config, out, resume) = visual_config(
        &a,
        "aac",
        s2v_exp::presets::aac_preset,
        |c: &AacConfig| c.run.seed,
        |c, s| c.run.seed = s,
    )?;
    if a.print_config {
        print!("{}", config.to_toml());
        return Ok(());
    }
    eprintln!(
        "training AAC on {} (seed {}, {} env steps) into {}",
        config.task,
        config.run.seed,
        config.run.total_env_steps,
        out.display()
    );
    let budget = config.run.clone();
    let s = train_aac(AacOptions {
        config,
        out_dir: out,
        resume,
        stop_after_env_steps: None,
    })?;
    check_budget_reached(&budget, s.env_steps, s.timers.wall, &s.run_dir)?;
    let t = &s.timers;
    println!(
        "done: {} env steps, {} updates, {:.0} s wall ({:.0} collect, {:.0} render, {:.0} update, {:.0} eval); \
         final eval return {}; run dir {}",
        s.env_steps, s.updates, t.wall, t.collect, t.render, t.update, t.eval, eval_text(s.last_eval.as_ref()), s.run_dir.display()
    );
    Ok(())
}

fn sac(a: SacArgs) -> Result<()> {
    let (config, out, resume) = if let Some(dir) = &a.resume {
        let (cfg, dir) = resume_config::<SacConfig>(&a, "sac", dir)?;
        (cfg, dir, true)
    } else {
        let task = a.task.as_deref().expect("clap requires --task");
        let cfg = resolve_config(task, a.config.as_ref(), a.seed, &a.set)?;
        let out = a.out.clone().unwrap_or_else(|| {
            PathBuf::from(format!(
                "runs/sac/{}/seed{}",
                cfg.task.replace('/', "_"),
                cfg.run.seed
            ))
        });
        (cfg, out, false)
    };
    if a.print_config {
        print!("{}", config.to_toml());
        return Ok(());
    }
    eprintln!(
        "training SAC on {} (seed {}, {} env steps) into {}",
        config.task,
        config.run.seed,
        config.run.total_env_steps,
        out.display()
    );
    let budget = config.run.clone();
    let summary = train(TrainOptions {
        config,
        out_dir: out,
        resume,
        factory: None,
        stop_after_env_steps: None,
        visual_preset: None,
    })?;
    check_budget_reached(
        &budget,
        summary.env_steps,
        summary.timers.wall,
        &summary.run_dir,
    )?;
    let t = &summary.timers;
    let eval = summary
        .last_eval
        .as_ref()
        .map(|e| {
            format!(
                "{:.1} (success {:.0}%)",
                e.mean_return,
                100.0 * e.success_rate
            )
        })
        .unwrap_or_else(|| "n/a".into());
    println!(
        "done: {} env steps, {} updates, {:.0} s wall ({:.0} collect, {:.0} update, {:.0} eval); \
         final eval return {eval}; run dir {}",
        summary.env_steps,
        summary.updates,
        t.wall,
        t.collect,
        t.update,
        t.eval,
        summary.run_dir.display()
    );
    Ok(())
}
