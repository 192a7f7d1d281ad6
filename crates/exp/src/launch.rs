//! Where `s2v compare`'s runs execute: as child processes here (`--launcher local`, run by
//! [`crate::compare::execute`]) or as Slurm job arrays (`--launcher slurm`). This file holds
//! what both need to show and decide without running anything — seed lists, the state of a
//! run directory, the dry-run plan, `--status` — and the Slurm side: the `[slurm]` options,
//! the `sbatch` scripts (one array per method and stage, DAgger after its own teacher by
//! `aftercorr`), the record of what was submitted, and `squeue`/`sacct` queries.
//!
//! Slurm is used, not re-implemented: every run is one array task whose command is
//! `s2v slurm-job --jobs FILE --index N` (it resumes a run with a checkpoint, skips a finished
//! one and writes `done.json` when the trainer succeeds), and a rerun of `compare` asks
//! `squeue` what is still queued and submits only the rest.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

use crate::compare::{Job, DONE_MARKER};
use crate::runs::Method;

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
fn recorded_budget(dir: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join("config.toml")).ok()?;
    let t: toml::Table = toml::from_str(&text).ok()?;
    t.get("run")?
        .get("total_env_steps")?
        .as_integer()
        .map(|n| n as u64)
}

fn quote(arg: &str) -> String {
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

fn label(job: &Job) -> String {
    format!("{} {} seed {}", job.task, job.method.as_str(), job.seed)
}

fn state_word(s: &DirState) -> String {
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

// ---------------------------------------------------------------------------------------------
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

fn valid_time(t: &str) -> bool {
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

fn run_tool(program: &str, args: &[&str]) -> Result<String, String> {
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

// ---------------------------------------------------------------------------------------------
// Submissions

/// The folder of `compare --launcher slurm`'s records inside `--out`.
pub const SLURM_DIR: &str = "slurm";

/// One submitted array, as recorded in `<out>/slurm/submission-N/arrays.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArrayRecord {
    pub method: String,
    pub array_job_id: String,
    pub script: PathBuf,
    pub jobs_file: PathBuf,
    pub dependency: Option<String>,
    /// Array task id → run directory.
    pub dirs: BTreeMap<usize, PathBuf>,
}

/// Every array ever submitted from `out`, oldest first.
pub fn read_submissions(out: &Path) -> Result<Vec<ArrayRecord>> {
    let root = out.join(SLURM_DIR);
    let mut subs: Vec<(u64, PathBuf)> = match std::fs::read_dir(&root) {
        Err(_) => return Ok(Vec::new()),
        Ok(rd) => rd
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                let n = name.strip_prefix("submission-")?.parse().ok()?;
                Some((n, e.path()))
            })
            .collect(),
    };
    subs.sort();
    let mut arrays = Vec::new();
    for (_, dir) in subs {
        let file = dir.join("arrays.json");
        let Ok(text) = std::fs::read_to_string(&file) else {
            continue;
        };
        let recs: Vec<ArrayRecord> = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a submission record s2v wrote", file.display()))?;
        arrays.extend(recs);
    }
    Ok(arrays)
}

/// The latest array task recorded for each run directory.
pub fn latest_tasks(records: &[ArrayRecord]) -> BTreeMap<PathBuf, TaskId> {
    let mut map = BTreeMap::new();
    for r in records {
        for (index, dir) in &r.dirs {
            map.insert(
                dir.clone(),
                TaskId {
                    array: r.array_job_id.clone(),
                    index: *index,
                },
            );
        }
    }
    map
}

/// What the submission does with one run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SlurmAction {
    Finished,
    /// Still pending or running in Slurm under this task: left alone.
    Queued(TaskId),
    /// Submitted now (cancelling `stale`, a task that can never start, first).
    Submit {
        stale: Option<TaskId>,
    },
}

/// An array's dependency: DAgger on its teachers' array, a wall-clock-matched AAC on its
/// students' array.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Dependency {
    None,
    /// On array `k` of this submission, submitted before it (array task t after task t).
    ThisSubmission(usize),
    /// On an earlier array still queued (its task k).
    Earlier(String),
}

/// One array to submit.
#[derive(Clone, Debug, PartialEq)]
pub struct ArrayPlan {
    pub method: Method,
    pub dependency: Dependency,
    /// (array task id, index into the plan's jobs).
    pub tasks: Vec<(usize, usize)>,
}

/// The slurm plan: per job what happens, and the arrays to submit. Array task ids are the
/// position of the job's (task, seed) in the compare, so a DAgger task and its teacher share
/// one id and `aftercorr` pairs them.
pub fn slurm_plan(
    jobs: &[Job],
    queue: &BTreeMap<TaskId, QueueEntry>,
    latest: &BTreeMap<PathBuf, TaskId>,
) -> (Vec<SlurmAction>, Vec<ArrayPlan>) {
    let mut pair: BTreeMap<(String, u64), usize> = BTreeMap::new();
    for j in jobs {
        let n = pair.len();
        pair.entry((j.task.clone(), j.seed)).or_insert(n);
    }
    let mut actions: Vec<SlurmAction> = jobs
        .iter()
        .map(|j| {
            if j.dir.join(DONE_MARKER).is_file() {
                return SlurmAction::Finished;
            }
            match latest.get(&j.dir).map(|t| (t, queue.get(t))) {
                Some((t, Some(q))) if q.active() => SlurmAction::Queued(t.clone()),
                Some((t, Some(q))) if q.never_runs() => SlurmAction::Submit {
                    stale: Some(t.clone()),
                },
                _ => SlurmAction::Submit { stale: None },
            }
        })
        .collect();
    // A pending job whose dependency is submitted again waits on the old instance, which
    // will never run (a student resubmitted because its teacher failed): it is submitted
    // again too, after the new one. Jobs come in dependency order, so this carries down a
    // chain (teacher → student → its matched AAC).
    for (i, j) in jobs.iter().enumerate() {
        let (Some(t), SlurmAction::Queued(id)) = (j.after, &actions[i]) else {
            continue;
        };
        let pending = queue.get(id).is_some_and(|q| q.state == "PENDING");
        if pending && matches!(actions[t], SlurmAction::Submit { .. }) {
            actions[i] = SlurmAction::Submit {
                stale: Some(id.clone()),
            };
        }
    }
    // Jobs come in dependency order (a job's `after` is an earlier job), so the array of the
    // job waited for is known when the waiting one is placed.
    let mut arrays: Vec<ArrayPlan> = Vec::new();
    let mut array_of: BTreeMap<usize, usize> = BTreeMap::new();
    for (i, j) in jobs.iter().enumerate() {
        if !matches!(actions[i], SlurmAction::Submit { .. }) {
            continue;
        }
        let dependency = match j.after.map(|t| (t, &actions[t])) {
            None | Some((_, SlurmAction::Finished)) => Dependency::None,
            Some((_, SlurmAction::Queued(id))) => Dependency::Earlier(id.array.clone()),
            Some((t, SlurmAction::Submit { .. })) => Dependency::ThisSubmission(array_of[&t]),
        };
        let task = pair[&(j.task.clone(), j.seed)];
        let k = match arrays
            .iter()
            .position(|a| a.method == j.method && a.dependency == dependency)
        {
            Some(k) => k,
            None => {
                arrays.push(ArrayPlan {
                    method: j.method,
                    dependency,
                    tasks: Vec::new(),
                });
                arrays.len() - 1
            }
        };
        arrays[k].tasks.push((task, i));
        array_of.insert(i, k);
    }
    // Arrays that wait for nothing of this submission first (teachers, then AAC, then
    // students), then those that wait for one of them, and so on: an array's dependency is
    // always submitted before it.
    fn depth(arrays: &[ArrayPlan], k: usize) -> usize {
        match arrays[k].dependency {
            Dependency::ThisSubmission(d) => 1 + depth(arrays, d),
            _ => 0,
        }
    }
    let rank = |m: Method| match m {
        Method::Sac | Method::Ppo => 0,
        Method::Aac | Method::Drqv2 => 1,
        Method::Dagger => 2,
    };
    let mut order: Vec<usize> = (0..arrays.len()).collect();
    order.sort_by_key(|&k| (depth(&arrays, k), rank(arrays[k].method)));
    let new_index: BTreeMap<usize, usize> = order
        .iter()
        .enumerate()
        .map(|(new, &old)| (old, new))
        .collect();
    let arrays = order
        .iter()
        .map(|&k| {
            let mut a = arrays[k].clone();
            if let Dependency::ThisSubmission(d) = a.dependency {
                a.dependency = Dependency::ThisSubmission(new_index[&d]);
            }
            a
        })
        .collect();
    (actions, arrays)
}

/// `0,1,3` for Slurm's `--array`.
fn array_spec(tasks: &[(usize, usize)]) -> String {
    tasks
        .iter()
        .map(|(t, _)| t.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// What a submission needs beyond the plan.
pub struct ScriptContext<'a> {
    pub exe: &'a Path,
    pub out: &'a Path,
    pub submission_dir: &'a Path,
    pub options: &'a SlurmOptions,
    /// Whether each job of the plan runs on a GPU (`run.device` other than `cpu`).
    pub uses_gpu: &'a dyn Fn(&Job) -> bool,
}

/// The first control character in `text` (newline, CR, tab, any other C0 or C1 control, DEL),
/// named for an error message.
fn control_char(text: &str) -> Option<String> {
    text.chars().find(|c| c.is_control()).map(|c| match c {
        '\n' => "a newline".to_string(),
        '\r' => "a carriage return".to_string(),
        '\t' => "a tab".to_string(),
        c => format!("the control character U+{:04X}", c as u32),
    })
}

/// Refuses a path that cannot be written into a generated Slurm script as it is: one with a
/// control character or one that is not UTF-8. A newline in `--out` used to end the
/// `#SBATCH` line and put the rest of the path in the script as a shell line of its own (and
/// sbatch stops reading `#SBATCH` lines at the first line that is not a comment, so every
/// option after it was dropped); no quoting makes a newline safe on an `#SBATCH` line, so
/// such a path is an error naming `option` and the path (shown with escapes).
pub fn check_script_path(option: &str, path: &Path) -> Result<()> {
    let Some(text) = path.to_str() else {
        bail!(
            "{option} {path:?} is not valid UTF-8; a path written into a Slurm script must be \
             (choose another path)"
        );
    };
    if let Some(what) = control_char(text) {
        bail!(
            "{option} {text:?} contains {what}; a path written into a Slurm script cannot \
             (it would end the #SBATCH line and become a line of its own); choose a path \
             without control characters"
        );
    }
    Ok(())
}

/// A value for an `#SBATCH` line. sbatch (not bash) reads these lines: it splits them at
/// unquoted spaces, takes `"..."` or `'...'` as one word, removes a backslash before any
/// character and ends the line at an unquoted `#` (src/sbatch/opt.c, `_get_argument`; older
/// versions end it at any unescaped `#`, even quoted). So the value is put in double quotes
/// with `\`, `"`, `'` and `#` escaped: a path with spaces or quotes arrives as one word,
/// unchanged. Control characters are refused before ([`check_script_path`]).
fn sbatch_quote(value: &str) -> String {
    let mut q = String::with_capacity(value.len() + 2);
    q.push('"');
    for c in value.chars() {
        if matches!(c, '\\' | '"' | '\'' | '#') {
            q.push('\\');
        }
        q.push(c);
    }
    q.push('"');
    q
}

/// The `sbatch` script of one array; `dependency` is the `--dependency` value, if any. Every
/// path in it is checked ([`check_script_path`]) and quoted for the line that holds it: for
/// sbatch on `#SBATCH` lines, for bash on the command line, and as a shell word in the
/// comment.
pub fn sbatch_script(
    array: &ArrayPlan,
    jobs: &[Job],
    name: &str,
    dependency: Option<&str>,
    ctx: &ScriptContext,
) -> Result<String> {
    check_script_path("--out", ctx.out)?;
    check_script_path("--out", ctx.submission_dir)?;
    check_script_path("the s2v executable", ctx.exe)?;
    let o = ctx.options;
    let jobs_file = ctx.submission_dir.join(format!("{name}.jobs.json"));
    // `%` starts a filename pattern in --output (`%A`, `%a` below); `%%` is a literal one.
    let logs = ctx
        .submission_dir
        .join("logs")
        .display()
        .to_string()
        .replace('%', "%%");
    let mut s = format!(
        "#!/bin/bash\n\
         # Written by `s2v compare --launcher slurm`: the {method} runs of {out_word}.\n\
         # Each array task runs one run directory (resumed if it has a checkpoint, skipped if\n\
         # finished); its trainer's output is DIR/train.log, this file's below.\n\
         #SBATCH --job-name=s2v-{method}\n\
         #SBATCH --array={array}\n\
         #SBATCH --requeue\n\
         #SBATCH --open-mode=append\n\
         #SBATCH --output={output}\n\
         #SBATCH --chdir={chdir}\n",
        method = array.method.as_str(),
        out_word = quote(&ctx.out.display().to_string()),
        array = array_spec(&array.tasks),
        output = sbatch_quote(&format!("{logs}/{name}-%A_%a.out")),
        chdir = sbatch_quote(&ctx.out.display().to_string()),
    );
    if let Some(d) = dependency {
        s += &format!("#SBATCH --dependency={d}\n");
    }
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &o.time {
        s += &format!("#SBATCH --time={t}\n");
        s += &format!(
            "#SBATCH --signal=B:TERM@{}\n",
            o.signal_before_s.unwrap_or(120)
        );
    }
    if let Some(c) = o.cpus_per_task {
        s += &format!("#SBATCH --cpus-per-task={c}\n");
    }
    let gpu = array.tasks.iter().any(|(_, j)| (ctx.uses_gpu)(&jobs[*j]));
    if let Some(g) = o.gpus.filter(|g| *g > 0 && gpu) {
        s += &format!("#SBATCH --gres=gpu:{g}\n");
    }
    if let Some(m) = &o.mem {
        s += &format!("#SBATCH --mem={m}\n");
    }
    for line in &o.extra {
        s += &format!("#SBATCH {}\n", line.trim());
    }
    s += &format!(
        "exec {} slurm-job --jobs {} --index \"$SLURM_ARRAY_TASK_ID\"\n",
        quote(&ctx.exe.display().to_string()),
        quote(&jobs_file.display().to_string())
    );
    Ok(s)
}

/// The jobs file of one array.
pub fn jobs_file_entries(array: &ArrayPlan, jobs: &[Job]) -> Vec<JobEntry> {
    array
        .tasks
        .iter()
        .map(|&(index, j)| {
            let job = &jobs[j];
            let teacher = job
                .after
                .filter(|_| job.matched.is_none())
                .map(|t| jobs[t].dir.clone());
            JobEntry {
                index,
                task: job.task.clone(),
                seed: job.seed,
                method: job.method.as_str().to_string(),
                dir: job.dir.clone(),
                args: job.args.clone(),
                teacher,
                matched: job.matched.clone(),
            }
        })
        .collect()
}

/// A name per array of a submission: the method, plus `-2`, `-3`... when one method needs
/// several arrays (students of teachers finished, submitted now, or queued earlier).
pub fn array_names(arrays: &[ArrayPlan]) -> Vec<String> {
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    arrays
        .iter()
        .map(|a| {
            let n = count.entry(a.method.as_str()).or_insert(0);
            *n += 1;
            if *n == 1 {
                a.method.as_str().to_string()
            } else {
                format!("{}-{n}", a.method.as_str())
            }
        })
        .collect()
}

/// The dependency string for an array, given the job ids of this submission's arrays
/// submitted so far (`ids[k]` for array `k`) and their names (for a dry run's placeholder).
pub fn dependency_value(dep: &Dependency, ids: &[String], names: &[String]) -> Option<String> {
    match dep {
        Dependency::None => None,
        Dependency::ThisSubmission(k) => Some(format!(
            "aftercorr:{}",
            ids.get(*k).cloned().unwrap_or_else(|| format!(
                "<the {} array above>",
                names.get(*k).map(String::as_str).unwrap_or("earlier")
            ))
        )),
        Dependency::Earlier(id) => Some(format!("aftercorr:{id}")),
    }
}

/// The next free `<out>/slurm/submission-N` folder (created, with its `logs/`).
pub fn new_submission_dir(out: &Path) -> Result<PathBuf> {
    let root = out.join(SLURM_DIR);
    for n in 1.. {
        let dir = root.join(format!("submission-{n}"));
        if dir.exists() {
            continue;
        }
        std::fs::create_dir_all(dir.join("logs"))
            .with_context(|| format!("creating {}", dir.display()))?;
        return Ok(dir);
    }
    unreachable!()
}

/// Runs `sbatch --parsable SCRIPT` and returns the job id it prints.
pub fn sbatch(script: &Path) -> Result<String> {
    let out = run_tool("sbatch", &["--parsable", &script.display().to_string()])
        .map_err(|e| anyhow::anyhow!("submitting {}: {e}", script.display()))?;
    let id = out.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!(
            "sbatch {} printed '{}', not a job id",
            script.display(),
            out.trim()
        );
    }
    Ok(id)
}

/// Cancels a task that can never start (it waits on a failed dependency).
pub fn scancel(task: &TaskId) -> Result<()> {
    run_tool("scancel", &[&task.to_string()])
        .map(|_| ())
        .map_err(|e| anyhow::anyhow!("cancelling {task}: {e}"))
}

// ---------------------------------------------------------------------------------------------
// --status

/// One run's line in `--status`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunStatus {
    pub dir: PathBuf,
    pub category: &'static str,
    pub detail: String,
}

/// Every run directory under `out` (`<task>/<method>/seed<k>`) and every recorded one.
fn known_run_dirs(out: &Path, records: &[ArrayRecord]) -> Vec<PathBuf> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compare::{plan, MethodSets};

    #[test]
    fn seeds_are_a_count_a_list_or_an_exclusive_range() {
        let p = |s: &str| s.parse::<SeedSpec>().map(|s| s.0);
        assert_eq!(p("3").unwrap(), vec![0, 1, 2]);
        assert_eq!(p("0,2,5").unwrap(), vec![0, 2, 5]);
        assert_eq!(p("3..6").unwrap(), vec![3, 4, 5]);
        assert!(p("0").unwrap_err().contains("at least 1"));
        assert!(p("6..3").unwrap_err().contains("empty"));
        assert!(p("3..3").is_err());
        assert!(p("1,1").unwrap_err().contains("twice"));
        assert!(p("a").is_err() && p("1,x").is_err() && p("-1").is_err());
    }

    #[test]
    fn slurm_options_come_from_the_slurm_section_and_flags_win() {
        let tmp = tempfile::tempdir().unwrap();
        let f = tmp.path().join("c.toml");
        std::fs::write(
            &f,
            "[slurm]\npartition = \"gpu\"\ntime = \"1-02:00:00\"\ngpus = 1\nmem = \"16G\"\nextra = [\"--account=abc\"]\n",
        )
        .unwrap();
        let file = SlurmOptions::from_file(&f).unwrap();
        let merged = file.overlay(SlurmOptions {
            partition: Some("short".into()),
            extra: vec!["--qos=low".into()],
            ..Default::default()
        });
        assert_eq!(merged.partition.as_deref(), Some("short"));
        assert_eq!(merged.gpus, Some(1));
        assert_eq!(merged.extra, ["--account=abc", "--qos=low"]);
        for (text, key) in [
            ("[slurm]\npartion = \"x\"\n", "partion"),
            ("[slurm]\ntime = \"2h\"\n", "time"),
            ("[slurm]\nmem = \"lots\"\n", "mem"),
            ("[other]\nx = 1\n", "other"),
            ("[slurm]\nextra = [\"account=abc\"]\n", "extra"),
        ] {
            std::fs::write(&f, text).unwrap();
            let err = format!("{:#}", SlurmOptions::from_file(&f).unwrap_err());
            assert!(err.contains(key), "{text}: {err}");
        }
    }

    #[test]
    fn students_follow_their_own_teacher_and_finished_or_queued_runs_are_not_resubmitted() {
        let tmp = tempfile::tempdir().unwrap();
        let jobs = plan(
            tmp.path(),
            &["dmc/cartpole-balance".into()],
            &[0, 1, 2],
            &MethodSets::default(),
        );
        // Fresh: three arrays, the students after the teachers task by task.
        let (actions, arrays) = slurm_plan(&jobs, &BTreeMap::new(), &BTreeMap::new());
        assert!(actions
            .iter()
            .all(|a| *a == SlurmAction::Submit { stale: None }));
        let shape: Vec<(Method, Dependency, String)> = arrays
            .iter()
            .map(|a| (a.method, a.dependency.clone(), array_spec(&a.tasks)))
            .collect();
        assert_eq!(
            shape,
            vec![
                (Method::Sac, Dependency::None, "0,1,2".into()),
                (Method::Aac, Dependency::None, "0,1,2".into()),
                (
                    Method::Dagger,
                    Dependency::ThisSubmission(0),
                    "0,1,2".into()
                ),
            ]
        );
        // Seed 0 finished; seed 1's teacher still queued as 40_1, its student can never
        // start (41_1); seed 2 untouched.
        for j in &jobs[0..3] {
            std::fs::create_dir_all(&j.dir).unwrap();
            std::fs::write(j.dir.join(DONE_MARKER), "{}").unwrap();
        }
        let t = |a: &str, i| TaskId {
            array: a.into(),
            index: i,
        };
        let q = |state: &str, reason: &str| QueueEntry {
            state: state.into(),
            reason: reason.into(),
            node: String::new(),
        };
        let mut latest = BTreeMap::new();
        latest.insert(jobs[3].dir.clone(), t("40", 1));
        latest.insert(jobs[4].dir.clone(), t("41", 1));
        latest.insert(jobs[5].dir.clone(), t("42", 1));
        let mut queue = BTreeMap::new();
        queue.insert(t("40", 1), q("RUNNING", "None"));
        queue.insert(t("41", 1), q("PENDING", "DependencyNeverSatisfied"));
        queue.insert(t("42", 1), q("FAILED", "NonZeroExitCode"));
        let (actions, arrays) = slurm_plan(&jobs, &queue, &latest);
        assert_eq!(actions[0], SlurmAction::Finished);
        assert_eq!(actions[3], SlurmAction::Queued(t("40", 1)));
        assert_eq!(
            actions[4],
            SlurmAction::Submit {
                stale: Some(t("41", 1))
            }
        );
        assert_eq!(actions[5], SlurmAction::Submit { stale: None });
        let shape: Vec<(Method, Dependency, String)> = arrays
            .iter()
            .map(|a| (a.method, a.dependency.clone(), array_spec(&a.tasks)))
            .collect();
        assert_eq!(
            shape,
            vec![
                (Method::Sac, Dependency::None, "2".into()),
                (Method::Aac, Dependency::None, "1,2".into()),
                (Method::Dagger, Dependency::Earlier("40".into()), "1".into()),
                (Method::Dagger, Dependency::ThisSubmission(0), "2".into()),
            ]
        );
        assert_eq!(array_names(&arrays), ["sac", "aac", "dagger", "dagger-2"]);
    }

    #[test]
    fn the_script_carries_the_options_and_gpus_only_for_gpu_runs() {
        let tmp = tempfile::tempdir().unwrap();
        let jobs = plan(
            tmp.path(),
            &["dmc/cartpole-balance".into()],
            &[0],
            &MethodSets::default(),
        );
        let (_, arrays) = slurm_plan(&jobs, &BTreeMap::new(), &BTreeMap::new());
        let opts = SlurmOptions {
            partition: Some("gpu".into()),
            time: Some("02:00:00".into()),
            gpus: Some(1),
            cpus_per_task: Some(4),
            mem: Some("8G".into()),
            extra: vec!["--account=abc".into()],
            ..Default::default()
        };
        let gpu_if_visual = |j: &Job| j.method != Method::Sac;
        let ctx = ScriptContext {
            exe: Path::new("/opt/s2v/bin/s2v"),
            out: tmp.path(),
            submission_dir: &tmp.path().join("slurm/submission-1"),
            options: &opts,
            uses_gpu: &gpu_if_visual,
        };
        let sac = sbatch_script(&arrays[0], &jobs, "sac", None, &ctx).unwrap();
        let dagger = sbatch_script(&arrays[2], &jobs, "dagger", Some("aftercorr:7"), &ctx).unwrap();
        for line in [
            "#SBATCH --array=0",
            "#SBATCH --requeue",
            "#SBATCH --partition=gpu",
            "#SBATCH --time=02:00:00",
            "#SBATCH --signal=B:TERM@120",
            "#SBATCH --cpus-per-task=4",
            "#SBATCH --mem=8G",
            "#SBATCH --account=abc",
            "exec /opt/s2v/bin/s2v slurm-job --jobs",
        ] {
            assert!(sac.contains(line), "{line} missing:\n{sac}");
        }
        assert!(!sac.contains("--gres"), "{sac}");
        assert!(dagger.contains("#SBATCH --gres=gpu:1"), "{dagger}");
        assert!(
            dagger.contains("#SBATCH --dependency=aftercorr:7"),
            "{dagger}"
        );
        let entries = jobs_file_entries(&arrays[2], &jobs);
        assert_eq!(entries[0].teacher.as_ref(), Some(&jobs[0].dir));
    }

    #[test]
    fn a_matched_aac_array_follows_its_students_and_is_resubmitted_with_them() {
        let tmp = tempfile::tempdir().unwrap();
        let task = "dmc/cartpole-balance".to_string();
        let budgets = [((Method::Aac, task.clone()), 128)].into_iter().collect();
        let jobs = crate::compare::plan_with_teacher(
            tmp.path(),
            &[task],
            &[0, 1],
            &MethodSets::default(),
            crate::compare::TeacherChoice::Sac,
            &[Method::Aac],
            Some(&budgets),
        );
        let (_, arrays) = slurm_plan(&jobs, &BTreeMap::new(), &BTreeMap::new());
        let shape: Vec<(Method, Dependency)> = arrays
            .iter()
            .map(|a| (a.method, a.dependency.clone()))
            .collect();
        assert_eq!(
            shape,
            vec![
                (Method::Sac, Dependency::None),
                (Method::Dagger, Dependency::ThisSubmission(0)),
                (Method::Aac, Dependency::ThisSubmission(1)),
            ]
        );
        let names = array_names(&arrays);
        let ids = vec!["40".to_string(), "41".to_string()];
        assert_eq!(
            dependency_value(&arrays[2].dependency, &ids, &names).as_deref(),
            Some("aftercorr:41")
        );
        assert_eq!(
            dependency_value(&arrays[2].dependency, &[], &names).as_deref(),
            Some("aftercorr:<the dagger array above>")
        );
        let entries = jobs_file_entries(&arrays[2], &jobs);
        assert_eq!(entries[0].teacher, None);
        assert_eq!(
            entries[0].matched.as_ref().map(|m| &m.student),
            Some(&jobs[1].dir)
        );
        // Seed 0's student waits on a teacher that failed (41_0 never runs) and its AAC on
        // that student (42_0, pending): both are submitted again, in that order.
        let t = |a: &str, i| TaskId {
            array: a.into(),
            index: i,
        };
        let q = |state: &str, reason: &str| QueueEntry {
            state: state.into(),
            reason: reason.into(),
            node: String::new(),
        };
        let mut latest = BTreeMap::new();
        latest.insert(jobs[0].dir.clone(), t("40", 0));
        latest.insert(jobs[1].dir.clone(), t("41", 0));
        latest.insert(jobs[2].dir.clone(), t("42", 0));
        let mut queue = BTreeMap::new();
        queue.insert(t("40", 0), q("FAILED", "NonZeroExitCode"));
        queue.insert(t("41", 0), q("PENDING", "DependencyNeverSatisfied"));
        queue.insert(t("42", 0), q("PENDING", "Dependency"));
        let (actions, _) = slurm_plan(&jobs[..3], &queue, &latest);
        assert_eq!(
            actions,
            vec![
                SlurmAction::Submit { stale: None },
                SlurmAction::Submit {
                    stale: Some(t("41", 0))
                },
                SlurmAction::Submit {
                    stale: Some(t("42", 0))
                },
            ]
        );
    }

    /// sbatch's reading of one `#SBATCH` value (src/sbatch/opt.c, `_get_argument`, Slurm
    /// 20.02 and later): a backslash takes the next character as it is, `"` or `'` quote up to
    /// the same character, an unquoted space ends the word and an unquoted `#` the line.
    fn sbatch_word(value: &str) -> String {
        let (mut word, mut quote, mut escaped) = (String::new(), None, false);
        for c in value.chars() {
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
                continue;
            } else if let Some(q) = quote {
                if c == q {
                    quote = None;
                    continue;
                }
            } else if c == '"' || c == '\'' {
                quote = Some(c);
                continue;
            } else if c == '#' || c.is_whitespace() {
                break;
            }
            word.push(c);
        }
        assert!(quote.is_none(), "unmatched quote in {value}");
        word
    }

    #[test]
    fn script_paths_are_quoted_for_sbatch_and_control_characters_are_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("my runs/it's a \"test\" #1 \\ 50%");
        let jobs = plan(
            &out,
            &["dmc/cartpole-balance".into()],
            &[0],
            &MethodSets::default(),
        );
        let (_, arrays) = slurm_plan(&jobs, &BTreeMap::new(), &BTreeMap::new());
        let opts = SlurmOptions::default();
        let submission = out.join("slurm/submission-1");
        let ctx = ScriptContext {
            exe: Path::new("/opt/my s2v/bin/s2v"),
            out: &out,
            submission_dir: &submission,
            options: &opts,
            uses_gpu: &|_| false,
        };
        let script = sbatch_script(&arrays[0], &jobs, "sac", None, &ctx).unwrap();
        let value = |option: &str| {
            let line = script
                .lines()
                .find_map(|l| l.strip_prefix(&format!("#SBATCH --{option}=")))
                .unwrap_or_else(|| panic!("no --{option} line:\n{script}"));
            sbatch_word(line)
        };
        assert_eq!(value("chdir"), out.display().to_string(), "{script}");
        assert_eq!(
            value("output"),
            format!(
                "{}/sac-%A_%a.out",
                submission
                    .join("logs")
                    .display()
                    .to_string()
                    .replace('%', "%%")
            ),
            "{script}"
        );
        // The header is one block of comments and #SBATCH lines, then the command.
        let body: Vec<&str> = script.lines().skip(1).collect();
        let first_command = body.iter().position(|l| !l.starts_with('#')).unwrap();
        assert_eq!(first_command, body.len() - 1, "{script}");
        assert!(body[first_command].starts_with("exec '/opt/my s2v/bin/s2v' slurm-job"));

        for bad in [
            "x\ntouch /tmp/PWNED\n#",
            "x\ry",
            "x\ty",
            "x\u{1}y",
            "x\u{7f}y",
        ] {
            let out = tmp.path().join(bad);
            let ctx = ScriptContext { out: &out, ..ctx };
            let err = sbatch_script(&arrays[0], &jobs, "sac", None, &ctx)
                .unwrap_err()
                .to_string();
            assert!(err.starts_with("--out "), "{err}");
            assert!(
                err.contains(&format!("{:?}", out.display().to_string())),
                "{err}"
            );
        }
        for bad in ["gpu\u{1}", "a\rb"] {
            let o = SlurmOptions {
                partition: Some(bad.into()),
                ..Default::default()
            };
            assert!(o.validate().is_err(), "{bad:?}");
        }
        let o = SlurmOptions {
            extra: vec!["--account=abc\r--qos=x".into()],
            ..Default::default()
        };
        assert!(o.validate().is_err());
    }
}
