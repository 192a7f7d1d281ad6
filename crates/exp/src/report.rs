//! `s2v report DIR`: a self-contained report (Markdown, SVG/PNG figures, an HTML page that
//! embeds them) from the run directories under `DIR`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;

use crate::metrics::{
    self, asymptotic, difficulty, interpolate, mean_ci95, offset_curve, time_to_fraction,
    Difficulty, EvalPoint, Interval, ASYMPTOTIC_WINDOW, EASY_THRESHOLD_STEPS, REACH_FRACTION,
};
use crate::paper::paper_result;
use crate::plots::{self, BarChart, BarGroup, Figure, LineChart, Series, PALETTE};
use crate::runs::{find_runs, Method, RunRecord};

/// What the report says about its own scale.
#[derive(Clone, Debug, Default)]
pub struct ReportOptions {
    pub title: String,
    /// One paragraph on the budget (steps, image size, encoder, machine) of the runs.
    pub scale_note: String,
}

/// Per-method results of one task.
#[derive(Clone, Debug, Serialize)]
pub struct MethodResult {
    pub method: Method,
    pub seeds: usize,
    /// Asymptotic performance across seeds, in the task's unit.
    pub asymptotic: Interval,
    /// Normalised (success rate or return / 1000).
    pub normalised: Interval,
    /// Mean env steps and wall-clock, counting stage 1 for S2V.
    pub env_steps: f64,
    pub wall_s: f64,
    /// Mean time to reach 90% of the method's own asymptotic performance.
    pub reach_env_steps: Option<f64>,
    pub reach_wall_s: Option<f64>,
    /// Mean seconds per phase (S2V: stage 1 + stage 2).
    pub phases: BTreeMap<String, f64>,
    /// True when some seed's asymptotic window held no evaluation point.
    pub window_fallback: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct TaskResult {
    pub task: String,
    pub benchmark: String,
    pub unit: String,
    pub difficulty: Difficulty,
    pub methods: Vec<MethodResult>,
    pub recommendation: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct ReportSummary {
    pub out_dir: PathBuf,
    pub tasks: Vec<TaskResult>,
    pub runs: usize,
}

fn benchmark_of(task: &str) -> String {
    match task.split('/').next().unwrap_or("") {
        "dmc" => "DMControl".into(),
        "adroit" => "Adroit".into(),
        "maniskill" => "ManiSkill".into(),
        other => other.to_string(),
    }
}

fn slug(task: &str) -> String {
    task.replace(['/', ' '], "_")
}

/// A run's curve as S2V counts it: stage-2 points shifted by the teacher's cost.
fn counted_curve(r: &RunRecord) -> Vec<EvalPoint> {
    match (r.method, r.teacher_cost) {
        (Method::Dagger, Some((steps, wall))) => offset_curve(&r.curve, steps, wall),
        _ => r.curve.clone(),
    }
}

fn counted_total(r: &RunRecord) -> (u64, f64) {
    let (s, w) = r.teacher_cost.unwrap_or((0, 0.0));
    match r.method {
        Method::Dagger => metrics::s2v_totals((s, w), (r.total_env_steps, r.wall_s)),
        _ => (r.total_env_steps, r.wall_s),
    }
}

fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

fn method_result(method: Method, runs: &[&RunRecord], teachers: &[&RunRecord]) -> MethodResult {
    let mut asym = Vec::new();
    let mut norm = Vec::new();
    let mut fallback = false;
    let (mut reach_steps, mut reach_wall) = (Vec::new(), Vec::new());
    for r in runs {
        if let Some(a) = asymptotic(&r.curve, r.total_env_steps, ASYMPTOTIC_WINDOW) {
            asym.push(a.value);
            norm.push(r.normalise(a.value));
            fallback |= a.points_in_window == 0;
            if let Some((s, w)) = time_to_fraction(&counted_curve(r), REACH_FRACTION, a.value) {
                reach_steps.push(s as f64);
                reach_wall.push(w);
            }
        }
    }
    let totals: Vec<(u64, f64)> = runs.iter().map(|r| counted_total(r)).collect();
    let mut phases: BTreeMap<String, f64> = BTreeMap::new();
    for r in runs {
        for (k, v) in &r.phases {
            *phases.entry(k.clone()).or_default() += v / runs.len() as f64;
        }
    }
    if method == Method::Dagger && !teachers.is_empty() {
        for t in teachers {
            for (k, v) in &t.phases {
                *phases.entry(k.clone()).or_default() += v / teachers.len() as f64;
            }
        }
    }
    MethodResult {
        method,
        seeds: runs.len(),
        asymptotic: mean_ci95(&asym),
        normalised: mean_ci95(&norm),
        env_steps: mean(&totals.iter().map(|t| t.0 as f64).collect::<Vec<_>>()).unwrap_or(0.0),
        wall_s: mean(&totals.iter().map(|t| t.1).collect::<Vec<_>>()).unwrap_or(0.0),
        reach_env_steps: (reach_steps.len() == runs.len())
            .then(|| mean(&reach_steps))
            .flatten(),
        reach_wall_s: (reach_wall.len() == runs.len())
            .then(|| mean(&reach_wall))
            .flatten(),
        phases,
        window_fallback: fallback,
    }
}

/// The paper's decision rules, applied to measured numbers (normalised scores).
pub fn recommend(s2v: Option<&MethodResult>, aac: Option<&MethodResult>) -> String {
    let (Some(s), Some(a)) = (s2v, aac) else {
        return "not enough runs: both S2V and AAC are needed for a recommendation".into();
    };
    let (sv, av) = (s.normalised.mean, a.normalised.mean);
    let gap = sv - av;
    let nums = format!("S2V {sv:.2} vs AAC {av:.2} normalised");
    if av < 0.1 && sv >= 0.1 {
        return format!("**S2V DAgger** — visual RL fails here ({nums}).");
    }
    if gap > 0.1 {
        return format!("**S2V DAgger** — visual RL is far behind ({nums}, gap {gap:+.2}).");
    }
    if gap < -0.1 {
        return format!("**Visual RL (AAC)** — S2V falls short ({nums}, gap {gap:+.2}).");
    }
    let solved = sv >= 0.1 && av >= 0.1;
    match (s.reach_wall_s, a.reach_wall_s) {
        (Some(sw), Some(aw)) if solved && sw < aw => format!(
            "**S2V DAgger if wall-clock matters** — the methods tie ({nums}) and S2V reaches 90% of its final \
             performance in {sw:.0} s vs {aw:.0} s for AAC (stage 1 + 2 counted); visual RL if no state is available."
        ),
        _ => format!(
            "**Either; visual RL (AAC) if no state is available** — the methods tie ({nums}) and S2V is not faster \
             in wall-clock here."
        ),
    }
}

type Line = Vec<(f64, f64)>;
type Band = Vec<(f64, f64, f64)>;
/// An x axis of a learning-curve figure: file suffix, label, value of a point on it.
type Axis = (&'static str, &'static str, fn(&EvalPoint) -> f64);

/// Mean and 95% CI per grid point over seeds.
fn banded(curves: &[Vec<EvalPoint>], grid: &[f64], key: fn(&EvalPoint) -> f64) -> (Line, Band) {
    let mut line = Vec::new();
    let mut band = Vec::new();
    for &x in grid {
        // A curve contributes only inside its own range (S2V's starts after stage 1).
        let values: Vec<f64> = curves
            .iter()
            .filter(|c| {
                let lo = c.iter().map(key).fold(f64::INFINITY, f64::min);
                let hi = c.iter().map(key).fold(f64::NEG_INFINITY, f64::max);
                x >= lo && x <= hi
            })
            .filter_map(|c| interpolate(c, x, key))
            .collect();
        if values.is_empty() {
            continue;
        }
        let ci = mean_ci95(&values);
        line.push((x, ci.mean));
        if let (Some(lo), Some(hi)) = (ci.lo, ci.hi) {
            band.push((x, lo, hi));
        }
    }
    (line, band)
}

fn grid(max: f64) -> Vec<f64> {
    (0..=200).map(|i| max * i as f64 / 200.0).collect()
}

fn method_color(m: Method) -> plotters::style::RGBColor {
    match m {
        Method::Dagger => PALETTE[0],
        Method::Aac => PALETTE[1],
        Method::Sac | Method::Ppo => PALETTE[2],
    }
}

fn curve_figures(
    dir: &Path,
    task: &str,
    unit: &str,
    by_method: &BTreeMap<Method, Vec<&RunRecord>>,
) -> Result<()> {
    let axes: [Axis; 2] = [
        ("steps", "environment steps", |p| p.env_steps as f64),
        ("wall", "wall-clock (s)", |p| p.wall_s),
    ];
    for (suffix, x_label, key) in axes {
        let mut series = Vec::new();
        for (method, runs) in by_method {
            let curves: Vec<Vec<EvalPoint>> = runs.iter().map(|r| counted_curve(r)).collect();
            let max = curves
                .iter()
                .flat_map(|c| c.iter().map(key))
                .fold(0.0, f64::max);
            let (points, band) = banded(&curves, &grid(max), key);
            series.push(Series {
                name: format!("{} (n={})", method.label(), runs.len()),
                color: method_color(*method),
                dashed: *method == Method::Sac,
                points,
                band,
            });
        }
        let title = format!("{task}: evaluation {unit}");
        let chart = LineChart {
            title: &title,
            x_label,
            y_label: unit,
            series: &series,
        };
        plots::save(
            dir,
            &format!("curves_{suffix}_{}", slug(task)),
            &Figure::Lines(chart),
        )?;
    }
    Ok(())
}

/// Writes the report for the runs under `root` into `out` and returns what it found.
pub fn write_report(root: &Path, out: &Path, opts: &ReportOptions) -> Result<ReportSummary> {
    let runs = find_runs(root)?;
    anyhow::ensure!(
        !runs.is_empty(),
        "no run directories (meta.json + metrics.jsonl) under {}",
        root.display()
    );
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut by_task: BTreeMap<String, BTreeMap<Method, Vec<&RunRecord>>> = BTreeMap::new();
    for r in &runs {
        by_task
            .entry(r.task.clone())
            .or_default()
            .entry(r.method)
            .or_default()
            .push(r);
    }

    let mut tasks = Vec::new();
    for (task, by_method) in &by_task {
        let any = by_method.values().next().and_then(|v| v.first()).unwrap();
        let unit = if any.reports_success {
            "success rate (%)"
        } else {
            "return"
        }
        .to_string();
        let teachers: Vec<&RunRecord> = by_method.get(&Method::Sac).cloned().unwrap_or_default();
        let methods: Vec<MethodResult> = by_method
            .iter()
            .map(|(m, rs)| method_result(*m, rs, &teachers))
            .collect();
        let diff = teachers
            .iter()
            .map(|t| {
                let norm: Vec<EvalPoint> = t
                    .curve
                    .iter()
                    .map(|p| EvalPoint {
                        value: t.normalise(p.value),
                        ..*p
                    })
                    .collect();
                difficulty(&norm, t.total_env_steps, EASY_THRESHOLD_STEPS)
            })
            .max_by_key(|d| match d {
                Difficulty::Hard => 2,
                Difficulty::Easy => 1,
                Difficulty::Undetermined => 0,
            })
            .unwrap_or(Difficulty::Undetermined);
        let find = |m: Method| methods.iter().find(|r| r.method == m);
        let recommendation = recommend(find(Method::Dagger), find(Method::Aac));
        curve_figures(out, task, &unit, by_method)?;
        tasks.push(TaskResult {
            task: task.clone(),
            benchmark: benchmark_of(task),
            unit,
            difficulty: diff,
            methods,
            recommendation,
        });
    }

    overview_figure(out, &tasks)?;
    breakdown_figure(out, &tasks)?;
    let summary = ReportSummary {
        out_dir: out.to_path_buf(),
        tasks,
        runs: runs.len(),
    };
    let markdown = markdown(&summary, opts);
    write_atomic(&out.join("report.md"), markdown.as_bytes())?;
    write_atomic(
        &out.join("index.html"),
        html(&summary, opts, out)?.as_bytes(),
    )?;
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    Ok(summary)
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("part");
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))
}

fn overview_figure(out: &Path, tasks: &[TaskResult]) -> Result<()> {
    let methods = [Method::Dagger, Method::Aac];
    let names: Vec<String> = methods.iter().map(|m| m.label().to_string()).collect();
    let mut groups: BTreeMap<String, Vec<&TaskResult>> = BTreeMap::new();
    for t in tasks {
        groups.entry(t.benchmark.clone()).or_default().push(t);
        let d = match t.difficulty {
            Difficulty::Easy => "easy",
            Difficulty::Hard => "hard",
            Difficulty::Undetermined => "undetermined",
        };
        groups.entry(format!("{d} tasks")).or_default().push(t);
    }
    let bar_groups: Vec<BarGroup> = groups
        .iter()
        .map(|(label, ts)| BarGroup {
            label: label.clone(),
            bars: methods
                .iter()
                .map(|m| {
                    let means: Vec<f64> = ts
                        .iter()
                        .filter_map(|t| t.methods.iter().find(|r| r.method == *m))
                        .map(|r| r.normalised.mean)
                        .collect();
                    (!means.is_empty()).then(|| {
                        let ci = mean_ci95(&means);
                        // One task: show that task's across-seed CI.
                        let single = (ts.len() == 1)
                            .then(|| ts[0].methods.iter().find(|r| r.method == *m))
                            .flatten()
                            .and_then(|r| Some((r.normalised.lo?, r.normalised.hi?)));
                        (ci.mean, single.or_else(|| Some((ci.lo?, ci.hi?))))
                    })
                })
                .collect(),
        })
        .collect();
    let chart = BarChart {
        title: "Normalised asymptotic performance (95% CI)",
        y_label: "success rate or return / 1000",
        methods: &names,
        groups: &bar_groups,
    };
    plots::save(out, "overview", &Figure::Bars(chart))
}

const PHASES: [&str; 5] = ["collect", "render", "update", "eval", "checkpoint"];

fn breakdown_figure(out: &Path, tasks: &[TaskResult]) -> Result<()> {
    let phases: Vec<String> = PHASES.iter().map(|s| s.to_string()).collect();
    let mut rows = Vec::new();
    for t in tasks {
        for m in &t.methods {
            if m.method.is_teacher() {
                continue;
            }
            let secs = PHASES
                .iter()
                .map(|p| m.phases.get(*p).copied().unwrap_or(0.0))
                .collect();
            let short = match m.method {
                Method::Dagger => "S2V",
                Method::Aac => "AAC",
                Method::Sac => "SAC",
                Method::Ppo => "PPO",
            };
            rows.push((
                format!("{} {short}", t.task.split('/').nth(1).unwrap_or(&t.task)),
                secs,
            ));
        }
    }
    plots::save(
        out,
        "wallclock_breakdown",
        &Figure::Stacked {
            title: "Wall-clock by phase (S2V counts stage 1 + 2)",
            phases: &phases,
            rows: &rows,
        },
    )
}

fn cell(r: Option<&MethodResult>) -> String {
    r.map(|r| r.asymptotic.format(2) + if r.window_fallback { "†" } else { "" })
        .unwrap_or_else(|| "—".into())
}

fn markdown(s: &ReportSummary, opts: &ReportOptions) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", opts.title);
    if !opts.scale_note.is_empty() {
        let _ = writeln!(md, "{}\n", opts.scale_note);
    }
    let _ = writeln!(md, "{} runs, {} tasks. Asymptotic performance = mean of the evaluation points in the last 3% of env steps; mean over seeds [95% Student-t CI].\n", s.runs, s.tasks.len());
    let _ = writeln!(md, "## Asymptotic performance\n");
    let _ = writeln!(md, "| Task | Difficulty | S2V DAgger | Visual RL (AAC) | State SAC (teacher) | Paper S2V | Paper AAC |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for t in &s.tasks {
        let find = |m| t.methods.iter().find(|r| r.method == m);
        let paper = paper_result(&t.task);
        let fmt = |x: (f64, f64, f64)| format!("{:.2} [{:.2}, {:.2}]", x.0, x.1, x.2);
        let _ = writeln!(
            md,
            "| {} | {:?} | {} | {} | {} | {} | {} |",
            t.task,
            t.difficulty,
            cell(find(Method::Dagger)),
            cell(find(Method::Aac)),
            cell(find(Method::Sac)),
            paper.map(|p| fmt(p.s2v)).unwrap_or_else(|| "—".into()),
            paper.map(|p| fmt(p.aac)).unwrap_or_else(|| "—".into()),
        );
    }
    let _ = writeln!(md, "\nUnits: return for DMControl, success rate (%) for Adroit and ManiSkill. † = no evaluation point fell in the last 3% of steps; the last point was used.\n");
    let _ = writeln!(md, "## Cost\n");
    let _ = writeln!(md, "| Task | Method | Env steps | Wall-clock (s) | To 90% (steps) | To 90% (s) | collect / render / update / eval (s) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for t in &s.tasks {
        for m in &t.methods {
            let p = |k: &str| m.phases.get(k).copied().unwrap_or(0.0);
            let _ = writeln!(
                md,
                "| {} | {} | {:.0} | {:.1} | {} | {} | {:.1} / {:.1} / {:.1} / {:.1} |",
                t.task,
                m.method.label(),
                m.env_steps,
                m.wall_s,
                m.reach_env_steps
                    .map(|x| format!("{x:.0}"))
                    .unwrap_or_else(|| "—".into()),
                m.reach_wall_s
                    .map(|x| format!("{x:.1}"))
                    .unwrap_or_else(|| "—".into()),
                p("collect"),
                p("render"),
                p("update"),
                p("eval"),
            );
        }
    }
    let _ = writeln!(md, "\n## Recommendation per task\n");
    for t in &s.tasks {
        let _ = writeln!(
            md,
            "- **{}** ({:?}): {}",
            t.task, t.difficulty, t.recommendation
        );
    }
    let _ = writeln!(md, "\n## Figures\n");
    let _ = writeln!(
        md,
        "![overview](overview.svg)\n\n![wall-clock breakdown](wallclock_breakdown.svg)\n"
    );
    for t in &s.tasks {
        let _ = writeln!(
            md,
            "![{0} vs env steps](curves_steps_{1}.svg) ![{0} vs wall-clock](curves_wall_{1}.svg)\n",
            t.task,
            slug(&t.task)
        );
    }
    md
}

fn html(s: &ReportSummary, opts: &ReportOptions, out: &Path) -> Result<String> {
    let md = markdown(s, opts);
    let mut body = String::new();
    let mut in_table = false;
    for line in md.lines() {
        if line.starts_with("|---") {
            continue;
        }
        if let Some(row) = line.strip_prefix('|') {
            if !in_table {
                body.push_str("<table>\n");
                in_table = true;
            }
            let cells: Vec<&str> = row
                .trim_end_matches('|')
                .split('|')
                .map(str::trim)
                .collect();
            let _ = writeln!(
                body,
                "<tr>{}</tr>",
                cells
                    .iter()
                    .map(|c| format!("<td>{}</td>", inline(c)))
                    .collect::<String>()
            );
            continue;
        }
        if in_table {
            body.push_str("</table>\n");
            in_table = false;
        }
        if let Some(h) = line.strip_prefix("## ") {
            let _ = writeln!(body, "<h2>{}</h2>", inline(h));
        } else if let Some(h) = line.strip_prefix("# ") {
            let _ = writeln!(body, "<h1>{}</h1>", inline(h));
        } else if let Some(item) = line.strip_prefix("- ") {
            let _ = writeln!(body, "<p>• {}</p>", inline(item));
        } else if line.starts_with("![") {
            for part in line.split(") ") {
                if let Some(file) = part.split('(').nth(1) {
                    let file = file.trim_end_matches(')');
                    let svg = std::fs::read_to_string(out.join(file)).unwrap_or_default();
                    let _ = writeln!(body, "<figure>{svg}</figure>");
                }
            }
        } else if !line.is_empty() {
            let _ = writeln!(body, "<p>{}</p>", inline(line));
        }
    }
    if in_table {
        body.push_str("</table>\n");
    }
    Ok(format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{}</title><style>\
         body{{font-family:DejaVu Sans,sans-serif;max-width:1500px;margin:2em auto;padding:0 1em}}\
         table{{border-collapse:collapse;margin:1em 0}}td{{border:1px solid #bbb;padding:4px 8px}}\
         tr:first-child td{{font-weight:bold;background:#f0f0f0}}figure{{display:inline-block;margin:0.5em}}\
         </style></head><body>\n{body}</body></html>\n",
        escape(&opts.title)
    ))
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// `**bold**` to `<b>` after escaping.
fn inline(s: &str) -> String {
    let escaped = escape(s);
    let mut out = String::new();
    for (i, part) in escaped.split("**").enumerate() {
        if i % 2 == 1 {
            let _ = write!(out, "<b>{part}</b>");
        } else {
            out.push_str(part);
        }
    }
    out
}
