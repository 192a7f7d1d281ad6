//! `compare --dry-run`, `--status` and `--seeds` lists and ranges with the local launcher (the
//! Slurm side, with a real Slurm, is in slurm_harness.rs).

mod common;
use common::{s2v, text};
use std::path::Path;

fn tiny(out: &Path, seeds: &str) -> Vec<String> {
    let mut a: Vec<String> = [
        "compare",
        "--task",
        "dmc/cartpole-balance",
        "--seeds",
        seeds,
        "--threads",
        "1",
        "--budget-sac",
        "160",
        "--budget-dagger",
        "64",
        "--budget-aac",
        "64",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend(["--out".into(), out.display().to_string()]);
    for s in [
        "run.progress=false",
        "run.checkpoint_every=0",
        "eval.every=0",
        "eval.episodes=1",
        "env.num_envs=2",
        "network.actor.hidden=[16]",
        "network.critic.hidden=[16]",
        "sac.batch_size=16",
        "sac.learning_starts=80",
    ] {
        a.extend(["--set-sac".into(), s.into()]);
    }
    for m in ["--set-dagger", "--set-aac"] {
        for s in [
            "run.progress=false",
            "run.checkpoint_every=0",
            "eval.every=0",
            "eval.episodes=1",
            "env.num_envs=2",
            "env.pixels.width=16",
            "env.pixels.height=16",
            "env.pixels.frame_stack=1",
        ] {
            a.extend([m.into(), s.into()]);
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
        a.extend([m.into(), s.into()]);
    }
    a
}

#[test]
fn dry_run_lists_every_run_and_status_follows_the_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let o = s2v()
        .args(tiny(&out, "3..5"))
        .arg("--dry-run")
        .output()
        .unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("plan: 6 runs"), "{t}");
    for seed in [3, 4] {
        assert!(t.contains(&format!("dagger seed {seed}")), "{t}");
        assert!(
            t.contains(&format!(
                "waits for: [{}] dmc/cartpole-balance sac seed {seed} (its teacher)",
                if seed == 3 { 1 } else { 4 }
            )),
            "{t}"
        );
    }
    assert_eq!(t.matches("    command: ").count(), 6, "{t}");
    assert!(!out.exists(), "a dry run created {}", out.display());

    // Bad seeds and flags of the other launcher are refused.
    for (args, msg) in [
        (vec!["--seeds", "5..3"], "empty"),
        (vec!["--seeds", "1,1"], "twice"),
        (vec!["--partition", "gpu"], "--launcher slurm"),
        (vec!["--launcher", "slurm", "--jobs", "2"], "--jobs 2"),
    ] {
        let mut a = tiny(&out, "1");
        if args[0] == "--seeds" {
            let i = a.iter().position(|x| x == "--seeds").unwrap();
            a.drain(i..i + 2);
        }
        let o = s2v().args(a).args(&args).output().unwrap();
        assert!(!o.status.success(), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(msg), "{args:?}: {}", text(&o));
    }

    // One seed of a list, run locally: --status says what is done, the dry run skips it.
    let o = s2v().args(tiny(&out, "4,")).output();
    let o = o.unwrap();
    assert!(!o.status.success(), "'4,' is not a seed list: {}", text(&o));
    let o = s2v().args(tiny(&out, "4..5")).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    // Issue 30, "Budgets": AAC ran after its seed's student, with S2V's measured wall-clock
    // (rounded up) and at least S2V's env steps as its budget.
    let (s2v_steps, s2v_wall) =
        s2v_exp::compare::s2v_totals(&out.join("dmc_cartpole-balance/dagger/seed4")).unwrap();
    let aac = out.join("dmc_cartpole-balance/aac/seed4");
    let cfg: toml::Table =
        toml::from_str(&std::fs::read_to_string(aac.join("config.toml")).unwrap()).unwrap();
    assert_eq!(cfg["run"]["max_wall_s"].as_float(), Some(s2v_wall.ceil()));
    assert_eq!(
        cfg["run"]["total_env_steps"].as_integer(),
        Some(s2v_steps.max(64) as i64)
    );
    let (rows, _) = s2v_learn::record::read_metrics(&aac).unwrap();
    let aac_wall = rows.last().unwrap().wall_s;
    assert!(
        aac_wall >= s2v_wall || text(&o).contains("ran shorter (raise --budget-aac)"),
        "AAC had {aac_wall} s against S2V's {s2v_wall} s, and nothing said so: {}",
        text(&o)
    );
    let st = s2v()
        .arg("compare")
        .arg("--status")
        .arg(&out)
        .output()
        .unwrap();
    let st = text(&st);
    assert!(
        st.contains("3 runs: 3 done, 0 running, 0 queued, 0 failed"),
        "{st}"
    );
    assert!(st.contains("dmc_cartpole-balance/sac/seed4"), "{st}");
    assert!(st.contains("all done: `s2v report"), "{st}");
    let o = s2v()
        .args(tiny(&out, "4..5"))
        .arg("--dry-run")
        .output()
        .unwrap();
    assert_eq!(
        text(&o).matches("finished: skipped").count(),
        3,
        "{}",
        text(&o)
    );
}

/// Issue 32, item 2: a newline in `--out` used to put a shell line of its own into the sbatch
/// script (`touch /tmp/PWNED` in the issue) and end the `#SBATCH` header. Every control
/// character in a path bound for a script is refused, naming the option and the path.
#[test]
fn a_control_character_in_a_slurm_path_is_refused_naming_the_option() {
    let tmp = tempfile::tempdir().unwrap();
    let marker = tmp.path().join("PWNED");
    for bad in [
        format!("x\ntouch {}\n#", marker.display()),
        "x\ry".into(),
        "x\ty".into(),
        "x\u{1b}y".into(),
        "x\u{7f}y".into(),
    ] {
        let out = tmp.path().join(&bad);
        let o = s2v()
            .args(tiny(&out, "1"))
            .args(["--launcher", "slurm", "--dry-run"])
            .output()
            .unwrap();
        let t = text(&o);
        assert!(!o.status.success(), "{bad:?} accepted:\n{t}");
        assert!(
            t.contains(&format!("--out {:?}", out.display().to_string())),
            "{bad:?}: {t}"
        );
        assert!(t.contains("control") || t.contains("newline"), "{t}");
        assert!(!t.contains("#SBATCH --"), "a script was printed: {t}");
        assert!(!out.exists());
    }
    assert!(!marker.exists());
}

/// Issue 30, "Budgets": each AAC run waits for its own seed's S2V student, whose measured
/// wall-clock and env steps set its budget; `--aac-budget steps` keeps the old, independent
/// AAC run.
#[test]
fn a_matched_aac_run_waits_for_its_student_and_shows_the_measured_budget() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let dry = |extra: &[&str]| {
        let o = s2v()
            .args(tiny(&out, "0..2"))
            .args(extra)
            .arg("--dry-run")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        text(&o)
    };
    let t = dry(&[]);
    for (aac, dagger, seed) in [(3, 2, 0), (6, 5, 1)] {
        assert!(
            t.contains(&format!("[{aac}] dmc/cartpole-balance aac seed {seed}"))
                && t.contains(&format!(
                    "waits for: [{dagger}] dmc/cartpole-balance dagger seed {seed} (its S2V seed"
                )),
            "{t}"
        );
    }
    assert_eq!(
        t.matches("run.max_wall_s=<the measured S2V wall-clock")
            .count(),
        2,
        "{t}"
    );
    let t = dry(&["--aac-budget", "steps"]);
    assert!(!t.contains("max_wall_s"), "{t}");
    assert_eq!(t.matches("waits for: nothing").count(), 4, "{t}");

    // A finished student of seed 0 (3000 env steps, 1234.2 s): its AAC's budget is read off.
    let student = out.join("dmc_cartpole-balance/dagger/seed0");
    std::fs::create_dir_all(&student).unwrap();
    let row = s2v_learn::record::MetricsRow {
        task: "dmc/cartpole-balance".into(),
        env_steps: 2000,
        wall_s: 600.0,
        s2v_total_env_steps: Some(3000),
        s2v_total_wall_s: Some(1234.2),
        ..Default::default()
    };
    std::fs::write(
        student.join("metrics.jsonl"),
        serde_json::to_string(&row).unwrap() + "\n",
    )
    .unwrap();
    std::fs::write(student.join("done.json"), "{}").unwrap();
    let t = dry(&[]);
    let aac_line = t
        .lines()
        .skip_while(|l| !l.starts_with("[3] dmc/cartpole-balance aac seed 0"))
        .nth(1)
        .unwrap();
    assert!(
        aac_line.contains("--set run.total_env_steps=3000 --set run.max_wall_s=1235.0"),
        "{t}"
    );
    // Seed 1's student is not finished: its AAC still shows the placeholder.
    assert_eq!(
        t.matches("run.max_wall_s=<the measured S2V wall-clock")
            .count(),
        1,
        "{t}"
    );
}

/// `--preset cpu`: every run's command starts from its method's CPU preset
/// (s2v_exp::cpu_presets), a user's `--set-*` comes after it (so it wins), and a task the
/// CPU presets were not tuned for is refused before anything starts.
#[test]
fn the_cpu_preset_goes_under_every_run_and_refuses_other_benchmarks() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let o = s2v()
        .args(["compare", "--task", "dmc/cartpole-swingup", "--seeds", "1"])
        .args(["--methods", "aac,drqv2", "--preset", "cpu", "--dry-run"])
        .args(["--set-aac", "sac.utd=0.25", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("plan: 4 runs"), "{t}");
    let command = |method: &str| {
        t.lines()
            .filter(|l| l.trim_start().starts_with("command: "))
            .find(|l| l.contains(&format!(" train {method} ")))
            .unwrap_or_else(|| panic!("no {method} command in:\n{t}"))
            .to_string()
    };
    let aac = command("aac");
    let (cpu_utd, user_utd) = (
        aac.find("sac.utd=0.5").expect(&aac),
        aac.find("sac.utd=0.25").expect(&aac),
    );
    assert!(
        cpu_utd < user_utd,
        "the user's --set-aac must come last: {aac}"
    );
    assert!(aac.contains("lookatcart"), "{aac}");
    let drq = command("drqv2");
    assert!(drq.contains("drq.std_schedule_env_steps=200000"), "{drq}");
    assert!(command("sac").contains("env.action_repeat=4"), "{t}");
    assert!(command("dagger").contains("student.encoder=tiny"), "{t}");
    // The paper presets stay the default: no CPU setting without --preset cpu.
    let o = s2v()
        .args([
            "compare",
            "--task",
            "dmc/cartpole-swingup",
            "--seeds",
            "1",
            "--dry-run",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(!text(&o).contains("student.encoder=tiny"), "{}", text(&o));

    let o = s2v()
        .args([
            "compare",
            "--task",
            "maniskill/pick-cube-v1",
            "--seeds",
            "1",
        ])
        .args([
            "--teacher",
            "scripted",
            "--preset",
            "cpu",
            "--dry-run",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("--preset cpu: no CPU preset for maniskill/pick-cube-v1"),
        "{}",
        text(&o)
    );
}

/// The demo starts from the CPU presets, which are DMC's: another benchmark's task is refused
/// by name before anything is written.
#[test]
fn the_demo_refuses_a_task_without_cpu_presets() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let o = s2v()
        .args(["demo", "--task", "maniskill/pick-cube-v1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("s2v demo --task maniskill/pick-cube-v1: the demo runs DMC tasks only"),
        "{}",
        text(&o)
    );
    assert!(!out.exists(), "the refused demo created {}", out.display());
    // Its seeds start at 1000, and the error for none says so.
    let o = s2v()
        .args(["demo", "--seeds", "0", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("seeds 1000..1000+N are run"),
        "{}",
        text(&o)
    );
    assert!(!out.exists(), "the refused demo created {}", out.display());
}
