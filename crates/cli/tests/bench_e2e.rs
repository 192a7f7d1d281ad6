//! `s2v bench e2e`: real `s2v train` runs of a configuration by this binary and by a
//! reference binary, interleaved. Against itself the two sides' results are the same (the
//! runs are deterministic); with `--against-set` changing the reference's learning rate they
//! differ, so the comparison can fail. No timing is asserted, only that both sides measured something.

use std::path::Path;
use std::process::Command;

fn bench(against: &Path, work: &Path, extra: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_s2v"))
        .env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE")
        .args([
            "bench",
            "e2e",
            "--configs",
            "demo-aac",
            "--env-steps",
            "2100",
        ])
        .args(["--repeats", "1", "--against"])
        .arg(against)
        .arg("--work")
        .arg(work)
        .args(extra)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "bench e2e failed:\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// The env steps/s median of the line starting with `label`.
fn rate(text: &str, label: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with(label))
        .unwrap_or_else(|| panic!("no '{label}' line in\n{text}"));
    line.split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no rate in '{line}'"))
}

#[test]
fn bench_e2e_measures_both_binaries_and_compares_their_results() {
    let dir = tempfile::tempdir().unwrap();
    let this = Path::new(env!("CARGO_BIN_EXE_s2v"));
    let same = bench(this, &dir.path().join("same"), &[]);
    assert!(
        rate(&same, "this") > 0.0 && rate(&same, "against") > 0.0,
        "{same}"
    );
    assert!(same.contains("this / against (per pair)"), "{same}");
    assert!(same.contains("timings aside): the same"), "{same}");
    assert!(same.contains("render ") && same.contains("eval "), "{same}");

    // A reference whose numerics differ: the same binary with another learning rate.
    let differ = bench(
        this,
        &dir.path().join("differ"),
        &["--against-set", "sac.lr_critic=0.003"],
    );
    assert!(
        differ.contains("against runs also get --set sac.lr_critic=0.003"),
        "{differ}"
    );
    assert!(differ.contains("timings aside): differ"), "{differ}");
}

#[test]
fn bench_e2e_refuses_a_missing_reference_naming_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_s2v"))
        .env_remove("RUST_BACKTRACE")
        .args(["bench", "e2e", "--against", "/nonexistent/s2v"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("--against /nonexistent/s2v"), "{err}");
}
