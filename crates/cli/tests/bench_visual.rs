//! `s2v bench visual --python`: a real PyTorch run (the tools/setup.sh venv) of the tiny
//! encoder's update, in PyTorch's default layout and in channels-last, beside s2v's prints a
//! ratio line for each; a Python that cannot run is an error,
//! not a skipped comparison. No timing is asserted, only that both sides measured something.

use std::path::PathBuf;
use std::process::Command;

fn s2v() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_s2v"));
    cmd.env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE")
        .args(["bench", "visual", "--encoders", "tiny", "--steps", "0"])
        .args(["--updates", "1", "--repeats", "2", "--threads", "1"]);
    cmd
}

/// The venv tools/setup.sh builds from crates/py/requirements-test.txt (torch among them).
fn venv_python() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.deps/pyvenv-py/bin/python")
}

/// The numbers after `label` in `line`: median, then the range's two ends.
fn figures_after(line: &str, label: &str) -> Vec<f64> {
    let rest = &line[line
        .find(label)
        .unwrap_or_else(|| panic!("no '{label}' in {line}"))
        + label.len()..];
    rest.split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter(|s| !s.is_empty())
        .take(3)
        .map(|s| s.parse().unwrap_or_else(|_| panic!("'{s}' in {line}")))
        .collect()
}

#[test]
fn tiny_encoder_against_pytorch_prints_both_rates_and_their_ratio() {
    let python = venv_python();
    if !python.is_file() {
        println!(
            "SKIPPED: no PyTorch venv at {} (tools/setup.sh makes it)",
            python.display()
        );
        return;
    }
    let out = s2v().arg("--python").arg(&python).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let line = stdout
        .lines()
        .find(|l| l.contains("1 thread(s):"))
        .unwrap_or_else(|| panic!("no 1-thread line in:\n{stdout}"));
    let (rates, ratios) = line.split_once("(per pair)").expect("a per-pair ratio");
    let ours = figures_after(rates, "s2v ");
    for layout in ["NCHW ", "channels-last "] {
        let theirs = figures_after(rates, &format!("PyTorch {layout}"));
        let ratio = figures_after(ratios, layout);
        for v in [&ours, &theirs, &ratio] {
            assert_eq!(v.len(), 3, "{line}");
            assert!(v.iter().all(|x| x.is_finite() && *x > 0.0), "{line}");
            assert!(
                v[1] <= v[0] && v[0] <= v[2],
                "median outside its range: {line}"
            );
        }
        // The ratio is of the same runs: it lies within the ratios of the ranges' ends.
        assert!(
            ratio[0] >= ours[1] / theirs[2] * 0.999 && ratio[0] <= ours[2] / theirs[1] * 1.001,
            "{layout}: {line}"
        );
    }
    assert!(stdout.contains("PyTorch: glibc's malloc"), "{stdout}");
}

#[test]
fn a_python_that_cannot_run_is_an_error() {
    let out = s2v()
        .args(["--python", "/nonexistent/bin/python"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("could not run /nonexistent/bin/python"),
        "{stderr}"
    );
    // A Python without the script's needs (here: one that fails at once) is an error too.
    let out = s2v().args(["--python", "/bin/false"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("exited"), "{stderr}");
}

#[test]
fn an_unknown_encoder_or_malloc_mode_is_refused_by_name() {
    let out = s2v().args(["--encoders", "tiny,huge"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("unknown encoder 'huge'"), "{stderr}");
    let out = s2v().env("S2V_MALLOC", "jemalloc").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("S2V_MALLOC=jemalloc"), "{stderr}");
}
