//! The event files `TbWriter` writes are read back by the real `tensorboard` package (pinned in
//! `tools/setup.sh`, run through `tools/tb_readback.py`), values, steps and wall times intact.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use s2v_learn::tensorboard::TbWriter;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `{tag: [(step, wall_time, value)]}` as TensorBoard reads `dir`.
fn read_back(dir: &Path) -> BTreeMap<String, Vec<(u64, f64, f64)>> {
    let root = repo_root();
    let python = root.join(".deps/pyvenv/bin/python");
    assert!(
        python.is_file(),
        "{} is missing: run `make setup` (it creates the venv with the pinned tensorboard)",
        python.display()
    );
    let out = Command::new(&python)
        .arg(root.join("tools/tb_readback.py"))
        .arg(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "tb_readback.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}", String::from_utf8_lossy(&out.stdout));
    })
}

fn scalars(pairs: &[(&str, f64)]) -> Vec<(String, f64)> {
    pairs.iter().map(|&(t, v)| (t.to_string(), v)).collect()
}

#[test]
fn tensorboard_reads_back_every_scalar() {
    let dir = tempfile::tempdir().unwrap();
    let mut tb = TbWriter::create(dir.path()).unwrap();
    assert!(tb.path().starts_with(dir.path()));
    let t0 = 1.7e9;
    for (i, step) in [0u64, 64, 128, 5_000_000_000].into_iter().enumerate() {
        let i = i as f64;
        tb.add_scalars(
            step,
            t0 + i * 0.25,
            &scalars(&[
                ("train/return", 10.5 * i - 3.0),
                ("loss/critic", 0.125 / (i + 1.0)),
            ]),
        )
        .unwrap();
    }
    // An event with fewer tags, and a tag only it has.
    tb.add_scalars(6_000_000_000, t0 + 9.0, &scalars(&[("eval/success", 0.75)]))
        .unwrap();
    let got = read_back(dir.path());
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        ["eval/success", "loss/critic", "train/return"]
    );
    let ret = &got["train/return"];
    assert_eq!(
        ret.iter().map(|r| r.0).collect::<Vec<_>>(),
        [0, 64, 128, 5_000_000_000]
    );
    for (i, &(_, wall, value)) in ret.iter().enumerate() {
        let i = i as f64;
        assert!((wall - (t0 + i * 0.25)).abs() < 1e-6, "wall time {wall}");
        assert_eq!(value, 10.5 * i - 3.0);
    }
    for (i, &(_, _, value)) in got["loss/critic"].iter().enumerate() {
        let want = 0.125 / (i as f64 + 1.0);
        // Scalars are stored as 32-bit floats.
        assert!((value - want).abs() <= want * 1e-7, "{value} vs {want}");
    }
    assert_eq!(got["eval/success"], [(6_000_000_000, t0 + 9.0, 0.75)]);
}

#[test]
fn a_resumed_run_adds_a_second_file_that_tensorboard_reads_too() {
    let dir = tempfile::tempdir().unwrap();
    let mut first = TbWriter::create(dir.path()).unwrap();
    first
        .add_scalars(100, 1.0e9, &scalars(&[("train/return", 1.0)]))
        .unwrap();
    let mut second = TbWriter::create(dir.path()).unwrap();
    assert_ne!(first.path(), second.path());
    second
        .add_scalars(200, 1.0e9 + 5.0, &scalars(&[("train/return", 2.0)]))
        .unwrap();
    let got = read_back(dir.path());
    let steps: Vec<(u64, f64)> = got["train/return"].iter().map(|r| (r.0, r.2)).collect();
    assert_eq!(steps, [(100, 1.0), (200, 2.0)]);
}

#[test]
fn a_corrupted_checksum_is_caught_by_tensorboard() {
    let dir = tempfile::tempdir().unwrap();
    let mut tb = TbWriter::create(dir.path()).unwrap();
    for step in [1, 2, 3] {
        tb.add_scalars(step, 1.0e9, &scalars(&[("x", step as f64)]))
            .unwrap();
    }
    let path = tb.path().to_path_buf();
    drop(tb);
    assert_eq!(read_back(dir.path())["x"].len(), 3);
    // Flip a bit in the last record's payload checksum: the reader stops before that event.
    let mut bytes = std::fs::read(&path).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&path, bytes).unwrap();
    let steps: Vec<u64> = read_back(dir.path())["x"].iter().map(|r| r.0).collect();
    assert_eq!(steps, [1, 2]);
}

#[path = "common/mod.rs"]
mod common;

#[test]
fn a_training_run_writes_events_tensorboard_reads() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = common::tiny_config("dmc/cartpole-balance");
    cfg.run.total_env_steps = 400;
    cfg.run.log_every = 100;
    cfg.run.checkpoint_every = 0;
    cfg.eval.every = 200;
    cfg.eval.episodes = 1;
    cfg.sac.learning_starts = 100;
    let out = dir.path().join("run");
    s2v_learn::algos::sac::train(s2v_learn::run_loop::RunOptions::new(cfg, &out)).unwrap();
    let events = read_back(&out);
    let eval = &events["eval/return"];
    assert_eq!(
        eval.iter().map(|e| e.0).collect::<Vec<_>>(),
        vec![200, 400],
        "{events:?}"
    );
    let (rows, _) = s2v_learn::record::read_metrics(&out).unwrap();
    let last = rows.last().unwrap();
    assert!((eval[1].2 - last.eval_return.unwrap()).abs() < 1e-3);
    assert!(events.contains_key("loss/critic_loss"));
}
