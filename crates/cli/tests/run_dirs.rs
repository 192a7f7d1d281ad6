//! Issue 17 with real processes: one writer per run directory, refusals instead of silent
//! overrides, errors that name the path. Each test spawns the built `s2v` with tiny budgets.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const TASK: &str = "dmc/cartpole-balance";

fn s2v() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_s2v"));
    c.env("RUST_BACKTRACE", "0")
        .env("RUST_LIB_BACKTRACE", "0")
        .env("S2V_LOG", "warn")
        .stdin(Stdio::null());
    c
}

/// A tiny SAC run of `steps` env steps into `out` (4 envs x action repeat 8 = 32 per step).
fn sac_args(out: &Path, steps: u64) -> Vec<String> {
    let mut a: Vec<String> = ["train", "sac", "--task", TASK, "--seed", "0", "--out"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    a.push(out.display().to_string());
    for s in [
        format!("run.total_env_steps={steps}"),
        "run.progress=false".into(),
        "run.threads=1".into(),
        "run.env_threads=1".into(),
        "run.checkpoint_every=0".into(),
        "run.log_every=64".into(),
        "eval.every=128".into(),
        "eval.episodes=1".into(),
        "sac.learning_starts=64".into(),
        "sac.batch_size=32".into(),
        "sac.buffer_size=5000".into(),
        "network.actor.hidden=[16]".into(),
        "network.critic.hidden=[16]".into(),
    ] {
        a.push("--set".into());
        a.push(s);
    }
    a
}

fn run(args: &[String]) -> Output {
    s2v().args(args).output().expect("spawn s2v")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn spawn_quiet(args: &[String], log: &Path) -> Child {
    let f = std::fs::File::create(log).unwrap();
    s2v()
        .args(args)
        .stdout(f.try_clone().unwrap())
        .stderr(f)
        .spawn()
        .expect("spawn s2v")
}

/// The PID in `dir`'s lock file once a process holds it.
fn wait_for_lock(dir: &Path, within: Duration) -> u32 {
    let t = Instant::now();
    loop {
        if let Some(pid) = std::fs::read_to_string(dir.join(".s2v-lock"))
            .ok()
            .and_then(|t| t.split_whitespace().next().and_then(|p| p.parse().ok()))
        {
            return pid;
        }
        assert!(t.elapsed() < within, "nobody locked {}", dir.display());
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Alive and not a zombie.
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            !s.rsplit_once(')')
                .is_some_and(|(_, r)| r.trim_start().starts_with('Z'))
        })
        .unwrap_or(false)
}

#[test]
fn a_second_trainer_on_a_live_run_dir_is_refused_naming_the_holder() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    // A long run that logs nothing and writes no checkpoint before it is killed.
    let mut long = sac_args(&out, 50_000_000);
    long.extend(["--set".into(), "run.log_every=100000000".into()]);
    long.extend(["--set".into(), "eval.every=0".into()]);
    let mut first = spawn_quiet(&long, &tmp.path().join("first.log"));
    let pid = wait_for_lock(&out, Duration::from_secs(60));
    assert_eq!(pid, first.id());
    let second = run(&sac_args(&out, 200));
    let msg = text(&second);
    assert!(!second.status.success(), "{msg}");
    assert!(msg.contains(&format!("pid {pid}")), "{msg}");
    assert!(msg.contains(&out.display().to_string()), "{msg}");
    assert!(alive(pid), "the first writer was disturbed");
    // SIGKILL leaves the lock file with a dead PID: the next writer takes over. The killed
    // run never logged, so the folder is still an unstarted run of ours.
    first.kill().unwrap();
    first.wait().unwrap();
    let third = run(&sac_args(&out, 200));
    assert!(third.status.success(), "{}", text(&third));
    assert!(std::fs::read_to_string(out.join("metrics.jsonl"))
        .unwrap()
        .contains("\"env_steps\":"));
}

/// Finished tiny run, shared by the resume tests.
fn finished_run(tmp: &Path) -> PathBuf {
    let out = tmp.join("done");
    let o = run(&sac_args(&out, 256));
    assert!(o.status.success(), "{}", text(&o));
    out
}

#[test]
fn resume_refuses_flags_that_would_change_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = finished_run(tmp.path());
    let d = dir.display().to_string();
    let resume = |extra: &[&str]| {
        let mut a: Vec<String> = ["train", "sac", "--resume", &d]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        run(&a)
    };
    let other = tmp.path().join("elsewhere").display().to_string();
    for (extra, expect) in [
        (vec!["--seed", "5"], "seed"),
        (vec!["--task", "dmc/cartpole-swingup"], "task"),
        (vec!["--out", other.as_str()], "--out"),
        (vec!["--set", "sac.gamma=0.5"], "sac.gamma"),
        (vec!["--set", "run.total_env_steps=100"], "only grow"),
    ] {
        let o = resume(&extra);
        let msg = text(&o);
        assert!(!o.status.success(), "{extra:?} was accepted: {msg}");
        assert!(msg.contains(expect) && msg.contains(&d), "{extra:?}: {msg}");
    }
    assert!(!Path::new(&other).exists());
    // The same values are not a conflict; a larger budget is the one change allowed.
    let o = resume(&["--seed", "0", "--task", TASK, "--print-config"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = resume(&["--set", "run.total_env_steps=512", "--print-config"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("total_env_steps = 512"), "{}", text(&o));
    // A run of another kind is named as such (not a raw TOML error).
    let o = run(&[
        "train".into(),
        "dagger".into(),
        "--teacher".into(),
        d.clone(),
        "--resume".into(),
        d.clone(),
    ]);
    assert!(text(&o).contains("is a sac run"), "{}", text(&o));
}

/// The trainer's side of a budget extension (issue 17, item 5): `--resume DIR --set
/// run.total_env_steps=N` must train on to N and record it. The CLI passes the new budget;
/// the trainers today take the checkpoint's config and stop at once.
#[test]
fn extending_a_finished_run_trains_to_the_new_budget() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = finished_run(tmp.path());
    // The finished run has a final checkpoint only with checkpoint_every=0.
    let o = run(&[
        "train".into(),
        "sac".into(),
        "--resume".into(),
        dir.display().to_string(),
        "--set".into(),
        "run.total_env_steps=512".into(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let last = s2v_last_env_steps(&dir);
    assert!(last >= 512, "stopped at {last}");
    let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(cfg.contains("total_env_steps = 512"), "{cfg}");
}

fn s2v_last_env_steps(dir: &Path) -> u64 {
    std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| v["env_steps"].as_u64())
        .max()
        .unwrap_or(0)
}

#[test]
fn a_users_folder_a_file_and_a_read_only_place_are_refused_with_the_path() {
    let tmp = tempfile::tempdir().unwrap();
    // A user's folder: nothing in it is touched.
    let mine = tmp.path().join("mine");
    std::fs::create_dir_all(mine.join("checkpoints")).unwrap();
    std::fs::write(mine.join("config.toml"), "# my notes\n").unwrap();
    std::fs::write(mine.join("meta.json"), "{\"mine\": true}").unwrap();
    std::fs::write(mine.join("checkpoints/keep.safetensors"), "x").unwrap();
    let o = run(&sac_args(&mine, 200));
    let msg = text(&o);
    assert!(!o.status.success(), "{msg}");
    assert!(
        msg.contains(&mine.display().to_string()) && msg.contains("--out"),
        "{msg}"
    );
    assert_eq!(
        std::fs::read_to_string(mine.join("config.toml")).unwrap(),
        "# my notes\n"
    );
    assert_eq!(
        std::fs::read_to_string(mine.join("meta.json")).unwrap(),
        "{\"mine\": true}"
    );
    assert!(mine.join("checkpoints/keep.safetensors").is_file());
    let entries = std::fs::read_dir(&mine).unwrap().count();
    assert_eq!(entries, 3, "files were added to the user's folder");
    // A file where the run directory should go.
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let o = run(&sac_args(&file, 200));
    let msg = text(&o);
    assert!(
        !o.status.success() && msg.contains(&file.display().to_string()),
        "{msg}"
    );
    assert!(msg.contains("not a directory"), "{msg}");
    // A place that cannot be written (a read-only folder; as root, which ignores modes, /sys).
    let ro = tmp.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    let root_writes = std::fs::write(ro.join("probe"), "").is_ok();
    let target = if root_writes {
        PathBuf::from("/sys/s2v-test-read-only/run")
    } else {
        ro.join("run")
    };
    let o = run(&sac_args(&target, 200));
    let msg = text(&o);
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
    assert!(!o.status.success(), "{msg}");
    assert!(
        msg.contains(&target.display().to_string()) && msg.contains("writable"),
        "{msg}"
    );
}

#[test]
fn config_task_conflicts_unknown_set_task_and_a_zero_budget_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("swingup.toml");
    std::fs::write(
        &cfg,
        "task = \"dmc/cartpole-swingup\"\n[env]\naction_repeat = 8\n",
    )
    .unwrap();
    let o = run(&[
        "train".into(),
        "sac".into(),
        "--task".into(),
        "dmc/walker-walk".into(),
        "--config".into(),
        cfg.display().to_string(),
        "--print-config".into(),
    ]);
    let msg = text(&o);
    assert!(!o.status.success(), "{msg}");
    assert!(
        msg.contains("dmc/cartpole-swingup") && msg.contains("dmc/walker-walk"),
        "{msg}"
    );
    // The same file with its own task is fine.
    let o = run(&[
        "train".into(),
        "sac".into(),
        "--task".into(),
        "dmc/cartpole-swingup".into(),
        "--config".into(),
        cfg.display().to_string(),
        "--print-config".into(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    for (set, expect) in [
        ("task=dmc/nonexistent", "unknown task"),
        ("task=dmc/walker-walk", "--task"),
        ("run.total_env_steps=0", "run.total_env_steps"),
        ("sac.lr_actor=nan", "sac.lr_actor"),
    ] {
        let o = run(&[
            "train".into(),
            "aac".into(),
            "--task".into(),
            TASK.into(),
            "--set".into(),
            set.into(),
            "--print-config".into(),
        ]);
        let msg = text(&o);
        assert!(!o.status.success(), "--set {set} accepted: {msg}");
        assert!(msg.contains(expect), "--set {set}: {msg}");
    }
}

/// Issue 17, item 16: nothing in SAC's training depends on the total budget (schedules count
/// env steps from the start; the budget only says when to stop), so a run's curve is a prefix
/// of a longer run's, line for line.
#[test]
fn a_runs_curve_does_not_depend_on_its_budget() {
    let tmp = tempfile::tempdir().unwrap();
    let (short, long) = (tmp.path().join("short"), tmp.path().join("long"));
    let mut a = spawn_quiet(&sac_args(&short, 256), &tmp.path().join("short.log"));
    let mut b = spawn_quiet(&sac_args(&long, 512), &tmp.path().join("long.log"));
    assert!(a.wait().unwrap().success() && b.wait().unwrap().success());
    let lines = |dir: &Path| -> Vec<serde_json::Value> {
        std::fs::read_to_string(dir.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                let m = v.as_object_mut().unwrap();
                m.retain(|k, _| !k.starts_with("time_") && k != "wall_s");
                v
            })
            .filter(|v| v["env_steps"].as_u64().unwrap() <= 256)
            .collect()
    };
    let (x, y) = (lines(&short), lines(&long));
    assert!(
        x.iter().filter(|v| v.get("eval_return").is_some()).count() >= 2,
        "{x:?}"
    );
    assert!(
        x.last().unwrap()["updates"].as_u64().unwrap() > 0,
        "no update ran: {x:?}"
    );
    assert_eq!(x, y);
}

/// Issue 32, item 8: `s2v rollout --out DIR` over an earlier rollout used to overwrite its
/// `trace.jsonl` (and frames, GIF). It follows `train`'s run-directory rules now: a new, an
/// empty or an s2v-created, still empty folder is taken; anything else is refused with the
/// path, and nothing in it changes.
#[test]
fn a_rollout_never_overwrites_an_earlier_one_or_a_users_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let rollout = |out: &Path, seed: &str| {
        let mut c = s2v();
        c.args([
            "rollout", "--task", TASK, "--steps", "5", "--seed", seed, "--out",
        ])
        .arg(out);
        c.output().unwrap()
    };
    let out = tmp.path().join("first");
    let o = rollout(&out, "0");
    assert!(o.status.success(), "{}", text(&o));
    let trace = std::fs::read(out.join("trace.jsonl")).unwrap();
    // A second rollout into it, with another seed: refused, the first trace kept.
    let o = rollout(&out, "1");
    let msg = text(&o);
    assert!(!o.status.success(), "overwrote the first rollout: {msg}");
    assert!(
        msg.contains(&out.display().to_string()) && msg.contains("--out"),
        "{msg}"
    );
    assert!(msg.contains("trace.jsonl"), "{msg}");
    assert_eq!(std::fs::read(out.join("trace.jsonl")).unwrap(), trace);
    assert!(!out.join("trace.jsonl.part").exists());
    // A user's folder (here one with only a GIF in it) is not written to either.
    let mine = tmp.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("rollout.gif"), "my gif").unwrap();
    let o = rollout(&mine, "0");
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains(&mine.display().to_string()),
        "{}",
        text(&o)
    );
    assert_eq!(std::fs::read_dir(&mine).unwrap().count(), 1);
    assert_eq!(std::fs::read(mine.join("rollout.gif")).unwrap(), b"my gif");
    // An empty folder is taken; a file where the folder should be is refused.
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = rollout(&empty, "0");
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(std::fs::read(empty.join("trace.jsonl")).unwrap(), trace);
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let o = rollout(&file, "0");
    assert!(
        !o.status.success() && text(&o).contains("not a directory"),
        "{}",
        text(&o)
    );
}
