//! `s2v scripted`: success rates of the privileged-state scripted solutions, the proof that a
//! ported task is solvable and that its success check fires.

use anyhow::Context;

use s2v_envs::maniskill::scripted::{policy_for, run_scripted};

#[derive(clap::Args)]
pub struct Args {
    /// Task id (e.g. maniskill/pick-cube-v1), or `all` for every task with a script.
    #[arg(long, default_value = "all")]
    task: String,
    /// Episodes per task, seeded seed, seed + 1, ...
    #[arg(long, default_value_t = 50)]
    episodes: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object per task instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes > 0, "--episodes must be at least 1");
    let tasks: Vec<String> = if args.task == "all" {
        s2v_envs::registry()
            .iter()
            .map(|e| e.id.to_string())
            .filter(|id| policy_for(id).is_some())
            .collect()
    } else {
        vec![args.task.clone()]
    };
    if !args.json {
        println!(
            "{:<34} {:>9} {:>8} {:>14}",
            "task", "success", "rate", "steps/success"
        );
    }
    for task in tasks {
        let start = std::time::Instant::now();
        let report = run_scripted(&task, args.episodes, args.seed)
            .with_context(|| format!("scripted run of {task}"))?;
        if args.json {
            println!("{}", serde_json::to_string(&report)?);
        } else {
            println!(
                "{:<34} {:>4}/{:<4} {:>8.2} {:>14.1}   ({:.1} s)",
                report.task,
                report.successes,
                report.episodes,
                report.success_rate(),
                report.mean_steps_to_success,
                start.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}
