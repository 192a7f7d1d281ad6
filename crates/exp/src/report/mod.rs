//! `s2v report DIR`: a self-contained report (Markdown, SVG/PNG/PDF figures, an HTML page that
//! embeds them, `summary.json` and a tidy `runs.csv`) from the run directories under `DIR`.
//!
//! The recommendation compares what a user cares about, and only claims what the seeds show:
//! * **Final performance** is each run's asymptotic value divided by a *common* baseline: the
//!   state teacher's (SAC or PPO run) mean asymptotic value on that task, or, without teacher runs, the
//!   task's maximum (100% success, DMC return 1000).
//! * **Wall-clock to a common threshold**: the first evaluation reaching 90% of that baseline,
//!   S2V counting stage 1 + stage 2.
//! * **At equal wall-clock**: S2V's final value against AAC read at the moment S2V finished
//!   (stage 1 + 2), seed by seed.
//! * The headline names the method ahead in final performance; failing that, the one ahead at
//!   equal wall-clock; failing that, the one faster to the threshold ("if wall-clock matters").
//! * A method is named better only when the two 95% CIs do not overlap (and each method has
//!   at least two seeds); otherwise the report says "no significant difference at n seeds".
//!   Returns have Student-t intervals, success rates Wilson + bootstrap ones and times bootstrap
//!   ones, which stay inside their range (see [`crate::stats`]).
//! * **Final means converged**: a "higher final performance" verdict is refused where either
//!   method is still rising at its budget's end (see [`crate::metrics`]); the verdict says
//!   which method is still rising instead of ranking final values.
//! * **Equal wall-clock needs equal time**: the verdict "at equal wall-clock" is refused where
//!   an AAC seed ran for less wall-clock than its S2V seed (stage 1 + 2); the verdict names the
//!   seed and both times instead of reading AAC's final value as its value at S2V's time.
//! * **Finished runs only**: unfinished runs are kept out unless asked for, and named (see
//!   [`crate::runs`]); the report lists the runs left out and those included unfinished.
//!
//! Across tasks it adds rliable's aggregates (see [`crate::stats`]): the IQM and mean with
//! stratified-bootstrap CIs, performance profiles and P(S2V > AAC).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;

use crate::metrics::{
    asymptotic, convergence, difficulty, interpolate, is_rising, mean_ci95, offset_curve,
    time_to_fraction, Convergence, Difficulty, EvalPoint, Interval, ASYMPTOTIC_WINDOW,
    EASY_THRESHOLD_STEPS, MIN_ASYMPTOTIC_POINTS, REACH_FRACTION,
};
use crate::paper::paper_result;
use crate::plots::{self, BarChart, BarGroup, Figure, LineChart, Series, StackRow, PALETTE};
use crate::runs::{
    load_runs, warn_left_out, LoadOptions, Method, Role, RunRecord, RunSet, RunStatus,
};
use crate::stats::{self, BootstrapCi, BOOTSTRAP_REPS, BOOTSTRAP_SEED};

mod analysis;
mod csv;
mod figures;
mod html;
mod markdown;
mod verdict;

pub use analysis::{aggregate, analyse, analyse_task, reported_visual_methods};
pub use csv::{csv_text, CSV_HEADER};
pub use markdown::seed_table;
pub use verdict::recommend;

use csv::*;
use figures::*;
use html::*;
use markdown::*;
use verdict::*;

/// What the report says about its own scale.
#[derive(Clone, Debug, Default)]
pub struct ReportOptions {
    pub title: String,
    /// One paragraph on the budget (steps, image size, encoder, machine) of the runs.
    pub scale_note: String,
}

/// What a task's scores are divided by before methods are compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BaselineSource {
    /// The mean asymptotic performance of the task's state-SAC (teacher) runs.
    Teacher,
    /// 100% success or DMC return 1000 (no teacher runs, or a teacher that scored ≤ 0).
    TaskMaximum,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Baseline {
    pub source: BaselineSource,
    /// In the task's unit.
    pub value: f64,
}

impl Baseline {
    fn phrase(&self) -> &'static str {
        match self.source {
            BaselineSource::Teacher => "the teacher's final performance",
            BaselineSource::TaskMaximum => "the task's maximum",
        }
    }
}

/// One seed of one method on one task.
/// The fewest episodes a final evaluation of a success rate may rest on (a rate from 10
/// episodes moves in steps of 10%).
pub const MIN_FINAL_EPISODES_SUCCESS: usize = 20;
/// The fewest episodes a final evaluation of a DMC return may rest on.
pub const MIN_FINAL_EPISODES_RETURN: usize = 10;

/// [`MIN_FINAL_EPISODES_SUCCESS`] or [`MIN_FINAL_EPISODES_RETURN`].
pub fn min_final_episodes(reports_success: bool) -> usize {
    if reports_success {
        MIN_FINAL_EPISODES_SUCCESS
    } else {
        MIN_FINAL_EPISODES_RETURN
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct SeedResult {
    pub seed: u64,
    /// Asymptotic performance in the task's unit.
    pub asymptotic: f64,
    /// Success rate or return / 1000.
    pub normalised: f64,
    /// `asymptotic / baseline`.
    pub of_baseline: f64,
    /// Env steps and wall-clock of the whole run, S2V counting stage 1 + 2.
    pub env_steps: u64,
    pub wall_s: f64,
    /// First evaluation at ≥ 90% of the baseline (counted as above); `None` if never.
    pub reach_env_steps: Option<u64>,
    pub reach_wall_s: Option<f64>,
    /// Seconds per phase summing to `wall_s` (S2V: `stage 1` is the teacher's whole run;
    /// `other` is wall-clock no phase timer accounted for).
    pub phases: BTreeMap<String, f64>,
    /// Evaluation points the asymptotic value averages (fewer than 3 only where the run has
    /// fewer), and the env steps (the run's own) of the first of them.
    pub asymptote_points: usize,
    pub asymptote_from_env_steps: u64,
    /// Evaluation episodes behind the asymptotic value, where recorded.
    pub episodes: Option<usize>,
    /// Episodes of the run's last evaluation (its final one), where recorded.
    pub final_episodes: Option<usize>,
    /// The asymptotic window's mean minus the stretch before it, and the curve's range (task
    /// unit); see `metrics`.
    pub rise: Option<f64>,
    pub range: f64,
    pub still_rising: bool,
    /// Reported although unfinished (at the user's request).
    pub unfinished: bool,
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
    /// Asymptotic performance as a fraction of the task's baseline.
    pub of_baseline: Interval,
    /// Mean env steps and wall-clock, counting stage 1 for S2V.
    pub env_steps: f64,
    pub wall_s: f64,
    /// Seeds that reached 90% of the baseline, and the times of those that did.
    pub reached: usize,
    pub reach_env_steps: Option<Interval>,
    pub reach_wall_s: Option<Interval>,
    /// Mean seconds per phase (see `SeedResult::phases`).
    pub phases: BTreeMap<String, f64>,
    /// Seeds whose asymptotic value averages fewer than 3 evaluation points (all they have).
    pub few_points_seeds: Vec<u64>,
    /// Seeds whose final evaluation has fewer episodes than the protocol asks
    /// ([`MIN_FINAL_EPISODES_SUCCESS`] for success rates, [`MIN_FINAL_EPISODES_RETURN`] for
    /// returns), with how many it has.
    pub few_episodes_seeds: Vec<(u64, usize)>,
    /// The seeds' mean rise over the stretch before their asymptotic window (task unit).
    pub rise: Option<f64>,
    /// Still rising at its budget's end: `rise` above the tolerance (see `metrics`).
    pub still_rising: bool,
    /// Seeds that are still rising on their own.
    pub rising_seeds: Vec<u64>,
    /// Seeds reported although unfinished.
    pub unfinished_seeds: Vec<u64>,
    /// S2V learnt from the task's scripted solution (stage 1 costs zero).
    pub scripted_teacher: bool,
    pub per_seed: Vec<SeedResult>,
}

/// The recommendation for one task, as data (for tests and `summary.json`) and as a sentence.
#[derive(Clone, Debug, Serialize)]
pub struct Verdict {
    /// The method whose final performance is higher with non-overlapping 95% CIs.
    pub final_winner: Option<Method>,
    /// The method that reaches the common threshold sooner in wall-clock, significantly (or
    /// that reaches it in every seed while the other never does).
    pub faster: Option<Method>,
    /// The method ahead when AAC is read at S2V's wall-clock (stage 1 + 2), with separated
    /// 95% CIs: what a user with S2V's compute budget gets from each.
    pub at_equal_wall_clock: Option<Method>,
    /// Methods still rising at their budget's end: no final-performance ranking.
    pub still_rising: Vec<Method>,
    /// Why no equal-wall-clock verdict is given, where one is refused (an AAC seed ran
    /// shorter than its S2V seed).
    pub equal_wall_clock_refused: Option<String>,
    pub text: String,
}

/// Both methods at the same wall-clock: S2V when it finished (stage 1 + 2) against a
/// visual-RL method (AAC or DrQ-v2) at that moment of its own run, the comparison a user with
/// a fixed compute budget cares about.
#[derive(Clone, Debug, Serialize)]
pub struct EqualWallClock {
    /// The visual-RL method read at S2V's wall-clock.
    pub method: Method,
    /// S2V's mean total wall-clock (stage 1 + 2), seconds.
    pub wall_s: f64,
    /// S2V's final performance as a fraction of the baseline.
    pub s2v: Interval,
    /// The visual-RL method's performance at the S2V run's wall-clock, seed by seed (its evaluation curve
    /// interpolated in wall-clock; its final value where it ran shorter), as a fraction of the
    /// baseline.
    pub visual: Interval,
    /// Its seeds that finished before their S2V seed did (their final value is used).
    pub visual_shorter: usize,
    pub per_seed: Vec<EqualWallSeed>,
}

/// One visual-RL seed at the wall-clock of the S2V run with the same seed.
#[derive(Clone, Debug, Serialize)]
pub struct EqualWallSeed {
    pub seed: u64,
    /// The S2V run's total wall-clock (stage 1 + 2), or S2V's mean without a run of this seed.
    pub wall_s: f64,
    /// That S2V run's final performance as a fraction of the baseline.
    pub s2v: Option<f64>,
    /// Its performance at `wall_s`, as a fraction of the baseline.
    pub visual: f64,
    /// The visual-RL run's own wall-clock.
    pub visual_wall_s: f64,
    /// It ended before `wall_s`: `visual` is its final value, not its value at S2V's time.
    pub visual_shorter: bool,
    /// Episodes of the evaluation that reading rests on, where recorded.
    pub episodes: Option<usize>,
}

#[derive(Clone, Debug, Serialize)]
pub struct TaskResult {
    pub task: String,
    pub benchmark: String,
    pub unit: String,
    /// The task's maximum score: 100 (success, in percent) or DMC return 1000.
    pub maximum: f64,
    pub difficulty: Difficulty,
    /// Why, in words (which teacher seeds converged, are still rising or never learned).
    pub difficulty_reason: String,
    /// Each teacher seed's convergence, from which `difficulty` follows.
    pub teacher_convergence: Vec<(u64, Convergence)>,
    pub baseline: Baseline,
    /// 90% of the baseline, in the task's unit.
    pub threshold: f64,
    pub methods: Vec<MethodResult>,
    /// S2V against each visual-RL method (AAC, DrQ-v2) that has runs of this task, in the
    /// method table's order; AAC's entry is there even without AAC runs (its verdict then
    /// says what is missing), so every task has a recommendation.
    pub comparisons: Vec<Comparison>,
}

/// S2V against one visual-RL method on one task.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    pub visual: Method,
    /// `None` unless the task has both S2V and this method's runs.
    pub equal_wall_clock: Option<EqualWallClock>,
    pub verdict: Verdict,
}

impl TaskResult {
    pub fn method(&self, m: Method) -> Option<&MethodResult> {
        self.methods.iter().find(|r| r.method == m)
    }

    /// The task's stage-1 teacher results: the first teacher row of the method table with
    /// runs (SAC, else PPO: whichever `compare --teacher` ran).
    pub fn teacher(&self) -> Option<&MethodResult> {
        Method::with_role(Role::Teacher).find_map(|m| self.method(m))
    }

    /// The S2V student's results.
    pub fn student(&self) -> Option<&MethodResult> {
        self.method(Method::student())
    }

    /// S2V against `visual`, if the task has that comparison.
    pub fn comparison(&self, visual: Method) -> Option<&Comparison> {
        self.comparisons.iter().find(|c| c.visual == visual)
    }

    /// The comparison with AAC, the paper's visual-RL method (always present).
    pub fn aac(&self) -> &Comparison {
        self.comparison(Method::Aac)
            .expect("every task has its AAC comparison")
    }

    /// The recommendation of S2V against AAC.
    pub fn verdict(&self) -> &Verdict {
        &self.aac().verdict
    }
}

/// rliable-style aggregates of one method over the tasks both S2V and the visual-RL method
/// of its [`Aggregates`] were run on.
#[derive(Clone, Debug, Serialize)]
pub struct MethodAggregate {
    pub method: Method,
    pub runs: usize,
    /// Over normalised scores (success rate or return / 1000), runs of all tasks pooled.
    pub mean: Option<BootstrapCi>,
    pub iqm: Option<BootstrapCi>,
    /// Fraction of runs with normalised score > τ, at `Aggregates::taus`.
    pub profile: Option<Vec<BootstrapCi>>,
}

/// S2V against one visual-RL method over the tasks both were run on (one per visual-RL method
/// in the report: AAC always, the others where they have runs).
#[derive(Clone, Debug, Serialize)]
pub struct Aggregates {
    /// The visual-RL method S2V is aggregated against.
    pub visual: Method,
    /// Tasks with both S2V and `visual` runs: the only ones aggregated.
    pub tasks: Vec<String>,
    /// S2V's, then `visual`'s.
    pub methods: Vec<MethodAggregate>,
    /// P(S2V > `visual`): per task over all seed pairs, averaged over tasks.
    pub p_s2v_over_visual: Option<BootstrapCi>,
    pub taus: Vec<f64>,
    pub bootstrap_reps: usize,
    pub bootstrap_seed: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct ReportSummary {
    pub out_dir: PathBuf,
    pub tasks: Vec<TaskResult>,
    /// S2V against each visual-RL method, AAC's first ([`ReportSummary::aggregates_vs`]).
    pub aggregates: Vec<Aggregates>,
    /// Runs reported.
    pub runs: usize,
    /// Runs reported although unfinished (`LoadOptions::include_unfinished`).
    pub included_unfinished: Vec<RunNote>,
    /// Runs kept out of every table: unfinished, or without an evaluation point.
    pub left_out: Vec<RunNote>,
    /// `compare`'s moved-aside earlier attempts (`<dir>.interrupted-<n>`), not read.
    pub set_aside: Vec<PathBuf>,
}

impl ReportSummary {
    /// The aggregates of S2V against the visual-RL method `m`, where the report has them.
    pub fn aggregates_vs(&self, m: Method) -> Option<&Aggregates> {
        self.aggregates.iter().find(|a| a.visual == m)
    }
}

/// A run the report names outside its tables, and why.
#[derive(Clone, Debug, Serialize)]
pub struct RunNote {
    pub path: PathBuf,
    pub task: String,
    pub method: Method,
    pub seed: u64,
    pub why: String,
}

impl RunNote {
    fn of(r: &RunRecord, why: String) -> Self {
        RunNote {
            path: r.path.clone(),
            task: r.task.clone(),
            method: r.method,
            seed: r.seed,
            why,
        }
    }
}

fn benchmark_of(task: &str) -> String {
    s2v_envs::suite_label(task)
}

fn slug(task: &str) -> String {
    task.replace(['/', ' '], "_")
}

/// The paper's cross-benchmark scale: 100 (success, in percent) or DMC return 1000.
fn task_maximum(reports_success: bool) -> f64 {
    if reports_success {
        100.0
    } else {
        1000.0
    }
}

/// A run's curve as S2V counts it: stage-2 points shifted by the teacher's cost.
fn counted_curve(r: &RunRecord) -> Vec<EvalPoint> {
    match (r.method, r.teacher_cost) {
        (m, Some((steps, wall))) if m.role() == Role::Student => {
            offset_curve(&r.curve, steps, wall)
        }
        _ => r.curve.clone(),
    }
}

fn counted_total(r: &RunRecord) -> (u64, f64) {
    match (r.method, r.teacher_cost) {
        (m, Some((s, w))) if m.role() == Role::Student => (r.total_env_steps + s, r.wall_s + w),
        _ => (r.total_env_steps, r.wall_s),
    }
}

/// Stage 1 (for S2V), the run's phase timers, and the wall-clock they leave unaccounted.
fn counted_phases(r: &RunRecord) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    if let (Role::Student, Some((_, w))) = (r.method.role(), r.teacher_cost) {
        out.insert(STAGE1.to_string(), w);
    }
    let mut timed = 0.0;
    for (k, v) in &r.phases {
        out.insert(k.clone(), *v);
        timed += v;
    }
    out.insert(OTHER.to_string(), (r.wall_s - timed).max(0.0));
    out
}

const STAGE1: &str = "stage 1 (teacher)";
const OTHER: &str = "other";

fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        0.0
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

/// Writes the report for the finished runs under `root` into `out` and returns what it found
/// ([`write_report_with`] with the default [`LoadOptions`]).
pub fn write_report(root: &Path, out: &Path, opts: &ReportOptions) -> Result<ReportSummary> {
    write_report_with(root, out, opts, &LoadOptions::default())
}

/// The runs under `root` that `load` selects; an error when none is left to report.
fn reportable(root: &Path, load: &LoadOptions) -> Result<RunSet> {
    let set = load_runs(root, load)?;
    warn_left_out(&set);
    if set.runs.is_empty() {
        let unfinished = set
            .left_out
            .iter()
            .filter(|r| !r.status.is_finished() && !r.curve.is_empty())
            .count();
        anyhow::ensure!(
            unfinished == 0,
            "no finished runs under {}: {unfinished} unfinished run(s) with evaluations were left \
             out (see the warnings above); let them finish, or report them as unfinished \
             (`s2v report --include-unfinished`)",
            root.display()
        );
        anyhow::bail!(
            "no run directories (meta.json + metrics.jsonl) with an evaluation under {}",
            root.display()
        );
    }
    Ok(set)
}

/// Writes the report for the runs under `root` that `load` selects into `out`.
pub fn write_report_with(
    root: &Path,
    out: &Path,
    opts: &ReportOptions,
    load: &LoadOptions,
) -> Result<ReportSummary> {
    let set = reportable(root, load)?;
    let runs = &set.runs;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let (tasks, aggregates) = analyse(runs);
    for t in &tasks {
        let mut by_method: BTreeMap<Method, Vec<&RunRecord>> = BTreeMap::new();
        for r in runs.iter().filter(|r| r.task == t.task) {
            by_method.entry(r.method).or_default().push(r);
        }
        curve_figures(out, t, &by_method)?;
    }
    overview_figure(out, &tasks)?;
    breakdown_figure(out, &tasks)?;
    for agg in &aggregates {
        profile_figure(out, agg)?;
        aggregates_figure(out, agg)?;
    }
    write_csv_rows(&out.join("runs.csv"), runs, &tasks)?;
    let summary = ReportSummary {
        out_dir: out.to_path_buf(),
        tasks,
        aggregates,
        runs: runs.len(),
        included_unfinished: set
            .included_unfinished()
            .map(|r| match &r.status {
                RunStatus::Unfinished { why } => RunNote::of(r, why.clone()),
                _ => RunNote::of(r, String::new()),
            })
            .collect(),
        left_out: set
            .left_out
            .iter()
            .map(|r| RunNote::of(r, crate::runs::left_out_reason(r)))
            .collect(),
        set_aside: set.set_aside.clone(),
    };
    let markdown = markdown(&summary, opts);
    write_atomic(&out.join("report.md"), markdown.as_bytes())?;
    write_atomic(
        &out.join("index.html"),
        html(&summary, opts, out).as_bytes(),
    )?;
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    Ok(summary)
}

/// The tidy export alone: one row per (task, method, seed, evaluation point) of the finished
/// runs under `root`, written to `path`. Returns the number of data rows.
pub fn write_csv(root: &Path, path: &Path) -> Result<usize> {
    write_csv_with(root, path, &LoadOptions::default())
}

/// [`write_csv`] of the runs that `load` selects.
pub fn write_csv_with(root: &Path, path: &Path, load: &LoadOptions) -> Result<usize> {
    let set = reportable(root, load)?;
    let (tasks, _) = analyse(&set.runs);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    write_csv_rows(path, &set.runs, &tasks)
}

/// The one atomic write (`s2v_learn::fsutil`), with the file named in its error.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    s2v_learn::fsutil::atomic_write(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}
