//! `s2v`: learn visual control policies by State-to-Visual DAgger or visual RL.
//!
//! The CLI only parses arguments and wires the library crates together; each subcommand
//! lives in its own module. It is a library so that one entry point, [`run_main`], serves both
//! the `s2v` binary (src/main.rs) and the `s2v` console script of the Python wheel, which calls
//! it through the extension module (crates/py) instead of shipping a second native executable.

mod cmd_bench;
mod cmd_bench_e2e;
mod cmd_bench_ppo;
mod cmd_bench_sac;
mod cmd_bench_visual;
mod cmd_compare;
mod cmd_demo;
mod cmd_envs;
mod cmd_eval;
mod cmd_launch;
mod cmd_rollout;
mod cmd_scripted;
mod cmd_train;
mod media;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "s2v",
    version,
    about = "State-to-Visual DAgger vs visual RL on MuJoCo tasks"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the tasks and their specs.
    Envs(cmd_envs::Args),
    /// Roll out random actions; write a JSONL trace (and frames with --pixels).
    Rollout(cmd_rollout::Args),
    /// Train a policy (stage 1: `s2v train sac --task T`).
    Train(cmd_train::Args),
    /// Evaluate a checkpoint's deterministic policy (optionally writing a GIF).
    Eval(cmd_eval::Args),
    /// Multi-seed S2V (stage 1 + 2) vs AAC runs, resumable, then the report.
    Compare(Box<cmd_compare::Args>),
    /// Writes the report (Markdown, figures, HTML) for a folder of run directories.
    Report(cmd_compare::ReportArgs),
    /// Throughput benchmarks.
    Bench(cmd_bench::Args),
    /// Success rates of the scripted (privileged-state) task solutions.
    Scripted(cmd_scripted::Args),
    /// The README's main job: a small built-in S2V-vs-AAC comparison and its report.
    Demo(cmd_demo::DemoArgs),
    /// One run of a `compare --launcher slurm` job array (what each array task executes).
    #[command(hide = true)]
    SlurmJob(cmd_launch::JobArgs),
}

/// The program later processes of this CLI are started from (`compare`'s trainers, the
/// Slurm scripts): the running executable, unless [`set_self_exe`] named another one.
static SELF_EXE: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();

/// Names the command that re-runs this CLI. The Python console script sets it to itself,
/// because there the running executable is the Python interpreter, not `s2v`. Only the first
/// call counts.
pub fn set_self_exe(path: std::path::PathBuf) {
    let _ = SELF_EXE.set(path);
}

/// The `s2v` executable to start child runs with (see [`set_self_exe`]).
pub(crate) fn self_exe() -> anyhow::Result<std::path::PathBuf> {
    use anyhow::Context;
    match SELF_EXE.get() {
        Some(p) => Ok(p.clone()),
        None => std::env::current_exe().context("locating the s2v executable"),
    }
}

/// Runs the CLI on `args` (the program name first) and returns the exit status: a failure is
/// printed as `error: <message: cause: ...>` and gives 1, since a user error (unknown task, bad
/// config key) is a message, not a stack trace. With `RUST_BACKTRACE` set, the full report
/// (causes and backtrace) is printed instead. A closed stdout (`s2v envs | head`) ends quietly.
/// Signals stopping a training run end the process itself (`128 + signal`, after the
/// checkpoint), as in the binary.
pub fn run_main<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    if let Err(e) = s2v_learn::runtime::retain_freed_memory() {
        eprintln!("error: {e}");
        return 1;
    }
    s2v_sim::route_mujoco_messages();
    // `try_init`: a second call in one process (the Python API) keeps the first subscriber.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("S2V_LOG")
                // usvg (the PDF export's SVG parser) warns about the zero-width bars of empty
                // phases, which it drops as intended.
                .unwrap_or_else(|_| "info,usvg=error".into()),
        )
        .with_writer(std::io::stderr)
        .try_init();
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // What `Cli::parse` does, without ending the process: help and version go to
            // stdout with status 0, usage errors to stderr with status 2.
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) if is_broken_pipe(&e) => 0,
        Err(e) => {
            let backtrace = std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0");
            if backtrace {
                eprintln!("error: {e:?}");
            } else {
                eprintln!("error: {e:#}");
            }
            1
        }
    }
}

/// Whether the error comes from writing to a pipe whose reader has gone.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Envs(a) => cmd_envs::run(a),
        Command::Rollout(a) => cmd_rollout::run(a),
        Command::Train(a) => cmd_train::run(a),
        Command::Eval(a) => cmd_eval::run(a),
        Command::Compare(a) => cmd_compare::run(*a),
        Command::Report(a) => cmd_compare::report(a),
        Command::Bench(a) => cmd_bench::run(a),
        Command::Demo(a) => cmd_demo::demo(a),
        Command::Scripted(a) => cmd_scripted::run(a),
        Command::SlurmJob(a) => cmd_launch::slurm_job(a),
    }
}
