//! Reading run directories (`meta.json` + `metrics.jsonl`) into what the metrics need.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use s2v_learn::record::{read_metrics, RunMeta};

use crate::metrics::EvalPoint;

/// What a run trains (the typed record shared with the trainers).
pub use s2v_learn::record::Method;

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
            });
        }
    }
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
            .is_some_and(|t| t.checkpoint == s2v_learn::dagger::SCRIPTED_TEACHER),
    })
}

/// Every run directory (a folder with `meta.json` and `metrics.jsonl`) under `root`.
///
/// A run without a single evaluation point (killed before its first evaluation, or whose only
/// rows were cut short) is incomplete: it is left out, and a warning on stderr names it, so a
/// report never averages in a run it cannot place (no "NaN [n=0]" rows).
pub fn find_runs(root: &Path) -> Result<Vec<RunRecord>> {
    let (complete, incomplete) = scan_runs(root)?;
    for r in &incomplete {
        eprintln!(
            "warning: {} has no evaluation rows yet; left out as incomplete",
            s2v_learn::record::metrics_path(&r.path).display()
        );
    }
    Ok(complete)
}

/// Every run under `root`, split into those with evaluation points and the incomplete rest.
pub fn scan_runs(root: &Path) -> Result<(Vec<RunRecord>, Vec<RunRecord>)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if dir.join("meta.json").is_file() && dir.join("metrics.jsonl").is_file() {
            out.push(load_run(&dir)?);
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
    out.sort_by(|a, b| (&a.task, a.method, a.seed).cmp(&(&b.task, b.method, b.seed)));
    Ok(out.into_iter().partition(|r| !r.curve.is_empty()))
}
