//! `s2v compare` and `s2v report`: multi-seed S2V-vs-AAC experiments as child `s2v train`
//! processes, then the report.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use anyhow::{bail, Context, Result};
use s2v_exp::compare::{self, plan, Job, MethodSets, Outcome};
use s2v_exp::report::{write_report, ReportOptions};

#[derive(clap::Args, Clone, Default)]
pub struct Args {
    /// Task ids (repeatable).
    #[arg(long = "task")]
    tasks: Vec<String>,
    /// A named set of tasks: `dmc-paper` (the paper's 5 DMC tasks) or `paper` (all 16).
    #[arg(long)]
    suite: Option<String>,
    /// Seeds 0..N.
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Training processes at once.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    #[arg(long, default_value = "runs/compare")]
    out: PathBuf,
    /// Env steps for stage 1 (default: the preset's).
    #[arg(long)]
    budget_sac: Option<u64>,
    /// Env steps for stage 2 (default: the preset's).
    #[arg(long)]
    budget_dagger: Option<u64>,
    /// Env steps for AAC (default: the preset's).
    #[arg(long)]
    budget_aac: Option<u64>,
    /// Overrides for every stage-1 run, e.g. --set-sac sac.utd=0.5 (repeatable).
    #[arg(long = "set-sac", value_name = "KEY=VALUE")]
    set_sac: Vec<String>,
    #[arg(long = "set-dagger", value_name = "KEY=VALUE")]
    set_dagger: Vec<String>,
    #[arg(long = "set-aac", value_name = "KEY=VALUE")]
    set_aac: Vec<String>,
    /// One line on the scale of these runs, written at the top of the report.
    #[arg(long, default_value = "")]
    scale_note: String,
}

fn budget(sets: &mut Vec<String>, steps: Option<u64>) {
    if let Some(n) = steps {
        sets.insert(0, format!("run.total_env_steps={n}"));
    }
}

pub fn run(args: Args) -> Result<()> {
    let summary = compare_and_report(&args)?;
    println!("{summary}");
    Ok(())
}

/// Runs the plan and writes the report; returns a summary line.
pub fn compare_and_report(args: &Args) -> Result<String> {
    let mut tasks = args.tasks.clone();
    if let Some(s) = &args.suite {
        tasks.extend(compare::suite(s)?);
    }
    anyhow::ensure!(!tasks.is_empty(), "name at least one --task or a --suite");
    let known: Vec<&str> = s2v_envs::registry().iter().map(|e| e.id).collect();
    let (available, missing): (Vec<String>, Vec<String>) =
        tasks.into_iter().partition(|t| known.contains(&t.as_str()));
    for t in &missing {
        eprintln!("not yet available: {t} (skipped)");
    }
    anyhow::ensure!(
        !available.is_empty(),
        "none of the requested tasks exists; see `s2v envs`"
    );
    let mut sets = MethodSets {
        sac: args.set_sac.clone(),
        dagger: args.set_dagger.clone(),
        aac: args.set_aac.clone(),
        ppo: Vec::new(),
    };
    budget(&mut sets.sac, args.budget_sac);
    budget(&mut sets.dagger, args.budget_dagger);
    budget(&mut sets.aac, args.budget_aac);
    if args.jobs > 1 {
        // Share the cores: libtorch threads per process, environments on one thread each.
        let threads = (s2v_learn::runtime::available_cores() / args.jobs).max(1);
        for list in [&mut sets.sac, &mut sets.dagger, &mut sets.aac] {
            list.insert(0, format!("run.threads={threads}"));
            list.insert(0, "run.env_threads=1".into());
        }
    }
    let seeds: Vec<u64> = (0..args.seeds).collect();
    let jobs = plan(&args.out, &available, &seeds, &sets);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let exe = std::env::current_exe().context("locating the s2v executable")?;
    let total = jobs.len();
    let mut started = 0;
    let outcomes = compare::execute(
        &jobs,
        args.jobs,
        |job: &Job, argv: Vec<String>| -> Result<(Child, PathBuf)> {
            started += 1;
            let log = job.dir.with_extension("log");
            std::fs::create_dir_all(log.parent().unwrap())?;
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&log)?;
            eprintln!(
                "[{started}/{total}] {} {} seed {} → {}",
                job.task,
                argv[1],
                job.seed,
                job.dir.display()
            );
            let child = Command::new(&exe)
                .args(&argv)
                .stdin(Stdio::null())
                .stdout(file.try_clone()?)
                .stderr(file)
                .spawn()
                .with_context(|| format!("starting {}", exe.display()))?;
            Ok((child, log))
        },
        |running: &mut Vec<(usize, (Child, PathBuf))>| wait_any(running),
    )?;
    let failed: Vec<String> = jobs
        .iter()
        .zip(&outcomes)
        .filter_map(|(j, o)| match o {
            Outcome::Failed(e) => Some(format!(
                "{} seed {} {:?}: {e} (log: {})",
                j.task,
                j.seed,
                j.method,
                j.dir.with_extension("log").display()
            )),
            Outcome::Blocked => Some(format!(
                "{} seed {} {:?}: not run, its teacher failed",
                j.task, j.seed, j.method
            )),
            _ => None,
        })
        .collect();
    let (ran, skipped) = (
        outcomes.iter().filter(|o| **o == Outcome::Ran).count(),
        outcomes.iter().filter(|o| **o == Outcome::Skipped).count(),
    );
    let report_dir = args.out.join("report");
    let note = if args.scale_note.is_empty() {
        default_scale_note()
    } else {
        args.scale_note.clone()
    };
    let report = write_report(
        &args.out,
        &report_dir,
        &ReportOptions {
            title: "S2V DAgger vs visual RL (AAC)".into(),
            scale_note: note,
        },
    );
    for f in &failed {
        eprintln!("failed: {f}");
    }
    let report = report?;
    if !failed.is_empty() {
        bail!("{} of {} runs did not finish (rerun the same command to resume them); partial report in {}", failed.len(), total, report_dir.display());
    }
    Ok(format!(
        "compare: {ran} runs trained, {skipped} already finished; {} tasks; report {} (open {})",
        report.tasks.len(),
        report_dir.join("report.md").display(),
        report_dir.join("index.html").display()
    ))
}

fn default_scale_note() -> String {
    format!(
        "Runs on this machine ({} CPU cores) with the presets and budgets given on the command line; \
         see each run's config.toml.",
        s2v_learn::runtime::available_cores()
    )
}

/// Waits for any child to exit; returns its index in `running` and whether it succeeded.
fn wait_any(running: &mut Vec<(usize, (Child, PathBuf))>) -> (usize, Result<()>) {
    loop {
        for k in 0..running.len() {
            let status = running[k].1 .0.try_wait();
            let done = match status {
                Ok(Some(s)) => Some(if s.success() {
                    Ok(())
                } else {
                    Err(anyhow::anyhow!("exited with {s}"))
                }),
                Ok(None) => None,
                Err(e) => Some(Err(anyhow::anyhow!("waiting: {e}"))),
            };
            if let Some(result) = done {
                let (i, (_, log)) = running.remove(k);
                let result =
                    result.map_err(|e| anyhow::anyhow!("{e}; last lines: {}", tail(&log, 3)));
                return (i, result);
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
}

fn tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join(" | ")
}

#[derive(clap::Args)]
pub struct ReportArgs {
    /// A folder of run directories (e.g. a `s2v compare --out` folder).
    dir: PathBuf,
    /// Where to write (default: DIR/report).
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long, default_value = "S2V DAgger vs visual RL (AAC)")]
    title: String,
    #[arg(long, default_value = "")]
    scale_note: String,
    /// Write only the tidy CSV (one row per task, method, seed and evaluation point) to
    /// OUT/runs.csv, for rliable or pandas; the full report writes the same file too.
    #[arg(long)]
    csv: bool,
}

pub fn report(a: ReportArgs) -> Result<()> {
    let out = a.out.clone().unwrap_or_else(|| a.dir.join("report"));
    if a.csv {
        let path = out.join("runs.csv");
        let rows = s2v_exp::report::write_csv(&a.dir, &path)?;
        println!("{rows} evaluation points: {}", path.display());
        return Ok(());
    }
    let note = if a.scale_note.is_empty() {
        default_scale_note()
    } else {
        a.scale_note
    };
    let s = write_report(
        &a.dir,
        &out,
        &ReportOptions {
            title: a.title,
            scale_note: note,
        },
    )?;
    println!(
        "report of {} runs over {} tasks: {} (and index.html, runs.csv; figures as SVG, PNG, PDF)",
        s.runs,
        s.tasks.len(),
        out.join("report.md").display()
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct DemoArgs {
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    #[arg(long, default_value_t = 1)]
    seeds: u64,
    #[arg(long, default_value = "dmc/cartpole-balance")]
    task: String,
}

/// Env steps of the demo: stage 1, stage 2, and AAC with the same total as S2V.
const DEMO_SAC_STEPS: u64 = 12_000;
const DEMO_DAGGER_STEPS: u64 = 8_000;
const DEMO_IMAGE: usize = 32;

/// The README's main job: a small but real S2V-vs-AAC comparison that fits a 2-core CPU in
/// about ten minutes, then its report. Every setting is an ordinary override of the
/// benchmark presets, listed in the report's scale note and in each run's config.toml.
pub fn demo(a: DemoArgs) -> Result<()> {
    let sets = |list: &[&str]| list.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let img = [
        format!("env.pixels.width={DEMO_IMAGE}"),
        format!("env.pixels.height={DEMO_IMAGE}"),
    ];
    let mut set_dagger = sets(&[
        "student.encoder=tiny",
        "student.head.hidden=[64]",
        "env.num_envs=4",
        "dagger.n_collect=500",
        "dagger.batch_size=64",
        "dagger.buffer_size=20000",
        "dagger.learning_starts=500",
        "eval.every=1000",
        "eval.episodes=3",
        "run.log_every=500",
        "run.checkpoint_every=8000",
    ]);
    set_dagger.extend(img.iter().cloned());
    let mut set_aac = sets(&[
        "actor.encoder=tiny",
        "actor.head.hidden=[64]",
        "critic.hidden=[128,128]",
        "env.num_envs=4",
        "env.pixels.action_repeat=4",
        "sac.batch_size=128",
        "sac.buffer_size=20000",
        "sac.learning_starts=2000",
        "sac.utd=0.5",
        "eval.every=2000",
        "eval.episodes=3",
        "run.log_every=1000",
        "run.checkpoint_every=8000",
    ]);
    set_aac.extend(img.iter().cloned());
    let set_sac = sets(&[
        "env.action_repeat=4",
        "network.actor.hidden=[128,128]",
        "network.critic.hidden=[128,128]",
        "sac.batch_size=128",
        "sac.utd=0.75",
        "sac.learning_starts=2000",
        "eval.every=2000",
        "eval.episodes=5",
        "run.log_every=1000",
        "run.checkpoint_every=8000",
    ]);
    let note = format!(
        "**Demo scale, not the paper's.** {task}, {seeds} seed(s) on this machine's {cores} CPU cores: stage 1 (state SAC, \
         2x128 MLPs) {DEMO_SAC_STEPS} env steps, stage 2 (DAgger) {DEMO_DAGGER_STEPS} env steps, AAC {aac} env steps (the same \
         total as S2V); visual policies see {DEMO_IMAGE}x{DEMO_IMAGE} RGB frames x3 through a 2-layer CNN, action repeat 4. \
         The paper-scale presets (84x84 or 128x128 images, the paper's encoders, millions of env steps) need a GPU: \
         `s2v compare --suite paper --set-... run.device=cuda`.",
        task = a.task,
        seeds = a.seeds,
        cores = s2v_learn::runtime::available_cores(),
        aac = DEMO_SAC_STEPS + DEMO_DAGGER_STEPS,
    );
    let args = Args {
        tasks: vec![a.task.clone()],
        seeds: a.seeds,
        jobs: 2,
        out: a.out.clone(),
        budget_sac: Some(DEMO_SAC_STEPS),
        budget_dagger: Some(DEMO_DAGGER_STEPS),
        budget_aac: Some(DEMO_SAC_STEPS + DEMO_DAGGER_STEPS),
        set_sac,
        set_dagger,
        set_aac,
        scale_note: note,
        ..Default::default()
    };
    let summary = compare_and_report(&args)?;
    let table = std::fs::read_to_string(a.out.join("report/report.md")).unwrap_or_default();
    let rows: Vec<&str> = table
        .lines()
        .filter(|l| l.starts_with('|'))
        .take(3)
        .collect();
    println!("{}\n{summary}", rows.join("\n"));
    Ok(())
}
