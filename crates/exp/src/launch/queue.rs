//! The Slurm options (`[slurm]` of `--slurm-config`, or flags) and the queue: the jobs file an
//! array task reads, and `squeue` / `sacct` queries.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

use crate::compare::Job;
use crate::runs::Method;

// Slurm options

/// The `[slurm]` section of `--slurm-config FILE`, or the same settings as flags (flags win).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` (minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS). With a time limit
    /// each job also gets `--signal=B:TERM@<signal_before_s>`, so the trainer checkpoints
    /// before Slurm kills it.
    pub time: Option<String>,
    /// Seconds before the time limit at which the trainer gets SIGTERM (default 120).
    pub signal_before_s: Option<u32>,
    /// `--cpus-per-task`.
    pub cpus_per_task: Option<u32>,
    /// GPUs per job (`--gres=gpu:N`) for the runs whose `run.device` is not `cpu`; CPU runs
    /// (the state teachers by default) never hold a GPU.
    pub gpus: Option<u32>,
    /// `--mem` (e.g. 16G).
    pub mem: Option<String>,
    /// More `#SBATCH` lines, each without the prefix, e.g. "--account=abc" or "--qos=low".
    #[serde(default)]
    pub extra: Vec<String>,
}

impl SlurmOptions {
    /// Reads the `[slurm]` table of a TOML file; any other key there is an error.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("--slurm-config {}", path.display()))?;
        let table: toml::Table = toml::from_str(&text)
            .with_context(|| format!("--slurm-config {}: not valid TOML", path.display()))?;
        if let Some(k) = table.keys().find(|k| *k != "slurm") {
            bail!(
                "--slurm-config {}: unknown top-level key '{k}'; only a [slurm] section is read",
                path.display()
            );
        }
        let Some(section) = table.get("slurm") else {
            bail!("--slurm-config {}: no [slurm] section", path.display());
        };
        let opts: SlurmOptions = section
            .clone()
            .try_into()
            .with_context(|| format!("--slurm-config {}: [slurm]", path.display()))?;
        opts.validate()
            .with_context(|| format!("--slurm-config {}: [slurm]", path.display()))?;
        Ok(opts)
    }

    /// `over`'s settings replace these where given; extra lines add up.
    pub fn overlay(mut self, over: SlurmOptions) -> Self {
        macro_rules! take {
            ($f:ident) => {
                if over.$f.is_some() {
                    self.$f = over.$f;
                }
            };
        }
        take!(partition);
        take!(time);
        take!(signal_before_s);
        take!(cpus_per_task);
        take!(gpus);
        take!(mem);
        self.extra.extend(over.extra);
        self
    }

    pub fn validate(&self) -> Result<()> {
        if let Some(t) = &self.time {
            if !valid_time(t) {
                bail!(
                    "time = '{t}': not a Slurm time limit (minutes, MM:SS, HH:MM:SS, D-HH, \
                     D-HH:MM or D-HH:MM:SS)"
                );
            }
        }
        if let Some(m) = &self.mem {
            let digits = m.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
            if digits.is_empty()
                || !digits.chars().all(|c| c.is_ascii_digit())
                || m.len() > digits.len() + 1
            {
                bail!("mem = '{m}': not a Slurm memory size (e.g. 4000, 8G, 512M)");
            }
        }
        if self.cpus_per_task == Some(0) {
            bail!("cpus_per_task = 0: need at least 1");
        }
        for (name, v) in [("partition", &self.partition)] {
            if v.as_deref().is_some_and(|p| {
                p.is_empty() || p.contains(|c: char| c.is_whitespace() || c.is_control())
            }) {
                bail!(
                    "{name} = '{}': empty or contains spaces",
                    v.as_deref().unwrap()
                );
            }
        }
        for line in &self.extra {
            if !line.trim_start().starts_with('-') || line.contains(char::is_control) {
                bail!(
                    "extra line '{line}': each is one sbatch option such as \"--account=abc\" \
                     (written after #SBATCH)"
                );
            }
        }
        Ok(())
    }
}

pub(super) fn valid_time(t: &str) -> bool {
    let nums = |s: &str, max_parts: usize| {
        let parts: Vec<&str> = s.split(':').collect();
        parts.len() <= max_parts
            && parts
                .iter()
                .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_digit()))
    };
    match t.split_once('-') {
        Some((d, rest)) => !d.is_empty() && d.chars().all(|c| c.is_ascii_digit()) && nums(rest, 3),
        None => nums(t, 3),
    }
}

// ---------------------------------------------------------------------------------------------
// What one array task runs

/// One run of a submitted array, as `s2v slurm-job` reads it back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobEntry {
    /// The array task id.
    pub index: usize,
    pub task: String,
    pub seed: u64,
    pub method: String,
    pub dir: PathBuf,
    /// `s2v` arguments of a fresh run (a resumed one keeps only `--resume` and `--teacher`).
    pub args: Vec<String>,
    /// A DAgger run's teacher run, which must be finished before it starts.
    pub teacher: Option<PathBuf>,
    /// A wall-clock-matched AAC run's budget source (its seed's student, which must be
    /// finished before it starts). Absent in jobs files written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matched: Option<crate::compare::Matched>,
}

impl JobEntry {
    pub fn job(&self) -> Result<Job> {
        let method = Method::parse(&self.method)
            .with_context(|| format!("unknown method '{}'", self.method))?;
        Ok(Job {
            task: self.task.clone(),
            seed: self.seed,
            method,
            dir: self.dir.clone(),
            after: None,
            args: self.args.clone(),
            matched: self.matched.clone(),
        })
    }
}

/// Reads entry `index` of a jobs file written at submission.
pub fn read_entry(file: &Path, index: usize) -> Result<JobEntry> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("--jobs {}", file.display()))?;
    let entries: Vec<JobEntry> = serde_json::from_str(&text)
        .with_context(|| format!("--jobs {}: not a jobs file s2v wrote", file.display()))?;
    entries
        .into_iter()
        .find(|e| e.index == index)
        .with_context(|| format!("--jobs {}: no entry with index {index}", file.display()))
}

// ---------------------------------------------------------------------------------------------
// Slurm queue

/// A recorded array task: `<array job id>_<index>`.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct TaskId {
    pub array: String,
    pub index: usize,
}

impl std::fmt::Display for TaskId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}_{}", self.array, self.index)
    }
}

/// One task as `squeue` or `sacct` reports it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct QueueEntry {
    pub state: String,
    pub reason: String,
    pub node: String,
}

impl QueueEntry {
    /// Pending or running: Slurm will still run (or is running) it.
    pub fn active(&self) -> bool {
        matches!(
            self.state.as_str(),
            "PENDING"
                | "RUNNING"
                | "CONFIGURING"
                | "COMPLETING"
                | "REQUEUED"
                | "REQUEUE_FED"
                | "REQUEUE_HOLD"
                | "RESIZING"
                | "SUSPENDED"
                | "SIGNALING"
                | "STAGE_OUT"
        ) && !self.never_runs()
    }

    /// Pending on a dependency that failed: it will never start.
    pub fn never_runs(&self) -> bool {
        self.state == "PENDING" && self.reason == "DependencyNeverSatisfied"
    }
}

pub(super) fn run_tool(program: &str, args: &[&str]) -> Result<String, String> {
    match Command::new(program).args(args).output() {
        Err(e) => Err(format!("{program}: {e}")),
        Ok(o) if !o.status.success() => Err(format!(
            "{program} {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Ok(o) => Ok(String::from_utf8_lossy(&o.stdout).into_owned()),
    }
}

/// This user's tasks known to `squeue` (finished ones too, while Slurm keeps them).
pub fn squeue() -> Result<BTreeMap<TaskId, QueueEntry>, String> {
    let text = run_tool(
        "squeue",
        &["--me", "-h", "-r", "-t", "all", "-o", "%F|%K|%T|%r|%N"],
    )?;
    let mut map = BTreeMap::new();
    for line in text.lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if f.len() < 5 {
            continue;
        }
        let Ok(index) = f[1].parse::<usize>() else {
            continue;
        };
        map.insert(
            TaskId {
                array: f[0].to_string(),
                index,
            },
            QueueEntry {
                state: f[2].to_string(),
                reason: f[3].to_string(),
                node: f[4].to_string(),
            },
        );
    }
    Ok(map)
}

/// Final states from Slurm's accounting, for tasks `squeue` no longer knows. Without an
/// accounting database (`AccountingStorageType=accounting_storage/none`) this is `Err` with
/// sacct's own message.
pub fn sacct(ids: &[TaskId]) -> Result<BTreeMap<TaskId, QueueEntry>, String> {
    if ids.is_empty() {
        return Ok(BTreeMap::new());
    }
    let list: Vec<String> = ids.iter().map(|t| t.to_string()).collect();
    let text = run_tool(
        "sacct",
        &[
            "-n",
            "-P",
            "-X",
            "-o",
            "JobID,State,ExitCode,NodeList",
            "-j",
            &list.join(","),
        ],
    )?;
    if text.contains("accounting storage is disabled") {
        return Err(text.trim().to_string());
    }
    let mut map = BTreeMap::new();
    for line in text.lines() {
        let f: Vec<&str> = line.split('|').collect();
        if f.len() < 4 {
            continue;
        }
        let Some((array, index)) = f[0].split_once('_') else {
            continue;
        };
        let Ok(index) = index.parse::<usize>() else {
            continue;
        };
        map.insert(
            TaskId {
                array: array.to_string(),
                index,
            },
            QueueEntry {
                state: f[1].split_whitespace().next().unwrap_or("").to_string(),
                reason: format!("exit {}", f[2]),
                node: f[3].to_string(),
            },
        );
    }
    Ok(map)
}
