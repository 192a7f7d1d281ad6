//! The built binary: task aliases work end to end, user errors are one message, MuJoCo writes
//! no log file into the working directory, and a closed pipe ends `s2v envs` quietly.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

fn s2v() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_s2v"));
    cmd.env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE");
    cmd
}

#[test]
fn train_sac_with_an_alias_records_the_canonical_id() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("run");
    let out = s2v()
        .current_dir(tmp.path())
        .args(["train", "sac", "--task", "adroit/hammer"])
        .args([
            "--set",
            "run.total_env_steps=50",
            "--set",
            "sac.learning_starts=0",
        ])
        .args([
            "--set",
            "sac.buffer_size=1000",
            "--set",
            "sac.batch_size=16",
        ])
        .args(["--set", "env.num_envs=1", "--set", "eval.episodes=1"])
        .args(["--set", "run.progress=false"])
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "train failed: {stderr}");
    let config = std::fs::read_to_string(out_dir.join("config.toml")).unwrap();
    assert!(
        config
            .lines()
            .any(|l| l.trim() == r#"task = "adroit/hammer-v1""#),
        "config.toml:\n{config}"
    );
    assert!(
        !tmp.path().join("MUJOCO_LOG.TXT").exists(),
        "MuJoCo wrote its log into the working directory"
    );
}

#[test]
fn an_unknown_task_is_one_error_line_with_a_suggestion_and_exit_1() {
    let tmp = tempfile::tempdir().unwrap();
    let out = s2v()
        .args(["train", "sac", "--task", "adroit/hamer", "--out"])
        .arg(tmp.path().join("run"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.starts_with("error: unknown task 'adroit/hamer'"),
        "{stderr}"
    );
    assert!(
        stderr.contains("did you mean 'adroit/hammer-v1'?"),
        "{stderr}"
    );
    assert!(!stderr.contains("backtrace"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
}

#[test]
fn envs_writes_no_mujoco_log_and_stops_quietly_when_the_pipe_closes() {
    let tmp = tempfile::tempdir().unwrap();
    let mut child = s2v()
        .current_dir(tmp.path())
        .arg("envs")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let header = lines.next().unwrap().unwrap();
    assert!(header.starts_with("task"), "{header}");
    let first = lines.next().unwrap().unwrap();
    assert!(first.starts_with("dmc/"), "{first}");
    drop(lines); // `| head -n 2`: the reader goes away while s2v still has tasks to print.
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    assert!(!stderr.contains("Broken pipe"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!stderr.contains("error"), "{stderr}");

    // The full listing compiles every model, warnings included (Adroit's `settotalmass`).
    let out = s2v().current_dir(tmp.path()).arg("envs").output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("adroit/hammer-v1"), "{stdout}");
    assert!(stdout.contains("(alias adroit/hammer)"), "{stdout}");
    let written: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(
        written.is_empty(),
        "files written into the working directory: {written:?}"
    );
}
