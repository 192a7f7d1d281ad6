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
static QUEUE: Mutex<Option<Queue>> = Mutex::new(None);

/// At most this many warnings wait for the host; later ones are counted, not kept, so a host
/// that drains rarely (or a model that warns every step) cannot grow memory without bound.
const MAX_QUEUED: usize = 100;

#[derive(Default)]
struct Queue {
    texts: Vec<String>,
    dropped: usize,
}

/// Queue MuJoCo's warnings for [`take_queued_warnings`] (`true`) or print them to stderr
/// (`false`, the default). Errors are always printed: MuJoCo ends the process after one.
pub fn queue_warnings(on: bool) {
    let mut q = QUEUE.lock().unwrap_or_else(|p| p.into_inner());
    match (on, q.is_some()) {
        (true, false) => *q = Some(Queue::default()),
        (false, _) => *q = None,
        (true, true) => {}
    }
}

/// The warnings queued since the last call, oldest first (empty when not queueing), then, if
/// more came than were kept, one line saying how many were dropped.
pub fn take_queued_warnings() -> Vec<String> {
    let mut q = QUEUE.lock().unwrap_or_else(|p| p.into_inner());
    let Some(Queue { mut texts, dropped }) = q.as_mut().map(std::mem::take) else {
        return Vec::new();
    };
    if dropped > 0 {
        texts.push(format!(
            "{dropped} more MuJoCo warning(s) since the last ones were dropped \
             (at most {MAX_QUEUED} are kept between reads)"
        ));
    }
    texts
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
                if q.texts.len() < MAX_QUEUED {
                    q.texts.push(text);
                } else {
                    q.dropped += 1;
                }
                return;
            }
        }
        eprintln!("MuJoCo {level}: {text}");
    });
}
