//! `s2v demo`: the README's main job, a small S2V-vs-AAC comparison through `compare` with the
//! demo's CPU settings, then its report and a summary table.

use std::path::PathBuf;

use anyhow::{Context, Result};
use s2v_exp::runs::Method;

use crate::cmd_compare::{compare_and_report, Args, PresetChoice};

#[derive(clap::Args)]
pub struct DemoArgs {
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// How many seeds, from 1000 on (1000..1000+N); each seed is a teacher, its student and
    /// an AAC run. Two show the spread.
    #[arg(long, default_value_t = 2)]
    seeds: u64,
    /// A DMC task (the CPU presets the demo starts from are DMC's).
    #[arg(long, default_value = "dmc/cartpole-balance")]
    task: String,
    /// Training processes at once, one core each. The default 2 fits the 2-core machine the
    /// demo's budget was set on; with 1 a run never shares its core with another demo run.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
}

/// The demo's first seed. Its DAgger settings were tuned on seeds 0 and 1 of cartpole-balance
/// (docs/benchmarks.md, "The tuning sweeps"), so the seeds it reports are others.
const DEMO_FIRST_SEED: u64 = 1000;

/// Env steps of the demo's stage 1 and stage 2. 20k-step teachers score 981 / 999 and their
/// students follow them within 2%; at 16k one seed's teacher had only just got there (675 at
/// 14k, 988 at 16k) and its student swung between 606 and 958 from round to round
/// (docs/benchmarks.md, the demo, session 6).
const DEMO_SAC_STEPS: u64 = 20_000;
const DEMO_DAGGER_STEPS: u64 = 24_000;
/// The demo renders without MuJoCo's shadow pass, which is about two thirds of a 48x48
/// frame's render time on llvmpipe; the demo's students learn the same with it (987.5 / 806.7
/// against 990.1 / 837.0 with shadows at 24k / 18k env steps on the session-12 teachers;
/// docs/benchmarks.md, "Shadowless frames for the demo's students"). The CPU presets keep
/// `fast-aa`, which every longer CPU baseline run used.
const DEMO_PRESET: &str = "fast-aa-noshadow";

/// The demo's `--set` overrides for each stage over the CPU presets (the exact settings
/// `s2v demo` trains with, also `s2v bench e2e`'s demo configurations), and the phrase
/// naming the camera.
pub(crate) struct DemoSets {
    pub sac: Vec<String>,
    pub dagger: Vec<String>,
    pub aac: Vec<String>,
    pub camera_phrase: String,
}

impl DemoSets {
    /// Each list with the CPU preset under it and the demo's budget at its end: the whole
    /// list a run of it gets (`s2v bench e2e` trains these without `compare`).
    pub fn with_cpu_presets(&self, task: &str) -> Result<DemoSets> {
        let full = |m: Method, own: &[String], steps: u64| -> Result<Vec<String>> {
            let mut v = s2v_exp::cpu_presets::cpu_sets(m, task).map_err(anyhow::Error::msg)?;
            v.extend(own.iter().cloned());
            v.push(format!("run.total_env_steps={steps}"));
            Ok(v)
        };
        Ok(DemoSets {
            sac: full(Method::Sac, &self.sac, DEMO_SAC_STEPS)?,
            dagger: full(Method::Dagger, &self.dagger, DEMO_DAGGER_STEPS)?,
            aac: full(Method::Aac, &self.aac, DEMO_SAC_STEPS + DEMO_DAGGER_STEPS)?,
            camera_phrase: self.camera_phrase.clone(),
        })
    }
}

/// What the demo changes in the CPU presets (`s2v_exp::cpu_presets`), all of it sized to
/// its small budget: shadowless frames, a denser evaluation, no checkpoints, a smaller AAC
/// replay, and faster SAC teachers (2x128 MLPs, batch 128, UTD 0.75).
pub(crate) fn demo_sets(task: &str) -> Result<DemoSets> {
    // Every evaluation has the benchmark's final-evaluation size (10 episodes on DMC), since
    // the report's final performance is the mean of the last three evaluations.
    let episodes = s2v_exp::presets::eval_episodes(task).map_err(anyhow::Error::msg)?;
    let sets = |list: &[&str]| {
        let mut v: Vec<String> = list.iter().map(|s| s.to_string()).collect();
        v.push(format!("eval.episodes={episodes}"));
        v
    };
    // The CPU presets refuse a task they were not tuned for; the demo says so before any run.
    s2v_exp::cpu_presets::cpu_sets(Method::Aac, task).map_err(anyhow::Error::msg)?;
    let camera_phrase = match s2v_exp::cpu_presets::cpu_camera(task) {
        Some(c) => format!("the `{c}` camera"),
        None => "the task's default camera".to_string(),
    };
    let shadowless = format!("env.pixels.preset=\"{DEMO_PRESET}\"");
    let mut set_dagger = sets(&[
        "eval.every=6000",
        "run.log_every=1000",
        "run.checkpoint_every=0",
    ]);
    set_dagger.push(shadowless.clone());
    let mut set_aac = sets(&[
        "sac.buffer_size=40000",
        "eval.every=6000",
        "run.log_every=1000",
        "run.checkpoint_every=0",
    ]);
    set_aac.push(shadowless);
    let set_sac = sets(&[
        "network.actor.hidden=[128,128]",
        "network.critic.hidden=[128,128]",
        "sac.batch_size=128",
        "sac.utd=0.75",
        "sac.learning_starts=2000",
        "eval.every=4000",
        "run.log_every=1000",
        "run.checkpoint_every=0",
    ]);
    Ok(DemoSets {
        sac: set_sac,
        dagger: set_dagger,
        aac: set_aac,
        camera_phrase,
    })
}

/// The README's main job: a small but real S2V-vs-AAC comparison that fits a 2-core CPU in
/// about ten minutes, then its report. Every setting is an ordinary override of the
/// benchmark presets, listed in the report's scale note and in each run's config.toml.
pub fn demo(a: DemoArgs) -> Result<()> {
    anyhow::ensure!(
        a.seeds >= 1,
        "--seeds {}: the demo needs at least 1 (seeds {DEMO_FIRST_SEED}..{DEMO_FIRST_SEED}+N are run)",
        a.seeds
    );
    let DemoSets {
        sac: set_sac,
        dagger: set_dagger,
        aac: set_aac,
        camera_phrase,
    } = demo_sets(&a.task).with_context(|| {
        format!(
            "s2v demo --task {}: the demo runs DMC tasks only (for other tasks use s2v compare)",
            a.task
        )
    })?;
    let note = format!(
        "**Demo scale, not the paper's.** {task}, {seeds} seed(s) ({seed_list}; the demo's DAgger settings were tuned on seeds 0 and 1, which it does not report) on this machine's {cores} CPU cores, one core per run, {jobs} run(s) at once: \
         stage 1 (state SAC, 2x128 MLPs) {DEMO_SAC_STEPS} env steps, stage 2 (DAgger) {DEMO_DAGGER_STEPS} env steps, \
         AAC at least S2V's env steps ({aac}) and at least its seed's measured S2V wall-clock (stage 1 + 2; it starts after that seed's student), whichever it reaches first; \
         visual policies see {img}x{img} RGB frames x3 of {camera_phrase} (`{DEMO_PRESET}` rendering) through the 2-layer `tiny` CNN \
         and a 256x256 head, action repeat 4 on cartpole. The paper-scale presets (84x84 or 128x128 images, the paper's encoders, \
         millions of env steps) need a GPU: `s2v compare --suite paper --set-... run.device=cuda`.",
        task = a.task,
        seeds = a.seeds,
        seed_list = seed_range_text(DEMO_FIRST_SEED, a.seeds),
        cores = s2v_learn::runtime::available_cores(),
        jobs = a.jobs,
        aac = DEMO_SAC_STEPS + DEMO_DAGGER_STEPS,
        img = s2v_exp::cpu_presets::CPU_IMAGE,
    );
    let args = Args {
        tasks: vec![a.task.clone()],
        seed_spec: Some(s2v_exp::launch::SeedSpec(
            (DEMO_FIRST_SEED..DEMO_FIRST_SEED + a.seeds).collect(),
        )),
        jobs: a.jobs,
        out: a.out.clone(),
        budget_sac: Some(DEMO_SAC_STEPS),
        budget_dagger: Some(DEMO_DAGGER_STEPS),
        budget_aac: Some(DEMO_SAC_STEPS + DEMO_DAGGER_STEPS),
        set_sac,
        set_dagger,
        set_aac,
        methods: vec![Method::Aac],
        preset: PresetChoice::Cpu,
        scale_note: note,
        ..Default::default()
    };
    let started = std::time::Instant::now();
    let summary = compare_and_report(&args)?;
    let elapsed = started.elapsed().as_secs_f64();
    let runs = s2v_exp::runs::find_runs(&a.out)?;
    let (tasks, _) = s2v_exp::report::analyse(&runs);
    for t in &tasks {
        println!("\n{} ({}), {} seed(s):\n", t.task, t.unit, a.seeds);
        print!("{}", s2v_exp::report::seed_table(t));
        println!("\nRecommendation: {}", t.verdict().text);
    }
    println!(
        "\nThe demo took {} on {} cores.\n{summary}",
        minutes_seconds(elapsed),
        s2v_learn::runtime::available_cores()
    );
    Ok(())
}

/// "seed 1000" or "seeds 1000-1001".
fn seed_range_text(first: u64, n: u64) -> String {
    match n {
        0 | 1 => format!("seed {first}"),
        _ => format!("seeds {first}-{}", first + n - 1),
    }
}

/// `m min s s` of whole seconds (rounded once, so 419.6 s is "7 min 0 s", not "6 min 60 s").
fn minutes_seconds(secs: f64) -> String {
    let whole = secs.max(0.0).round() as u64;
    format!("{} min {} s", whole / 60, whole % 60)
}

#[cfg(test)]
mod tests {
    use super::{minutes_seconds, seed_range_text};

    #[test]
    fn the_seed_list_names_the_demos_seeds() {
        assert_eq!(seed_range_text(1000, 2), "seeds 1000-1001");
        assert_eq!(seed_range_text(1000, 1), "seed 1000");
    }

    #[test]
    fn durations_round_once() {
        assert_eq!(minutes_seconds(419.6), "7 min 0 s");
        assert_eq!(minutes_seconds(305.3), "5 min 5 s");
        assert_eq!(minutes_seconds(59.4), "0 min 59 s");
    }
}
