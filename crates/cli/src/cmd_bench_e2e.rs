//! `s2v bench e2e`: end-to-end throughput of real training configurations, this binary
//! against a reference binary (`--against`), runs interleaved so that a load change hits both.
//!
//! Each configuration is an ordinary `s2v train` command (the demo's DAgger and AAC, the AAC
//! settings that learn cartpole-swingup, the pick-cube student of `docs/results/`), run for
//! `--env-steps` with one final evaluation, one torch thread and one env thread. Its env
//! steps/s and phase shares come from the run's own last `metrics.jsonl` row, and the two
//! binaries' rows are compared with their timings removed: equal rows mean the change kept
//! the results.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};

use crate::cmd_bench::Spread;

#[derive(clap::Args)]
pub struct E2eArgs {
    /// The reference s2v binary, e.g. an installed copy of an older commit
    /// (`make install PREFIX=DIR`, then `DIR/bin/s2v`).
    #[arg(long)]
    against: PathBuf,
    /// Configurations to run (default: all of them).
    #[arg(long, value_delimiter = ',', default_values_t = E2eConfig::ALL)]
    configs: Vec<E2eConfig>,
    /// Env steps per run (each run ends with one evaluation of its configuration's size).
    #[arg(long, default_value_t = 4000)]
    env_steps: u64,
    /// Runs of each binary per configuration, alternating A B B A ...
    #[arg(long, default_value_t = 2)]
    repeats: usize,
    /// Folder for the run directories (kept); by default a temporary folder, removed after.
    #[arg(long)]
    work: Option<PathBuf>,
    /// An extra `--set KEY=VALUE` for this binary's runs (repeatable): with `--against`
    /// this same binary, `--set` and `--against-set` compare two settings, e.g. two
    /// `env.pixels.preset` values.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set_this: Vec<String>,
    /// An extra `--set KEY=VALUE` for the reference binary's runs (repeatable).
    #[arg(long, value_name = "KEY=VALUE")]
    against_set: Vec<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum E2eConfig {
    /// The demo's DAgger student on dmc/cartpole-balance (48x48 fast-aa lookatcart, tiny
    /// CNN), taught by a short SAC run with the demo's teacher settings.
    DemoDagger,
    /// The demo's AAC on dmc/cartpole-balance.
    DemoAac,
    /// AAC on dmc/cartpole-swingup with the settings that reached the teacher (issue 29):
    /// the visual-RL side of the campaign at CPU scale.
    SwingupAac,
    /// DrQ-v2 on dmc/cartpole-swingup with its CPU preset (issue 29): the campaign's other
    /// DMC visual-RL method. Its 4,000 seed frames come first: give `--env-steps` well past them.
    SwingupDrqv2,
    /// The pick-cube student of `docs/results/2026-12-16-cpu-three-benchmarks` (2x64x64
    /// RGBD + state, scripted teacher): the campaign's ManiSkill student preset.
    PickCubeDagger,
}

impl E2eConfig {
    const ALL: [E2eConfig; 5] = [
        E2eConfig::DemoDagger,
        E2eConfig::DemoAac,
        E2eConfig::SwingupAac,
        E2eConfig::SwingupDrqv2,
        E2eConfig::PickCubeDagger,
    ];
}

impl std::fmt::Display for E2eConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use clap::ValueEnum;
        let v = self.to_possible_value().expect("no skipped variants");
        f.write_str(v.get_name())
    }
}

/// One configuration as `s2v train` arguments (after `train`), and whether it needs the
/// demo's SAC teacher.
struct Recipe {
    task: &'static str,
    method: &'static str,
    sets: Vec<String>,
    teacher: Teacher,
}

enum Teacher {
    None,
    Scripted,
    /// A short SAC run with the demo's teacher settings (these `--set`s).
    DemoSac(Vec<String>),
}

fn recipe(config: E2eConfig) -> Result<Recipe> {
    let list = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    Ok(match config {
        E2eConfig::DemoDagger => {
            let task = "dmc/cartpole-balance";
            let demo = crate::cmd_demo::demo_sets(task)?.with_cpu_presets(task)?;
            Recipe {
                task,
                method: "dagger",
                sets: demo.dagger,
                teacher: Teacher::DemoSac(demo.sac),
            }
        }
        E2eConfig::DemoAac => {
            let task = "dmc/cartpole-balance";
            Recipe {
                task,
                method: "aac",
                sets: crate::cmd_demo::demo_sets(task)?
                    .with_cpu_presets(task)?
                    .aac,
                teacher: Teacher::None,
            }
        }
        // The CPU presets, as docs/results/2026-12-21-visual-rl-swingup/aac-run-seed.sh and
        // drqv2-report-run.sh ran them.
        E2eConfig::SwingupAac | E2eConfig::SwingupDrqv2 => {
            let task = "dmc/cartpole-swingup";
            let (method, name) = match config {
                E2eConfig::SwingupAac => (s2v_exp::runs::Method::Aac, "aac"),
                _ => (s2v_exp::runs::Method::Drqv2, "drqv2"),
            };
            let mut sets =
                s2v_exp::cpu_presets::cpu_sets(method, task).map_err(anyhow::Error::msg)?;
            sets.push("eval.episodes=10".into());
            Recipe {
                task,
                method: name,
                sets,
                teacher: Teacher::None,
            }
        }
        // docs/results/2026-12-16-cpu-three-benchmarks/commands.sh, the DAgger side.
        E2eConfig::PickCubeDagger => Recipe {
            task: "maniskill/pick-cube-v1",
            method: "dagger",
            sets: list(&[
                "env.num_envs=4",
                "env.pixels.control_mode=\"pd_ee_delta_pose\"",
                "eval.episodes=10",
                "student.encoder=tiny",
                "student.head.hidden=[256,256]",
                "dagger.n_collect=500",
                "dagger.batch_size=64",
                "dagger.buffer_size=60000",
                "dagger.learning_starts=1000",
                "dagger.bc_threshold=0.002",
            ]),
            teacher: Teacher::Scripted,
        },
    })
}

/// What one run measured: its last metrics row, and that row without timings.
struct Measured {
    env_steps_per_s: f64,
    /// Optimiser steps taken, and ms per step: DAgger's early stopping makes the count
    /// depend on the numerics, so env steps/s alone can hide faster updates.
    updates: f64,
    update_ms: f64,
    shares: [f64; 4],
    untimed: serde_json::Value,
}

const PHASES: [(&str, &str); 4] = [
    ("collect", "time_collect_s"),
    ("render", "time_render_s"),
    ("update", "time_update_s"),
    ("eval", "time_eval_s"),
];

/// The fields of a metrics row that measure time rather than results: `time_*` phases and
/// every `*wall_s` (the run's own, and DAgger's `s2v_total_wall_s` with its teacher's).
fn is_timing(key: &str) -> bool {
    key.starts_with("time_") || key.ends_with("wall_s")
}

fn measure(run_dir: &Path) -> Result<Measured> {
    let path = run_dir.join("metrics.jsonl");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let last = text
        .lines()
        .rfind(|l| !l.trim().is_empty())
        .with_context(|| format!("{} has no rows", path.display()))?;
    let mut row: serde_json::Map<String, serde_json::Value> = serde_json::from_str(last)
        .with_context(|| format!("the last row of {} is not JSON", path.display()))?;
    let number = |k: &str| {
        row.get(k)
            .and_then(serde_json::Value::as_f64)
            .with_context(|| format!("{}: the last row has no {k}", path.display()))
    };
    let (steps, wall) = (number("env_steps")?, number("wall_s")?);
    if wall <= 0.0 {
        bail!("{}: wall_s {wall} is not positive", path.display());
    }
    let mut shares = [0.0; 4];
    for (share, (_, key)) in shares.iter_mut().zip(PHASES) {
        *share = number(key)? / wall;
    }
    let updates = number("updates")?;
    let update_ms = if updates > 0.0 {
        1000.0 * number("time_update_s")? / updates
    } else {
        f64::NAN
    };
    row.retain(|k, _| !is_timing(k));
    Ok(Measured {
        env_steps_per_s: steps / wall,
        updates,
        update_ms,
        shares,
        untimed: serde_json::Value::Object(row),
    })
}

/// The bench's own temporary folder, removed however the bench ends.
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn run_checked(mut cmd: Command, what: &str) -> Result<()> {
    let out = cmd
        .output()
        .with_context(|| format!("starting {what}: {cmd:?}"))?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        // The trainer's own message (its `error:` line and what follows, before any
        // backtrace), else the end of its output.
        let lines: Vec<&str> = stderr.lines().collect();
        let shown: Vec<&str> = match lines.iter().position(|l| l.starts_with("error:")) {
            Some(i) => lines[i..]
                .iter()
                .take_while(|l| !l.starts_with("Stack backtrace:"))
                .take(10)
                .copied()
                .collect(),
            None => lines[lines.len().saturating_sub(15)..].to_vec(),
        };
        bail!(
            "{what} failed ({}): {cmd:?}\n{}",
            out.status,
            shown.join("\n")
        );
    }
    Ok(())
}

/// `s2v train METHOD` for one measurement: the recipe, the budget, one final evaluation,
/// single-threaded, no progress line.
fn train_command(
    exe: &Path,
    r: &Recipe,
    extra: &[String],
    teacher: Option<&std::ffi::OsStr>,
    out: &Path,
    env_steps: u64,
) -> Command {
    let mut c = Command::new(exe);
    c.arg("train")
        .arg(r.method)
        .args(["--task", r.task, "--seed", "0", "--out"])
        .arg(out);
    if let Some(t) = teacher {
        c.arg("--teacher").arg(t);
    }
    let fixed = [
        format!("run.total_env_steps={env_steps}"),
        format!("eval.every={env_steps}"),
        "run.log_every=1000".into(),
        "run.checkpoint_every=0".into(),
        "run.threads=1".into(),
        "run.env_threads=1".into(),
        "run.progress=false".into(),
    ];
    let key = |s: &str| s.split('=').next().unwrap_or("").trim().to_string();
    // The bench's own budget, schedule and threads replace the recipe's, and a user's
    // `--set` / `--against-set` replaces both.
    let replaced = |s: &String| fixed.iter().chain(extra).any(|f| key(f) == key(s));
    for s in r.sets.iter().filter(|s| !replaced(s)) {
        c.args(["--set", s]);
    }
    for s in fixed
        .iter()
        .filter(|s| !extra.iter().any(|e| key(e) == key(s)))
    {
        c.args(["--set", s]);
    }
    for s in extra {
        c.args(["--set", s]);
    }
    c
}

pub fn run(a: E2eArgs) -> Result<()> {
    if !a.against.is_file() {
        bail!(
            "--against {}: not a file (give the reference s2v binary, e.g. DIR/bin/s2v of `make install PREFIX=DIR`)",
            a.against.display()
        );
    }
    if a.repeats == 0 || a.env_steps == 0 {
        bail!("--repeats and --env-steps must be at least 1");
    }
    for s in a.set_this.iter().chain(&a.against_set) {
        if !s.contains('=') {
            bail!("--set / --against-set '{s}': expected KEY=VALUE");
        }
    }
    let this = crate::self_exe()?;
    let _cleanup;
    let work = match &a.work {
        Some(w) => {
            std::fs::create_dir_all(w).with_context(|| format!("creating {}", w.display()))?;
            w.clone()
        }
        None => {
            let w = std::env::temp_dir().join(format!("s2v-bench-e2e-{}", std::process::id()));
            std::fs::create_dir(&w).with_context(|| format!("creating {}", w.display()))?;
            _cleanup = RemoveOnDrop(w.clone());
            w
        }
    };
    println!(
        "s2v bench e2e: this binary ({}) against {}; {} env steps per run, {} run(s) each, alternating; one torch and one env thread per run",
        this.display(),
        a.against.display(),
        a.env_steps,
        a.repeats
    );
    for (side, sets) in [("this", &a.set_this), ("against", &a.against_set)] {
        if !sets.is_empty() {
            println!("  {side} runs also get --set {}", sets.join(" --set "));
        }
    }
    let mut teacher_dir: Option<PathBuf> = None;
    for config in &a.configs {
        let r = recipe(*config)?;
        let dir = work.join(config.to_string());
        if dir.exists() {
            bail!(
                "{} exists: give a new --work folder (runs are never overwritten)",
                dir.display()
            );
        }
        if let (Teacher::DemoSac(sac_sets), None) = (&r.teacher, &teacher_dir) {
            // One short teacher with the demo's settings, trained by this binary and read by
            // both (the checkpoint format is the same): throughput, not its return, matters.
            let t = work.join("teacher-demo-sac");
            let mut c = Command::new(&this);
            c.args(["train", "sac", "--task", r.task, "--seed", "0", "--out"])
                .arg(&t);
            for s in sac_sets {
                c.args(["--set", s]);
            }
            c.args([
                "--set",
                "run.total_env_steps=4000",
                "--set",
                "eval.every=4000",
                "--set",
                "run.progress=false",
            ]);
            run_checked(c, "the demo teacher's SAC run")?;
            teacher_dir = Some(t);
        }
        let teacher: Option<&std::ffi::OsStr> = match &r.teacher {
            Teacher::None => None,
            Teacher::Scripted => Some("scripted".as_ref()),
            Teacher::DemoSac(_) => teacher_dir.as_deref().map(Path::as_os_str),
        };
        let mut measured: [Vec<Measured>; 2] = [Vec::new(), Vec::new()];
        for rep in 0..a.repeats {
            // A B, then B A: neither binary always runs first.
            let order: [usize; 2] = if rep % 2 == 0 { [0, 1] } else { [1, 0] };
            for side in order {
                let (exe, label, extra) = if side == 0 {
                    (&this, "this", &a.set_this)
                } else {
                    (&a.against, "against", &a.against_set)
                };
                let out = dir.join(format!("{label}-{rep}"));
                let cmd = train_command(exe, &r, extra, teacher, &out, a.env_steps);
                run_checked(cmd, &format!("{config} ({label}, run {rep})"))?;
                measured[side].push(measure(&out)?);
            }
        }
        report(*config, &r, &measured);
    }
    Ok(())
}

fn report(config: E2eConfig, r: &Recipe, m: &[Vec<Measured>; 2]) {
    println!("\n{config}: s2v train {} --task {}", r.method, r.task);
    for (label, runs) in ["this", "against"].iter().zip(m) {
        let rates: Vec<f64> = runs.iter().map(|x| x.env_steps_per_s).collect();
        let shares: Vec<String> = PHASES
            .iter()
            .enumerate()
            .map(|(i, (name, _))| {
                let v: Vec<f64> = runs.iter().map(|x| 100.0 * x.shares[i]).collect();
                format!("{name} {:.0}%", Spread::of(&v).median)
            })
            .collect();
        let updates: Vec<f64> = runs.iter().map(|x| x.updates).collect();
        let update_ms: Vec<f64> = runs.iter().map(|x| x.update_ms).collect();
        println!(
            "  {label:<8} {:>22.1} env steps/s   {}   {:.0} updates at {:.1} ms",
            Spread::of(&rates),
            shares.join(", "),
            Spread::of(&updates).median,
            Spread::of(&update_ms).median
        );
    }
    let ratio: Vec<f64> = m[0]
        .iter()
        .zip(&m[1])
        .map(|(a, b)| a.env_steps_per_s / b.env_steps_per_s)
        .collect();
    println!("  this / against (per pair) {:.2}", Spread::of(&ratio));
    let same = m[0].iter().zip(&m[1]).all(|(a, b)| a.untimed == b.untimed);
    println!(
        "  results (last metrics row, timings aside): {}",
        if same {
            "the same"
        } else {
            "differ (numerics changed between the binaries)"
        }
    );
}

#[cfg(test)]
mod tests {
    use super::is_timing;

    #[test]
    fn every_wall_clock_field_is_a_timing_and_results_are_not() {
        for k in ["wall_s", "s2v_total_wall_s", "time_eval_s", "time_render_s"] {
            assert!(is_timing(k), "{k}");
        }
        for k in [
            "env_steps",
            "updates",
            "eval_return",
            "bc_loss",
            "eval_episodes",
        ] {
            assert!(!is_timing(k), "{k}");
        }
    }
}
