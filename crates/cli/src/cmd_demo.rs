//! `s2v demo`: the README's main job, a small S2V-vs-AAC comparison through `compare` with the
//! demo's CPU settings, then its report and a summary table.

use std::path::PathBuf;

use anyhow::Result;
use s2v_exp::runs::Method;

use crate::cmd_compare::{compare_and_report, Args};

#[derive(clap::Args)]
pub struct DemoArgs {
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Seeds 0..N; each seed is a teacher, its student and an AAC run. Two show the spread.
    #[arg(long, default_value_t = 2)]
    seeds: u64,
    #[arg(long, default_value = "dmc/cartpole-balance")]
    task: String,
    /// Training processes at once, one core each. The default 2 fits the 2-core machine the
    /// demo's budget was set on; with 1 a run never shares its core with another demo run.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
}

/// Env steps of the demo's stage 1 and stage 2. 20k-step teachers score 981 / 999 and their
/// students follow them within 2%; at 16k one seed's teacher had only just got there (675 at
/// 14k, 988 at 16k) and its student swung between 606 and 958 from round to round
/// (docs/benchmarks.md, the demo, session 6).
const DEMO_SAC_STEPS: u64 = 20_000;
const DEMO_DAGGER_STEPS: u64 = 24_000;
/// Frames of 48x48 pixels rendered with multisampling: at 32x32 the pole is one pixel wide and
/// a student cannot see the small angles balancing needs (docs/benchmarks.md, the demo entry).
const DEMO_IMAGE: usize = 48;
/// The camera both visual policies see. cartpole's `lookatcart` (dm_control's second camera,
/// 2 m from the cart and turning to follow it) shows the pole about twice as large as the
/// default `fixed` camera 4 m away; at 48x48 the fixed view leaves a student at two thirds of
/// its teacher, this one within a few percent (docs/benchmarks.md, the demo, session 6).
const DEMO_CAMERA: &str = "lookatcart";
/// Multisampled frames without MuJoCo's shadow pass, which is about two thirds of a 48x48
/// frame's render time on llvmpipe; the demo's students learn the same with it (987.5 / 806.7
/// against 990.1 / 837.0 with shadows at 24k / 18k env steps on the session-12 teachers;
/// docs/benchmarks.md, "Shadowless frames for the demo's students").
const DEMO_PRESET: &str = "fast-aa-noshadow";

/// The camera the demo's visual policies see: `lookatcart` on cartpole tasks, the task's
/// default camera on any other `--task`.
fn demo_camera(task: &str) -> Option<&'static str> {
    task.starts_with("dmc/cartpole-").then_some(DEMO_CAMERA)
}

/// The demo's `--set` overrides for each stage (the exact settings `s2v demo` trains with,
/// also `s2v bench e2e`'s demo configurations), and the phrase naming the camera.
pub(crate) struct DemoSets {
    pub sac: Vec<String>,
    pub dagger: Vec<String>,
    pub aac: Vec<String>,
    pub camera_phrase: String,
}

pub(crate) fn demo_sets(task: &str) -> Result<DemoSets> {
    // Every evaluation has the benchmark's final-evaluation size (10 episodes on DMC), since
    // the report's final performance is the mean of the last three evaluations.
    let episodes = s2v_exp::presets::eval_episodes(task).map_err(anyhow::Error::msg)?;
    let sets = |list: &[&str]| {
        let mut v: Vec<String> = list.iter().map(|s| s.to_string()).collect();
        v.push(format!("eval.episodes={episodes}"));
        v
    };
    let camera = demo_camera(task);
    let mut img = vec![
        format!("env.pixels.width={DEMO_IMAGE}"),
        format!("env.pixels.height={DEMO_IMAGE}"),
        format!("env.pixels.preset=\"{DEMO_PRESET}\""),
    ];
    if let Some(c) = camera {
        img.push(format!("env.pixels.cameras=[\"{c}\"]"));
    }
    let camera_phrase = match camera {
        Some(c) => format!("the `{c}` camera"),
        None => "the task's default camera".to_string(),
    };
    let mut set_dagger = sets(&[
        "student.encoder=tiny",
        "student.head.hidden=[256,256]",
        "env.num_envs=4",
        "dagger.n_collect=500",
        "dagger.batch_size=64",
        "dagger.buffer_size=20000",
        "dagger.learning_starts=500",
        "eval.every=6000",
        "run.log_every=1000",
        "run.checkpoint_every=0",
    ]);
    set_dagger.extend(img.iter().cloned());
    let mut set_aac = sets(&[
        "actor.encoder=tiny",
        "actor.head.hidden=[256,256]",
        "critic.hidden=[128,128]",
        "env.num_envs=4",
        "env.pixels.action_repeat=4",
        "sac.batch_size=128",
        "sac.buffer_size=40000",
        "sac.learning_starts=2000",
        "sac.utd=0.5",
        "eval.every=6000",
        "run.log_every=1000",
        "run.checkpoint_every=0",
    ]);
    set_aac.extend(img.iter().cloned());
    let set_sac = sets(&[
        "env.action_repeat=4",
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
    let DemoSets {
        sac: set_sac,
        dagger: set_dagger,
        aac: set_aac,
        camera_phrase,
    } = demo_sets(&a.task)?;
    let note = format!(
        "**Demo scale, not the paper's.** {task}, {seeds} seed(s) on this machine's {cores} CPU cores, one core per run, {jobs} run(s) at once: \
         stage 1 (state SAC, 2x128 MLPs) {DEMO_SAC_STEPS} env steps, stage 2 (DAgger) {DEMO_DAGGER_STEPS} env steps, \
         AAC at least S2V's env steps ({aac}) and at least its seed's measured S2V wall-clock (stage 1 + 2; it starts after that seed's student), whichever it reaches first; \
         visual policies see {DEMO_IMAGE}x{DEMO_IMAGE} RGB frames x3 of {camera_phrase} (`{DEMO_PRESET}` rendering) through the 2-layer `tiny` CNN \
         and a 256x256 head, action repeat 4. The paper-scale presets (84x84 or 128x128 images, the paper's encoders, \
         millions of env steps) need a GPU: `s2v compare --suite paper --set-... run.device=cuda`.",
        task = a.task,
        seeds = a.seeds,
        cores = s2v_learn::runtime::available_cores(),
        jobs = a.jobs,
        aac = DEMO_SAC_STEPS + DEMO_DAGGER_STEPS,
    );
    let args = Args {
        tasks: vec![a.task.clone()],
        seeds: a.seeds,
        jobs: a.jobs,
        out: a.out.clone(),
        budget_sac: Some(DEMO_SAC_STEPS),
        budget_dagger: Some(DEMO_DAGGER_STEPS),
        budget_aac: Some(DEMO_SAC_STEPS + DEMO_DAGGER_STEPS),
        set_sac,
        set_dagger,
        set_aac,
        methods: vec![Method::Aac],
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

/// `m min s s` of whole seconds (rounded once, so 419.6 s is "7 min 0 s", not "6 min 60 s").
fn minutes_seconds(secs: f64) -> String {
    let whole = secs.max(0.0).round() as u64;
    format!("{} min {} s", whole / 60, whole % 60)
}

#[cfg(test)]
mod tests {
    use super::minutes_seconds;

    #[test]
    fn durations_round_once() {
        assert_eq!(minutes_seconds(419.6), "7 min 0 s");
        assert_eq!(minutes_seconds(305.3), "5 min 5 s");
        assert_eq!(minutes_seconds(59.4), "0 min 59 s");
    }
}
