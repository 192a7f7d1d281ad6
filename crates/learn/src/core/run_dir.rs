//! One folder per run: `config.toml` (resolved), `meta.json`, `metrics.jsonl`, `checkpoints/`.
//!
//! Guarantees (see the README's section on runs):
//! - **Ownership**: a fresh run writes only into a folder it created, an empty one, or one
//!   holding s2v's own marker ([`MARKER`]) with no run started in it. A user's folder is
//!   never written to, so nothing of theirs is overwritten or deleted.
//! - **One writer**: the writing process holds an OS lock ([`DirLock`], `flock` on
//!   [`LOCK_FILE`]) for the [`RunDir`]'s lifetime; the OS drops it when the process exits,
//!   however it exits, so a lock left by a dead process is taken over. A second writer is
//!   refused with the holder's PID and host.

use std::io::{Read, Seek, Write};
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

/// Ownership marker: written by s2v into every run directory it creates.
pub const MARKER: &str = ".s2v-run";
/// The lock file; it holds the writer's `pid host` while locked (for the refusal message).
pub const LOCK_FILE: &str = ".s2v-lock";

#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    #[error("{path}: {what}: {source}")]
    Io {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path} exists and is not a directory; choose a new --out (a path that does not exist yet)"
    )]
    NotADirectory { path: PathBuf },
    #[error("cannot create a run directory at {path}: {source}; choose a writable --out")]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write in {path}: {source}; choose a writable --out (or fix the permissions)")]
    NotWritable {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path} is not empty and was not created by s2v (no {MARKER} marker); refusing to write \
         into it, nothing there was changed; choose a new --out (or --resume DIR for a run s2v started)"
    )]
    NotOurs { path: PathBuf },
    #[error(
        "{path} already holds a run; use --resume {path} to continue it or choose a new --out"
    )]
    AlreadyStarted { path: PathBuf },
    #[error(
        "--resume {path}: not an s2v run directory (no {MARKER} marker and no checkpoint); \
         start a fresh run with --out instead"
    )]
    NotARun { path: PathBuf },
    #[error(
        "{path} is in use by another s2v process (pid {pid} on host {host}); wait for it to \
         finish or stop it, or choose a new --out"
    )]
    Locked {
        path: PathBuf,
        pid: String,
        host: String,
    },
}

/// An exclusive lock on a directory (a run or a `compare --out`), held until dropped.
///
/// `flock` is released by the OS when the process ends, even by SIGKILL, so a stale lock
/// (its PID dead) never blocks: the next writer simply gets the lock and overwrites the PID.
#[derive(Debug)]
pub struct DirLock {
    file: std::fs::File,
}

/// Who holds (or last held) a lock, as written in the lock file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Holder {
    pub pid: String,
    pub host: String,
}

fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname NUL-terminates within it.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if rc == 0 {
        let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
        String::from_utf8_lossy(&buf[..end]).into_owned()
    } else {
        "unknown".into()
    }
}

fn read_holder(file: &mut std::fs::File) -> Holder {
    let mut text = String::new();
    let _ = file.rewind().and_then(|_| file.read_to_string(&mut text));
    let mut words = text.split_whitespace();
    Holder {
        pid: words.next().unwrap_or("unknown").to_string(),
        host: words.next().unwrap_or("unknown").to_string(),
    }
}

/// Whether a process with this PID exists here (a zombie counts as dead).
fn pid_alive(pid: &str) -> bool {
    let Ok(n) = pid.parse::<i32>() else {
        return false;
    };
    match std::fs::read_to_string(format!("/proc/{n}/stat")) {
        Ok(stat) => !stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

impl DirLock {
    /// Takes the lock of `dir` (which must exist), refusing if another live process holds it.
    pub fn acquire(dir: &Path) -> Result<Self, RunDirError> {
        let path = dir.join(LOCK_FILE);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|source| RunDirError::NotWritable {
                path: dir.to_path_buf(),
                source,
            })?;
        // SAFETY: a valid, open file descriptor.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let err = std::io::Error::last_os_error();
            let holder = read_holder(&mut file);
            let unsupported = matches!(
                err.raw_os_error(),
                Some(libc::ENOLCK) | Some(libc::EOPNOTSUPP) | Some(libc::ENOSYS)
            );
            // Without flock (some network file systems) the PID file is all we have.
            if !unsupported || (holder.host == hostname() && pid_alive(&holder.pid)) {
                return Err(RunDirError::Locked {
                    path: dir.to_path_buf(),
                    pid: holder.pid,
                    host: holder.host,
                });
            }
        }
        let me = format!("{} {}\n", std::process::id(), hostname());
        let io = |source| RunDirError::Io {
            path: path.clone(),
            what: "writing the lock file",
            source,
        };
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        file.write_all(me.as_bytes()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(Self { file })
    }

    /// Who holds `dir`'s lock now, if anyone (without taking it).
    pub fn holder(dir: &Path) -> Option<Holder> {
        let mut file = std::fs::File::open(dir.join(LOCK_FILE)).ok()?;
        // SAFETY: a valid, open file descriptor. A shared lock is enough to probe.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_SH | libc::LOCK_NB) };
        if rc == 0 {
            // SAFETY: as above; we release the probe at once.
            unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_UN) };
            return None;
        }
        Some(read_holder(&mut file))
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        // Clear the PID so nobody reads a finished writer as the holder; the lock itself goes
        // with the file descriptor.
        let _ = self.file.set_len(0);
    }
}

pub struct RunDir {
    pub path: PathBuf,
    metrics: std::fs::File,
    _lock: DirLock,
}

/// Entries of `dir` other than the lock file.
fn entries(dir: &Path) -> Result<Vec<std::ffi::OsString>, RunDirError> {
    let rd = std::fs::read_dir(dir).map_err(|source| RunDirError::Io {
        path: dir.to_path_buf(),
        what: "listing",
        source,
    })?;
    Ok(rd
        .filter_map(|e| e.ok().map(|e| e.file_name()))
        .filter(|n| n != LOCK_FILE)
        .collect())
}

/// Whether a run has begun writing results in `dir` (metrics or checkpoints).
fn run_started(dir: &Path) -> bool {
    let metrics = std::fs::metadata(dir.join("metrics.jsonl")).is_ok_and(|m| m.len() > 0);
    let ckpts = std::fs::read_dir(dir.join("checkpoints"))
        .map(|mut r| r.next().is_some())
        .unwrap_or(false);
    metrics || ckpts
}

fn open_metrics(path: &Path) -> Result<std::fs::File, RunDirError> {
    let metrics_path = path.join("metrics.jsonl");
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&metrics_path)
        .map_err(|source| RunDirError::Io {
            path: metrics_path,
            what: "opening",
            source,
        })
}

fn write_marker(path: &Path) -> Result<(), RunDirError> {
    let marker = json!({
        "written_by": "s2v",
        "note": "this folder is an s2v run directory; s2v refuses to start a run in a folder without this file",
        "pid": std::process::id(),
        "host": hostname(),
        "created_unix": std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
    });
    crate::fsutil::atomic_write(&path.join(MARKER), marker.to_string().as_bytes()).map_err(
        |source| RunDirError::NotWritable {
            path: path.to_path_buf(),
            source,
        },
    )
}

impl RunDir {
    /// A fresh run at `path`: creates the folder (or takes an empty one, or one s2v created
    /// where no run started yet), takes its lock and writes the ownership marker. Anything
    /// else is refused before a single byte is written.
    pub fn create(path: &Path) -> Result<Self, RunDirError> {
        match std::fs::metadata(path) {
            Ok(m) if !m.is_dir() => {
                return Err(RunDirError::NotADirectory {
                    path: path.to_path_buf(),
                })
            }
            Ok(_) => {}
            Err(_) => {
                std::fs::create_dir_all(path).map_err(|source| RunDirError::Create {
                    path: path.to_path_buf(),
                    source,
                })?;
            }
        }
        let owned = path.join(MARKER).is_file();
        if !owned && !entries(path)?.is_empty() {
            return Err(RunDirError::NotOurs {
                path: path.to_path_buf(),
            });
        }
        let lock = DirLock::acquire(path)?;
        // Checked again under the lock: another process may have started in between.
        if path.join(MARKER).is_file() {
            if run_started(path) {
                return Err(RunDirError::AlreadyStarted {
                    path: path.to_path_buf(),
                });
            }
        } else if !entries(path)?.is_empty() {
            return Err(RunDirError::NotOurs {
                path: path.to_path_buf(),
            });
        }
        write_marker(path)?;
        Ok(Self {
            path: path.to_path_buf(),
            metrics: open_metrics(path)?,
            _lock: lock,
        })
    }

    /// Continues the run at `path`: requires s2v's marker (or, for runs from before the
    /// marker, a checkpoint), takes the lock, and drops metrics lines after
    /// `keep_until_env_steps` (they will be logged again from the checkpoint).
    pub fn resume(path: &Path, keep_until_env_steps: u64) -> Result<Self, RunDirError> {
        if std::fs::metadata(path).is_ok_and(|m| !m.is_dir()) {
            return Err(RunDirError::NotADirectory {
                path: path.to_path_buf(),
            });
        }
        let marked = path.join(MARKER).is_file();
        let legacy = path.join("checkpoints/latest.json").is_file();
        if !marked && !legacy {
            return Err(RunDirError::NotARun {
                path: path.to_path_buf(),
            });
        }
        let lock = DirLock::acquire(path)?;
        if !marked {
            write_marker(path)?;
        }
        // Rows after the checkpoint are logged again from it.
        crate::record::retain_jsonl_until(
            &crate::record::metrics_path(path),
            keep_until_env_steps,
        )?;
        Ok(Self {
            path: path.to_path_buf(),
            metrics: open_metrics(path)?,
            _lock: lock,
        })
    }

    /// Appends one metrics line.
    pub fn log<T: serde::Serialize>(&mut self, row: &T) -> std::io::Result<()> {
        let mut text = serde_json::to_string(row)?;
        text.push('\n');
        self.metrics.write_all(text.as_bytes())?;
        self.metrics.flush()
    }

    pub fn write_text(&self, name: &str, text: &str) -> std::io::Result<()> {
        crate::fsutil::atomic_write(&self.path.join(name), text.as_bytes())
    }

    pub fn checkpoints(&self) -> PathBuf {
        self.path.join("checkpoints")
    }
}

/// What the machine and source were, for `meta.json`.
pub fn machine_info() -> Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let host = std::fs::read_to_string("/etc/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    json!({
        "hostname": host,
        "cpu": cpu,
        "cores": crate::runtime::available_cores(),
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
    })
}

/// The source's commit, when run from a git checkout.
pub fn git_commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fresh_run_refuses_a_users_folder_and_leaves_it_untouched() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("mine");
        std::fs::create_dir_all(dir.join("checkpoints")).unwrap();
        std::fs::write(dir.join("config.toml"), "# my notes\n").unwrap();
        std::fs::write(dir.join("checkpoints/keep.bin"), "x").unwrap();
        let err = RunDir::create(&dir).err().expect("refused").to_string();
        assert!(err.contains(&dir.display().to_string()), "{err}");
        assert!(err.contains("--out"), "{err}");
        assert_eq!(
            std::fs::read_to_string(dir.join("config.toml")).unwrap(),
            "# my notes\n"
        );
        assert!(dir.join("checkpoints/keep.bin").is_file());
        assert!(!dir.join(LOCK_FILE).exists() && !dir.join(MARKER).exists());
    }

    #[test]
    fn empty_and_own_unstarted_folders_are_taken_started_ones_refused() {
        let tmp = tempfile::tempdir().unwrap();
        // An existing empty folder.
        let run = RunDir::create(tmp.path()).unwrap();
        assert!(tmp.path().join(MARKER).is_file());
        drop(run);
        // Our own marker, nothing started (a crash before the first line): taken again.
        let mut run = RunDir::create(tmp.path()).unwrap();
        run.log(&json!({"env_steps": 1})).unwrap();
        drop(run);
        let err = RunDir::create(tmp.path()).err().unwrap().to_string();
        assert!(err.contains("--resume"), "{err}");
        // A file where the folder should be.
        let file = tmp.path().join("f");
        std::fs::write(&file, "").unwrap();
        let err = RunDir::create(&file).err().unwrap().to_string();
        assert!(err.contains(&file.display().to_string()), "{err}");
    }

    #[test]
    fn one_writer_at_a_time_and_the_lock_goes_with_the_run() {
        let tmp = tempfile::tempdir().unwrap();
        let first = RunDir::create(tmp.path()).unwrap();
        let err = RunDir::resume(tmp.path(), 0).err().unwrap();
        match &err {
            RunDirError::Locked { pid, .. } => assert_eq!(pid, &std::process::id().to_string()),
            other => panic!("expected Locked, got {other}"),
        }
        assert!(err.to_string().contains("pid"));
        assert_eq!(
            DirLock::holder(tmp.path()).map(|h| h.pid),
            Some(std::process::id().to_string())
        );
        drop(first);
        assert_eq!(DirLock::holder(tmp.path()), None);
        RunDir::resume(tmp.path(), 0).unwrap();
    }

    #[test]
    fn a_stale_lock_file_of_a_dead_process_is_taken_over() {
        let tmp = tempfile::tempdir().unwrap();
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        std::fs::write(tmp.path().join(MARKER), "{}").unwrap();
        std::fs::write(
            tmp.path().join(LOCK_FILE),
            format!("{dead} {}\n", hostname()),
        )
        .unwrap();
        let _run = RunDir::resume(tmp.path(), 0).unwrap();
        let text = std::fs::read_to_string(tmp.path().join(LOCK_FILE)).unwrap();
        assert!(text.starts_with(&std::process::id().to_string()), "{text}");
    }

    #[test]
    fn resume_needs_an_s2v_run() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("notes.txt"), "x").unwrap();
        let err = RunDir::resume(tmp.path(), 0).err().unwrap().to_string();
        assert!(err.contains("not an s2v run"), "{err}");
    }
}
