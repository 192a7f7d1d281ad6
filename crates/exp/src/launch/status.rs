//! `compare --status`: every known run directory with its state, from the disk and the queue.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

use super::plan::{dir_state, last_env_steps, recorded_budget, DirState};
use super::queue::{sacct, squeue, QueueEntry, TaskId};
use super::scripts::{latest_tasks, read_submissions, ArrayRecord};
use crate::runs::Method;

// --status

/// One run's line in `--status`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunStatus {
    pub dir: PathBuf,
    pub category: &'static str,
    pub detail: String,
}

/// Every run directory under `out` (`<task>/<method>/seed<k>`) and every recorded one.
pub(super) fn known_run_dirs(out: &Path, records: &[ArrayRecord]) -> Vec<PathBuf> {
    let mut dirs = std::collections::BTreeSet::new();
    for r in records {
        dirs.extend(r.dirs.values().cloned());
    }
    let list = |p: &Path| -> Vec<PathBuf> {
        std::fs::read_dir(p)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .map(|e| e.path())
                    .filter(|p| p.is_dir())
                    .collect()
            })
            .unwrap_or_default()
    };
    for task in list(out) {
        for method in list(&task) {
            let Some(m) = method.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            if Method::parse(m).is_none() {
                continue;
            }
            for seed in list(&method) {
                let name = seed.file_name().unwrap().to_string_lossy().into_owned();
                if name
                    .strip_prefix("seed")
                    .is_some_and(|n| n.parse::<u64>().is_ok())
                {
                    dirs.insert(seed);
                }
            }
        }
    }
    // Records hold absolute paths; a scan of a relative `out` gives relative ones.
    let mut seen = std::collections::BTreeSet::new();
    dirs.into_iter()
        .filter(|d| seen.insert(d.canonicalize().unwrap_or_else(|_| d.clone())))
        .collect()
}

/// `s2v compare --status DIR`: done, running, queued, failed and not started, from the run
/// directories and, where runs were submitted to Slurm, `squeue` and `sacct`.
pub fn status(out: &Path) -> Result<String> {
    if !out.is_dir() {
        bail!("--status {}: no such directory", out.display());
    }
    let records = read_submissions(out)?;
    let latest: BTreeMap<PathBuf, TaskId> = latest_tasks(&records)
        .into_iter()
        .map(|(d, t)| (d.canonicalize().unwrap_or(d), t))
        .collect();
    let mut notes = Vec::new();
    let (queue, accounting) = if records.is_empty() {
        (BTreeMap::new(), BTreeMap::new())
    } else {
        let queue = squeue().unwrap_or_else(|e| {
            notes.push(format!(
                "squeue: unavailable ({e}); queued and running jobs are not known"
            ));
            BTreeMap::new()
        });
        let gone: Vec<TaskId> = latest
            .values()
            .filter(|t| !queue.contains_key(*t))
            .cloned()
            .collect();
        let acct = sacct(&gone).unwrap_or_else(|e| {
            notes.push(format!(
                "sacct: unavailable ({e}); jobs squeue no longer lists are judged by their run \
                 directories only"
            ));
            BTreeMap::new()
        });
        (queue, acct)
    };
    let mut rows = Vec::new();
    for dir in known_run_dirs(out, &records) {
        let key = dir.canonicalize().unwrap_or_else(|_| dir.clone());
        let task = latest.get(&key);
        let slurm = task.and_then(|t| queue.get(t).or_else(|| accounting.get(t)));
        let progress = match (last_env_steps(&dir), recorded_budget(&dir)) {
            (Some(n), Some(b)) => format!(", {n}/{b} env steps"),
            (Some(n), None) => format!(", {n} env steps"),
            _ => String::new(),
        };
        let job = |t: Option<&TaskId>, q: &QueueEntry| {
            format!(
                "slurm {} {}{}{}",
                t.map(|t| t.to_string()).unwrap_or_default(),
                q.state,
                if q.reason.is_empty() || q.reason == "None" {
                    String::new()
                } else {
                    format!(" ({})", q.reason)
                },
                if q.node.is_empty() {
                    String::new()
                } else {
                    format!(" on {}", q.node)
                }
            )
        };
        let (category, detail) = match (dir_state(&dir), slurm) {
            (DirState::Finished, _) => ("done", progress.trim_start_matches(", ").to_string()),
            (DirState::Running { pid, host }, q) => (
                "running",
                format!(
                    "pid {pid} on {host}{progress}{}",
                    q.map(|q| format!("; {}", job(task, q))).unwrap_or_default()
                ),
            ),
            (_, Some(q)) if q.never_runs() => (
                "failed",
                format!(
                    "{}: its teacher failed, so it can never start; rerun the compare",
                    job(task, q)
                ),
            ),
            (_, Some(q)) if q.state == "PENDING" || q.state.starts_with("REQUEUE") => {
                ("queued", format!("{}{progress}", job(task, q)))
            }
            (_, Some(q)) if q.active() => ("running", format!("{}{progress}", job(task, q))),
            (state, q) => {
                let what = match state {
                    DirState::Resumable { .. } => "stopped with a checkpoint (resumes)",
                    DirState::NoCheckpoint => "stopped without a checkpoint (restarts)",
                    _ => "",
                };
                let slurm = q.map(|q| job(task, q)).unwrap_or_default();
                if what.is_empty() && slurm.is_empty() {
                    ("not started", String::new())
                } else {
                    (
                        "failed",
                        [what, &slurm]
                            .iter()
                            .filter(|s| !s.is_empty())
                            .cloned()
                            .collect::<Vec<_>>()
                            .join("; ")
                            + &progress,
                    )
                }
            }
        };
        rows.push(RunStatus {
            dir,
            category,
            detail,
        });
    }
    let count = |c: &str| rows.iter().filter(|r| r.category == c).count();
    let mut text = format!(
        "{}: {} runs: {} done, {} running, {} queued, {} failed, {} not started\n",
        out.display(),
        rows.len(),
        count("done"),
        count("running"),
        count("queued"),
        count("failed"),
        count("not started")
    );
    for r in &rows {
        let rel = r.dir.strip_prefix(out).unwrap_or(&r.dir);
        text += &format!(
            "  {:<12} {}{}\n",
            r.category,
            rel.display(),
            if r.detail.is_empty() {
                String::new()
            } else {
                format!("  ({})", r.detail)
            }
        );
    }
    for n in notes {
        text += &format!("note: {n}\n");
    }
    if count("failed") + count("not started") > 0 {
        text += "rerun the same `s2v compare` command to start (or submit) only what is missing\n";
    } else if !rows.is_empty() && count("done") == rows.len() {
        text += &format!(
            "all done: `s2v report {}` writes the report\n",
            out.display()
        );
    }
    Ok(text)
}
