//! MuJoCo's warnings and errors go to stderr, never to `MUJOCO_LOG.TXT`.
//!
//! MuJoCo's default handler prints a warning and also appends it to `MUJOCO_LOG.TXT` in the
//! current directory, which litters wherever the user ran `s2v` (or a test). Every model load
//! installs, once per process, a handler that writes `MuJoCo warning: ...` to stderr instead.
//! Info and debug messages are dropped. An error still ends the process (MuJoCo cannot
//! continue after one), with its message on stderr.

use std::sync::Once;

use mujoco_rs::wrappers::mj_logging::{MjLogMessage, MjtLogLevel};

static ROUTED: Once = Once::new();

/// Installs the stderr handler (idempotent). Model loading calls it, so no MuJoCo message can
/// precede it; programs may also call it first thing.
pub fn route_mujoco_messages() {
    ROUTED.call_once(|| {
        // SAFETY: `Once` serialises the call, and it runs before this process loads its first
        // model (every load calls it first), so no other thread is using MuJoCo yet.
        unsafe { mujoco_rs::logging::set_log_handler(to_stderr) };
    });
}

fn to_stderr(message: &MjLogMessage) {
    let level = match message.level() {
        MjtLogLevel::mjLOG_ERROR => "error",
        MjtLogLevel::mjLOG_WARNING => "warning",
        MjtLogLevel::mjLOG_INFO | MjtLogLevel::mjLOG_DEBUG => return,
    };
    // The handler runs across the C boundary, where a panic would abort: never panic here.
    let _ = std::panic::catch_unwind(|| {
        let body = message.body().unwrap_or_default();
        let sep = if body.is_empty() { "" } else { "\n" };
        eprintln!(
            "MuJoCo {level}: {}{sep}{body}",
            message.subject().trim_end()
        );
    });
}
