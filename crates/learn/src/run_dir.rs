//! One folder per run: `config.toml` (resolved), `meta.json`, `metrics.jsonl`, `checkpoints/`.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

pub struct RunDir {
    pub path: PathBuf,
    metrics: std::fs::File,
}

impl RunDir {
    /// A fresh run: refuses a folder that already holds one.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Self::open(path, None)
    }

    /// Continues the run in `path`; metrics lines after `keep_until_env_steps` are dropped
    /// (they will be logged again from the checkpoint).
    pub fn resume(path: &Path, keep_until_env_steps: u64) -> std::io::Result<Self> {
        Self::open(path, Some(keep_until_env_steps))
    }

    fn open(path: &Path, resume_from_steps: Option<u64>) -> std::io::Result<Self> {
        std::fs::create_dir_all(path)?;
        let metrics_path = path.join("metrics.jsonl");
        match resume_from_steps {
            None => {
                if metrics_path.exists() {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::AlreadyExists,
                        format!(
                            "{} already holds a run; use --resume {} to continue it or choose \
                             another --out",
                            path.display(),
                            path.display()
                        ),
                    ));
                }
            }
            Some(steps) => {
                crate::record::retain_jsonl_until(&metrics_path, steps)
                    .map_err(std::io::Error::other)?;
            }
        }
        let metrics = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&metrics_path)?;
        Ok(Self {
            path: path.to_path_buf(),
            metrics,
        })
    }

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
