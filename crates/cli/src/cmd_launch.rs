//! `s2v compare`'s launchers beyond the local default: `--dry-run`, `--status DIR`,
//! `--launcher slurm` (job arrays through `sbatch`), the hidden `s2v slurm-job` that each array
//! task runs, and the GPU spreading of local `--jobs N`. The decisions live in
//! `s2v_exp::launch`; this file wires them to the command line, files and processes.

use std::collections::BTreeMap;
use std::io::Write;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use s2v_exp::compare::{self, Job, JobState, DONE_MARKER};
use s2v_exp::launch::{self, ArrayRecord, Dependency, ScriptContext, SlurmAction, SlurmOptions};

#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Launcher {
    /// Child processes on this machine, `--jobs` at once.
    #[default]
    Local,
    /// Slurm job arrays through `sbatch` (one per method and stage; students after their
    /// own teacher); `s2v compare --status DIR` follows them, a rerun submits what is missing.
    Slurm,
}

#[derive(clap::Args, Clone, Debug, Default)]
pub struct LaunchArgs {
    /// Where the runs execute.
    #[arg(long, value_enum, default_value_t = Launcher::Local)]
    pub launcher: Launcher,
    /// Print the plan (every run, its command line, what it waits for; with
    /// `--launcher slurm` also the sbatch scripts) and start nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Summarise the compare in DIR (done, running, queued, failed, not started) from its run
    /// directories, plus squeue/sacct for runs submitted to Slurm; starts nothing.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["tasks", "suite", "dry_run"])]
    pub status: Option<PathBuf>,
    /// A TOML file whose `[slurm]` section sets partition, time, cpus_per_task, gpus, mem,
    /// signal_before_s and extra (more #SBATCH lines); the flags below override it.
    #[arg(long, value_name = "FILE")]
    pub slurm_config: Option<PathBuf>,
    /// Slurm partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Slurm time limit per run (e.g. 2-00:00:00); the trainer gets SIGTERM 120 s before it
    /// and checkpoints.
    #[arg(long)]
    pub time: Option<String>,
    /// CPUs per Slurm job.
    #[arg(long)]
    pub cpus_per_task: Option<u32>,
    /// GPUs per Slurm job, for the runs whose run.device is not cpu.
    #[arg(long)]
    pub gpus: Option<u32>,
    /// Memory per Slurm job (e.g. 32G).
    #[arg(long)]
    pub mem: Option<String>,
    /// One more `#SBATCH` option, e.g. --sbatch-line=--account=abc (repeatable).
    #[arg(
        long = "sbatch-line",
        value_name = "OPTION",
        allow_hyphen_values = true
    )]
    pub sbatch_lines: Vec<String>,
}

impl LaunchArgs {
    fn flags(&self) -> SlurmOptions {
        SlurmOptions {
            partition: self.partition.clone(),
            time: self.time.clone(),
            signal_before_s: None,
            cpus_per_task: self.cpus_per_task,
            gpus: self.gpus,
            mem: self.mem.clone(),
            extra: self.sbatch_lines.clone(),
        }
    }

    /// The Slurm options (file, then flags), checked.
    pub fn slurm_options(&self) -> Result<SlurmOptions> {
        let base = match &self.slurm_config {
            Some(f) => SlurmOptions::from_file(f)?,
            None => SlurmOptions::default(),
        };
        let opts = base.overlay(self.flags());
        opts.validate().context("the Slurm flags")?;
        Ok(opts)
    }

    /// Flags that only make sense with the other launcher are errors, not ignored.
    pub fn check(&self, jobs: usize) -> Result<()> {
        match self.launcher {
            Launcher::Local => {
                if self.slurm_config.is_some() || self.flags() != SlurmOptions::default() {
                    bail!(
                        "--slurm-config, --partition, --time, --cpus-per-task, --gpus, --mem and \
                         --sbatch-line need --launcher slurm"
                    );
                }
            }
            Launcher::Slurm => {
                if jobs != 1 {
                    bail!(
                        "--jobs {jobs} is for --launcher local; Slurm runs every job in its own \
                         allocation (size it with --cpus-per-task / [slurm] cpus_per_task)"
                    );
                }
                self.slurm_options()?;
            }
        }
        Ok(())
    }
}

/// `--dry-run`: the plan, nothing started, nothing written.
pub fn dry_run(
    l: &LaunchArgs,
    out: &Path,
    jobs: &[Job],
    parallel: usize,
    on_gpu: &[bool],
) -> Result<String> {
    let exe = crate::self_exe()?;
    match l.launcher {
        Launcher::Local => Ok(launch::local_plan_text(jobs, &exe, parallel)),
        Launcher::Slurm => slurm_dry_run(l, out, jobs, &exe, on_gpu),
    }
}

/// The tasks `squeue` knows, or why it could not be asked.
type QueueView = Result<BTreeMap<launch::TaskId, launch::QueueEntry>, String>;

/// What Slurm already has of this compare: (records, queue).
fn slurm_view(out: &Path) -> Result<(Vec<ArrayRecord>, QueueView)> {
    let records = launch::read_submissions(out)?;
    let queue = if records.is_empty() {
        Ok(BTreeMap::new())
    } else {
        launch::squeue()
    };
    Ok((records, queue))
}

fn slurm_dry_run(
    l: &LaunchArgs,
    out: &Path,
    jobs: &[Job],
    exe: &Path,
    on_gpu: &[bool],
) -> Result<String> {
    let opts = l.slurm_options()?;
    let (records, queue) = slurm_view(out)?;
    let mut text = String::new();
    let queue = queue.unwrap_or_else(|e| {
        text +=
            &format!("note: {e}; runs queued earlier are not known and would be submitted again\n");
        BTreeMap::new()
    });
    let (actions, arrays) = launch::slurm_plan(jobs, &queue, &launch::latest_tasks(&records));
    let names = launch::array_names(&arrays);
    let submission = out.join(launch::SLURM_DIR).join("submission-N");
    text = format!(
        "plan: {} runs, {} to submit as {} Slurm job array(s) (nothing was submitted)\n{text}",
        jobs.len(),
        actions
            .iter()
            .filter(|a| matches!(a, SlurmAction::Submit { .. }))
            .count(),
        arrays.len()
    );
    let array_of: BTreeMap<usize, (&str, usize)> = arrays
        .iter()
        .zip(&names)
        .flat_map(|(a, n)| a.tasks.iter().map(move |&(t, j)| (j, (n.as_str(), t))))
        .collect();
    for (i, (job, action)) in jobs.iter().zip(&actions).enumerate() {
        let what = match action {
            SlurmAction::Finished => "finished: skipped".to_string(),
            SlurmAction::Queued(t) => format!("already in Slurm as {t}: left alone"),
            SlurmAction::Submit { stale } => {
                let (name, t) = array_of[&i];
                let stale = stale
                    .as_ref()
                    .map(|s| format!(", replacing {s} (it waits on a failed teacher)"))
                    .unwrap_or_default();
                format!("array {name}, task {t}{stale}")
            }
        };
        text += &format!(
            "[{}] {} {} seed {} → {} ({what})\n",
            i + 1,
            job.task,
            job.method.as_str(),
            job.seed,
            job.dir.display()
        );
        if matches!(action, SlurmAction::Submit { .. }) {
            let state = match launch::dir_state(&job.dir) {
                launch::DirState::Resumable { .. } => JobState::Resume,
                _ => JobState::Fresh,
            };
            text += &format!(
                "    command: {}\n",
                launch::shell_line(exe, &compare::shown_args(job, &state))
            );
        }
        let why = launch::waits_why(job);
        let waits = match job.after {
            None => "nothing".to_string(),
            Some(t) => match &actions[t] {
                SlurmAction::Finished => format!("nothing ({why} has finished)"),
                SlurmAction::Queued(id) => format!("{why}: {id} (afterok, via aftercorr)"),
                SlurmAction::Submit { .. } => format!(
                    "[{}] {why}: {} seed {} (afterok, via aftercorr on the {} array)",
                    t + 1,
                    jobs[t].method.as_str(),
                    jobs[t].seed,
                    array_of
                        .get(&t)
                        .map(|(name, _)| *name)
                        .unwrap_or(jobs[t].method.as_str())
                ),
            },
        };
        text += &format!("    waits for: {waits}\n");
    }
    let gpu_of: BTreeMap<&Path, bool> = jobs
        .iter()
        .zip(on_gpu)
        .map(|(j, g)| (j.dir.as_path(), *g))
        .collect();
    let uses_gpu = |j: &Job| gpu_of.get(j.dir.as_path()).copied().unwrap_or(false);
    let ctx = ScriptContext {
        exe,
        out,
        submission_dir: &submission,
        options: &opts,
        uses_gpu: &uses_gpu,
    };
    for (a, name) in arrays.iter().zip(&names) {
        let dep = launch::dependency_value(&a.dependency, &[], &names);
        text += &format!(
            "\n--- {} ---\n{}",
            submission.join(format!("{name}.sbatch")).display(),
            launch::sbatch_script(a, jobs, name, dep.as_deref(), &ctx)?
        );
    }
    Ok(text)
}

/// `--launcher slurm`: submits what is missing and records it under `<out>/slurm/`.
pub fn submit(l: &LaunchArgs, out: &Path, jobs: &[Job], on_gpu: &[bool]) -> Result<String> {
    let opts = l.slurm_options()?;
    if let Some(j) = jobs
        .iter()
        .zip(on_gpu)
        .find(|(_, g)| **g)
        .map(|(j, _)| j)
        .filter(|_| opts.gpus.unwrap_or(0) == 0)
    {
        bail!(
            "{} {} runs with run.device other than cpu, but no GPUs are requested: set [slurm] \
             gpus = 1 (or --gpus 1), or run.device=cpu",
            j.task,
            j.method.as_str()
        );
    }
    let (records, queue) = slurm_view(out)?;
    let queue = queue.map_err(|e| {
        anyhow::anyhow!(
            "--launcher slurm: {e}; cannot tell which of {}'s earlier jobs are still queued",
            out.display()
        )
    })?;
    let (actions, arrays) = launch::slurm_plan(jobs, &queue, &launch::latest_tasks(&records));
    let finished = actions
        .iter()
        .filter(|a| **a == SlurmAction::Finished)
        .count();
    let queued = actions
        .iter()
        .filter(|a| matches!(a, SlurmAction::Queued(_)))
        .count();
    if arrays.is_empty() {
        return Ok(format!(
            "compare: nothing to submit: {finished} runs finished, {queued} still in Slurm; \
             `s2v compare --status {}` follows them, `s2v report {}` writes the report",
            out.display(),
            out.display()
        ));
    }
    for a in &actions {
        if let SlurmAction::Submit { stale: Some(t) } = a {
            launch::scancel(t)?;
            eprintln!(
                "compare: cancelled {t}: it waited on a failed teacher and could never start"
            );
        }
    }
    let exe = crate::self_exe()?;
    let submission = launch::new_submission_dir(out)?;
    let gpu_of: BTreeMap<PathBuf, bool> = jobs
        .iter()
        .zip(on_gpu)
        .map(|(j, g)| (j.dir.clone(), *g))
        .collect();
    let uses_gpu = |j: &Job| gpu_of.get(&j.dir).copied().unwrap_or(false);
    let ctx = ScriptContext {
        exe: &exe,
        out,
        submission_dir: &submission,
        options: &opts,
        uses_gpu: &uses_gpu,
    };
    let names = launch::array_names(&arrays);
    // The job id of each array submitted so far, in the plan's order.
    let mut ids: Vec<String> = Vec::new();
    let mut recorded: Vec<ArrayRecord> = Vec::new();
    let mut submitted = 0;
    for (a, name) in arrays.iter().zip(&names) {
        if let Dependency::ThisSubmission(k) = a.dependency {
            if k >= ids.len() {
                bail!("internal: array {name} came before the array it waits for");
            }
        }
        let dep = launch::dependency_value(&a.dependency, &ids, &names);
        let script = submission.join(format!("{name}.sbatch"));
        let jobs_file = submission.join(format!("{name}.jobs.json"));
        let entries = launch::jobs_file_entries(a, jobs);
        write_new(&jobs_file, &serde_json::to_vec_pretty(&entries)?)?;
        write_new(
            &script,
            launch::sbatch_script(a, jobs, name, dep.as_deref(), &ctx)?.as_bytes(),
        )?;
        let id = launch::sbatch(&script)?;
        ids.push(id.clone());
        eprintln!(
            "compare: submitted {name}: job array {id}, {} run(s){}",
            a.tasks.len(),
            dep.as_ref()
                .map(|d| format!(", --dependency={d}"))
                .unwrap_or_default()
        );
        submitted += a.tasks.len();
        recorded.push(ArrayRecord {
            method: a.method.as_str().to_string(),
            array_job_id: id,
            script,
            jobs_file,
            dependency: dep,
            dirs: a
                .tasks
                .iter()
                .map(|&(t, j)| (t, jobs[j].dir.clone()))
                .collect(),
        });
        // Recorded after every sbatch, so a failure half-way still knows what was submitted.
        s2v_learn::fsutil::atomic_write(
            &submission.join("arrays.json"),
            &serde_json::to_vec_pretty(&recorded)?,
        )?;
    }
    Ok(format!(
        "compare: submitted {submitted} runs in {} job array(s) ({}); {finished} finished, {queued} \
         still in Slurm from earlier; follow with `s2v compare --status {}`, then `s2v report {}`",
        recorded.len(),
        submission.display(),
        out.display(),
        out.display()
    ))
}

/// Creates `path` with `bytes`; an existing file is never overwritten.
fn write_new(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .with_context(|| format!("creating {}", path.display()))?;
    f.write_all(bytes)
        .with_context(|| format!("writing {}", path.display()))
}

#[derive(clap::Args)]
pub struct JobArgs {
    /// The jobs file of the array (written by `compare --launcher slurm`).
    #[arg(long)]
    jobs: PathBuf,
    /// The array task id (`$SLURM_ARRAY_TASK_ID`).
    #[arg(long)]
    index: usize,
}

/// One Slurm array task: skips a finished run, resumes one with a checkpoint, otherwise
/// starts it (a folder without checkpoint is moved aside first), with the trainer's output in
/// `DIR/train.log`; writes `done.json` when the trainer succeeds. The trainer runs in this
/// process, so a SIGTERM from Slurm (preemption, time limit, `scancel --signal=TERM --full`)
/// reaches it once: it checkpoints and exits 143, and a requeued task resumes.
pub fn slurm_job(a: JobArgs) -> Result<()> {
    let entry = launch::read_entry(&a.jobs, a.index)?;
    let job = entry.job()?;
    let id = match (
        std::env::var("SLURM_ARRAY_JOB_ID"),
        std::env::var("SLURM_ARRAY_TASK_ID"),
    ) {
        (Ok(j), Ok(t)) => format!("{j}_{t}"),
        _ => format!("index {}", a.index),
    };
    if let Some(t) = &entry.teacher {
        if !t.join(DONE_MARKER).is_file() {
            bail!(
                "{}: its teacher {} has not finished (no {DONE_MARKER}); submit it with `s2v \
                 compare --launcher slurm`, which makes it wait for its teacher",
                job.dir.display(),
                t.display()
            );
        }
    }
    if let Some(m) = &job.matched {
        if !m.student.join(DONE_MARKER).is_file() {
            bail!(
                "{}: its S2V seed {} has not finished (no {DONE_MARKER}), and its wall-clock \
                 sets this run's budget; submit it with `s2v compare --launcher slurm`, which \
                 makes it wait for that run",
                job.dir.display(),
                m.student.display()
            );
        }
    }
    let state = compare::prepare(&job)?;
    if state == JobState::Finished {
        eprintln!(
            "s2v slurm-job {id}: {} is finished ({DONE_MARKER}); not run again",
            job.dir.display()
        );
        return Ok(());
    }
    if state == JobState::Fresh {
        // An s2v-owned folder with no run in it yet, so the log can live inside.
        drop(s2v_learn::run_dir::RunDir::create(&job.dir)?);
    }
    let argv = compare::start_args(&job, &state)?;
    let log_path = job.dir.join("train.log");
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .with_context(|| format!("opening {}", log_path.display()))?;
    let exe = crate::self_exe()?;
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    writeln!(
        log,
        "== s2v slurm-job {id} on {}: {} ==",
        host.trim(),
        launch::shell_line(&exe, &argv)
    )?;
    eprintln!(
        "s2v slurm-job {id}: {} {}; log {}",
        if state == JobState::Resume {
            "resuming"
        } else {
            "starting"
        },
        job.dir.display(),
        log_path.display()
    );
    // SAFETY: dup/dup2 on descriptors this process owns; stdout/stderr now go to the log.
    let slurm_err = unsafe {
        let saved = libc::dup(2);
        libc::dup2(log.as_raw_fd(), 1);
        libc::dup2(log.as_raw_fd(), 2);
        saved
    };
    let cli = <crate::Cli as clap::Parser>::try_parse_from(
        std::iter::once("s2v".to_string()).chain(argv.iter().cloned()),
    )
    .context("the recorded command line")?;
    let crate::Command::Train(train) = cli.command else {
        bail!(
            "{}: entry {} is not a train command",
            a.jobs.display(),
            a.index
        );
    };
    let result = crate::cmd_train::run(train).and_then(|()| compare::mark_done(&job));
    let line = match &result {
        Ok(()) => format!(
            "s2v slurm-job {id}: finished {}{}\n",
            job.dir.display(),
            compare::matched_shortfall(&job)
                .map(|w| format!("; note: {w}"))
                .unwrap_or_default()
        ),
        Err(e) => format!(
            "s2v slurm-job {id}: failed: {e:#}; log {}\n",
            log_path.display()
        ),
    };
    // SAFETY: writing to the descriptor saved above (Slurm's output file).
    unsafe {
        libc::write(slurm_err, line.as_ptr().cast(), line.len());
    }
    result
}

/// GPUs for local `--jobs N`: each child whose device is CUDA gets one GPU of this node
/// through `CUDA_VISIBLE_DEVICES`, the least busy one, when there are at least two.
pub struct GpuPool {
    gpus: Vec<String>,
    holders: Vec<Vec<u32>>,
}

impl GpuPool {
    /// The GPUs this process may use: `CUDA_VISIBLE_DEVICES` if set, else `nvidia-smi -L`.
    pub fn detect() -> Self {
        let gpus = match std::env::var("CUDA_VISIBLE_DEVICES") {
            Ok(list) => list
                .split(',')
                .map(|s| s.trim().to_string())
                .filter(|s| !s.is_empty())
                .collect(),
            Err(_) => std::process::Command::new("nvidia-smi")
                .arg("-L")
                .output()
                .ok()
                .filter(|o| o.status.success())
                .map(|o| {
                    String::from_utf8_lossy(&o.stdout)
                        .lines()
                        .filter(|l| l.starts_with("GPU "))
                        .enumerate()
                        .map(|(i, _)| i.to_string())
                        .collect()
                })
                .unwrap_or_default(),
        };
        Self::from_list(gpus)
    }

    pub fn from_list(gpus: Vec<String>) -> Self {
        let holders = vec![Vec::new(); gpus.len()];
        Self { gpus, holders }
    }

    /// The GPU for the next CUDA child (None with fewer than two GPUs: nothing to spread).
    pub fn assign(&mut self) -> Option<(usize, String)> {
        if self.gpus.len() < 2 {
            return None;
        }
        for h in &mut self.holders {
            h.retain(|pid| Path::new(&format!("/proc/{pid}")).exists());
        }
        let (k, _) = self
            .holders
            .iter()
            .enumerate()
            .min_by_key(|(k, h)| (h.len(), *k))?;
        Some((k, self.gpus[k].clone()))
    }

    pub fn hold(&mut self, gpu: usize, pid: u32) {
        self.holders[gpu].push(pid);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuda_children_go_to_the_least_busy_gpu_and_free_it_when_they_end() {
        assert!(GpuPool::from_list(vec!["0".into()]).assign().is_none());
        let mut pool = GpuPool::from_list(vec!["2".into(), "5".into()]);
        let me = std::process::id();
        let (a, name) = pool.assign().unwrap();
        assert_eq!((a, name.as_str()), (0, "2"));
        pool.hold(a, me);
        let (b, name) = pool.assign().unwrap();
        assert_eq!((b, name.as_str()), (1, "5"));
        pool.hold(b, me);
        // A child that has exited frees its GPU.
        let mut dead = std::process::Command::new("true").spawn().unwrap();
        let pid = dead.id();
        dead.wait().unwrap();
        pool.hold(0, pid);
        assert_eq!(pool.assign().unwrap().0, 0);
        pool.hold(1, me);
        assert_eq!(pool.assign().unwrap().0, 0);
    }

    #[test]
    fn slurm_flags_need_the_slurm_launcher_and_jobs_need_the_local_one() {
        let local = LaunchArgs {
            partition: Some("gpu".into()),
            ..Default::default()
        };
        assert!(format!("{:#}", local.check(1).unwrap_err()).contains("--launcher slurm"));
        let slurm = LaunchArgs {
            launcher: Launcher::Slurm,
            ..Default::default()
        };
        assert!(format!("{:#}", slurm.check(4).unwrap_err()).contains("--jobs 4"));
        slurm.check(1).unwrap();
        let bad_time = LaunchArgs {
            launcher: Launcher::Slurm,
            time: Some("two hours".into()),
            ..Default::default()
        };
        assert!(format!("{:#}", bad_time.check(1).unwrap_err()).contains("time"));
    }
}
