//! `s2v eval --checkpoint PATH`: the deterministic policy on fresh evaluation episodes, and
//! optionally a GIF of one episode.

use std::path::PathBuf;

use anyhow::{Context, Result};
use s2v_envs::{EnvOptions, PixelConfig};
use s2v_learn::checkpoint::StatePolicy;
use s2v_learn::eval::{evaluate, evaluate_with};
use s2v_learn::train::registry_factory;
use s2v_learn::visual::{observations_to_input, VisualCheckpoint};
use s2v_sim::VisualPreset;
use tch::Tensor;

use crate::media;

#[derive(clap::Args)]
pub struct Args {
    /// A checkpoint sidecar (.json), its .safetensors file, or a run directory.
    #[arg(long)]
    checkpoint: PathBuf,
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Evaluation seed (episodes are seeded from it).
    #[arg(long, default_value_t = 12345)]
    seed: u64,
    /// Also render one episode and write it as a GIF into --out.
    #[arg(long)]
    pixels: bool,
    #[arg(long, default_value = "fast")]
    preset: VisualPreset,
    #[arg(long, default_value = "out/eval")]
    out: PathBuf,
    /// `cpu`, `cuda`, `cuda:N` or `auto`.
    #[arg(long, default_value = "cpu")]
    device: String,
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

pub fn run(args: Args) -> Result<()> {
    anyhow::ensure!(args.episodes > 0, "--episodes must be at least 1");
    let rt = s2v_learn::runtime::init(&args.device, args.threads).map_err(anyhow::Error::msg)?;
    if let Some(msg) = &rt.fallback {
        eprintln!("warning: {msg}");
    }
    if s2v_learn::visual::is_visual_checkpoint(&args.checkpoint) {
        return run_visual(&args, rt.torch_device);
    }
    let policy = StatePolicy::load(&args.checkpoint, rt.torch_device)?;
    let side = &policy.sidecar;
    let action_repeat = side.action_repeat;
    let factory = registry_factory(&side.task_id, action_repeat);
    let probe = factory(0)?;
    policy.check_task(probe.spec())?;
    drop(probe);
    let act = |s: &Tensor| policy.act(s);
    let result = evaluate(factory, args.episodes, 1, args.seed, &act)?;
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::json!({
            "checkpoint": policy.path,
            "task": side.task_id,
            "env_steps": side.env_steps,
            "eval": result,
        }))?
    );
    if args.pixels {
        let gif = episode_gif(&policy, action_repeat, &args)?;
        println!("wrote {}", gif.display());
    }
    Ok(())
}

fn episode_gif(policy: &StatePolicy, action_repeat: usize, args: &Args) -> Result<PathBuf> {
    let task = &policy.sidecar.task_id;
    let probe = s2v_envs::make(task)?;
    let pixels = PixelConfig::task_default(probe.spec(), args.preset);
    drop(probe);
    let mut env = s2v_envs::make_with(
        task,
        &EnvOptions {
            pixels: Some(pixels),
            action_repeat,
            frame_stack: 1,
        },
    )?;
    let cameras = env.spec().default_image.cameras.len();
    let mut ts = env.reset(args.seed)?;
    let mut frames = Vec::new();
    loop {
        if let Some(p) = &ts.obs.pixels {
            frames.push(media::to_image(p, cameras));
        }
        if ts.done() {
            break;
        }
        let state: Vec<f32> = ts.obs.state.iter().map(|&x| x as f32).collect();
        let s = Tensor::from_slice(&state).reshape([1, state.len() as i64]);
        let a: Vec<f64> = Vec::try_from(policy.act(&s).to_kind(tch::Kind::Double).flatten(0, -1))?;
        ts = env.step(&a)?;
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let path = args.out.join("episode.gif");
    let delay = (1000.0 * env.spec().control_timestep).round().max(20.0) as u32;
    media::write_gif(&path, &frames, delay)?;
    Ok(path)
}

/// A DAgger student or AAC actor: pixels in, actions out, on its own image settings.
fn run_visual(args: &Args, device: tch::Device) -> Result<()> {
    let ckpt = VisualCheckpoint::load(&args.checkpoint, device)?;
    let side = &ckpt.sidecar;
    let factory = ckpt.pixels.factory(&side.task_id);
    let probe = factory(0)?;
    ckpt.check_task(probe.spec())?;
    let cameras = ckpt.pixels.camera_count(probe.spec());
    drop(probe);
    let result = evaluate_with(factory, args.episodes, 1, args.seed, &|b| ckpt.act(b))?;
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::json!({
            "checkpoint": ckpt.path,
            "kind": side.kind,
            "task": side.task_id,
            "env_steps": side.env_steps,
            "eval": result,
        }))?
    );
    if args.pixels {
        let mut env = s2v_envs::make_with(&side.task_id, &ckpt.pixels.env_options())?;
        let mut ts = env.reset(args.seed)?;
        let mut frames = Vec::new();
        loop {
            let pixels = ts.obs.pixels.clone().context("pixel env gave no pixels")?;
            frames.push(media::to_image(&pixels, cameras));
            if ts.done() {
                break;
            }
            let x = observations_to_input(&[pixels], device);
            let a: Vec<f64> = Vec::try_from(
                tch::no_grad(|| ckpt.policy.act(&x))
                    .to_kind(tch::Kind::Double)
                    .flatten(0, -1),
            )?;
            ts = env.step(&a)?;
        }
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("creating {}", args.out.display()))?;
        let path = args.out.join("episode.gif");
        let delay = (1000.0 * env.spec().control_timestep).round().max(20.0) as u32;
        media::write_gif(&path, &frames, delay)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
