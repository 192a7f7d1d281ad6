//! `s2v compare`: for each task and seed, stage 1 (state SAC, or PPO with `--teacher ppo`)
//! → stage 2 (DAgger from that seed's teacher, or from the task's scripted solution with
//! `--teacher scripted`, which has no stage-1 run), and AAC, as separate `s2v train`
//! processes.
//!
//! Layout: `<out>/<task>/<method>/seed<k>/` (a run directory each) with `<dir>.log` beside it.
//! A run is *finished* when its `done.json` marker exists (written after the trainer exits
//! successfully); a rerun skips it. An unfinished run with a checkpoint is resumed; one
//! without a checkpoint is moved aside to `<dir>.interrupted-<n>` (nothing is deleted) and
//! started again. DAgger waits for its seed's SAC run.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

use crate::runs::{Method, Role};

/// The paper's five DMC tasks.
pub const DMC_PAPER: [&str; 5] = [
    "dmc/walker-run",
    "dmc/swimmer-swimmer6",
    "dmc/hopper-hop",
    "dmc/acrobot-swingup",
    "dmc/humanoid-walk",
];

/// The paper's 16 tasks, with the reward versions its teachers used.
pub const PAPER: [&str; 16] = [
    "maniskill/pick-cube-v1",
    "maniskill/stack-cube-v1",
    "maniskill/open-cabinet-drawer-v1",
    "maniskill/pick-clutter-v1",
    "maniskill/turn-faucet-v0",
    "maniskill/pick-single-v1",
    "maniskill/peg-insertion-side-v1",
    "maniskill/move-bucket-v1",
    "dmc/walker-run",
    "dmc/swimmer-swimmer6",
    "dmc/hopper-hop",
    "dmc/acrobot-swingup",
    "dmc/humanoid-walk",
    "adroit/hammer-v1",
    "adroit/pen-v1",
    "adroit/relocate-v1",
];

/// Expands `--suite` names; unknown names are an error naming the known ones.
pub fn suite(name: &str) -> Result<Vec<String>> {
    Ok(match name {
        "dmc-paper" => DMC_PAPER.iter().map(|s| s.to_string()).collect(),
        "paper" => PAPER.iter().map(|s| s.to_string()).collect(),
        other => bail!("unknown suite '{other}'; known suites: dmc-paper, paper"),
    })
}

/// Per-method extra `--set` overrides, by method: a task's preset layer (`compare --preset
/// cpu`), then every task's (budgets, threads, the user's `--set-<method>`), so the later
/// ones win. A method without an entry gets none.
#[derive(Clone, Debug, Default)]
pub struct MethodSets {
    every_task: BTreeMap<Method, Vec<String>>,
    task_layer: BTreeMap<(String, Method), Vec<String>>,
}

impl MethodSets {
    /// `sets` for `m` on every task (any earlier ones replaced).
    pub fn with(mut self, m: Method, sets: Vec<String>) -> Self {
        self.every_task.insert(m, sets);
        self
    }
    /// `sets` for `m` on `task` alone, applied before the every-task ones (any earlier
    /// ones replaced).
    pub fn with_task_layer(mut self, task: &str, m: Method, sets: Vec<String>) -> Self {
        self.task_layer.insert((task.to_string(), m), sets);
        self
    }
    /// Every override of `m` on `task`, in the order they apply.
    pub fn of(&self, task: &str, m: Method) -> Vec<String> {
        let layer = self.task_layer.get(&(task.to_string(), m));
        let every = self.every_task.get(&m);
        layer.into_iter().chain(every).flatten().cloned().collect()
    }
}

/// One `s2v train` invocation.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    pub task: String,
    pub seed: u64,
    pub method: Method,
    pub dir: PathBuf,
    /// Index of the job this one needs finished first (DAgger → its teacher's run; a
    /// wall-clock-matched AAC → its seed's DAgger student).
    pub after: Option<usize>,
    /// Arguments after `s2v`.
    pub args: Vec<String>,
    /// An AAC run whose budget follows its seed's measured S2V run (`--aac-budget matched`).
    pub matched: Option<Matched>,
}

/// How `compare` budgets the visual-RL (AAC) runs (`--aac-budget`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AacBudget {
    /// Each AAC run gets at least the wall-clock its seed's S2V run measured (stage 1 + 2), and
    /// an env-step budget of at least S2V's env steps: see [`Matched`].
    #[default]
    Matched,
    /// Only the env-step budget (`--budget-aac` or the preset's), independent of S2V: the
    /// old behaviour, reproducible in length, but AAC may get less wall-clock than S2V.
    Steps,
}

impl std::str::FromStr for AacBudget {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "matched" => Ok(Self::Matched),
            "steps" => Ok(Self::Steps),
            other => Err(format!(
                "unknown AAC budget '{other}' (expected matched or steps)"
            )),
        }
    }
}

/// The budget of a wall-clock-matched AAC run (issue 30, "Budgets"). The run starts after its
/// seed's S2V student has finished; then, from that student's last metrics row (which
/// carries S2V's totals, stage 1 + 2: `s2v_total_wall_s`, `s2v_total_env_steps`):
/// - `run.max_wall_s` = S2V's wall-clock, rounded up to a whole second, so that AAC is never
///   stopped by its wall-clock before S2V's time (the loop stops at the first step at or past
///   it);
/// - `run.total_env_steps` = the larger of AAC's own budget ([`Matched::env_steps`]:
///   `--budget-aac`, else the preset's) and S2V's env steps, so the equal-env-steps reading
///   is never cut short by a smaller AAC budget.
///
/// The run stops at whichever comes first. With the presets (millions of env steps) the
/// wall-clock is what stops it. Where a small `--budget-aac` is spent before S2V's
/// wall-clock, the run is complete but had less time than S2V: [`matched_shortfall`] says so
/// (compare prints it and `s2v slurm-job` logs it) instead of passing it off as a matched run;
/// a larger `--budget-aac` fixes it. It is not extended afterwards: AAC does not save its
/// replay, so a resumed run would start again from an empty buffer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Matched {
    /// The seed's S2V student run directory.
    pub student: PathBuf,
    /// AAC's own env-step budget, before it is raised to S2V's env steps.
    pub env_steps: u64,
}

/// S2V's measured totals (stage 1 + 2) from a finished student run: (env steps, wall-clock s).
pub fn s2v_totals(student: &Path) -> Result<(u64, f64)> {
    let (rows, _) = s2v_learn::record::read_metrics(student)?;
    let last = rows
        .iter()
        .rev()
        .find_map(|r| r.s2v_total_env_steps.zip(r.s2v_total_wall_s));
    match last {
        Some((steps, wall)) if wall.is_finite() && wall > 0.0 => Ok((steps, wall)),
        _ => bail!(
            "{}: its metrics.jsonl has no S2V totals (s2v_total_env_steps, s2v_total_wall_s); \
             cannot give its seed's AAC run S2V's wall-clock",
            student.display()
        ),
    }
}

impl Matched {
    /// The AAC run's (run.total_env_steps, run.max_wall_s) from the finished student.
    pub fn budget(&self) -> Result<(u64, f64)> {
        let (steps, wall) = s2v_totals(&self.student)?;
        Ok((self.env_steps.max(steps), wall.ceil()))
    }
}

/// The `--set`s that give a matched AAC run its budget.
pub fn budget_sets(env_steps: u64, wall_s: f64) -> Vec<String> {
    vec![
        "--set".into(),
        format!("run.total_env_steps={env_steps}"),
        "--set".into(),
        format!("run.max_wall_s={wall_s:.1}"),
    ]
}

/// Where a finished matched AAC run had less wall-clock than its S2V seed (its env-step
/// budget came first): a line saying so, else `None`.
pub fn matched_shortfall(job: &Job) -> Option<String> {
    let m = job.matched.as_ref()?;
    let (_, s2v_wall) = s2v_totals(&m.student).ok()?;
    let (rows, _) = s2v_learn::record::read_metrics(&job.dir).ok()?;
    let last = rows.last()?;
    (last.wall_s < s2v_wall).then(|| {
        format!(
            "{} AAC seed {}: its env-step budget ran out at {} env steps after {:.0} s, before \
             its S2V seed's {:.0} s; at equal wall-clock it ran shorter (raise --budget-aac)",
            job.task, job.seed, last.env_steps, last.wall_s, s2v_wall
        )
    })
}

pub fn task_dir(out: &Path, task: &str) -> PathBuf {
    out.join(task.replace('/', "_"))
}

fn method_name(m: Method) -> &'static str {
    m.as_str()
}

/// Which stage-1 teacher S2V's DAgger learns from (`s2v compare --teacher`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TeacherChoice {
    /// State SAC (the paper's).
    #[default]
    Sac,
    /// State PPO over many parallel envs.
    Ppo,
    /// The task's scripted solution: no stage-1 run, stage 1 costs nothing.
    Scripted,
}

impl TeacherChoice {
    pub fn as_str(self) -> &'static str {
        match self {
            TeacherChoice::Sac => "sac",
            TeacherChoice::Ppo => "ppo",
            TeacherChoice::Scripted => "scripted",
        }
    }
}

impl std::str::FromStr for TeacherChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sac" => Ok(Self::Sac),
            "ppo" => Ok(Self::Ppo),
            "scripted" => Ok(Self::Scripted),
            other => Err(format!(
                "unknown teacher '{other}' (expected sac, ppo or scripted)"
            )),
        }
    }
}

/// The jobs for `tasks` × `seeds` with state-SAC teachers and AAC on its env-step budget
/// alone ([`AacBudget::Steps`]), in dependency order.
pub fn plan(out: &Path, tasks: &[String], seeds: &[u64], sets: &MethodSets) -> Vec<Job> {
    plan_with_teacher(
        out,
        tasks,
        seeds,
        sets,
        TeacherChoice::Sac,
        &[Method::Aac],
        None,
    )
}

/// Each visual-RL method's own env-step budget per task (`(method, task)`), for
/// wall-clock-matched runs ([`Matched`]).
pub type VisualBudgets = std::collections::BTreeMap<(Method, String), u64>;

/// The jobs for `tasks` × `seeds`, in dependency order: per seed the teacher's run (none
/// for a scripted teacher), DAgger from it, and one run of each visual-RL method in
/// `visual` (AAC, DrQ-v2). With `matched` (each visual-RL method's own env-step budget per
/// task), each visual-RL run is wall-clock-matched ([`Matched`]): it waits for its seed's
/// student.
pub fn plan_with_teacher(
    out: &Path,
    tasks: &[String],
    seeds: &[u64],
    sets: &MethodSets,
    teacher: TeacherChoice,
    visual: &[Method],
    matched: Option<&VisualBudgets>,
) -> Vec<Job> {
    assert!(
        visual.iter().all(|m| m.is_visual_rl()),
        "not visual-RL methods: {visual:?}"
    );
    let mut jobs = Vec::new();
    for task in tasks {
        for &seed in seeds {
            let dir = |m: Method| {
                task_dir(out, task)
                    .join(method_name(m))
                    .join(format!("seed{seed}"))
            };
            let args = |m: Method, extra: Vec<String>| {
                let mut a = vec![
                    "train".into(),
                    method_name(m).into(),
                    "--task".into(),
                    task.clone(),
                    "--seed".into(),
                    seed.to_string(),
                    "--out".into(),
                    dir(m).display().to_string(),
                ];
                a.extend(extra);
                for s in sets.of(task, m) {
                    a.push("--set".into());
                    a.push(s);
                }
                a
            };
            let stage1 = match teacher {
                TeacherChoice::Sac => Some(Method::Sac),
                TeacherChoice::Ppo => Some(Method::Ppo),
                TeacherChoice::Scripted => None,
            };
            let (after, teacher_arg) = match stage1 {
                Some(m) => {
                    jobs.push(Job {
                        task: task.clone(),
                        seed,
                        method: m,
                        dir: dir(m),
                        after: None,
                        args: args(m, vec![]),
                        matched: None,
                    });
                    (Some(jobs.len() - 1), dir(m).display().to_string())
                }
                None => (None, "scripted".to_string()),
            };
            jobs.push(Job {
                task: task.clone(),
                seed,
                method: Method::student(),
                dir: dir(Method::student()),
                after,
                args: args(Method::student(), vec!["--teacher".into(), teacher_arg]),
                matched: None,
            });
            let student = jobs.len() - 1;
            for &m in visual {
                let matched = matched.map(|budgets| Matched {
                    student: dir(Method::student()),
                    env_steps: budgets.get(&(m, task.clone())).copied().unwrap_or(1),
                });
                jobs.push(Job {
                    task: task.clone(),
                    seed,
                    method: m,
                    dir: dir(m),
                    after: matched.is_some().then_some(student),
                    args: args(m, vec![]),
                    matched,
                });
            }
        }
    }
    jobs
}

/// What to do with a job's directory before (re)running it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum JobState {
    Finished,
    Resume,
    Fresh,
}

pub const DONE_MARKER: &str = "done.json";

/// Inspects (and, for a crashed run without checkpoint, moves aside) a job's directory. A
/// directory another process is writing (an orphaned trainer, another `compare`) is refused,
/// never moved.
pub fn prepare(job: &Job) -> Result<JobState> {
    if job.dir.join(DONE_MARKER).is_file() {
        return Ok(JobState::Finished);
    }
    if let Some(h) = s2v_learn::run_dir::DirLock::holder(&job.dir) {
        bail!(
            "{} is being written by another process (pid {} on host {}); not touching it",
            job.dir.display(),
            h.pid,
            h.host
        );
    }
    if job.dir.join("checkpoints/latest.json").is_file() {
        return Ok(JobState::Resume);
    }
    if job.dir.exists() {
        let mut n = 1;
        let aside = loop {
            let candidate = job.dir.with_file_name(format!(
                "{}.interrupted-{n}",
                job.dir.file_name().unwrap().to_string_lossy()
            ));
            if !candidate.exists() {
                break candidate;
            }
            n += 1;
        };
        std::fs::rename(&job.dir, &aside)?;
    }
    Ok(JobState::Fresh)
}

/// The arguments for a job in its state: a resumed run keeps only `train <method> --resume`.
pub fn invocation(job: &Job, state: &JobState) -> Vec<String> {
    match state {
        JobState::Resume => {
            let mut a = vec![
                "train".into(),
                method_name(job.method).into(),
                "--resume".into(),
                job.dir.display().to_string(),
            ];
            if job.method == Method::student() {
                // The teacher is recorded in the run; nothing else may change on resume.
                let i = job.args.iter().position(|x| x == "--teacher").unwrap();
                a.extend(job.args[i..i + 2].iter().cloned());
            }
            a
        }
        _ => job.args.clone(),
    }
}

/// The arguments that start a job now: [`invocation`], plus, for a fresh wall-clock-matched
/// AAC run, the budget measured from its seed's finished S2V student ([`Matched::budget`]).
/// A resumed run keeps the budget recorded when it started.
pub fn start_args(job: &Job, state: &JobState) -> Result<Vec<String>> {
    let mut a = invocation(job, state);
    if let (Some(m), JobState::Fresh) = (&job.matched, state) {
        let (steps, wall) = m.budget()?;
        a.extend(budget_sets(steps, wall));
    }
    Ok(a)
}

/// [`start_args`] for a plan shown before its runs: where the student has not finished yet,
/// its measured values are placeholders.
pub fn shown_args(job: &Job, state: &JobState) -> Vec<String> {
    start_args(job, state).unwrap_or_else(|_| {
        let mut a = invocation(job, state);
        let m = job
            .matched
            .as_ref()
            .expect("only a matched run needs the student");
        a.extend([
            "--set".into(),
            format!(
                "run.total_env_steps=<the larger of {} and the measured S2V env steps>",
                m.env_steps
            ),
            "--set".into(),
            "run.max_wall_s=<the measured S2V wall-clock, stage 1 + 2>".into(),
        ]);
        a
    })
}

/// Writes a job's `done.json` marker once its trainer exited successfully (here for local
/// runs, in `s2v slurm-job` for Slurm's): from then on every launcher skips it.
pub fn mark_done(job: &Job) -> Result<()> {
    let marker =
        serde_json::json!({"task": job.task, "seed": job.seed, "method": method_name(job.method)});
    std::fs::write(job.dir.join(DONE_MARKER), marker.to_string())?;
    Ok(())
}

/// Outcome of one job in a `compare` call.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    Skipped,
    Ran,
    Failed(String),
    /// Its dependency failed.
    Blocked,
}

/// Runs the plan with at most `parallel` jobs at once. `start` launches a job and returns a
/// handle; `wait` blocks for any running handle to finish and returns (handle index, result).
/// Finished runs get their `done.json` marker here.
pub fn execute<H>(
    jobs: &[Job],
    parallel: usize,
    mut start: impl FnMut(&Job, Vec<String>) -> Result<H>,
    mut wait: impl FnMut(&mut Vec<(usize, H)>) -> (usize, Result<()>),
) -> Result<Vec<Outcome>> {
    let mut outcomes: Vec<Option<Outcome>> = vec![None; jobs.len()];
    let mut running: Vec<(usize, H)> = Vec::new();
    let mut pending: BTreeSet<usize> = (0..jobs.len()).collect();
    loop {
        // Launch whatever is ready.
        let ready: Vec<usize> = pending
            .iter()
            .copied()
            .filter(|&i| match jobs[i].after {
                None => true,
                Some(d) => outcomes[d].is_some(),
            })
            .collect();
        // Stage 1 starts first, then stage 2, then AAC: with two slots a teacher/student/AAC
        // compare then runs the S2V chains side by side and the AAC runs side by side, and
        // ends with its slowest lane instead of one AAC running alone.
        let mut ready = ready;
        ready.sort_by_key(|&i| match jobs[i].method.role() {
            Role::Teacher => 0,
            Role::Student => 1,
            Role::VisualRl => 2,
        });
        for i in ready {
            if let Some(d) = jobs[i].after {
                if !matches!(outcomes[d], Some(Outcome::Ran) | Some(Outcome::Skipped)) {
                    outcomes[i] = Some(Outcome::Blocked);
                    pending.remove(&i);
                    continue;
                }
            }
            if running.len() >= parallel.max(1) {
                break;
            }
            pending.remove(&i);
            let state = match prepare(&jobs[i]) {
                Ok(s) => s,
                Err(e) => {
                    outcomes[i] = Some(Outcome::Failed(e.to_string()));
                    continue;
                }
            };
            if state == JobState::Finished {
                outcomes[i] = Some(Outcome::Skipped);
                continue;
            }
            match start_args(&jobs[i], &state).and_then(|args| start(&jobs[i], args)) {
                Ok(h) => running.push((i, h)),
                Err(e) => outcomes[i] = Some(Outcome::Failed(e.to_string())),
            }
        }
        if running.is_empty() {
            if pending.is_empty() {
                break;
            }
            continue;
        }
        let (i, result) = wait(&mut running);
        outcomes[i] = Some(match result {
            Ok(()) => {
                mark_done(&jobs[i])?;
                Outcome::Ran
            }
            Err(e) => Outcome::Failed(e.to_string()),
        });
    }
    Ok(outcomes
        .into_iter()
        .map(|o| o.unwrap_or(Outcome::Blocked))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fake trainer: creates the run dir; fails the jobs named in `fail`.
    fn fake_run(
        jobs: &[Job],
        fail: &[(Method, u64)],
        calls: &mut Vec<Vec<String>>,
    ) -> Vec<Outcome> {
        execute(
            jobs,
            2,
            |job, args| {
                calls.push(args);
                std::fs::create_dir_all(&job.dir)?;
                Ok((job.method, job.seed))
            },
            |running| {
                let (i, (m, s)) = running.remove(0);
                let r = if fail.contains(&(m, s)) {
                    Err(anyhow::anyhow!("killed"))
                } else {
                    Ok(())
                };
                (i, r)
            },
        )
        .unwrap()
    }

    #[test]
    fn rerun_skips_finished_runs_and_reruns_the_interrupted_one() {
        let tmp = tempfile::tempdir().unwrap();
        let jobs = plan(
            tmp.path(),
            &["dmc/cartpole-swingup".into()],
            &[0, 1],
            &MethodSets::default(),
        );
        assert_eq!(jobs.len(), 6);
        let mut calls = Vec::new();
        // First call: seed 1's SAC is killed, so its DAgger is blocked.
        let first = fake_run(&jobs, &[(Method::Sac, 1)], &mut calls);
        assert_eq!(calls.len(), 5);
        assert_eq!(first.iter().filter(|o| **o == Outcome::Ran).count(), 4);
        assert!(matches!(first[3], Outcome::Failed(_)));
        assert_eq!(first[4], Outcome::Blocked);
        // Second call: only the killed run and its dependant run again.
        calls.clear();
        let second = fake_run(&jobs, &[], &mut calls);
        assert_eq!(second.iter().filter(|o| **o == Outcome::Skipped).count(), 4);
        assert_eq!(
            (second[3].clone(), second[4].clone()),
            (Outcome::Ran, Outcome::Ran)
        );
        assert_eq!(calls.len(), 2);
        // The killed run left a folder without checkpoint: it was moved aside, not deleted.
        let aside = jobs[3].dir.with_file_name("seed1.interrupted-1");
        assert!(aside.is_dir());
        // Third call: everything is finished.
        calls.clear();
        let third = fake_run(&jobs, &[], &mut calls);
        assert!(third.iter().all(|o| *o == Outcome::Skipped) && calls.is_empty());
    }

    #[test]
    fn teachers_start_before_runs_nobody_waits_for() {
        let tmp = tempfile::tempdir().unwrap();
        let jobs = plan(
            tmp.path(),
            &["dmc/cartpole-swingup".into()],
            &[0, 1],
            &MethodSets::default(),
        );
        let mut calls = Vec::new();
        fake_run(&jobs, &[], &mut calls);
        let started: Vec<(String, String)> = calls
            .iter()
            .map(|a| {
                let seed = a.windows(2).find(|w| w[0] == "--seed").unwrap()[1].clone();
                (a[1].clone(), seed)
            })
            .collect();
        let name = |m: &str, s: &str| (m.to_string(), s.to_string());
        assert_eq!(
            started[..2],
            [name("sac", "0"), name("sac", "1")],
            "both teachers first: {started:?}"
        );
        assert_eq!(
            started[2..4],
            [name("dagger", "0"), name("dagger", "1")],
            "then the students, before AAC: {started:?}"
        );
        assert_eq!(started.len(), 6);
    }

    #[test]
    fn runs_with_a_checkpoint_are_resumed_and_dagger_names_its_teacher() {
        let tmp = tempfile::tempdir().unwrap();
        let jobs = plan(
            tmp.path(),
            &["dmc/cartpole-swingup".into()],
            &[3],
            &MethodSets::default().with(Method::Dagger, vec!["run.threads=1".into()]),
        );
        let dagger = &jobs[1];
        assert!(dagger
            .args
            .windows(2)
            .any(|w| w[0] == "--teacher" && w[1].ends_with("sac/seed3")));
        assert!(dagger
            .args
            .windows(2)
            .any(|w| w[0] == "--set" && w[1] == "run.threads=1"));
        std::fs::create_dir_all(dagger.dir.join("checkpoints")).unwrap();
        std::fs::write(dagger.dir.join("checkpoints/latest.json"), "{}").unwrap();
        let state = prepare(dagger).unwrap();
        assert_eq!(state, JobState::Resume);
        let args = invocation(dagger, &state);
        assert_eq!(&args[..3], &["train", "dagger", "--resume"]);
        assert!(args.contains(&"--teacher".to_string()));
    }

    #[test]
    fn a_run_dir_another_process_writes_is_neither_moved_nor_started() {
        let tmp = tempfile::tempdir().unwrap();
        let jobs = plan(
            tmp.path(),
            &["dmc/cartpole-swingup".into()],
            &[0],
            &MethodSets::default(),
        );
        std::fs::create_dir_all(&jobs[2].dir).unwrap();
        let live = s2v_learn::run_dir::RunDir::create(&jobs[2].dir).unwrap();
        let err = prepare(&jobs[2]).unwrap_err().to_string();
        assert!(err.contains(&std::process::id().to_string()), "{err}");
        assert!(jobs[2].dir.is_dir());
        let mut calls = Vec::new();
        let outcomes = fake_run(&jobs, &[], &mut calls);
        assert!(matches!(outcomes[2], Outcome::Failed(_)), "{outcomes:?}");
        assert_eq!(calls.len(), 2);
        drop(live);
    }

    /// A finished student as compare leaves it: a last metrics row with S2V's totals.
    fn finished_student(dir: &Path, env_steps: u64, wall_s: f64) {
        std::fs::create_dir_all(dir).unwrap();
        let row = s2v_learn::record::MetricsRow {
            task: "dmc/cartpole-swingup".into(),
            env_steps: 1000,
            wall_s: wall_s / 2.0,
            s2v_total_env_steps: Some(env_steps),
            s2v_total_wall_s: Some(wall_s),
            ..Default::default()
        };
        std::fs::write(
            dir.join("metrics.jsonl"),
            serde_json::to_string(&row).unwrap() + "\n",
        )
        .unwrap();
        std::fs::write(dir.join(DONE_MARKER), "{}").unwrap();
    }

    #[test]
    fn a_matched_aac_run_waits_for_its_student_and_gets_its_measured_budget() {
        let tmp = tempfile::tempdir().unwrap();
        let task = "dmc/cartpole-swingup".to_string();
        let budgets = [((Method::Aac, task.clone()), 500)].into_iter().collect();
        let jobs = plan_with_teacher(
            tmp.path(),
            &[task],
            &[0, 1],
            &MethodSets::default(),
            TeacherChoice::Sac,
            &[Method::Aac],
            Some(&budgets),
        );
        let (dagger, aac) = (&jobs[1], &jobs[2]);
        assert_eq!(aac.after, Some(1), "AAC waits for its own seed's student");
        assert_eq!(jobs[5].after, Some(4));
        // Before the student has finished there is nothing to measure: no start.
        assert!(start_args(aac, &JobState::Fresh).is_err());
        assert!(shown_args(aac, &JobState::Fresh)
            .iter()
            .any(|a| a.starts_with("run.max_wall_s=<")));
        // S2V took 1234.2 s and 3000 env steps: AAC gets 1235 s and 3000 (> its own 500).
        finished_student(&dagger.dir, 3000, 1234.2);
        let args = start_args(aac, &JobState::Fresh).unwrap();
        let tail: Vec<&str> = args[args.len() - 4..].iter().map(|s| s.as_str()).collect();
        assert_eq!(
            tail,
            [
                "--set",
                "run.total_env_steps=3000",
                "--set",
                "run.max_wall_s=1235.0"
            ]
        );
        // Its own budget wins where it is larger.
        finished_student(&jobs[4].dir, 300, 10.0);
        let args = start_args(&jobs[5], &JobState::Fresh).unwrap();
        assert!(
            args.contains(&"run.total_env_steps=500".to_string()),
            "{args:?}"
        );
        // A resumed run keeps its recorded budget.
        let resumed = start_args(aac, &JobState::Resume).unwrap();
        assert!(!resumed.iter().any(|a| a.starts_with("run.max_wall_s")));
    }

    #[test]
    fn each_visual_rl_method_gets_its_own_matched_run_after_the_student() {
        let tmp = tempfile::tempdir().unwrap();
        let task = "dmc/cartpole-swingup".to_string();
        let budgets = [
            ((Method::Aac, task.clone()), 500),
            ((Method::Drqv2, task.clone()), 700),
        ]
        .into_iter()
        .collect();
        let sets = MethodSets::default().with(Method::Drqv2, vec!["drq.n_step=1".into()]);
        let jobs = plan_with_teacher(
            tmp.path(),
            std::slice::from_ref(&task),
            &[0],
            &sets,
            TeacherChoice::Sac,
            &[Method::Aac, Method::Drqv2],
            Some(&budgets),
        );
        let methods: Vec<Method> = jobs.iter().map(|j| j.method).collect();
        assert_eq!(
            methods,
            [Method::Sac, Method::Dagger, Method::Aac, Method::Drqv2]
        );
        let drq = &jobs[3];
        assert_eq!(
            drq.after,
            Some(1),
            "DrQ-v2 waits for its seed's student too"
        );
        assert!(drq.dir.ends_with("drqv2/seed0"), "{}", drq.dir.display());
        assert_eq!(&drq.args[..2], ["train", "drqv2"]);
        assert!(drq.args.contains(&"drq.n_step=1".to_string()));
        assert!(!jobs[2].args.contains(&"drq.n_step=1".to_string()));
        finished_student(&jobs[1].dir, 300, 10.0);
        let args = start_args(drq, &JobState::Fresh).unwrap();
        assert!(
            args.contains(&"run.total_env_steps=700".to_string()),
            "{args:?}"
        );
    }

    #[test]
    fn a_matched_aac_run_is_blocked_when_its_student_fails_and_starts_after_it() {
        let tmp = tempfile::tempdir().unwrap();
        let task = "dmc/cartpole-swingup".to_string();
        let budgets = [((Method::Aac, task.clone()), 500)].into_iter().collect();
        let jobs = plan_with_teacher(
            tmp.path(),
            &[task],
            &[0, 1],
            &MethodSets::default(),
            TeacherChoice::Sac,
            &[Method::Aac],
            Some(&budgets),
        );
        let mut started: Vec<(Method, u64)> = Vec::new();
        let outcomes = execute(
            &jobs,
            2,
            |job, _args| {
                started.push((job.method, job.seed));
                std::fs::create_dir_all(&job.dir)?;
                if job.method == Method::Dagger {
                    finished_student(&job.dir, 100, 5.0);
                    std::fs::remove_file(job.dir.join(DONE_MARKER))?;
                }
                Ok((job.method, job.seed))
            },
            |running| {
                let (i, (m, s)) = running.remove(0);
                let r = if (m, s) == (Method::Dagger, 1) {
                    Err(anyhow::anyhow!("killed"))
                } else {
                    Ok(())
                };
                (i, r)
            },
        )
        .unwrap();
        assert_eq!(outcomes[2], Outcome::Ran);
        assert!(matches!(outcomes[4], Outcome::Failed(_)));
        assert_eq!(outcomes[5], Outcome::Blocked, "{outcomes:?}");
        let aac0 = started.iter().position(|x| *x == (Method::Aac, 0)).unwrap();
        let dagger0 = started
            .iter()
            .position(|x| *x == (Method::Dagger, 0))
            .unwrap();
        assert!(dagger0 < aac0, "{started:?}");
        assert!(!started.contains(&(Method::Aac, 1)));
    }

    #[test]
    fn suites_expand_and_unknown_ones_are_refused() {
        assert_eq!(suite("paper").unwrap().len(), 16);
        assert_eq!(suite("dmc-paper").unwrap().len(), 5);
        assert!(suite("nope").unwrap_err().to_string().contains("dmc-paper"));
    }
}
