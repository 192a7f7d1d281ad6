//! `s2v eval --pixels --video-size N`: the episode video is drawn at the chosen size for state
//! and visual policies alike, one frame per agent step, and an impossible request is an error.

use std::path::Path;
use std::process::{Command, Output};

use image::AnimationDecoder;

const TASK: &str = "dmc/cartpole-balance";

fn s2v() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_s2v"));
    c.env("OMP_WAIT_POLICY", "PASSIVE");
    c
}

fn run(c: &mut Command) -> Output {
    c.output().unwrap()
}

fn ok(c: &mut Command) -> Output {
    let out = run(c);
    assert!(
        out.status.success(),
        "{c:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn train(kind: &str, out: &Path, extra: &[&str]) {
    let mut c = s2v();
    c.args(["train", kind, "--task", TASK, "--out"]).arg(out);
    for s in [
        "run.total_env_steps=160",
        "run.threads=1",
        "run.env_threads=1",
        "run.progress=false",
        "run.checkpoint_every=0",
        "env.num_envs=1",
        "eval.every=0",
        "eval.episodes=1",
    ]
    .iter()
    .chain(extra)
    {
        c.arg("--set").arg(s);
    }
    ok(&mut c);
}

/// (frames, width, height) of an animated GIF.
fn gif_shape(path: &Path) -> (usize, u32, u32) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    let (w, h) = frames[0].buffer().dimensions();
    (frames.len(), w, h)
}

#[test]
fn videos_are_drawn_at_the_requested_size_for_state_and_visual_policies() {
    let tmp = tempfile::tempdir().unwrap();
    let teacher = tmp.path().join("teacher");
    train(
        "sac",
        &teacher,
        &[
            "env.action_repeat=8",
            "network.actor.hidden=[8]",
            "network.critic.hidden=[8]",
            "sac.learning_starts=80",
            "sac.batch_size=8",
        ],
    );
    let video = tmp.path().join("teacher-video");
    let mut c = s2v();
    c.args(["eval", "--episodes", "1", "--pixels", "--video-size", "48"])
        .arg("--checkpoint")
        .arg(&teacher)
        .arg("--out")
        .arg(&video);
    ok(&mut c);
    // cartpole: 1000 control steps at action repeat 8 = 125 actions, plus the first frame.
    assert_eq!(gif_shape(&video.join("episode.gif")), (126, 48, 48));

    let student = tmp.path().join("student");
    let mut c = s2v();
    c.args(["train", "dagger", "--task", TASK, "--teacher"])
        .arg(&teacher)
        .arg("--out")
        .arg(&student);
    for s in [
        "run.total_env_steps=128",
        "run.threads=1",
        "run.env_threads=1",
        "run.progress=false",
        "run.checkpoint_every=0",
        "env.num_envs=1",
        "env.pixels.width=16",
        "env.pixels.height=16",
        "env.pixels.frame_stack=2",
        "student.encoder=\"tiny\"",
        "student.head.hidden=[8]",
        "dagger.n_collect=64",
        "dagger.batch_size=8",
        "dagger.learning_starts=64",
        "dagger.buffer_size=500",
        "eval.every=0",
        "eval.episodes=1",
    ] {
        c.arg("--set").arg(s);
    }
    ok(&mut c);
    let own = tmp.path().join("student-own");
    let mut c = s2v();
    c.args(["eval", "--episodes", "1", "--pixels", "--checkpoint"])
        .arg(&student)
        .arg("--out")
        .arg(&own);
    ok(&mut c);
    assert_eq!(
        gif_shape(&own.join("episode.gif")),
        (126, 16, 16),
        "without --video-size the student's own input size"
    );
    let big = tmp.path().join("student-big");
    let mut c = s2v();
    c.args(["eval", "--episodes", "1", "--pixels", "--video-size", "40"])
        .arg("--checkpoint")
        .arg(&student)
        .arg("--out")
        .arg(&big);
    ok(&mut c);
    assert_eq!(gif_shape(&big.join("episode.gif")), (126, 40, 40));

    // An impossible size and an MP4 without an encoder are errors that say why.
    let mut c = s2v();
    c.args(["eval", "--pixels", "--video-size", "3", "--checkpoint"])
        .arg(&teacher)
        .arg("--out")
        .arg(tmp.path().join("tiny"));
    let o = run(&mut c);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--video-size 3"));
    let mp4 = tmp.path().join("mp4");
    let mut c = s2v();
    c.args([
        "eval",
        "--episodes",
        "1",
        "--pixels",
        "--video-format",
        "mp4",
    ])
    .arg("--checkpoint")
    .arg(&teacher)
    .arg("--out")
    .arg(&mp4);
    let o = run(&mut c);
    let has_ffmpeg = Command::new("ffmpeg").arg("-version").output().is_ok();
    if has_ffmpeg {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(std::fs::metadata(mp4.join("episode.mp4")).unwrap().len() > 0);
    } else {
        assert!(!o.status.success(), "no ffmpeg here: MP4 must be refused");
        assert!(String::from_utf8_lossy(&o.stderr).contains("apt install ffmpeg"));
    }
}
