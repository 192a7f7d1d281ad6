//! Submissions: the array plan (one array per method and stage, DAgger after its own teacher
//! by `aftercorr`), the `sbatch` scripts with every path checked and quoted, and the record of
//! what was submitted.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

use super::plan::quote;
use super::queue::{run_tool, JobEntry, QueueEntry, SlurmOptions, TaskId};
use crate::compare::{Job, DONE_MARKER};
use crate::runs::{Method, Role};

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
    let rank = |m: Method| match m.role() {
        Role::Teacher => 0,
        Role::VisualRl => 1,
        Role::Student => 2,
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
pub(super) fn array_spec(tasks: &[(usize, usize)]) -> String {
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
pub(super) fn control_char(text: &str) -> Option<String> {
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
pub(super) fn sbatch_quote(value: &str) -> String {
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
