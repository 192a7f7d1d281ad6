//! MuJoCo's warnings and errors go to stderr, never to `MUJOCO_LOG.TXT`.
//!
//! MuJoCo's default handler prints a warning and also appends it to `MUJOCO_LOG.TXT` in the
//! current directory, which litters wherever the user ran `s2v` (or a test). Every model load
//! installs, once per process, a handler that writes `MuJoCo warning: ...` to stderr instead.
//! Info and debug messages are dropped. An error still ends the process (MuJoCo cannot
//! continue after one), with its message on stderr.
//!
//! A host with its own warning machinery (the Python package) can [`queue_warnings`] instead
//! and drain them with [`take_queued_warnings`], to re-raise them as its own warnings.

use std::sync::{Mutex, Once};

use mujoco_rs::wrappers::mj_logging::{MjLogMessage, MjtLogLevel};

static ROUTED: Once = Once::new();

/// `Some`: warnings are queued here instead of printed (see [`queue_warnings`]).
static QUEUE: Mutex<Option<Vec<String>>> = Mutex::new(None);

/// Queue MuJoCo's warnings for [`take_queued_warnings`] (`true`) or print them to stderr
/// (`false`, the default). Errors are always printed: MuJoCo ends the process after one.
pub fn queue_warnings(on: bool) {
    let mut q = QUEUE.lock().unwrap_or_else(|p| p.into_inner());
    match (on, q.is_some()) {
        (true, false) => *q = Some(Vec::new()),
        (false, _) => *q = None,
        (true, true) => {}
    }
}

/// The warnings queued since the last call, oldest first (empty when not queueing).
pub fn take_queued_warnings() -> Vec<String> {
    let mut q = QUEUE.lock().unwrap_or_else(|p| p.into_inner());
    q.as_mut().map(std::mem::take).unwrap_or_default()
}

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
        let text = format!("{}{sep}{body}", message.subject().trim_end());
        if level == "warning" {
            let mut q = QUEUE.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(q) = q.as_mut() {
                q.push(text);
                return;
            }
        }
        eprintln!("MuJoCo {level}: {text}");
    });
}
