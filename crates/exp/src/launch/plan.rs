//! What `compare` shows and decides without running anything: seed lists, the state of a run
//! directory, shell quoting and the local dry-run plan.

use std::path::Path;

use anyhow::Result;

use crate::compare::{Job, DONE_MARKER};

/// `--seeds`: `N` (seeds 0..N), a list `0,2,5`, or a range `3..6` (Rust style: the end is
/// excluded, so 3, 4 and 5).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SeedSpec(pub Vec<u64>);

impl std::str::FromStr for SeedSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let num = |t: &str| {
            t.trim()
                .parse::<u64>()
                .map_err(|_| format!("'{t}' is not a seed (a non-negative integer)"))
        };
        let seeds: Vec<u64> = if let Some((a, b)) = s.split_once("..") {
            let (a, b) = (num(a)?, num(b)?);
            if b <= a {
                return Err(format!(
                    "range {s} is empty: the end is excluded ({a}..{} gives seed {a})",
                    a + 1
                ));
            }
            (a..b).collect()
        } else if s.contains(',') {
            let list = s.split(',').map(num).collect::<Result<Vec<_>, _>>()?;
            let mut seen = std::collections::BTreeSet::new();
            if let Some(d) = list.iter().find(|x| !seen.insert(**x)) {
                return Err(format!("seed {d} is listed twice in {s}"));
            }
            list
        } else {
            let n = num(s)?;
            if n == 0 {
                return Err("0 seeds: need at least 1 (N means seeds 0..N)".into());
            }
            (0..n).collect()
        };
        Ok(SeedSpec(seeds))
    }
}

/// What a run directory holds now, read without changing anything.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DirState {
    /// `done.json`: finished; never run again.
    Finished,
    /// A live writer holds its lock.
    Running { pid: String, host: String },
    /// A checkpoint at this many env steps: the next start resumes it.
    Resumable { env_steps: Option<u64> },
    /// Started but no checkpoint: the next start moves it aside and begins again.
    NoCheckpoint,
    /// No directory yet.
    Absent,
}

pub fn dir_state(dir: &Path) -> DirState {
    if dir.join(DONE_MARKER).is_file() {
        return DirState::Finished;
    }
    if let Some(h) = s2v_learn::run_dir::DirLock::holder(dir) {
        return DirState::Running {
            pid: h.pid,
            host: h.host,
        };
    }
    if dir.join("checkpoints/latest.json").is_file() {
        return DirState::Resumable {
            env_steps: last_env_steps(dir),
        };
    }
    if dir.exists() {
        DirState::NoCheckpoint
    } else {
        DirState::Absent
    }
}

/// The env steps of a run's last metrics row, if it has one.
pub fn last_env_steps(dir: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join("metrics.jsonl")).ok()?;
    let line = text.lines().rev().find(|l| !l.trim().is_empty())?;
    serde_json::from_str::<serde_json::Value>(line)
        .ok()?
        .get("env_steps")?
        .as_u64()
}

/// The budget recorded in a run's `config.toml`.
pub(super) fn recorded_budget(dir: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join("config.toml")).ok()?;
    let t: toml::Table = toml::from_str(&text).ok()?;
    t.get("run")?
        .get("total_env_steps")?
        .as_integer()
        .map(|n| n as u64)
}

pub(super) fn quote(arg: &str) -> String {
    if !arg.is_empty()
        && arg
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-=+,:@%[]".contains(c))
    {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', r"'\''"))
    }
}

/// A command line as a shell would read it back.
pub fn shell_line(exe: &Path, args: &[String]) -> String {
    std::iter::once(quote(&exe.display().to_string()))
        .chain(args.iter().map(|a| quote(a)))
        .collect::<Vec<_>>()
        .join(" ")
}

pub(super) fn label(job: &Job) -> String {
    format!("{} {} seed {}", job.task, job.method.as_str(), job.seed)
}

pub(super) fn state_word(s: &DirState) -> String {
    match s {
        DirState::Finished => "finished: skipped".into(),
        DirState::Running { pid, host } => format!("being written by pid {pid} on {host}"),
        DirState::Resumable { env_steps } => match env_steps {
            Some(n) => format!("resumes from its checkpoint (metrics up to {n} env steps)"),
            None => "resumes from its checkpoint".into(),
        },
        DirState::NoCheckpoint => {
            "restarts (its folder has no checkpoint and is moved aside first)".into()
        }
        DirState::Absent => "new".into(),
    }
}

/// `--dry-run --launcher local`: every run, its command line and what it waits for.
pub fn local_plan_text(jobs: &[Job], exe: &Path, parallel: usize) -> String {
    let mut out = format!(
        "plan: {} runs, at most {parallel} at once on this machine (nothing was started)\n",
        jobs.len()
    );
    for (i, job) in jobs.iter().enumerate() {
        let state = dir_state(&job.dir);
        let args = crate::compare::shown_args(
            job,
            &match state {
                DirState::Resumable { .. } => crate::compare::JobState::Resume,
                _ => crate::compare::JobState::Fresh,
            },
        );
        out += &format!(
            "[{}] {} → {} ({})\n",
            i + 1,
            label(job),
            job.dir.display(),
            state_word(&state)
        );
        if state != DirState::Finished {
            out += &format!("    command: {}\n", shell_line(exe, &args));
        }
        let waits = match job.after {
            Some(d) => format!(
                "[{}] {} ({}) to finish successfully",
                d + 1,
                label(&jobs[d]),
                waits_why(job)
            ),
            None => "nothing".into(),
        };
        out += &format!("    waits for: {waits}\n");
    }
    out
}

/// Why a job waits for the one it follows.
pub fn waits_why(job: &Job) -> &'static str {
    if job.matched.is_some() {
        "its S2V seed, whose measured wall-clock and env steps set its budget"
    } else {
        "its teacher"
    }
}
