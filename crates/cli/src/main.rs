//! `s2v`: learn visual control policies by State-to-Visual DAgger or visual RL.
//!
//! This binary only parses arguments and wires the library crates together; each subcommand
//! lives in its own module.

mod cmd_bench;
mod cmd_bench_ppo;
mod cmd_bench_sac;
mod cmd_bench_visual;
mod cmd_compare;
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
    Demo(cmd_compare::DemoArgs),
    /// One run of a `compare --launcher slurm` job array (what each array task executes).
    #[command(hide = true)]
    SlurmJob(cmd_launch::JobArgs),
}

/// Prints a failure as `error: <message: cause: ...>` and exits 1: a user error (unknown task,
/// bad config key) is a message, not a stack trace. With `RUST_BACKTRACE` set, the full report
/// (causes and backtrace) is printed instead. A closed stdout (`s2v envs | head`) ends quietly.
fn main() -> std::process::ExitCode {
    s2v_learn::runtime::ensure_passive_omp();
    if let Err(e) = s2v_learn::runtime::retain_freed_memory() {
        eprintln!("error: {e}");
        return std::process::ExitCode::FAILURE;
    }
    s2v_sim::route_mujoco_messages();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("S2V_LOG")
                // usvg (the PDF export's SVG parser) warns about the zero-width bars of empty
                // phases, which it drops as intended.
                .unwrap_or_else(|_| "info,usvg=error".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if is_broken_pipe(&e) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            let backtrace = std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0");
            if backtrace {
                eprintln!("error: {e:?}");
            } else {
                eprintln!("error: {e:#}");
            }
            std::process::ExitCode::FAILURE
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
        Command::Demo(a) => cmd_compare::demo(a),
        Command::Scripted(a) => cmd_scripted::run(a),
        Command::SlurmJob(a) => cmd_launch::slurm_job(a),
    }
}
