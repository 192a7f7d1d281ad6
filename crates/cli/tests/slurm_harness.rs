//! `s2v compare --launcher slurm` against a real one-node Slurm (tools/slurm_harness.sh:
//! Debian's slurmctld, slurmd and munge, started here and stopped at the end): the report equals
//! the local launcher's; a rerun submits nothing; a job stopped with `scancel --signal=TERM`
//! and requeued resumes from its checkpoint and finishes, and a rerun of compare submits only
//! the student that could no longer start. Without root (slurmd and apt need it) or without
//! the packages, the test prints a SKIPPED line with the reason.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const TASK: &str = "dmc/cartpole-balance";

/// A SKIPPED line on the real stderr (not the test harness's captured output), so it shows in
/// `cargo test`'s output even though the test passes.
fn skipped(msg: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIPPED {msg}");
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The daemons of one harness folder; stopped when dropped, also when the test panics.
struct Harness {
    dir: PathBuf,
}

impl Harness {
    fn conf(&self) -> PathBuf {
        self.dir.join("slurm.conf")
    }
}

impl Drop for Harness {
    fn drop(&mut self) {
        let _ = Command::new(repo().join("tools/slurm_harness.sh"))
            .arg("stop")
            .arg(&self.dir)
            .status();
    }
}

/// Starts the harness, or says why it cannot run here.
fn start_harness() -> Result<Harness, String> {
    // SAFETY: getuid has no preconditions.
    if unsafe { libc::getuid() } != 0 {
        return Err("not root: slurmd (and installing Slurm with apt) needs root".into());
    }
    let dir = std::env::temp_dir().join(format!("s2v-slurm-test-{}", std::process::id()));
    let harness = Harness { dir: dir.clone() };
    let o = Command::new(repo().join("tools/slurm_harness.sh"))
        .arg("start")
        .arg(&dir)
        .env("S2V_SLURM_PORT", "16837")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    match o.status.code() {
        Some(0) => Ok(harness),
        Some(3) => Err(text(&o).trim().to_string()),
        _ => panic!("tools/slurm_harness.sh start failed:\n{}", text(&o)),
    }
}

fn s2v(conf: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_s2v"));
    c.env("RUST_BACKTRACE", "0")
        .env("S2V_LOG", "warn")
        .env("SLURM_CONF", conf)
        .env("OMP_WAIT_POLICY", "PASSIVE")
        .stdin(Stdio::null());
    c
}

fn slurm_tool(conf: &Path, program: &str, args: &[&str]) -> String {
    let o = Command::new(program)
        .args(args)
        .env("SLURM_CONF", conf)
        .output()
        .unwrap();
    assert!(o.status.success(), "{program} {args:?}: {}", text(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A tiny compare (state SAC teacher of `sac_steps`, 16x16 pixel students) as arguments.
fn compare_args(out: &Path, seeds: &str, sac_steps: u64) -> Vec<String> {
    let mut a: Vec<String> = [
        "compare",
        "--task",
        TASK,
        "--seeds",
        seeds,
        "--threads",
        "1",
        "--budget-sac",
        &sac_steps.to_string(),
        "--budget-dagger",
        "128",
        "--budget-aac",
        "128",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend(["--out".into(), out.display().to_string()]);
    let mut set = |flag: &str, s: &str| a.extend([flag.to_string(), s.to_string()]);
    for s in [
        "run.progress=false",
        "run.env_threads=1",
        "run.log_every=80",
        "run.checkpoint_every=640",
        "env.num_envs=2",
        "env.action_repeat=4",
        "network.actor.hidden=[16]",
        "network.critic.hidden=[16]",
        "sac.batch_size=16",
        "sac.learning_starts=80",
        "sac.training_freq=8",
        "eval.every=160",
        "eval.episodes=1",
    ] {
        set("--set-sac", s);
    }
    for m in ["--set-dagger", "--set-aac"] {
        for s in [
            "run.progress=false",
            "run.env_threads=1",
            "run.log_every=64",
            "run.checkpoint_every=128",
            "env.num_envs=2",
            "env.pixels.width=16",
            "env.pixels.height=16",
            "env.pixels.frame_stack=1",
            "eval.every=64",
            "eval.episodes=1",
        ] {
            set(m, s);
        }
    }
    for (m, s) in [
        ("--set-dagger", "student.encoder=tiny"),
        ("--set-dagger", "dagger.batch_size=16"),
        ("--set-dagger", "dagger.learning_starts=32"),
        ("--set-dagger", "dagger.buffer_size=1000"),
        ("--set-dagger", "dagger.n_collect=32"),
        ("--set-aac", "actor.encoder=tiny"),
        ("--set-aac", "sac.batch_size=16"),
        ("--set-aac", "sac.learning_starts=32"),
        ("--set-aac", "sac.buffer_size=1000"),
    ] {
        set(m, s);
    }
    a
}

fn run_ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{c:?}:\n{}", text(&o));
    text(&o)
}

fn status(conf: &Path, out: &Path) -> String {
    run_ok(s2v(conf).arg("compare").arg("--status").arg(out))
}

fn wait_until(what: &str, within: Duration, mut ok: impl FnMut() -> Option<String>) -> String {
    let t = Instant::now();
    loop {
        if let Some(s) = ok() {
            return s;
        }
        assert!(t.elapsed() < within, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(500));
    }
}

fn wait_all_done(conf: &Path, out: &Path, runs: usize) -> String {
    wait_until(
        &format!("{runs} runs done in {}", out.display()),
        Duration::from_secs(240),
        || {
            let s = status(conf, out);
            assert!(!s.lines().any(|l| l.starts_with("  failed ")), "{s}");
            s.contains(&format!("{runs} runs: {runs} done"))
                .then_some(s)
        },
    )
}

/// runs.csv without its wall-clock columns (the one thing that differs between launchers)
/// and without AAC's rows: a wall-clock-matched AAC run stops at its S2V seed's measured
/// wall-clock, so its length differs from one machine load to the next.
fn values(report: &Path) -> Vec<Vec<String>> {
    let csv = std::fs::read_to_string(report.join("runs.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].contains("wall"))
        .collect();
    assert!(keep.len() + 2 <= header.len(), "wall columns: {header:?}");
    let method = header.iter().position(|h| *h == "method").unwrap();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>())
        .filter(|f| !f[method].eq_ignore_ascii_case("aac"))
        .map(|f| keep.iter().map(|&i| f[i].clone()).collect())
        .collect();
    assert!(!rows.is_empty());
    rows
}

/// Each AAC run of a compare got its S2V seed's measured budget: the student had finished
/// when it started (it could read its totals), and AAC ran at least that wall-clock or said
/// why not in its log.
fn assert_matched_aac(out: &Path, seeds: &[u64]) {
    for seed in seeds {
        let student = out.join(format!("dmc_cartpole-balance/dagger/seed{seed}"));
        let aac = out.join(format!("dmc_cartpole-balance/aac/seed{seed}"));
        let (steps, wall) = s2v_exp::compare::s2v_totals(&student).unwrap();
        let cfg: toml::Table =
            toml::from_str(&std::fs::read_to_string(aac.join("config.toml")).unwrap()).unwrap();
        assert_eq!(
            cfg["run"]["max_wall_s"].as_float(),
            Some(wall.ceil()),
            "seed {seed}"
        );
        assert_eq!(
            cfg["run"]["total_env_steps"].as_integer(),
            Some(steps.max(128) as i64),
            "seed {seed}"
        );
    }
}

#[test]
fn slurm_compare_end_to_end_or_skipped_without_root_or_packages() {
    let harness = match start_harness() {
        Ok(h) => h,
        Err(why) => {
            skipped(&format!("slurm_compare_end_to_end: {why}"));
            return;
        }
    };
    let conf = harness.conf();
    let tmp = tempfile::tempdir().unwrap();

    // 1. The same compare on both launchers gives the same report numbers.
    let local = tmp.path().join("local");
    let mut c = s2v(&conf);
    c.args(compare_args(&local, "0,1", 320))
        .args(["--jobs", "2"]);
    run_ok(&mut c);
    // A path with spaces and both kinds of quotes (issue 32, item 2): the #SBATCH lines
    // quote it for sbatch, the command line for bash.
    let slurm = tmp.path().join("slurm runs/it's a \"quoted\" dir");
    let dry = run_ok(s2v(&conf).args(compare_args(&slurm, "0..2", 320)).args([
        "--launcher",
        "slurm",
        "--dry-run",
    ]));
    assert!(dry.contains("#SBATCH --dependency=aftercorr:"), "{dry}");
    assert!(
        dry.contains("#SBATCH --chdir=\"") && dry.contains(r#"it\'s a \"quoted\" dir""#),
        "{dry}"
    );
    assert!(!slurm.exists(), "a dry run wrote {}", slurm.display());
    let submitted = run_ok(
        s2v(&conf)
            .args(compare_args(&slurm, "0..2", 320))
            .args(["--launcher", "slurm"]),
    );
    assert!(
        submitted.contains("submitted 6 runs in 3 job array(s)"),
        "{submitted}"
    );
    wait_all_done(&conf, &slurm, 6);
    let again = run_ok(
        s2v(&conf)
            .args(compare_args(&slurm, "0..2", 320))
            .args(["--launcher", "slurm"]),
    );
    assert!(
        again.contains("nothing to submit: 6 runs finished"),
        "{again}"
    );
    run_ok(s2v(&conf).arg("report").arg(&slurm));
    assert_eq!(values(&local.join("report")), values(&slurm.join("report")));
    // Issue 30, "Budgets": on Slurm too, AAC waited for its seed's student (aftercorr on the
    // dagger array) and took its measured wall-clock.
    assert_matched_aac(&slurm, &[0, 1]);
    assert_matched_aac(&local, &[0, 1]);
    let scripts = std::fs::read_dir(slurm.join("slurm/submission-1"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("aac"))
        .filter(|e| e.file_name().to_string_lossy().ends_with(".sbatch"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap())
        .collect::<Vec<_>>();
    assert_eq!(scripts.len(), 1);
    assert!(
        scripts[0].contains("#SBATCH --dependency=aftercorr:"),
        "{}",
        scripts[0]
    );
    for m in ["sac", "dagger", "aac"] {
        let log = slurm.join(format!("dmc_cartpole-balance/{m}/seed1/train.log"));
        let log = std::fs::read_to_string(&log).unwrap();
        assert!(log.contains("== s2v slurm-job "), "{log}");
    }

    // 2. A teacher stopped by SIGTERM mid-run checkpoints; requeued, it resumes and finishes;
    // its student, whose dependency failed with it, is all a rerun of compare submits.
    let kill = tmp.path().join("kill");
    let budget = 8000;
    run_ok(
        s2v(&conf)
            .args(compare_args(&kill, "7..8", budget))
            .args(["--launcher", "slurm"]),
    );
    let arrays: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(kill.join("slurm/submission-1/arrays.json")).unwrap(),
    )
    .unwrap();
    let sac_array = arrays
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["method"] == "sac")
        .unwrap()["array_job_id"]
        .as_str()
        .unwrap()
        .to_string();
    let task = format!("{sac_array}_0");
    let teacher = kill.join("dmc_cartpole-balance/sac/seed7");
    wait_until(
        "the teacher's first metrics rows",
        Duration::from_secs(120),
        || {
            let rows = std::fs::read_to_string(teacher.join("metrics.jsonl")).unwrap_or_default();
            (rows.lines().count() >= 3).then_some(rows)
        },
    );
    slurm_tool(&conf, "scancel", &["--signal=TERM", "--full", &task]);
    let state = |conf: &Path| {
        slurm_tool(
            conf,
            "squeue",
            &["-h", "-t", "all", "-j", &task, "-o", "%T"],
        )
        .trim()
        .to_string()
    };
    wait_until(
        "the stopped teacher to leave RUNNING",
        Duration::from_secs(60),
        || {
            let s = state(&conf);
            (s == "FAILED").then_some(s)
        },
    );
    let log = std::fs::read_to_string(teacher.join("train.log")).unwrap();
    assert!(log.contains("interrupted at "), "{log}");
    assert!(!teacher.join("done.json").exists());
    // Slurm marks the student's dependency as failed at its next scheduling pass.
    let st = wait_until(
        "the status of the stopped teacher and its student",
        Duration::from_secs(60),
        || {
            let s = status(&conf, &kill);
            (s.contains("stopped with a checkpoint") && s.contains("can never start")).then_some(s)
        },
    );
    assert!(st.contains("2 failed"), "{st}");
    slurm_tool(&conf, "scontrol", &["requeue", &task]);
    // A requeued job waits about two minutes before it may start; not in a test.
    slurm_tool(
        &conf,
        "scontrol",
        &["update", &format!("jobid={task}"), "StartTime=now"],
    );
    wait_until(
        "the requeued teacher to finish",
        Duration::from_secs(180),
        || teacher.join("done.json").is_file().then_some(String::new()),
    );
    let log = std::fs::read_to_string(teacher.join("train.log")).unwrap();
    assert_eq!(log.matches("== s2v slurm-job ").count(), 2, "{log}");
    assert!(log.contains("--resume"), "the second start resumed: {log}");
    assert_eq!(
        s2v_exp::launch::last_env_steps(&teacher),
        Some(budget),
        "the resumed teacher ran to its budget"
    );
    let rerun = run_ok(
        s2v(&conf)
            .args(compare_args(&kill, "7..8", budget))
            .args(["--launcher", "slurm"]),
    );
    assert!(rerun.contains("could never start"), "{rerun}");
    // The student, and its matched AAC run, which waited on the student's old instance.
    assert!(
        rerun.contains("submitted 2 runs in 2 job array(s)"),
        "{rerun}"
    );
    wait_all_done(&conf, &kill, 3);

    // 3. Long finished jobs leave squeue; without an accounting database --status says so.
    let st = wait_until(
        "phase 1's jobs to leave squeue",
        Duration::from_secs(90),
        || {
            let s = status(&conf, &slurm);
            s.contains("sacct: unavailable").then_some(s)
        },
    );
    assert!(st.contains("6 runs: 6 done"), "{st}");
    drop(harness);
}
