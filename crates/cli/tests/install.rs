//! The install is relocatable: `tools/install.sh` (`make install PREFIX=...`) makes a folder
//! whose binary finds MuJoCo, libtorch and the model files relative to itself, so it runs
//! after being moved, with the checkout's `.deps` hidden. And after `S2V_CUDA=1 make setup`,
//! every library `libtorch_cuda.so` needs resolves.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A SKIPPED line on the real stderr (not the test harness's captured output), so it shows in
/// `cargo test`'s output even though the test passes.
fn skipped(msg: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIPPED {msg}");
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn deps() -> PathBuf {
    repo().join(".deps").canonicalize().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Runs the installed binary with nothing of the checkout in its environment; as root, in a
/// private mount namespace where the checkout's `.deps` is an empty tmpfs.
fn run_installed(bin: &Path, args: &[&str]) -> (Output, bool) {
    let mut hidden = false;
    // SAFETY: getuid has no preconditions.
    let root = unsafe { libc::getuid() } == 0;
    let mut c = if root
        && Command::new("unshare")
            .args(["--mount", "--propagation", "private", "true"])
            .status()
            .is_ok_and(|s| s.success())
    {
        hidden = true;
        let mut c = Command::new("unshare");
        c.args(["--mount", "--propagation", "private", "sh", "-c"])
            .arg(r#"mount -t tmpfs tmpfs "$1" && shift && exec "$@""#)
            .arg("sh")
            .arg(deps())
            .arg(bin)
            .args(args);
        c
    } else {
        let mut c = Command::new(bin);
        c.args(args);
        c
    };
    for var in [
        "LD_LIBRARY_PATH",
        "S2V_DEPS_DIR",
        "S2V_ASSETS_DIR",
        "LIBTORCH",
        "MUJOCO_DYNAMIC_LINK_DIR",
    ] {
        c.env_remove(var);
    }
    c.env("OMP_WAIT_POLICY", "PASSIVE")
        .env("RUST_BACKTRACE", "0");
    (c.output().unwrap(), hidden)
}

#[test]
fn a_moved_install_runs_from_its_new_place_without_the_checkout_deps() {
    let tmp = tempfile::tempdir().unwrap();
    let first = tmp.path().join("first");
    let o = Command::new(repo().join("tools/install.sh"))
        .arg(&first)
        .env("S2V_BIN", env!("CARGO_BIN_EXE_s2v"))
        .env("S2V_INSTALL_LINK", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "install.sh: {}", text(&o));
    // A second install into the same place replaces it; a folder it did not make is refused.
    let o = Command::new(repo().join("tools/install.sh"))
        .arg(&first)
        .env("S2V_BIN", env!("CARGO_BIN_EXE_s2v"))
        .env("S2V_INSTALL_LINK", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "reinstall: {}", text(&o));
    let foreign = tmp.path().join("foreign");
    std::fs::create_dir_all(foreign.join("lib/s2v")).unwrap();
    let o = Command::new(repo().join("tools/install.sh"))
        .arg(&foreign)
        .env("S2V_BIN", env!("CARGO_BIN_EXE_s2v"))
        .output()
        .unwrap();
    assert!(!o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("not made by this script"), "{}", text(&o));

    // Moved somewhere else entirely.
    let moved = tmp.path().join("elsewhere/shared/s2v");
    std::fs::create_dir_all(moved.parent().unwrap()).unwrap();
    std::fs::rename(&first, &moved).unwrap();
    let bin = moved.join("bin/s2v");
    let ldd = Command::new("ldd").arg(&bin).output().unwrap();
    let libs = String::from_utf8_lossy(&ldd.stdout).into_owned();
    assert!(!libs.contains("not found"), "{libs}");
    for lib in ["libmujoco.so", "libtorch_cpu.so", "libc10.so"] {
        let line = libs
            .lines()
            .find(|l| l.contains(lib))
            .unwrap_or_else(|| panic!("{lib} not linked: {libs}"));
        assert!(
            line.contains(&moved.display().to_string()),
            "{lib} does not come from the install: {line}"
        );
    }
    let (o, hidden) = run_installed(&bin, &["envs"]);
    assert!(o.status.success(), "installed s2v envs: {}", text(&o));
    assert!(text(&o).contains("dmc/cartpole-balance"), "{}", text(&o));
    let out = tmp.path().join("rollout");
    let out_s = out.display().to_string();
    let (o, _) = run_installed(
        &bin,
        &[
            "rollout",
            "--task",
            "dmc/cartpole-balance",
            "--steps",
            "3",
            "--pixels",
            "--out",
            &out_s,
        ],
    );
    assert!(o.status.success(), "installed s2v rollout: {}", text(&o));
    assert!(out.join("trace.jsonl").is_file());
    if !hidden {
        skipped(
            "(in part) a_moved_install_runs: the checkout's .deps could not be hidden \
             (needs root and `unshare --mount`); checked through ldd and a clean environment only",
        );
    }
}

#[test]
fn cuda_libraries_all_resolve_after_s2v_cuda_setup_or_skipped() {
    let stamp = deps().join("stamps/torch_cuda");
    if !stamp.is_file() {
        skipped(&format!(
            "cuda_libraries_all_resolve: the CUDA libraries are not installed (no {}); \
             `S2V_CUDA=1 make setup` installs them",
            stamp.display()
        ));
        return;
    }
    let lib = deps().join("torch/lib/libtorch_cuda.so");
    let o = Command::new("ldd").arg(&lib).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let libs = String::from_utf8_lossy(&o.stdout);
    let missing: Vec<&str> = libs.lines().filter(|l| l.contains("not found")).collect();
    assert!(missing.is_empty(), "{} misses: {missing:#?}", lib.display());
    for needed in [
        "libcublas.so.13",
        "libcudnn.so.9",
        "libnccl.so.2",
        "libcusparse.so.12",
    ] {
        let line = libs.lines().find(|l| l.contains(needed)).unwrap();
        let path = line
            .split("=> ")
            .nth(1)
            .and_then(|r| r.split(" (").next())
            .map(|p| Path::new(p.trim()).canonicalize().unwrap())
            .unwrap_or_else(|| panic!("no path in: {line}"));
        assert!(
            path.starts_with(deps().join("nvidia")),
            "{needed} does not come from .deps/nvidia: {line}"
        );
    }
}
