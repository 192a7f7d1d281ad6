//! `s2v compare --teacher ppo|scripted` with real processes: the plan runs the chosen teacher
//! as stage 1 (PPO) or none at all (a script), DAgger learns from it, and the report counts
//! stage 1 as it was (PPO's env steps and wall-clock; zero for a script, said in the scale
//! note and the cost table).

mod common;
use common::{s2v, text};
use std::path::Path;
use std::process::Output;

/// Tiny visual settings shared by DAgger and AAC: 16x16 frames, the tiny encoder.
const VISUAL: [&str; 6] = [
    "env.pixels.width=16",
    "env.pixels.height=16",
    "env.num_envs=2",
    "eval.episodes=1",
    "run.progress=false",
    "run.checkpoint_every=0",
];

fn compare(out: &Path, task: &str, teacher: &str, extra: &[&str]) -> Output {
    let mut a: Vec<String> = [
        "compare",
        "--task",
        task,
        "--seeds",
        "1",
        "--jobs",
        "1",
        "--threads",
        "1",
        "--teacher",
        teacher,
        "--budget-dagger",
        "200",
        "--budget-aac",
        "200",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend(["--out".into(), out.display().to_string()]);
    for s in VISUAL.iter().chain(&[
        "student.encoder=tiny",
        "student.head.hidden=[16]",
        "dagger.n_collect=100",
        "dagger.batch_size=16",
        "dagger.buffer_size=1000",
        "dagger.learning_starts=100",
        "eval.every=200",
    ]) {
        a.extend(["--set-dagger".into(), s.to_string()]);
    }
    for s in VISUAL.iter().chain(&[
        "actor.encoder=tiny",
        "actor.head.hidden=[16]",
        "critic.hidden=[16]",
        "sac.batch_size=16",
        "sac.buffer_size=1000",
        "sac.learning_starts=100",
        "eval.every=200",
    ]) {
        a.extend(["--set-aac".into(), s.to_string()]);
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    s2v().args(&a).output().unwrap()
}

#[test]
fn compare_with_a_ppo_teacher_runs_ppo_then_dagger_and_counts_stage_1() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let mut extra: Vec<&str> = vec!["--budget-ppo", "512"];
    for s in [
        "ppo.num_envs=4",
        "ppo.rollout_steps=16",
        "ppo.num_minibatches=2",
        "ppo.update_epochs=1",
        "run.progress=false",
        "run.checkpoint_every=0",
        "eval.every=512",
        "eval.episodes=1",
    ] {
        extra.extend(["--set-ppo", s]);
    }
    let o = compare(&out, "dmc/cartpole-balance", "ppo", &extra);
    let msg = text(&o);
    assert!(o.status.success(), "{msg}");
    let task = out.join("dmc_cartpole-balance");
    // The plan: PPO (no SAC), DAgger from it, AAC; every run finished.
    assert!(!task.join("sac").exists(), "a SAC teacher ran: {msg}");
    for m in ["ppo", "dagger", "aac"] {
        assert!(task.join(m).join("seed0/done.json").is_file(), "{m}: {msg}");
    }
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(task.join("dagger/seed0/meta.json")).unwrap(),
    )
    .unwrap();
    let teacher = &meta["teacher"];
    assert_eq!(teacher["method"], "ppo", "{meta}");
    assert!(
        teacher["checkpoint"]
            .as_str()
            .unwrap()
            .contains("ppo/seed0"),
        "{meta}"
    );
    // Stage 1 is counted: the teacher's env steps (at least the budget) and its wall-clock.
    assert!(teacher["env_steps"].as_u64().unwrap() >= 512, "{meta}");
    assert!(teacher["wall_s"].as_f64().unwrap() > 0.0, "{meta}");
    let report = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(report.contains("state PPO teachers"), "{report}");
}

#[test]
fn compare_with_a_scripted_teacher_has_no_stage_1_and_says_it_costs_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let o = compare(&out, "maniskill/pick-cube-v1", "scripted", &[]);
    let msg = text(&o);
    assert!(o.status.success(), "{msg}");
    let task = out.join("maniskill_pick-cube-v1");
    assert!(
        !task.join("sac").exists() && !task.join("ppo").exists(),
        "{msg}"
    );
    assert!(task.join("dagger/seed0/done.json").is_file(), "{msg}");
    let config = std::fs::read_to_string(task.join("dagger/seed0/config.toml")).unwrap();
    assert!(config.contains("teacher = \"scripted\""), "{config}");
    assert!(
        config.contains("control_mode = \"pd_ee_delta_pose\""),
        "{config}"
    );
    let report = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(
        report.contains("it costs 0 env steps and 0 s"),
        "scale note: {report}"
    );
    assert!(
        report.contains("scripted teacher: stage 1 costs 0 env steps, 0 s"),
        "cost table: {report}"
    );

    // A task whose script keeps phase memory is refused before anything starts.
    let out2 = tmp.path().join("cmp2");
    let o = compare(&out2, "maniskill/turn-faucet-v0", "scripted", &[]);
    let msg = text(&o);
    assert!(!o.status.success(), "{msg}");
    assert!(msg.contains("maniskill/turn-faucet-v0"), "{msg}");
    assert!(!out2.join("maniskill_turn-faucet-v0").exists(), "{msg}");
}
