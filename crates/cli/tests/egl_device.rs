//! `S2V_EGL_DEVICE` (MUJOCO_EGL_DEVICE_ID's convention: an index into EGL's device list) picks
//! the rendering device; a value that is not an index, or out of range, is an error naming
//! the variable and the device count, never a silent pick of another device.

use std::process::{Command, Output};

fn rollout(var: &str, value: &str, out: &std::path::Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_s2v"))
        .args([
            "rollout",
            "--task",
            "dmc/cartpole-balance",
            "--steps",
            "2",
            "--pixels",
            "--out",
        ])
        .arg(out)
        .env_remove("S2V_EGL_DEVICE")
        .env_remove("MUJOCO_EGL_DEVICE_ID")
        .env(var, value)
        .env("RUST_BACKTRACE", "0")
        .env("OMP_WAIT_POLICY", "PASSIVE")
        .output()
        .unwrap()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn the_egl_device_is_chosen_by_index_and_a_bad_index_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let o = rollout("S2V_EGL_DEVICE", "gpu0", &tmp.path().join("a"));
    assert!(!o.status.success());
    assert!(err(&o).contains("S2V_EGL_DEVICE='gpu0'"), "{}", err(&o));
    let o = rollout("MUJOCO_EGL_DEVICE_ID", "999", &tmp.path().join("b"));
    assert!(!o.status.success());
    let e = err(&o);
    assert!(
        e.contains("MUJOCO_EGL_DEVICE_ID=999: must be an integer between 0 and"),
        "{e}"
    );
    let count: usize = e
        .split("this machine has ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no device count in: {e}"));
    assert!(count >= 1, "{e}");
    // Some device in the list renders (llvmpipe here, a GPU on a GPU node).
    let ok = (0..count).filter(|i| {
        let out = tmp.path().join(format!("dev{i}"));
        rollout("S2V_EGL_DEVICE", &i.to_string(), &out)
            .status
            .success()
            && out.join("trace.jsonl").is_file()
    });
    assert!(ok.count() >= 1, "no EGL device of {count} rendered");
}
