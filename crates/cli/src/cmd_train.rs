//! `s2v train {sac,dagger,aac} ...`: resolves the config (preset, file, overrides) and runs
//! the trainer.

use s2v_learn::toml_config::TomlConfig;
use std::path::PathBuf;

use anyhow::{Context, Result};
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
    let mut cfg = s2v_exp::presets::sac_preset(task).map_err(anyhow::Error::msg)?;
    if let Some(f) = file {
        cfg = cfg.merge_file(f)?;
    }
    if let Some(s) = seed {
        cfg.run.seed = s;
    }
    for s in sets {
        cfg = cfg.set(s)?;
    }
    Ok(cfg)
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
        let path = dir.join("config.toml");
        let toml = std::fs::read_to_string(&path)
            .with_context(|| format!("--resume {}: no config.toml there", dir.display()))?;
        return Ok((
            C::from_toml(&toml, &path.display().to_string())?,
            dir.clone(),
            true,
        ));
    }
    let task = a.task.as_deref().expect("clap requires --task");
    let mut cfg = preset(&task_spec(task)?).map_err(anyhow::Error::msg)?;
    if let Some(f) = &a.config {
        cfg = cfg.merge_file(f)?;
    }
    if let Some(s) = a.seed {
        set_seed(&mut cfg, s);
    }
    for s in &a.set {
        cfg = cfg.set(s)?;
    }
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "runs/{kind}/{}/seed{}",
            task.replace('/', "_"),
            seed_of(&cfg)
        ))
    });
    Ok((cfg, out, false))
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
    let s = train_dagger(DaggerOptions {
        config,
        teacher: a.teacher,
        out_dir: out,
        resume,
        stop_after_env_steps: None,
    })?;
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
    let s = train_aac(AacOptions {
        config,
        out_dir: out,
        resume,
        stop_after_env_steps: None,
    })?;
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
        let toml = std::fs::read_to_string(dir.join("config.toml"))
            .with_context(|| format!("--resume {}: no config.toml there", dir.display()))?;
        let cfg = SacConfig::from_toml(&toml, &dir.join("config.toml").display().to_string())?;
        (cfg, dir.clone(), true)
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
    let summary = train(TrainOptions {
        config,
        out_dir: out,
        resume,
        factory: None,
        stop_after_env_steps: None,
        visual_preset: None,
    })?;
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
