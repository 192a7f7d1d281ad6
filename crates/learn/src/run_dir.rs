//! One folder per run: `config.toml` (resolved), `meta.json`, `metrics.jsonl`, `checkpoints/`.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

pub struct RunDir {
    pub path: PathBuf,
    metrics: std::fs::File,
}

impl RunDir {
    /// Opens `path` for a run; a fresh run refuses a folder that already holds metrics.
    /// On resume, lines after `keep_until_steps` env steps are dropped (they will be
    /// logged again from the checkpoint).
    pub fn open(path: &Path, resume_from_steps: Option<u64>) -> std::io::Result<Self> {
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
                let text = std::fs::read_to_string(&metrics_path).unwrap_or_default();
                let kept: String = text
                    .lines()
                    .filter(|l| {
                        serde_json::from_str::<Value>(l)
                            .ok()
                            .and_then(|v| v["env_steps"].as_u64())
                            .is_some_and(|s| s <= steps)
                    })
                    .map(|l| format!("{l}\n"))
                    .collect();
                crate::fsutil::atomic_write(&metrics_path, kept.as_bytes())?;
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

    pub fn log(&mut self, line: &Value) -> std::io::Result<()> {
        let mut text = serde_json::to_string(line)?;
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

/// Reads a run's metrics lines.
pub fn read_metrics(run: &Path) -> std::io::Result<Vec<Value>> {
    let text = std::fs::read_to_string(run.join("metrics.jsonl"))?;
    Ok(text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect())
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
