//! The tidy `runs.csv`: one row per (task, method, seed, evaluation point).

use super::*;

/// The CSV's columns (documented in `csv_text`).
pub const CSV_HEADER: [&str; 12] = [
    "task",
    "benchmark",
    "method",
    "seed",
    "env_steps",
    "wall_s",
    "run_env_steps",
    "run_wall_s",
    "value",
    "unit",
    "normalised",
    "of_baseline",
];

/// One field, quoted when it holds a comma, quote or line break (RFC 4180).
pub(super) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The tidy table: `env_steps`/`wall_s` are counted as in the figures (S2V: stage 1 + 2),
/// `run_*` are the run's own clock, `value` is in `unit`, `normalised` is success rate or
/// return / 1000, `of_baseline` is value / the task's baseline (teacher's final performance, or
/// the task's maximum without teacher runs).
pub fn csv_text(runs: &[RunRecord], tasks: &[TaskResult]) -> (String, usize) {
    let mut out = CSV_HEADER.join(",");
    out.push('\n');
    let mut rows = 0;
    for r in runs {
        let task = tasks.iter().find(|t| t.task == r.task);
        let base = task.map(|t| t.baseline.value);
        let unit = if r.reports_success {
            "success_pct"
        } else {
            "return"
        };
        let counted = counted_curve(r);
        for (p, c) in r.curve.iter().zip(&counted) {
            let fields = [
                csv_field(&r.task),
                csv_field(&benchmark_of(&r.task)),
                csv_field(Method::short(r.method)),
                r.seed.to_string(),
                c.env_steps.to_string(),
                c.wall_s.to_string(),
                p.env_steps.to_string(),
                p.wall_s.to_string(),
                p.value.to_string(),
                unit.to_string(),
                (p.value / task_maximum(r.reports_success)).to_string(),
                base.map(|b| (p.value / b).to_string()).unwrap_or_default(),
            ];
            out.push_str(&fields.join(","));
            out.push('\n');
            rows += 1;
        }
    }
    (out, rows)
}

pub(super) fn write_csv_rows(
    path: &Path,
    runs: &[RunRecord],
    tasks: &[TaskResult],
) -> Result<usize> {
    let (text, rows) = csv_text(runs, tasks);
    write_atomic(path, text.as_bytes())?;
    Ok(rows)
}
