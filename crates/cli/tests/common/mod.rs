//! What the command-line tests share: the `s2v` binary as a child process with quiet, fixed
//! settings, and its output as one string for error messages.

use std::process::{Command, Output, Stdio};

/// The `s2v` under test: no backtraces, warnings only, no stdin, and libgomp's threads
/// parked instead of spinning (so two trainers of one test do not slow each other down).
pub fn s2v() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_s2v"));
    c.env("RUST_BACKTRACE", "0")
        .env("RUST_LIB_BACKTRACE", "0")
        .env("S2V_LOG", "warn")
        .env("OMP_WAIT_POLICY", "PASSIVE")
        .stdin(Stdio::null());
    c
}

/// stdout then stderr.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}
