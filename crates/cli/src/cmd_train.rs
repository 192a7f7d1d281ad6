//! `s2v train sac ...`: resolves the config (preset, file, overrides) and runs the trainer.

use s2v_learn::toml_config::TomlConfig;
use std::path::PathBuf;

use anyhow::{Context, Result};
use s2v_learn::config::SacConfig;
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
    }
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
