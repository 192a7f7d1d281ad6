//! Issue 17 for `s2v compare`, with real processes: one compare per `--out`, signals reach the
//! trainers, bad input stops everything before the first run, old runs are never reported as
//! a new budget.

mod common;
use common::{s2v, text};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const TASK: &str = "dmc/cartpole-balance";

/// `compare` of one seed of TASK into `out` with a stage-1 budget of `sac_steps`.
fn compare_args(out: &Path, sac_steps: u64, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "compare",
        "--task",
        TASK,
        "--seeds",
        "1",
        "--jobs",
        "1",
        "--threads",
        "1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend(["--out".into(), out.display().to_string()]);
    a.extend(["--budget-sac".into(), sac_steps.to_string()]);
    for s in [
        "run.progress=false",
        "run.checkpoint_every=0",
        "run.log_every=100000000",
        "eval.every=0",
        "eval.episodes=1",
        "sac.buffer_size=5000",
    ] {
        a.extend(["--set-sac".into(), s.into()]);
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn lock_pid(dir: &Path) -> Option<u32> {
    std::fs::read_to_string(dir.join(".s2v-lock"))
        .ok()
        .and_then(|t| t.split_whitespace().next().and_then(|p| p.parse().ok()))
}

fn wait_for_lock(dir: &Path, within: Duration) -> u32 {
    let t = Instant::now();
    loop {
        if let Some(p) = lock_pid(dir) {
            return p;
        }
        assert!(t.elapsed() < within, "nobody locked {}", dir.display());
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            !s.rsplit_once(')')
                .is_some_and(|(_, r)| r.trim_start().starts_with('Z'))
        })
        .unwrap_or(false)
}

#[test]
fn a_second_compare_is_refused_and_sigterm_stops_the_trainers() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let log = std::fs::File::create(tmp.path().join("first.log")).unwrap();
    let mut first = s2v()
        .args(compare_args(&out, 50_000_000, &[]))
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .spawn()
        .unwrap();
    assert_eq!(wait_for_lock(&out, Duration::from_secs(60)), first.id());
    let run_dir = out.join("dmc_cartpole-balance/sac/seed0");
    let trainer = wait_for_lock(&run_dir, Duration::from_secs(60));
    assert_ne!(trainer, first.id());

    let second = s2v()
        .args(compare_args(&out, 50_000_000, &[]))
        .output()
        .unwrap();
    let msg = text(&second);
    assert!(!second.status.success(), "{msg}");
    assert!(msg.contains(&format!("pid {}", first.id())), "{msg}");
    assert!(
        alive(trainer),
        "the second compare disturbed the first one's trainer"
    );
    assert!(run_dir.is_dir(), "the live run dir was moved");
    assert!(!out
        .join("dmc_cartpole-balance/sac/seed0.interrupted-1")
        .exists());

    // SIGTERM to compare reaches its trainer; compare waits for it and fails.
    Command::new("kill")
        .args(["-TERM", &first.id().to_string()])
        .status()
        .unwrap();
    let t = Instant::now();
    let status = loop {
        if let Some(s) = first.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > Duration::from_secs(60) {
            let _ = first.kill();
            panic!("compare did not exit after SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(!status.success());
    let t = Instant::now();
    while alive(trainer) && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(!alive(trainer), "trainer {trainer} outlived its compare");
    assert!(
        !run_dir.join("done.json").exists(),
        "a stopped run was marked finished"
    );
}

#[test]
fn bad_input_is_refused_before_anything_starts() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let run = |args: Vec<String>| s2v().args(args).output().unwrap();
    // A misspelt task: an error with a suggestion, not a skip with exit 0.
    let mut a = compare_args(&out, 200, &[]);
    let i = a.iter().position(|x| x == TASK).unwrap();
    a[i] = "dmc/cartpol-balance".into();
    let o = run(a);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("did you mean 'dmc/cartpole-balance'"),
        "{}",
        text(&o)
    );
    // No seeds.
    let mut a = compare_args(&out, 200, &[]);
    let i = a.iter().position(|x| x == "--seeds").unwrap();
    a[i + 1] = "0".into();
    let o = run(a);
    assert!(
        !o.status.success() && text(&o).contains("--seeds"),
        "{}",
        text(&o)
    );
    // A bad key or value of any method, even the last one to run.
    for (flag, set, key) in [
        ("--set-aac", "sac.lr_actr=1e-3", "lr_actr"),
        ("--set-dagger", "dagger.lr=nan", "dagger.lr"),
        ("--set-sac", "sac.reward_scale=inf", "sac.reward_scale"),
    ] {
        let o = run(compare_args(&out, 200, &[flag, set]));
        assert!(!o.status.success(), "{flag} {set}: {}", text(&o));
        assert!(text(&o).contains(key), "{flag} {set}: {}", text(&o));
    }
    assert!(!out.exists(), "something was started: {:?}", out);
}

#[test]
fn a_rerun_with_another_budget_does_not_report_the_old_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    // A finished stage-1 run of 200 env steps, as compare leaves it (its resolved config and
    // the done marker; the rest of the run does not matter here).
    let dir = out.join("dmc_cartpole-balance/sac/seed0");
    std::fs::create_dir_all(&dir).unwrap();
    let o = s2v()
        .args([
            "train",
            "sac",
            "--task",
            TASK,
            "--seed",
            "0",
            "--set",
            "run.total_env_steps=200",
            "--set",
            "run.threads=1",
            "--set",
            "run.progress=false",
            "--set",
            "run.checkpoint_every=0",
            "--set",
            "run.log_every=100000000",
            "--set",
            "eval.every=0",
            "--set",
            "eval.episodes=1",
            "--set",
            "sac.buffer_size=5000",
            "--print-config",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    std::fs::write(dir.join("config.toml"), &o.stdout).unwrap();
    std::fs::write(dir.join(".s2v-run"), "{}").unwrap();
    std::fs::write(dir.join("done.json"), "{}").unwrap();
    // Asking for 400 now: refused, naming the run and both budgets; nothing else starts.
    let o = s2v().args(compare_args(&out, 400, &[])).output().unwrap();
    let msg = text(&o);
    assert!(!o.status.success(), "{msg}");
    assert!(msg.contains(&dir.display().to_string()), "{msg}");
    assert!(
        msg.contains("run.total_env_steps recorded 200, asked 400"),
        "{msg}"
    );
    assert!(!out.join("dmc_cartpole-balance/dagger").exists());
    assert!(!out.join("dmc_cartpole-balance/aac").exists());
    assert!(!out.join("report").exists());
}

/// `s2v train sac --print-config` with `args` (tiny settings as in `compare_args`).
fn print_config(method: &str, args: &[&str]) -> std::process::Output {
    let mut c = s2v();
    c.args(["train", method, "--task", TASK]).args(args);
    c.arg("--print-config").output().unwrap()
}

/// A finished, tiny state SAC teacher (a real checkpoint) for the DAgger tests.
fn tiny_teacher(dir: &Path) {
    let mut c = s2v();
    c.args(["train", "sac", "--task", TASK, "--seed", "0", "--out"])
        .arg(dir);
    for s in [
        "run.total_env_steps=200",
        "run.threads=1",
        "run.progress=false",
        "run.checkpoint_every=0",
        "run.log_every=100000000",
        "eval.every=0",
        "eval.episodes=1",
        "sac.buffer_size=5000",
        "sac.learning_starts=100",
        "network.actor.hidden=[16]",
        "network.critic.hidden=[16]",
    ] {
        c.args(["--set", s]);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

/// Issue 32, item 1, the root: a trainer's `--set` that contradicts a flag of the same
/// command (`--seed 0 --set run.seed=5` trained seed 5; `--teacher A --set teacher=B`
/// learnt from B) is refused, naming both; agreeing values are not a conflict.
#[test]
fn a_trainers_set_that_contradicts_its_own_flag_is_refused_naming_both() {
    for method in ["sac", "aac", "ppo"] {
        let o = print_config(method, &["--seed", "0", "--set", "run.seed=5"]);
        let msg = text(&o);
        assert!(!o.status.success(), "{method}: accepted: {msg}");
        assert!(
            msg.contains("--set run.seed=5") && msg.contains("--seed is 0"),
            "{method}: {msg}"
        );
        let o = print_config(method, &["--seed", "3", "--set", "run.seed=3"]);
        assert!(o.status.success(), "{method}: {}", text(&o));
        // Without --seed, the --set is the one source of the seed.
        let o = print_config(method, &["--set", "run.seed=4"]);
        assert!(text(&o).contains("seed = 4"), "{method}: {}", text(&o));
    }
    let tmp = tempfile::tempdir().unwrap();
    let teacher = tmp.path().join("teacher");
    tiny_teacher(&teacher);
    let t = teacher.display().to_string();
    let other = tmp.path().join("other-teacher");
    tiny_teacher(&other);
    let b = other.display().to_string();
    let set_b = format!("teacher={b}");
    let o = print_config("dagger", &["--teacher", &t, "--set", &set_b]);
    let msg = text(&o);
    assert!(!o.status.success(), "--set teacher= accepted: {msg}");
    assert!(
        msg.contains(&format!("--set {set_b}")) && msg.contains(&format!("--teacher is {t}")),
        "{msg}"
    );
    // A config file's teacher line is no quieter.
    let file = tmp.path().join("student.toml");
    std::fs::write(&file, format!("task = \"{TASK}\"\nteacher = \"{b}\"\n")).unwrap();
    let f = file.display().to_string();
    let o = print_config("dagger", &["--teacher", &t, "--config", &f]);
    let msg = text(&o);
    assert!(!o.status.success(), "--config teacher accepted: {msg}");
    assert!(msg.contains(&format!("--config {f}")), "{msg}");
    // The same teacher, named by its run directory, is not a conflict.
    let same = format!("teacher={t}");
    let o = print_config("dagger", &["--teacher", &t, "--set", &same]);
    assert!(o.status.success(), "{}", text(&o));
}

/// Issue 32, item 1: compare's `--set-*` may not override what compare sets for each run,
/// and options of a teacher this compare does not train are refused (they were ignored).
#[test]
fn compare_refuses_sets_of_its_own_keys_and_options_of_another_teacher() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    for (extra, expect) in [
        (
            vec!["--set-sac", "run.seed=5"],
            vec!["--set-sac run.seed=5", "run.seed", "--seeds"],
        ),
        (
            vec!["--set-dagger", "teacher=/some/run"],
            vec!["--set-dagger teacher=/some/run", "teacher"],
        ),
        (
            vec!["--set-aac", "task=dmc/cartpole-balance"],
            vec!["--set-aac task=dmc/cartpole-balance", "task"],
        ),
        (
            vec![
                "--budget-dagger",
                "2000",
                "--set-dagger",
                "run.total_env_steps=800",
            ],
            vec!["--set-dagger run.total_env_steps=800", "--budget-dagger"],
        ),
        (
            vec!["--set-sac", "run={seed=5}"],
            vec!["--set-sac run={seed=5}", "run.seed"],
        ),
        (
            vec!["--set-aac", "run.threads=4"],
            vec!["--set-aac run.threads=4", "--threads"],
        ),
        (
            vec!["--set-aac", "run.max_wall_s=100"],
            vec!["--set-aac run.max_wall_s=100", "--aac-budget"],
        ),
        (
            vec!["--teacher", "ppo"],
            vec!["--budget-sac", "--teacher sac", "ppo"],
        ),
        (
            vec!["--teacher", "scripted"],
            vec!["--budget-sac", "no stage-1 run"],
        ),
        (vec!["--budget-ppo", "1000"], vec!["--budget-ppo", "ppo"]),
        (
            vec!["--set-ppo", "ppo.num_envs=4"],
            vec!["--set-ppo", "this compare's teacher is sac"],
        ),
        // DrQ-v2's options without DrQ-v2 among the methods, and an unknown method.
        (
            vec!["--set-drqv2", "drq.n_step=1"],
            vec!["--set-drqv2", "--methods does not include drqv2"],
        ),
        (
            vec!["--budget-drqv2", "100"],
            vec!["--budget-drqv2", "--methods"],
        ),
        (
            vec!["--methods", "aac,dagger"],
            vec!["'dagger' is not a visual-RL method", "aac or drqv2"],
        ),
        (
            vec!["--methods", "drqv2", "--set-drqv2", "run.seed=3"],
            vec!["--set-drqv2 run.seed=3", "--seeds"],
        ),
    ] {
        let o = s2v()
            .args(compare_args(&out, 200, &extra))
            .arg("--dry-run")
            .output()
            .unwrap();
        let msg = text(&o);
        assert!(!o.status.success(), "{extra:?} accepted: {msg}");
        for e in &expect {
            assert!(msg.contains(e), "{extra:?}: '{e}' missing: {msg}");
        }
    }
    // The wall-clock is yours with --aac-budget steps.
    let o = s2v()
        .args(compare_args(
            &out,
            200,
            &["--aac-budget", "steps", "--set-aac", "run.max_wall_s=100"],
        ))
        .arg("--dry-run")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(!out.exists());
    // Both visual-RL methods: a DrQ-v2 run per seed beside AAC's, with its own --set-drqv2.
    let o = s2v()
        .args(compare_args(
            &out,
            200,
            &["--methods", "aac,drqv2", "--set-drqv2", "drq.n_step=1"],
        ))
        .arg("--dry-run")
        .output()
        .unwrap();
    let msg = text(&o);
    assert!(o.status.success(), "{msg}");
    assert!(
        msg.contains("train drqv2") && msg.contains("drq.n_step=1"),
        "{msg}"
    );
    assert!(msg.contains("train aac"), "{msg}");
    assert!(!out.exists());
}

/// Issue 32, item 1: a rerun used to take such runs as finished. A run recorded with
/// another seed than its folder's, or a student recorded with another teacher than its
/// seed's, is named as made with other settings, and nothing starts.
#[test]
fn a_rerun_refuses_runs_recorded_with_another_seed_or_teacher() {
    let tmp = tempfile::tempdir().unwrap();
    let tiny = [
        "--set",
        "run.total_env_steps=200",
        "--set",
        "run.threads=1",
        "--set",
        "run.progress=false",
        "--set",
        "run.checkpoint_every=0",
        "--set",
        "run.log_every=100000000",
        "--set",
        "eval.every=0",
        "--set",
        "eval.episodes=1",
        "--set",
        "sac.buffer_size=5000",
    ];
    let finished = |dir: &Path, config: &[u8]| {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join("config.toml"), config).unwrap();
        std::fs::write(dir.join(".s2v-run"), "{}").unwrap();
        std::fs::write(dir.join("done.json"), "{}").unwrap();
    };
    // "seed 0" that trained seed 5 (what `--set-sac run.seed=5` used to leave).
    let out = tmp.path().join("seed");
    let mut a = vec!["--seed", "5"];
    a.extend(tiny);
    let o = print_config("sac", &a);
    assert!(o.status.success(), "{}", text(&o));
    let dir = out.join("dmc_cartpole-balance/sac/seed0");
    finished(&dir, &o.stdout);
    // Tiny AAC settings: the old code took such runs as finished and went on to train AAC.
    let mut tiny_aac = vec!["--budget-aac", "64"];
    for s in [
        "run.progress=false",
        "run.checkpoint_every=0",
        "eval.every=0",
        "eval.episodes=1",
        "env.num_envs=2",
        "env.pixels.width=16",
        "env.pixels.height=16",
        "env.pixels.frame_stack=1",
        "actor.encoder=tiny",
        "sac.batch_size=16",
        "sac.learning_starts=32",
        "sac.buffer_size=1000",
    ] {
        tiny_aac.extend(["--set-aac", s]);
    }
    let o = s2v()
        .args(compare_args(&out, 200, &tiny_aac))
        .output()
        .unwrap();
    let msg = text(&o);
    assert!(!o.status.success(), "{msg}");
    assert!(msg.contains("run.seed recorded 5, asked 0"), "{msg}");
    assert!(msg.contains(&dir.display().to_string()), "{msg}");
    assert!(!out.join("dmc_cartpole-balance/dagger").exists());

    // A student of seed 0 that learnt from a teacher outside its compare.
    let out = tmp.path().join("teacher");
    let stranger = tmp.path().join("stranger");
    tiny_teacher(&stranger);
    let mut a = vec!["--seed", "0"];
    a.extend(tiny);
    let o = print_config("sac", &a);
    assert!(o.status.success(), "{}", text(&o));
    finished(&out.join("dmc_cartpole-balance/sac/seed0"), &o.stdout);
    let stranger_arg = stranger.display().to_string();
    let o = print_config(
        "dagger",
        &[
            "--seed",
            "0",
            "--teacher",
            &stranger_arg,
            "--set",
            "run.threads=1",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let student = out.join("dmc_cartpole-balance/dagger/seed0");
    finished(&student, &o.stdout);
    let o = s2v()
        .args(compare_args(&out, 200, &tiny_aac))
        .output()
        .unwrap();
    let msg = text(&o);
    assert!(!o.status.success(), "{msg}");
    assert!(
        msg.contains(&student.display().to_string()) && msg.contains("teacher recorded"),
        "{msg}"
    );
    assert!(!out.join("dmc_cartpole-balance/aac").exists());
    assert!(!out.join("report").exists());
}
