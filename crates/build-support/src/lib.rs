//! Build-script helper shared by every s2v crate that links an executable (binaries, tests,
//! benches). `cargo:rustc-link-arg` only reaches the package that emits it, so each such crate
//! calls [`link_runtime_libraries`] from its own `build.rs`; the paths live here, once.

use std::path::{Path, PathBuf};

/// The command that installs everything the build needs.
pub const SETUP_COMMAND: &str = "make setup";

/// MuJoCo release the bindings were generated for.
pub const MUJOCO_VERSION: &str = "3.17.0";

/// The project's `.deps` folder, where `make setup` installs MuJoCo, models and libtorch.
pub fn deps_dir() -> PathBuf {
    if let Ok(dir) = std::env::var("S2V_DEPS_DIR_BUILD") {
        return PathBuf::from(dir);
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.deps")
}

/// The folder holding `libmujoco.so.<version>`, or a panic telling the user how to install it.
pub fn mujoco_lib_dir() -> PathBuf {
    let dir = deps_dir().join("mujoco/lib");
    let lib = dir.join(format!("libmujoco.so.{MUJOCO_VERSION}"));
    // Re-run the build script when the library appears or disappears.
    println!("cargo:rerun-if-changed={}", lib.display());
    if !lib.is_file() {
        panic!(
            "\n\nMuJoCo {MUJOCO_VERSION} is not installed (expected {}).\n\
             Run `{SETUP_COMMAND}` in the repository root first; it installs MuJoCo, the model \
             files and libtorch into .deps/.\n",
            lib.display()
        );
    }
    dir.canonicalize().unwrap_or(dir)
}

/// Where an installed executable's libraries sit, relative to its own folder (`bin/`):
/// `make install PREFIX=...` (tools/install.sh) copies `.deps`' MuJoCo, libtorch (with its
/// CUDA libraries, when installed) and model files to `PREFIX/lib/s2v/`.
pub const INSTALL_LIB_DIR: &str = "../lib/s2v";

/// Emits the rpath entries so that executables find MuJoCo (and libtorch, when `with_torch`)
/// without `LD_LIBRARY_PATH`: first `$ORIGIN`-relative, for an installed copy that may be
/// moved anywhere; then the checkout's `.deps`, for the binaries cargo builds in `target/`.
pub fn link_runtime_libraries(with_torch: bool) {
    println!("cargo:rerun-if-env-changed=S2V_DEPS_DIR_BUILD");
    let mujoco = mujoco_lib_dir();
    println!("cargo:rustc-link-search=native={}", mujoco.display());
    println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/{INSTALL_LIB_DIR}/mujoco/lib");
    if with_torch {
        println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/{INSTALL_LIB_DIR}/torch/lib");
    }
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", mujoco.display());
    if with_torch {
        let torch = deps_dir().join("torch/lib");
        println!(
            "cargo:rerun-if-changed={}",
            torch.join("libtorch_cpu.so").display()
        );
        if !torch.join("libtorch_cpu.so").is_file() {
            panic!(
                "\n\nlibtorch is not installed (expected {}).\nRun `{SETUP_COMMAND}` first.\n",
                torch.display()
            );
        }
        let torch = torch.canonicalize().unwrap_or(torch);
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", torch.display());
    }
}
