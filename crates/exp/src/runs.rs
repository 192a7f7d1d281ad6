//! Reading run directories (`meta.json` + `metrics.jsonl`) into what the metrics need.
//!
//! **Finished or not.** A report's final table holds finished runs only ([`RunStatus`]):
//! * a run with the `done.json` marker ([`crate::compare::DONE_MARKER`]), which `compare` and
//!   `s2v slurm-job` write once its trainer exited successfully, is finished;
//! * a run without it (trained by `s2v train` alone, or whose `compare` stopped before writing
//!   it) is finished only when its own records show the end of a run: its last metrics row is
//!   an evaluation at its budget (`meta.json`'s `total_env_steps`, or `max_wall_s` where set;
//!   the run loop evaluates when the budget is spent), and no process holds its lock;
//! * every other run is *unfinished* (cut after some evaluations, killed, or still being
//!   written): kept out of the report, named in it, unless [`LoadOptions::include_unfinished`]
//!   asks for it, and then the report names it as included unfinished.
//!
//! A run without a single evaluation point is never reported (there is nothing to place).
//! `compare` moves a crashed run without a checkpoint aside to `<dir>.interrupted-<n>`;
//! those folders are earlier attempts of a run, listed as set aside and never read as runs.
//! Two run directories of the same (task, method, seed) are an error naming both: counted as
//! two seeds they would fake a tighter interval.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use s2v_learn::record::{read_metrics, RunMeta};
use serde::Serialize;

use crate::metrics::EvalPoint;

/// What a run trains (the typed record shared with the trainers).
pub use s2v_learn::record::{Method, Role};

/// Cumulative seconds per phase at the end of a run.
pub type Phases = BTreeMap<String, f64>;

/// One finished (or partial) run.
#[derive(Clone, Debug)]
pub struct RunRecord {
    pub path: PathBuf,
    pub method: Method,
    pub task: String,
    pub seed: u64,
    /// Success-rate task (percent) or return task.
    pub reports_success: bool,
    /// Evaluation curve in the task's own unit (return, or success rate in percent).
    pub curve: Vec<EvalPoint>,
    pub total_env_steps: u64,
    pub wall_s: f64,
    pub phases: Phases,
    /// For a DAgger run: the env steps and wall-clock of its teacher's run.
    pub teacher_cost: Option<(u64, f64)>,
    /// For a DAgger run: its teacher was the task's scripted solution (stage 1 costs zero).
    pub scripted_teacher: bool,
    /// Finished or not (module doc).
    pub status: RunStatus,
}

/// Whether a run has finished (module doc).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "state")]
pub enum RunStatus {
    /// Its `done.json` marker is there.
    Finished,
    /// No marker, but its last row is an evaluation at its budget and nobody writes it.
    BudgetSpent,
    /// Neither: why, in words.
    Unfinished { why: String },
}

impl RunStatus {
    pub fn is_finished(&self) -> bool {
        !matches!(self, RunStatus::Unfinished { .. })
    }
}

/// Which runs [`load_runs`] returns for reporting.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// Report unfinished runs too (each named in the report as included unfinished), instead
    /// of keeping them out of the final table.
    pub include_unfinished: bool,
}

/// The runs under a folder, sorted by (task, method, seed).
#[derive(Clone, Debug, Default)]
pub struct RunSet {
    /// The runs to report: the finished ones, and the unfinished ones with evaluation points
    /// where [`LoadOptions::include_unfinished`] asked for them.
    pub runs: Vec<RunRecord>,
    /// Runs kept out: unfinished ones (unless included) and any without an evaluation point.
    pub left_out: Vec<RunRecord>,
    /// `compare`'s moved-aside earlier attempts (`<dir>.interrupted-<n>`), not read.
    pub set_aside: Vec<PathBuf>,
}

impl RunSet {
    /// The unfinished runs that are reported anyway.
    pub fn included_unfinished(&self) -> impl Iterator<Item = &RunRecord> {
        self.runs.iter().filter(|r| !r.status.is_finished())
    }
}

impl RunRecord {
    /// The paper's cross-benchmark score: success rate, or DMC return / 1000.
    pub fn normalise(&self, value: f64) -> f64 {
        if self.reports_success {
            value / 100.0
        } else {
            value / 1000.0
        }
    }
}

/// Loads one run directory through the typed records: a missing or misspelt field in
/// `meta.json` or `metrics.jsonl` is an error naming the file (and line).
pub fn load_run(dir: &Path) -> Result<RunRecord> {
    let meta = RunMeta::read(dir)?;
    let (rows, issues) = read_metrics(dir)?;
    if let Some(line) = issues.torn_last_line {
        eprintln!(
            "warning: {} line {line} is cut short (the run was killed mid-write); it is left out",
            s2v_learn::record::metrics_path(dir).display()
        );
    }
    let reports_success = meta.task.reports_success;
    let mut curve = Vec::new();
    let (mut total, mut wall) = (0u64, 0.0f64);
    let mut phases = Phases::new();
    for row in &rows {
        if row.task != meta.task.id
            || row.seed != meta.seed
            || row.method.is_some_and(|m| m != meta.method)
        {
            bail!(
                "{}: a row for {} seed {} does not belong to this run ({} {} seed {})",
                s2v_learn::record::metrics_path(dir).display(),
                row.task,
                row.seed,
                meta.method,
                meta.task.id,
                meta.seed
            );
        }
        total = total.max(row.env_steps);
        wall = wall.max(row.wall_s);
        for (name, x) in row.phases() {
            phases.insert(name.to_string(), x);
        }
        let value = if reports_success {
            row.eval_success.map(|s| s * 100.0)
        } else {
            row.eval_return
        };
        if let Some(value) = value {
            curve.push(EvalPoint {
                env_steps: row.env_steps,
                wall_s: row.wall_s,
                value,
                episodes: row.eval_episodes,
            });
        }
    }
    let status = run_status(dir, &meta, rows.last(), issues.torn_last_line);
    Ok(RunRecord {
        path: dir.to_path_buf(),
        method: meta.method,
        task: meta.task.id.clone(),
        seed: meta.seed,
        reports_success,
        curve,
        total_env_steps: total,
        wall_s: wall,
        phases,
        teacher_cost: meta.teacher.as_ref().map(|t| (t.env_steps, t.wall_s)),
        scripted_teacher: meta
            .teacher
            .as_ref()
            .is_some_and(|t| t.checkpoint == s2v_learn::algos::dagger::SCRIPTED_TEACHER),
        status,
    })
}

/// Whether the run in `dir` finished (module doc), from its marker, lock and last row.
fn run_status(
    dir: &Path,
    meta: &RunMeta,
    last: Option<&s2v_learn::record::MetricsRow>,
    torn_line: Option<usize>,
) -> RunStatus {
    if dir.join(crate::compare::DONE_MARKER).is_file() {
        return RunStatus::Finished;
    }
    let marker = crate::compare::DONE_MARKER;
    if let Some(h) = s2v_learn::run_dir::DirLock::holder(dir) {
        return RunStatus::Unfinished {
            why: format!(
                "still being written (pid {} on host {}); no {marker}",
                h.pid, h.host
            ),
        };
    }
    let Some(last) = last else {
        return RunStatus::Unfinished {
            why: format!("no metrics rows; no {marker}"),
        };
    };
    let by_steps = last.env_steps >= meta.total_env_steps;
    let by_wall = meta.max_wall_s > 0.0 && last.wall_s >= meta.max_wall_s;
    let evaluated = last.eval_return.is_some() || last.eval_success.is_some();
    let torn = torn_line.map_or(String::new(), |l| format!(", line {l} cut short"));
    match (by_steps || by_wall, evaluated) {
        (true, true) if torn_line.is_none() => RunStatus::BudgetSpent,
        (true, _) => RunStatus::Unfinished {
            why: format!(
                "its last row (at {} env steps) is not its final evaluation{torn}; no {marker}",
                last.env_steps
            ),
        },
        (false, _) => RunStatus::Unfinished {
            why: format!(
                "stopped at {} of {} env steps{}{torn}; no {marker}",
                last.env_steps,
                meta.total_env_steps,
                if meta.max_wall_s > 0.0 {
                    format!(" ({:.0} of {:.0} s)", last.wall_s, meta.max_wall_s)
                } else {
                    String::new()
                }
            ),
        },
    }
}

/// The finished runs under `root` with their evaluation points (unfinished ones left out,
/// each named in a warning on stderr): [`load_runs`] with the default options.
pub fn find_runs(root: &Path) -> Result<Vec<RunRecord>> {
    let set = load_runs(root, &LoadOptions::default())?;
    warn_left_out(&set);
    Ok(set.runs)
}

/// One warning line on stderr per run kept out or included unfinished.
pub fn warn_left_out(set: &RunSet) {
    for r in &set.left_out {
        eprintln!(
            "warning: {}: left out, {}",
            r.path.display(),
            left_out_reason(r)
        );
    }
    for r in set.included_unfinished() {
        if let RunStatus::Unfinished { why } = &r.status {
            eprintln!(
                "warning: {}: included although unfinished ({why})",
                r.path.display()
            );
        }
    }
}

/// Why a run is not in the report.
pub fn left_out_reason(r: &RunRecord) -> String {
    match (&r.status, r.curve.is_empty()) {
        (_, true) => "no evaluation rows yet".to_string(),
        (RunStatus::Unfinished { why }, false) => format!("unfinished: {why}"),
        _ => "finished".to_string(),
    }
}

/// A folder `compare` moved aside: `<name>.interrupted-<n>`.
fn is_set_aside(dir: &Path) -> bool {
    dir.file_name()
        .and_then(|n| n.to_str())
        .and_then(|n| n.rsplit_once(".interrupted-"))
        .is_some_and(|(_, k)| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
}

/// Every run under `root` (module doc): the ones to report, those kept out, and the folders
/// set aside. Duplicate (task, method, seed) runs are an error naming both directories.
pub fn load_runs(root: &Path, opts: &LoadOptions) -> Result<RunSet> {
    let mut all = Vec::new();
    let mut set_aside = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if is_set_aside(&dir) {
            set_aside.push(dir);
            continue;
        }
        if dir.join("meta.json").is_file() && dir.join("metrics.jsonl").is_file() {
            all.push(load_run(&dir)?);
            continue;
        }
        let entries =
            std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))?;
        for e in entries {
            let p = e?.path();
            if p.is_dir()
                && p.file_name()
                    .is_some_and(|n| n != "checkpoints" && n != "report")
            {
                stack.push(p);
            }
        }
    }
    all.sort_by(|a, b| {
        (&a.task, a.method, a.seed, &a.path).cmp(&(&b.task, b.method, b.seed, &b.path))
    });
    for w in all.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if (&a.task, a.method, a.seed) == (&b.task, b.method, b.seed) {
            bail!(
                "two runs of {} {} seed {}: {} and {}; a seed counts once (move one of them \
                 out of {})",
                a.task,
                a.method,
                a.seed,
                a.path.display(),
                b.path.display(),
                root.display()
            );
        }
    }
    set_aside.sort();
    let (runs, left_out): (Vec<RunRecord>, Vec<RunRecord>) = all
        .into_iter()
        .partition(|r| !r.curve.is_empty() && (r.status.is_finished() || opts.include_unfinished));
    Ok(RunSet {
        runs,
        left_out,
        set_aside,
    })
}
