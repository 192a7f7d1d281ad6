//! The run loop seen from the command line, with real processes: SIGTERM checkpoints and exits
//! with the conventional code and a resume line; a SIGKILLed DAgger and AAC resume from their
//! last checkpoint and finish with each DAgger round logged once; loading a checkpoint of the
//! wrong kind says what it is.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use s2v_learn::record::{read_metrics, MetricsRow};

const TASK: &str = "dmc/cartpole-balance";

fn s2v() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_s2v"));
    c.env("OMP_WAIT_POLICY", "PASSIVE");
    c
}

/// A tiny SAC teacher config as `--set`s.
fn tiny_sac(total: u64) -> Vec<String> {
    [
        format!("run.total_env_steps={total}"),
        "run.threads=1".into(),
        "run.env_threads=1".into(),
        "run.progress=false".into(),
        "run.log_every=80".into(),
        "run.checkpoint_every=320".into(),
        "env.num_envs=2".into(),
        "env.action_repeat=4".into(),
        "network.actor.hidden=[16]".into(),
        "network.critic.hidden=[16]".into(),
        "sac.batch_size=16".into(),
        "sac.learning_starts=80".into(),
        "sac.training_freq=8".into(),
        "eval.every=0".into(),
        "eval.episodes=1".into(),
    ]
    .to_vec()
}

/// A tiny visual config (DAgger or AAC) as `--set`s.
fn tiny_visual(total: u64, ckpt_every: u64) -> Vec<String> {
    [
        format!("run.total_env_steps={total}"),
        "run.threads=1".into(),
        "run.env_threads=1".into(),
        "run.progress=false".into(),
        "run.log_every=64".into(),
        format!("run.checkpoint_every={ckpt_every}"),
        "env.num_envs=2".into(),
        "env.pixels.width=16".into(),
        "env.pixels.height=16".into(),
        "env.pixels.frame_stack=1".into(),
        "eval.every=0".into(),
        "eval.episodes=1".into(),
    ]
    .to_vec()
}

fn with_sets(c: &mut Command, sets: &[String]) {
    for s in sets {
        c.arg("--set").arg(s);
    }
}

fn run_ok(c: &mut Command) -> Output {
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{:?} failed: {}\n{}",
        c,
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    out
}

fn rows(dir: &Path) -> Vec<MetricsRow> {
    read_metrics(dir).unwrap().0
}

fn wait_for(what: &str, timeout: Duration, mut ok: impl FnMut() -> bool) {
    let t = Instant::now();
    while !ok() {
        assert!(t.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn kill(child: &Child, sig: i32) {
    // SAFETY: sending a signal to our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

fn train_teacher(dir: &Path) -> PathBuf {
    let out = dir.join("teacher");
    let mut c = s2v();
    c.args(["train", "sac", "--task", TASK, "--out"]).arg(&out);
    with_sets(&mut c, &tiny_sac(320));
    run_ok(&mut c);
    out
}

#[test]
fn sigterm_checkpoints_exits_143_and_the_resumed_run_finishes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sac");
    let mut c = s2v();
    c.args(["train", "sac", "--task", TASK, "--out"]).arg(&out);
    // A budget far beyond the test: only the signal ends it.
    let mut sets = tiny_sac(10_000_000);
    sets.push("run.checkpoint_every=1000000".into());
    with_sets(&mut c, &sets);
    let child = c
        .stderr(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for("training rows", Duration::from_secs(60), || {
        out.join("metrics.jsonl").is_file() && rows(&out).len() >= 3
    });
    kill(&child, libc::SIGTERM);
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(143), "{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.starts_with("interrupted at "))
        .unwrap_or_else(|| panic!("no interruption line in {stderr}"));
    assert!(
        line.contains(&format!("s2v train sac --resume {}", out.display())),
        "{line}"
    );
    // The checkpoint is at the step the message names, and so is the last metrics row.
    let steps: u64 = line
        .trim_start_matches("interrupted at ")
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let side = s2v_learn::checkpoint::read_sidecar(&out.join("checkpoints/latest.json")).unwrap();
    assert_eq!(side.env_steps, steps);
    let before = rows(&out);
    assert_eq!(before.last().unwrap().env_steps, steps);

    // Resume with a wall-clock budget two seconds past the stop (a recorded extension): it
    // finishes with a final evaluation, keeping every row up to the stop exactly as written.
    let wall = before.last().unwrap().wall_s + 2.0;
    let mut c = s2v();
    c.args(["train", "sac", "--resume"]).arg(&out);
    c.args(["--set", &format!("run.max_wall_s={wall}")]);
    run_ok(&mut c);
    let after = rows(&out);
    assert_eq!(&after[..before.len()], &before[..]);
    assert!(after.last().unwrap().env_steps > steps);
    assert!(
        after.last().unwrap().eval_return.is_some(),
        "final evaluation"
    );
    let meta = s2v_learn::record::RunMeta::read(&out).unwrap();
    assert_eq!(meta.max_wall_s, wall, "the extension is recorded");

    // Resume refuses flags that would change the run.
    let out2 = s2v()
        .args(["train", "sac", "--resume"])
        .arg(&out)
        .args(["--set", "sac.gamma=0.5"])
        .output()
        .unwrap();
    assert!(!out2.status.success());
    assert!(String::from_utf8_lossy(&out2.stderr).contains("sac.gamma"));
}

/// SIGKILLs `c` once its run has a checkpoint and at least one row after it.
fn kill_after_checkpoint(c: &mut Command, out: &Path) -> u64 {
    let mut child = c
        .stderr(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let latest = out.join("checkpoints/latest.json");
    let mut ckpt_steps = 0;
    wait_for(
        "a checkpoint and a row after it",
        Duration::from_secs(120),
        || {
            if let Ok(side) = s2v_learn::checkpoint::read_sidecar(&latest) {
                ckpt_steps = side.env_steps;
                return rows(out).last().is_some_and(|r| r.env_steps > ckpt_steps);
            }
            false
        },
    );
    kill(&child, libc::SIGKILL);
    child.wait().unwrap();
    ckpt_steps
}

#[test]
fn dagger_aac_and_drqv2_resume_after_a_kill_and_finish_with_each_round_once() {
    let tmp = tempfile::tempdir().unwrap();
    let teacher = train_teacher(tmp.path());

    let dagger = tmp.path().join("dagger");
    let mut sets = tiny_visual(4_000, 256);
    sets.extend([
        "student.encoder=\"tiny\"".to_string(),
        "student.head.hidden=[16]".into(),
        "dagger.n_collect=32".into(),
        "dagger.batch_size=16".into(),
        "dagger.learning_starts=32".into(),
        "dagger.buffer_size=2000".into(),
    ]);
    let cmd = |resume: bool| {
        let mut c = s2v();
        if resume {
            c.args(["train", "dagger", "--resume"]).arg(&dagger);
        } else {
            c.args(["train", "dagger", "--task", TASK, "--teacher"])
                .arg(&teacher)
                .arg("--out")
                .arg(&dagger);
            with_sets(&mut c, &sets);
        }
        c
    };
    let at = kill_after_checkpoint(&mut cmd(false), &dagger);
    assert!(at > 0 && at < 4_000);
    // No --teacher on resume: the run records its own.
    run_ok(&mut cmd(true));
    let r = rows(&dagger);
    assert_eq!(r.last().unwrap().env_steps, 4_000);
    let steps: Vec<u64> = r.iter().map(|r| r.env_steps).collect();
    assert!(
        steps.windows(2).all(|w| w[0] < w[1]),
        "rows repeat: {steps:?}"
    );
    let rounds: Vec<u64> = std::fs::read_to_string(dagger.join("rounds.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["round"]
                .as_u64()
                .unwrap()
        })
        .collect();
    let expected: Vec<u64> = (rounds[0]..rounds[0] + rounds.len() as u64).collect();
    assert_eq!(rounds, expected, "each round once, in order");
    // A different teacher is refused on resume.
    let other = tmp.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    let err = s2v()
        .args(["train", "dagger", "--resume"])
        .arg(&dagger)
        .arg("--teacher")
        .arg(dagger.join("checkpoints"))
        .output()
        .unwrap();
    assert!(!err.status.success());

    let aac = tmp.path().join("aac");
    let mut sets = tiny_visual(2_000, 256);
    sets.extend([
        "actor.encoder=\"tiny\"".to_string(),
        "actor.head.hidden=[16]".into(),
        "critic.hidden=[16]".into(),
        "sac.batch_size=16".into(),
        "sac.learning_starts=64".into(),
        "sac.training_freq=16".into(),
        "sac.buffer_size=2000".into(),
    ]);
    let mut c = s2v();
    c.args(["train", "aac", "--task", TASK, "--out"]).arg(&aac);
    with_sets(&mut c, &sets);
    kill_after_checkpoint(&mut c, &aac);
    run_ok(s2v().args(["train", "aac", "--resume"]).arg(&aac));
    let r = rows(&aac);
    assert_eq!(r.last().unwrap().env_steps, 2_000);
    assert!(r.windows(2).all(|w| w[0].env_steps < w[1].env_steps));

    // DrQ-v2 the same way: killed after a checkpoint, resumed, finished once.
    let drq = tmp.path().join("drqv2");
    let mut sets = tiny_visual(2_000, 256);
    sets.extend([
        "actor.encoder=\"tiny\"".to_string(),
        "actor.trunk=8".into(),
        "actor.head.hidden=[16]".into(),
        "critic_features=8".into(),
        "critic.hidden=[16]".into(),
        "drq.batch_size=16".into(),
        "drq.learning_starts=64".into(),
        "drq.training_freq=16".into(),
        "drq.buffer_size=2000".into(),
    ]);
    let mut c = s2v();
    c.args(["train", "drqv2", "--task", TASK, "--out"])
        .arg(&drq);
    with_sets(&mut c, &sets);
    kill_after_checkpoint(&mut c, &drq);
    run_ok(s2v().args(["train", "drqv2", "--resume"]).arg(&drq));
    let r = rows(&drq);
    assert_eq!(r.last().unwrap().env_steps, 2_000);
    assert!(r.windows(2).all(|w| w[0].env_steps < w[1].env_steps));
    assert!(r.last().unwrap().explore_std.is_some());
    let pre_tanh = r
        .last()
        .unwrap()
        .actor_pre_tanh
        .expect("the saturation gauge is logged");
    assert!(pre_tanh.is_finite() && pre_tanh >= 0.0, "{pre_tanh}");
}

#[test]
fn a_checkpoint_of_the_wrong_kind_says_what_it_is() {
    let tmp = tempfile::tempdir().unwrap();
    let teacher = train_teacher(tmp.path());
    // A state teacher resumed as AAC, or used as a visual policy where a teacher is wanted.
    let out = s2v()
        .args(["train", "aac", "--resume"])
        .arg(&teacher)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("that is a sac run"), "{err}");
    let tiny = tmp.path().join("aac");
    let mut c = s2v();
    c.args(["train", "aac", "--task", TASK, "--out"]).arg(&tiny);
    let mut sets = tiny_visual(128, 0);
    sets.extend([
        "actor.encoder=\"tiny\"".to_string(),
        "actor.head.hidden=[8]".into(),
        "critic.hidden=[8]".into(),
        "sac.learning_starts=1000".into(),
        "sac.buffer_size=500".into(),
    ]);
    with_sets(&mut c, &sets);
    run_ok(&mut c);
    let student = tmp.path().join("student");
    let out = s2v()
        .args(["train", "dagger", "--task", TASK, "--teacher"])
        .arg(&tiny)
        .arg("--out")
        .arg(&student)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("is an AAC actor (visual policy), not a state teacher (SAC or PPO)"),
        "{err}"
    );
    assert!(
        !student.exists(),
        "a refused run leaves no directory behind"
    );
}

#[test]
fn a_ppo_run_is_a_teacher_dagger_accepts() {
    let tmp = tempfile::tempdir().unwrap();
    let teacher = tmp.path().join("ppo");
    let mut c = s2v();
    c.args(["train", "ppo", "--task", TASK, "--out"])
        .arg(&teacher);
    with_sets(
        &mut c,
        &[
            "run.checkpoint_every=0".into(),
            "run.total_env_steps=1024".into(),
            "run.threads=1".into(),
            "run.progress=false".into(),
            "ppo.num_envs=4".into(),
            "ppo.rollout_steps=16".into(),
            "ppo.num_minibatches=4".into(),
            "ppo.network.actor.hidden=[16]".into(),
            "ppo.network.critic.hidden=[16]".into(),
            "eval.episodes=1".into(),
        ],
    );
    run_ok(&mut c);
    let side =
        s2v_learn::checkpoint::read_sidecar(&teacher.join("checkpoints/latest.json")).unwrap();
    assert_eq!(side.kind, s2v_learn::checkpoint::CheckpointKind::PpoTeacher);
    let r = rows(&teacher);
    assert!(r.last().unwrap().policy_loss.is_some_and(f64::is_finite));
    // `s2v eval` and DAgger take it as a state teacher (normalisation applied when it acts).
    let out = run_ok(
        s2v()
            .args(["eval", "--episodes", "1", "--checkpoint"])
            .arg(&teacher),
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("mean_return"));
    let student = tmp.path().join("student");
    let mut sets = tiny_visual(256, 0);
    sets.extend([
        "student.encoder=\"tiny\"".to_string(),
        "student.head.hidden=[8]".into(),
        "dagger.n_collect=64".into(),
        "dagger.batch_size=16".into(),
        "dagger.learning_starts=64".into(),
        "dagger.buffer_size=500".into(),
    ]);
    let mut c = s2v();
    c.args(["train", "dagger", "--task", TASK, "--teacher"])
        .arg(&teacher)
        .arg("--out")
        .arg(&student);
    with_sets(&mut c, &sets);
    run_ok(&mut c);
    let meta = s2v_learn::record::RunMeta::read(&student).unwrap();
    let t = meta.teacher.unwrap();
    assert_eq!(t.method, Some(s2v_learn::record::Method::Ppo));
    assert_eq!(t.env_steps, r.last().unwrap().env_steps);
}

#[test]
fn cuda_that_is_not_usable_is_an_error_not_a_cpu_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cuda");
    let mut c = s2v();
    c.args(["train", "sac", "--task", TASK, "--out"]).arg(&out);
    let mut sets = tiny_sac(160);
    sets.push("run.device=cuda".into());
    with_sets(&mut c, &sets);
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    // This test machine has no usable CUDA (no GPU, no CUDA libraries); where one is usable
    // the run must say so in its meta.json instead.
    if o.status.success() {
        let meta = s2v_learn::record::RunMeta::read(&out).unwrap();
        assert!(
            meta.runtime["device"].as_str().unwrap().starts_with("cuda"),
            "{err}"
        );
        return;
    }
    assert!(err.contains("CUDA is not usable here"), "{err}");
    assert!(err.contains("run.device=cpu"), "names the way out: {err}");
    assert!(
        err.contains("S2V_CUDA=1 make setup"),
        "says how to install CUDA: {err}"
    );
    assert!(
        !out.exists(),
        "no run directory for a run that cannot start"
    );
    // `auto` is the documented choice that may take the CPU: it runs and records it.
    let auto = tmp.path().join("auto");
    let mut c = s2v();
    c.args(["train", "sac", "--task", TASK, "--out"]).arg(&auto);
    let mut sets = tiny_sac(160);
    sets.push("run.device=auto".into());
    with_sets(&mut c, &sets);
    run_ok(&mut c);
    let meta = s2v_learn::record::RunMeta::read(&auto).unwrap();
    assert_eq!(meta.runtime["device"], "cpu");
    assert_eq!(meta.runtime["requested"], "auto");
}

#[test]
fn final_points_add_evaluations_in_the_asymptotic_window_and_leave_training_alone() {
    // 2048 env steps, 8 per loop step, evaluation only at the end unless final points are on:
    // then also at 2048 − round(0.03 × 2048 × k/3) for k = 2, 1 (2007 and 2028), taken at
    // the first loop steps past them (2008, 2032). Separate processes: libtorch's RNG is
    // process-wide, so in-process runs beside other tests would not be comparable.
    let tmp = tempfile::tempdir().unwrap();
    let run = |final_points: u32| {
        let out = tmp.path().join(format!("fp{final_points}"));
        let mut c = s2v();
        c.args(["train", "sac", "--task", TASK, "--seed", "3", "--out"])
            .arg(&out);
        with_sets(&mut c, &tiny_sac(2048));
        with_sets(&mut c, &[format!("eval.final_points={final_points}")]);
        run_ok(&mut c);
        rows(&out)
    };
    let (plain, dense) = (run(0), run(3));
    let eval_steps = |rows: &[MetricsRow]| -> Vec<u64> {
        rows.iter()
            .filter(|r| r.eval_return.is_some())
            .map(|r| r.env_steps)
            .collect()
    };
    assert_eq!(eval_steps(&plain), [2048]);
    assert_eq!(eval_steps(&dense), [2008, 2032, 2048]);
    // The extra evaluations change no training row and not the final evaluation.
    let training = |rows: &[MetricsRow]| -> Vec<(u64, u64, Option<f64>, Option<f64>)> {
        rows.iter()
            .filter(|r| r.eval_return.is_none() || r.env_steps == 2048)
            .map(|r| (r.env_steps, r.updates, r.critic_loss, r.actor_loss))
            .collect()
    };
    assert_eq!(training(&plain), training(&dense));
    assert_eq!(
        plain.last().unwrap().eval_return,
        dense.last().unwrap().eval_return
    );
}

#[test]
fn background_evaluation_writes_the_metrics_of_evaluation_in_line() {
    // `eval.background` evaluates a copy of the policy on its own thread while training goes
    // on: every row, its evaluations included, must be those of the run that evaluates in
    // line, timings aside, for a state policy and a visual one (and in env-step order).
    let tmp = tempfile::tempdir().unwrap();
    let untimed = |rows: Vec<MetricsRow>| -> Vec<serde_json::Value> {
        rows.into_iter()
            .map(|r| {
                let mut v = serde_json::to_value(r).unwrap();
                let obj = v.as_object_mut().unwrap();
                obj.retain(|k, _| !k.starts_with("time_") && !k.ends_with("wall_s"));
                v
            })
            .collect()
    };
    let run = |method: &str, sets: &[String], background: bool| {
        let out = tmp.path().join(format!("{method}-{background}"));
        let mut c = s2v();
        c.args(["train", method, "--task", TASK, "--seed", "5", "--out"])
            .arg(&out);
        with_sets(&mut c, sets);
        with_sets(&mut c, &[format!("eval.background={background}")]);
        run_ok(&mut c);
        let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
        assert!(
            config.contains(&format!("background = {background}")),
            "{config}"
        );
        rows(&out)
    };
    let mut sac = tiny_sac(640);
    sac.extend(["eval.every=160".into(), "eval.episodes=2".into()]);
    let mut visual = tiny_visual(384, 192);
    visual.extend([
        "eval.every=96".to_string(),
        "env.pixels.preset=\"fast-noshadow\"".into(),
        "eval.episodes=2".into(),
        "actor.encoder=\"tiny\"".into(),
        "actor.head.hidden=[16]".into(),
        "critic.hidden=[16]".into(),
    ]);
    let mut aac = visual.clone();
    aac.extend([
        "sac.batch_size=16".to_string(),
        "sac.learning_starts=64".into(),
        "sac.buffer_size=2000".into(),
    ]);
    let mut drq = visual;
    drq.extend([
        "actor.trunk=8".to_string(),
        "critic_features=8".into(),
        "drq.batch_size=16".into(),
        "drq.learning_starts=64".into(),
        "drq.buffer_size=2000".into(),
    ]);
    for (method, sets) in [("sac", &sac), ("aac", &aac), ("drqv2", &drq)] {
        let (inline, background) = (run(method, sets, false), run(method, sets, true));
        let evals = background
            .iter()
            .filter(|r| r.eval_return.is_some())
            .count();
        assert!(evals >= 4, "{method}: {evals} evaluations");
        let steps: Vec<u64> = background.iter().map(|r| r.env_steps).collect();
        assert!(steps.windows(2).all(|w| w[0] < w[1]), "{method}: {steps:?}");
        assert_eq!(untimed(inline), untimed(background), "{method}");
    }
}
