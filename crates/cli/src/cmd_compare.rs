//! `s2v compare` and `s2v report`: multi-seed S2V-vs-AAC experiments as child `s2v train`
//! processes, then the report.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use s2v_exp::compare::{
    self, plan_with_teacher, AacBudget, Job, MethodSets, Outcome, TeacherChoice,
};
use s2v_exp::report::{write_report, ReportOptions};
use s2v_exp::runs::Method;
use s2v_learn::record::Role;
use s2v_learn::run_dir::DirLock;
use s2v_learn::toml_config::TomlConfig;

#[derive(clap::Args, Clone, Default)]
pub struct Args {
    /// Task ids (repeatable).
    #[arg(long = "task")]
    pub(crate) tasks: Vec<String>,
    /// A named set of tasks: `dmc-paper` (the paper's 5 DMC tasks) or `paper` (all 16).
    #[arg(long)]
    pub(crate) suite: Option<String>,
    /// Seeds: N (seeds 0..N), a list `0,2,5`, or a range `3..6` (the end is excluded, as in
    /// Rust: 3, 4, 5). Default: 3 (seeds 0, 1, 2).
    #[arg(long = "seeds", value_name = "N|LIST|A..B")]
    pub(crate) seed_spec: Option<s2v_exp::launch::SeedSpec>,
    /// Seeds 0..N when `--seeds` is not given.
    #[arg(skip = 3u64)]
    pub(crate) seeds: u64,
    /// Training processes at once.
    #[arg(long, default_value_t = 1)]
    pub(crate) jobs: usize,
    /// libtorch threads per training process (`run.threads`, recorded in each run). Default:
    /// 1 with --jobs > 1 (never derived from the core count: results would then depend on
    /// the machine), else the preset's.
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    #[arg(long, default_value = "runs/compare")]
    pub(crate) out: PathBuf,
    /// Env steps for stage 1 (default: the preset's).
    #[arg(long)]
    pub(crate) budget_sac: Option<u64>,
    /// Env steps for stage 2 (default: the preset's).
    #[arg(long)]
    pub(crate) budget_dagger: Option<u64>,
    /// Env steps for AAC (default: the preset's).
    #[arg(long)]
    pub(crate) budget_aac: Option<u64>,
    /// Overrides for every stage-1 run, e.g. --set-sac sac.utd=0.5 (repeatable).
    #[arg(long = "set-sac", value_name = "KEY=VALUE")]
    pub(crate) set_sac: Vec<String>,
    #[arg(long = "set-dagger", value_name = "KEY=VALUE")]
    pub(crate) set_dagger: Vec<String>,
    #[arg(long = "set-aac", value_name = "KEY=VALUE")]
    pub(crate) set_aac: Vec<String>,
    /// The visual-RL methods S2V is compared with: `aac`, `drqv2`, or both (`aac,drqv2`).
    #[arg(long, value_delimiter = ',', default_value = "aac", value_parser = parse_visual_method)]
    pub(crate) methods: Vec<Method>,
    /// Env steps for DrQ-v2 (default: the preset's).
    #[arg(long)]
    pub(crate) budget_drqv2: Option<u64>,
    #[arg(long = "set-drqv2", value_name = "KEY=VALUE")]
    pub(crate) set_drqv2: Vec<String>,
    /// One line on the scale of these runs, written at the top of the report.
    #[arg(long, default_value = "")]
    pub(crate) scale_note: String,
    /// The settings every run starts from: `paper` (the paper's presets: its image sizes,
    /// encoders and millions of env steps, for GPUs) or `cpu` (the settings tuned on a 2-core
    /// CPU, DMC tasks only: 48x48 frames, the `tiny` CNN, 100-150k env steps; see
    /// `s2v_exp::cpu_presets`). `--budget-*` and `--set-*` apply over either.
    #[arg(long, value_enum, default_value_t = PresetChoice::Paper)]
    pub(crate) preset: PresetChoice,
    #[command(flatten)]
    pub(crate) launch: crate::cmd_launch::LaunchArgs,
    /// S2V's stage-1 teacher: `sac` (the paper's), `ppo` (state PPO; its env steps and
    /// wall-clock count as stage 1), or `scripted` (the task's scripted solution: no stage-1
    /// run, stage 1 costs nothing, and the report says so).
    #[arg(long, default_value = "sac")]
    pub(crate) teacher: TeacherChoice,
    /// Env steps for a PPO stage 1 (default: the preset's).
    #[arg(long)]
    pub(crate) budget_ppo: Option<u64>,
    /// Overrides for every PPO stage-1 run, e.g. --set-ppo ppo.num_envs=32 (repeatable).
    #[arg(long = "set-ppo", value_name = "KEY=VALUE")]
    pub(crate) set_ppo: Vec<String>,
    /// How the visual-RL runs (AAC, DrQ-v2) are budgeted. `matched` (the fair protocol):
    /// each starts after its seed's S2V student and gets at least that seed's measured S2V
    /// wall-clock (stage 1 + 2) as `run.max_wall_s`, and at least S2V's env steps (its
    /// `--budget-*`, or the preset's, is raised to them); if a small budget runs out first,
    /// compare says so. `steps`: only the env-step budget, independent of S2V (reproducible
    /// in length).
    #[arg(
        long,
        visible_alias = "visual-budget",
        default_value = "matched",
        value_name = "matched|steps"
    )]
    pub(crate) aac_budget: AacBudget,
}

/// `compare --preset`: which settings every run starts from.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PresetChoice {
    /// The paper's presets ([`s2v_exp::presets`]).
    #[default]
    Paper,
    /// The CPU presets over them ([`s2v_exp::cpu_presets`]).
    Cpu,
}

/// `--methods` entries: the visual-RL methods of the method table.
fn parse_visual_method(name: &str) -> Result<Method, String> {
    Method::parse(name.trim())
        .filter(|m| m.is_visual_rl())
        .ok_or_else(|| {
            let known: Vec<&str> = Method::visual_rl().map(Method::as_str).collect();
            format!(
                "'{name}' is not a visual-RL method (expected {})",
                known.join(" or ")
            )
        })
}

/// Each method's `--set-<method>` overrides and `--budget-<method>` env steps. clap needs
/// every flag as its own field, so this list is the one place the CLI pairs a method with
/// its flags; everything else reads it (and the method table for what each method is).
fn method_flags(args: &Args) -> [(Method, &[String], Option<u64>); 5] {
    [
        (Method::Sac, &args.set_sac, args.budget_sac),
        (Method::Ppo, &args.set_ppo, args.budget_ppo),
        (Method::Dagger, &args.set_dagger, args.budget_dagger),
        (Method::Aac, &args.set_aac, args.budget_aac),
        (Method::Drqv2, &args.set_drqv2, args.budget_drqv2),
    ]
}

/// A compare option that applies to one kind of stage-1 teacher only.
fn teacher_options(args: &Args) -> [(&'static str, bool, TeacherChoice); 4] {
    [
        (
            "--budget-sac",
            args.budget_sac.is_some(),
            TeacherChoice::Sac,
        ),
        ("--set-sac", !args.set_sac.is_empty(), TeacherChoice::Sac),
        (
            "--budget-ppo",
            args.budget_ppo.is_some(),
            TeacherChoice::Ppo,
        ),
        ("--set-ppo", !args.set_ppo.is_empty(), TeacherChoice::Ppo),
    ]
}

/// Refuses what compare would otherwise drop or let a `--set-*` override in silence
/// (issue 32, item 1): options of a stage-1 teacher this compare does not train
/// (`--teacher ppo --budget-sac 1000` ignored the budget), and `--set-*` keys that compare
/// sets itself for each run: the task, the seed, a student's teacher, a budget given by
/// `--budget-*`, the threads given by `--threads`, and a matched AAC run's wall-clock.
/// `--set-sac run.seed=5` used to train seed 5 as "seed 0", and a rerun took it as finished.
fn check_options(args: &Args) -> Result<()> {
    let visual_flags = method_flags(args)
        .into_iter()
        .filter(|(m, _, _)| m.is_visual_rl())
        .flat_map(|(m, sets, budget)| {
            [
                (format!("--budget-{m}"), budget.is_some(), m),
                (format!("--set-{m}"), !sets.is_empty(), m),
            ]
        });
    for (option, given, method) in visual_flags {
        if given && !args.methods.contains(&method) {
            bail!(
                "{option} applies to {method} runs, but --methods does not include {method}:                  add it to --methods or drop {option} (nothing was started)"
            );
        }
    }
    for (option, given, applies_to) in teacher_options(args) {
        if given && args.teacher != applies_to {
            let instead = match args.teacher {
                TeacherChoice::Sac => "use --budget-sac / --set-sac for its SAC teachers",
                TeacherChoice::Ppo => "use --budget-ppo / --set-ppo for its PPO teachers",
                TeacherChoice::Scripted => "it has no stage-1 run to set",
            };
            bail!(
                "{option} applies to a {} teacher (--teacher {}), but this compare's teacher is \
                 {}: {instead}; drop {option}",
                applies_to.as_str(),
                applies_to.as_str(),
                args.teacher.as_str()
            );
        }
    }
    let mut common: Vec<(&str, String)> = vec![
        ("task", "from --task / --suite".into()),
        ("run.seed", "from --seeds".into()),
    ];
    if args.threads.is_some() {
        common.push(("run.threads", "from --threads".into()));
    }
    for (method, sets, budget) in method_flags(args) {
        let option = format!("--set-{method}");
        let mut pinned = common.clone();
        if budget.is_some() {
            pinned.push(("run.total_env_steps", format!("from --budget-{method}")));
        }
        if method.role() == Role::Student {
            pinned.push(("teacher", "its own seed's teacher run".into()));
        }
        if method.is_visual_rl() && args.aac_budget == AacBudget::Matched {
            pinned.push((
                "run.max_wall_s",
                "from its S2V seed's measured wall-clock (--aac-budget matched; \
                 --aac-budget steps leaves it to you)"
                    .into(),
            ));
        }
        for set in sets {
            let key = set.split_once('=').map_or(set.as_str(), |(k, _)| k).trim();
            // A key names a value or a whole section (`run={...}` holds run.seed).
            if let Some((p, why)) = pinned
                .iter()
                .find(|(p, _)| *p == key || p.starts_with(&format!("{key}.")))
            {
                bail!(
                    "{option} {set}: compare sets {p} itself for each run ({why}); drop this \
                     --set (nothing was started)"
                );
            }
        }
    }
    Ok(())
}

fn budget(sets: &mut Vec<String>, steps: Option<u64>) {
    if let Some(n) = steps {
        sets.insert(0, format!("run.total_env_steps={n}"));
    }
}

pub fn run(args: Args) -> Result<()> {
    if let Some(dir) = &args.launch.status {
        print!("{}", s2v_exp::launch::status(dir)?);
        return Ok(());
    }
    let summary = compare_and_report(&args)?;
    println!("{summary}");
    Ok(())
}

/// The thread settings of every trainer: a fixed count, never one derived from this
/// machine's cores or from `--jobs` (it used to be cores / jobs). The thread count changes
/// libtorch's reduction order, so results would follow the machine (issue 17, item 14).
fn thread_sets(jobs: usize, threads: Option<usize>) -> Vec<String> {
    let mut sets = Vec::new();
    if jobs > 1 {
        sets.push("run.env_threads=1".to_string());
    }
    if let Some(t) = threads.or((jobs > 1).then_some(1)) {
        sets.push(format!("run.threads={t}"));
    }
    sets
}

/// A config as a TOML tree, to compare a recorded run with what is asked now.
fn tree<C: TomlConfig>(c: &C) -> toml::Value {
    toml::Value::Table(toml::Table::try_from(c).expect("serialisable"))
}

/// What each method's runs of one task will be: the configs every job resolves to, built
/// here, before anything starts, with the same code `s2v train` uses; so a bad `--set-*` key
/// or value of any method stops the whole compare before its first run.
/// Each method's resolved config as a TOML tree (PPO with `--teacher ppo`, a visual-RL method
/// other than AAC when `--methods` names it).
struct Requested(std::collections::BTreeMap<Method, toml::Value>);

impl Requested {
    fn tree(&self, m: Method) -> &toml::Value {
        self.0
            .get(&m)
            .unwrap_or_else(|| panic!("planned without resolving {m}"))
    }
    /// A `run.*` value of a method's config.
    fn run_value(&self, m: Method, key: &str) -> Option<&toml::Value> {
        self.0.get(&m)?.get("run")?.get(key)
    }
}

fn requested(
    task: &str,
    sets: &MethodSets,
    teacher: TeacherChoice,
    visual: &[Method],
) -> Result<Requested> {
    let ctx = |m: &str| format!("compare: the {m} settings for {task}");
    let sac = crate::cmd_train::resolve_config(task, None, None, &sets.of(task, Method::Sac))
        .with_context(|| ctx("stage-1 (--set-sac, --budget-sac)"))?;
    let ppo = match teacher {
        TeacherChoice::Ppo => {
            let preset = s2v_exp::presets::ppo_config(task).map_err(anyhow::Error::msg)?;
            Some(
                s2v_learn::layering::layer(preset, task, None, None, &sets.of(task, Method::Ppo))
                    .with_context(|| ctx("PPO stage-1 (--set-ppo, --budget-ppo)"))?,
            )
        }
        _ => None,
    };
    let spec = s2v_envs::make(task)?.spec().clone();
    let mut dagger = s2v_exp::presets::dagger_preset(&spec).map_err(anyhow::Error::msg)?;
    // As `s2v train dagger` does (DaggerConfig::follow_teacher): the student's control
    // interval is its teacher's; a scripted teacher acts at the env's own step.
    let teacher_repeat = match (&ppo, teacher) {
        (Some(p), _) => Some(p.env.action_repeat),
        (None, TeacherChoice::Scripted) => {
            if !s2v_learn::algos::dagger::state_function_tasks().contains(&task) {
                bail!(
                    "compare --teacher scripted: {task} has no scripted solution that is a function of the state; tasks with one: {}",
                    s2v_learn::algos::dagger::state_function_tasks().join(", ")
                );
            }
            None
        }
        (None, _) => Some(sac.env.action_repeat),
    };
    dagger.follow_teacher(teacher_repeat);
    let dagger =
        s2v_learn::layering::layer(dagger, task, None, None, &sets.of(task, Method::Dagger))
            .with_context(|| ctx("stage-2 (--set-dagger, --budget-dagger)"))?;
    let aac = s2v_exp::presets::aac_preset(&spec).map_err(anyhow::Error::msg)?;
    let aac = s2v_learn::layering::layer(aac, task, None, None, &sets.of(task, Method::Aac))
        .with_context(|| ctx("AAC (--set-aac, --budget-aac)"))?;
    let drqv2 = if visual.contains(&Method::Drqv2) {
        let preset = s2v_exp::presets::drqv2_preset(&spec).map_err(anyhow::Error::msg)?;
        Some(
            s2v_learn::layering::layer(preset, task, None, None, &sets.of(task, Method::Drqv2))
                .with_context(|| ctx("DrQ-v2 (--set-drqv2, --budget-drqv2)"))?,
        )
    } else {
        None
    };
    let mut trees = std::collections::BTreeMap::new();
    trees.insert(Method::Sac, tree(&sac));
    if let Some(p) = &ppo {
        trees.insert(Method::Ppo, tree(p));
    }
    trees.insert(Method::Dagger, tree(&dagger));
    trees.insert(Method::Aac, tree(&aac));
    if let Some(d) = &drqv2 {
        trees.insert(Method::Drqv2, tree(d));
    }
    Ok(Requested(trees))
}

/// The device a job's method runs on, as resolved for its task.
fn device(r: &Requested, m: Method) -> &str {
    r.run_value(m, "device")
        .and_then(toml::Value::as_str)
        .unwrap_or("cpu")
}

fn job_index(jobs: &[Job], job: &Job) -> usize {
    jobs.iter()
        .position(|j| j.dir == job.dir)
        .expect("a job of the plan")
}

/// Keys that may differ between a recorded run and this call: how many threads a run got
/// and whether it drew a progress bar do not change what it trains.
/// A DAgger run's `teacher` is the path of its own teacher run's checkpoint, set when it
/// starts; it is checked on its own ([`teacher_mismatch`]). The seed is compared (the asked
/// tree holds each job's seed): a run recorded with another seed than its folder's is not
/// taken as finished.
const IGNORED_KEYS: [&str; 4] = ["run.threads", "run.env_threads", "run.progress", "teacher"];

/// Where a recorded DAgger run learnt from another teacher than its seed's: the checkpoint
/// it records must lie in its own teacher run's folder (or be `scripted` for a scripted
/// teacher). `--set-dagger teacher=...` is refused now, but a folder from before may hold
/// such a run.
fn teacher_mismatch(job: &Job, jobs: &[Job]) -> Option<String> {
    if job.method != Method::student() {
        return None;
    }
    let text = std::fs::read_to_string(job.dir.join("config.toml")).ok()?;
    let recorded: toml::Table = toml::from_str(&text).ok()?;
    let teacher = recorded.get("teacher")?.as_str()?.to_string();
    let ok = match job.after {
        Some(t) => {
            let own = jobs[t].dir.canonicalize().unwrap_or(jobs[t].dir.clone());
            let rec = Path::new(&teacher);
            rec.canonicalize()
                .unwrap_or(rec.to_path_buf())
                .starts_with(&own)
        }
        None => teacher == s2v_learn::algos::dagger::SCRIPTED_TEACHER,
    };
    (!ok).then(|| {
        format!(
            "{}: teacher recorded {teacher}, asked {}",
            job.dir.display(),
            job.after
                .map(|t| format!("a checkpoint of {}", jobs[t].dir.display()))
                .unwrap_or_else(|| "scripted".into())
        )
    })
}

/// Where a run already in `job.dir` (finished or resumable) was recorded with other settings
/// than asked now: one line per differing key. A rerun must never report old runs as if
/// they had the new budget.
fn recorded_mismatch(job: &Job, asked: &toml::Value) -> Option<String> {
    let path = job.dir.join("config.toml");
    let text = std::fs::read_to_string(&path).ok()?;
    let Ok(recorded) = toml::from_str::<toml::Table>(&text) else {
        return Some(format!("{}: unreadable", path.display()));
    };
    let mut diffs = Vec::new();
    s2v_learn::layering::differences(&toml::Value::Table(recorded), asked, "", &mut diffs);
    let lines: Vec<String> = diffs
        .into_iter()
        .filter(|(k, _, _)| !IGNORED_KEYS.contains(&k.as_str()))
        .map(|(k, old, new)| format!("{k} recorded {old}, asked {new}"))
        .collect();
    (!lines.is_empty()).then(|| format!("{}: {}", job.dir.display(), lines.join(", ")))
}

/// Signals that stop a compare; its trainers get SIGTERM and are waited for.
struct Stop {
    term: Arc<AtomicBool>,
    int: Arc<AtomicBool>,
}

impl Stop {
    fn install() -> Result<Self> {
        let stop = Stop {
            term: Arc::new(AtomicBool::new(false)),
            int: Arc::new(AtomicBool::new(false)),
        };
        signal_hook::flag::register(signal_hook::consts::SIGTERM, stop.term.clone())?;
        signal_hook::flag::register(signal_hook::consts::SIGINT, stop.int.clone())?;
        Ok(stop)
    }

    /// The exit code for the signal received, if any.
    fn requested(&self) -> Option<i32> {
        if self.term.load(Ordering::SeqCst) {
            Some(128 + libc::SIGTERM)
        } else if self.int.load(Ordering::SeqCst) {
            Some(128 + libc::SIGINT)
        } else {
            None
        }
    }

    /// Forwards SIGTERM to every running trainer (they checkpoint and exit), waits for all of
    /// them, and ends this process with the signal's exit code. No run is marked finished.
    fn stop_children(&self, code: i32, running: &mut [(usize, (Child, PathBuf))]) -> ! {
        eprintln!(
            "compare: stopping on a signal; asking {} trainer(s) to checkpoint and exit",
            running.len()
        );
        for (_, (child, _)) in running.iter() {
            // SAFETY: kill(2) with a PID we spawned and have not reaped yet.
            unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        }
        for (_, (child, log)) in running.iter_mut() {
            let status = child.wait();
            eprintln!(
                "compare: trainer {} exited ({}); log {}",
                child.id(),
                status
                    .map(|s| s.to_string())
                    .unwrap_or_else(|e| e.to_string()),
                log.display()
            );
        }
        eprintln!("compare: stopped; rerun the same command to resume the unfinished runs");
        std::process::exit(code)
    }
}

/// Runs the plan and writes the report; returns a summary line.
pub fn compare_and_report(args: &Args) -> Result<String> {
    let seeds: Vec<u64> = match &args.seed_spec {
        Some(s) => s.0.clone(),
        None => (0..args.seeds).collect(),
    };
    anyhow::ensure!(
        !seeds.is_empty(),
        "--seeds {}: need at least 1 (seeds 0..N are run)",
        args.seeds
    );
    anyhow::ensure!(args.jobs >= 1, "--jobs must be at least 1");
    args.launch.check(args.jobs)?;
    check_options(args)?;
    let slurm = args.launch.launcher == crate::cmd_launch::Launcher::Slurm;
    // Slurm jobs start elsewhere (another cwd, another node): their paths are absolute.
    let out = if slurm {
        std::path::absolute(&args.out).context("--out")?
    } else {
        args.out.clone()
    };
    if slurm {
        // Paths go into the sbatch scripts: refused before anything is created or planned.
        s2v_exp::launch::check_script_path("--out", &out)?;
        let exe = crate::self_exe()?;
        s2v_exp::launch::check_script_path("the s2v executable", &exe)?;
    }
    let mut tasks = args.tasks.clone();
    if let Some(s) = &args.suite {
        tasks.extend(compare::suite(s)?);
    }
    anyhow::ensure!(!tasks.is_empty(), "name at least one --task or a --suite");
    anyhow::ensure!(
        !args.methods.is_empty(),
        "name at least one visual-RL method in --methods (aac, drqv2)"
    );
    // Aliases resolve to their canonical id; every unknown id (each with the registry's
    // suggestion) is one error before anything starts.
    let (known, unknown): (Vec<_>, Vec<_>) = tasks
        .iter()
        .map(|t| s2v_envs::canonical_id(t).map(str::to_string))
        .partition(Result::is_ok);
    if !unknown.is_empty() {
        let why: Vec<String> = unknown
            .into_iter()
            .filter_map(Result::err)
            .map(|e| e.to_string())
            .collect();
        bail!("{}; nothing was started", why.join("; "));
    }
    let tasks: Vec<String> = known.into_iter().filter_map(Result::ok).collect();
    let mut sets = MethodSets::default();
    for (method, given, steps) in method_flags(args) {
        let mut list = given.to_vec();
        budget(&mut list, steps);
        for (k, s) in thread_sets(args.jobs, args.threads).into_iter().enumerate() {
            list.insert(k, s);
        }
        sets = sets.with(method, list);
        if args.preset == PresetChoice::Cpu {
            for task in &tasks {
                let layer = s2v_exp::cpu_presets::cpu_sets(method, task)
                    .map_err(|e| anyhow::anyhow!("--preset cpu: {e}; nothing was started"))?;
                sets = sets.with_task_layer(task, method, layer);
            }
        }
    }
    // Every method's settings of every task, checked before the first run.
    let mut asked = std::collections::BTreeMap::new();
    for task in &tasks {
        asked.insert(
            task.clone(),
            requested(task, &sets, args.teacher, &args.methods)?,
        );
    }
    // Each visual-RL method's own env-step budget per task, for wall-clock-matched runs
    // (compare::Matched).
    let mut own_steps = compare::VisualBudgets::new();
    for (t, r) in &asked {
        for m in Method::visual_rl() {
            if let Some(steps) = r
                .run_value(m, "total_env_steps")
                .and_then(|v| v.as_integer())
            {
                own_steps.insert((m, t.clone()), steps as u64);
            }
        }
    }
    let matched = (args.aac_budget == AacBudget::Matched).then_some(&own_steps);
    let mut visual = args.methods.clone();
    visual.sort();
    visual.dedup();
    let jobs = plan_with_teacher(&out, &tasks, &seeds, &sets, args.teacher, &visual, matched);
    // Which runs use a GPU (their run.device is not cpu): GPU spreading and Slurm's --gres.
    let on_gpu: Vec<bool> = jobs
        .iter()
        .map(|j| device(&asked[&j.task], j.method) != "cpu")
        .collect();
    if args.launch.dry_run {
        return crate::cmd_launch::dry_run(&args.launch, &out, &jobs, args.jobs, &on_gpu);
    }
    if std::fs::metadata(&args.out).is_ok_and(|m| !m.is_dir()) {
        bail!(
            "--out {} exists and is not a directory; choose a new --out",
            args.out.display()
        );
    }
    std::fs::create_dir_all(&args.out).with_context(|| {
        format!(
            "creating --out {} (choose a writable --out)",
            args.out.display()
        )
    })?;
    // One compare per output folder: its runs, done markers and report are its own.
    let _lock = DirLock::acquire(&args.out)?;
    let mismatched: Vec<String> = jobs
        .iter()
        .filter_map(|j| {
            let r = &asked[&j.task];
            let mut t = r.tree(j.method).clone();
            if let Some(run) = t.get_mut("run").and_then(|r| r.as_table_mut()) {
                run.insert("seed".into(), toml::Value::Integer(j.seed as i64));
                if let Some(m) = &j.matched {
                    // A matched visual-RL run records the budget measured from its S2V seed.
                    let (steps, wall) = match m.budget() {
                        Ok((steps, wall)) => {
                            (toml::Value::Integer(steps as i64), toml::Value::Float(wall))
                        }
                        Err(_) => (
                            toml::Value::String("(its S2V seed has not finished)".into()),
                            toml::Value::String("(its S2V seed's wall-clock)".into()),
                        ),
                    };
                    run.insert("total_env_steps".into(), steps);
                    run.insert("max_wall_s".into(), wall);
                }
            }
            match (recorded_mismatch(j, &t), teacher_mismatch(j, &jobs)) {
                (Some(a), Some(b)) => Some(format!("{a}; {b}")),
                (a, b) => a.or(b),
            }
        })
        .collect();
    if !mismatched.is_empty() {
        bail!(
            "{} already holds runs made with other settings than this call asks for; they are \
             neither reported as the new settings nor changed. Rerun with their settings, or use \
             a new --out (runs cannot be extended here):\n  {}",
            args.out.display(),
            mismatched.join("\n  ")
        );
    }
    if slurm {
        return crate::cmd_launch::submit(&args.launch, &out, &jobs, &on_gpu);
    }
    let mut gpus = crate::cmd_launch::GpuPool::detect();
    let stop = Stop::install()?;
    let exe = crate::self_exe()?;
    let total = jobs.len();
    let mut started = 0;
    let outcomes = compare::execute(
        &jobs,
        args.jobs,
        |job: &Job, argv: Vec<String>| -> Result<(Child, PathBuf)> {
            started += 1;
            let log = job.dir.with_extension("log");
            std::fs::create_dir_all(log.parent().unwrap())?;
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&log)?;
            eprintln!(
                "[{started}/{total}] {} {} seed {} → {}",
                job.task,
                argv[1],
                job.seed,
                job.dir.display()
            );
            let mut cmd = Command::new(&exe);
            let gpu = on_gpu[job_index(&jobs, job)]
                .then(|| gpus.assign())
                .flatten();
            if let Some((_, id)) = &gpu {
                cmd.env("CUDA_VISIBLE_DEVICES", id);
            }
            cmd.args(&argv)
                .stdin(Stdio::null())
                .stdout(file.try_clone()?)
                .stderr(file)
                // Its own process group: a Ctrl-C reaches only compare, which forwards a
                // SIGTERM (the trainers checkpoint on it) and waits.
                .process_group(0);
            // SAFETY: prctl is async-signal-safe; it runs in the child before exec.
            // If compare dies without forwarding (SIGKILL), the kernel sends the SIGTERM.
            unsafe {
                cmd.pre_exec(|| {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                    Ok(())
                });
            }
            let child = cmd
                .spawn()
                .with_context(|| format!("starting {}", exe.display()))?;
            if let Some((k, _)) = gpu {
                gpus.hold(k, child.id());
            }
            Ok((child, log))
        },
        |running: &mut Vec<(usize, (Child, PathBuf))>| wait_any(running, &stop),
    )?;
    if let Some(code) = stop.requested() {
        stop.stop_children(code, &mut []);
    }
    let failed: Vec<String> = jobs
        .iter()
        .zip(&outcomes)
        .filter_map(|(j, o)| match o {
            Outcome::Failed(e) => Some(format!(
                "{} seed {} {:?}: {e} (log: {})",
                j.task,
                j.seed,
                j.method,
                j.dir.with_extension("log").display()
            )),
            Outcome::Blocked => Some(format!(
                "{} seed {} {:?}: not run, {} failed",
                j.task,
                j.seed,
                j.method,
                if j.matched.is_some() {
                    "its S2V seed (whose wall-clock sets its budget)"
                } else {
                    "its teacher"
                }
            )),
            _ => None,
        })
        .collect();
    let (ran, skipped) = (
        outcomes.iter().filter(|o| **o == Outcome::Ran).count(),
        outcomes.iter().filter(|o| **o == Outcome::Skipped).count(),
    );
    let report_dir = args.out.join("report");
    let note = if args.scale_note.is_empty() {
        default_scale_note()
    } else {
        args.scale_note.clone()
    };
    let note = match args.preset {
        PresetChoice::Paper => note,
        PresetChoice::Cpu => format!(
            "{note} Every run starts from the CPU presets (`--preset cpu`: {img}x{img} frames, \
             the `tiny` CNN; s2v_exp::cpu_presets), not the paper's.",
            img = s2v_exp::cpu_presets::CPU_IMAGE
        ),
    };
    let note = format!("{note} {}", teacher_note(args.teacher));
    let report = write_report(
        &args.out,
        &report_dir,
        &ReportOptions {
            title: "S2V DAgger vs visual RL (AAC)".into(),
            scale_note: note,
        },
    );
    for f in &failed {
        eprintln!("failed: {f}");
    }
    // A matched AAC run whose env-step budget ran out before its S2V seed's wall-clock.
    for (j, o) in jobs.iter().zip(&outcomes) {
        if matches!(o, Outcome::Ran | Outcome::Skipped) {
            if let Some(w) = compare::matched_shortfall(j) {
                eprintln!("note: {w}");
            }
        }
    }
    let report = report?;
    if !failed.is_empty() {
        bail!("{} of {} runs did not finish (rerun the same command to resume them); partial report in {}", failed.len(), total, report_dir.display());
    }
    Ok(format!(
        "compare: {ran} runs trained, {skipped} already finished; {} tasks; report {} (open {})",
        report.tasks.len(),
        report_dir.join("report.md").display(),
        report_dir.join("index.html").display()
    ))
}

/// What the report's scale note says about stage 1.
fn teacher_note(teacher: TeacherChoice) -> &'static str {
    match teacher {
        TeacherChoice::Sac => "Stage 1: state SAC teachers; S2V's totals count their env steps and wall-clock.",
        TeacherChoice::Ppo => "Stage 1: state PPO teachers; S2V's totals count their env steps and wall-clock.",
        TeacherChoice::Scripted => "Stage 1: the task's scripted solution labels the student's states; it costs 0 env steps and 0 s (no teacher run), so S2V's totals are stage 2 alone.",
    }
}

fn default_scale_note() -> String {
    format!(
        "Runs on this machine ({} CPU cores) with the presets and budgets given on the command line; \
         see each run's config.toml.",
        s2v_learn::runtime::available_cores()
    )
}

/// Waits for any child to exit; returns its index in `running` and whether it succeeded.
/// On SIGTERM/SIGINT it stops every child and exits (see [`Stop::stop_children`]).
fn wait_any(running: &mut Vec<(usize, (Child, PathBuf))>, stop: &Stop) -> (usize, Result<()>) {
    loop {
        if let Some(code) = stop.requested() {
            stop.stop_children(code, running);
        }
        for k in 0..running.len() {
            let status = running[k].1 .0.try_wait();
            let done = match status {
                Ok(Some(s)) => Some(if s.success() {
                    Ok(())
                } else {
                    Err(anyhow::anyhow!("exited with {s}"))
                }),
                Ok(None) => None,
                Err(e) => Some(Err(anyhow::anyhow!("waiting: {e}"))),
            };
            if let Some(result) = done {
                let (i, (_, log)) = running.remove(k);
                let result =
                    result.map_err(|e| anyhow::anyhow!("{e}; last lines: {}", tail(&log, 3)));
                return (i, result);
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
}

fn tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join(" | ")
}

#[derive(clap::Args)]
pub struct ReportArgs {
    /// A folder of run directories (e.g. a `s2v compare --out` folder).
    dir: PathBuf,
    /// Where to write (default: DIR/report).
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long, default_value = "S2V DAgger vs visual RL (AAC)")]
    title: String,
    #[arg(long, default_value = "")]
    scale_note: String,
    /// Write only the tidy CSV (one row per task, method, seed and evaluation point) to
    /// OUT/runs.csv, for rliable or pandas; the full report writes the same file too.
    #[arg(long)]
    csv: bool,
    /// Also report runs that have not finished (no done.json, or stopped before their budget);
    /// the report names each and marks it `*`. Without it they are left out of every table.
    #[arg(long)]
    include_unfinished: bool,
}

pub fn report(a: ReportArgs) -> Result<()> {
    let out = a.out.clone().unwrap_or_else(|| a.dir.join("report"));
    let load = s2v_exp::runs::LoadOptions {
        include_unfinished: a.include_unfinished,
    };
    if a.csv {
        let path = out.join("runs.csv");
        let rows = s2v_exp::report::write_csv_with(&a.dir, &path, &load)?;
        println!("{rows} evaluation points: {}", path.display());
        return Ok(());
    }
    let note = if a.scale_note.is_empty() {
        default_scale_note()
    } else {
        a.scale_note
    };
    let s = s2v_exp::report::write_report_with(
        &a.dir,
        &out,
        &ReportOptions {
            title: a.title,
            scale_note: note,
        },
        &load,
    )?;
    println!(
        "report of {} runs over {} tasks: {} (and index.html, runs.csv; figures as SVG, PNG, PDF)",
        s.runs,
        s.tasks.len(),
        out.join("report.md").display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_counts_follow_the_arguments_only() {
        assert_eq!(thread_sets(2, None), ["run.env_threads=1", "run.threads=1"]);
        assert_eq!(
            thread_sets(4, Some(3)),
            ["run.env_threads=1", "run.threads=3"]
        );
        assert_eq!(thread_sets(1, Some(2)), ["run.threads=2"]);
        assert!(thread_sets(1, None).is_empty());
    }
}
