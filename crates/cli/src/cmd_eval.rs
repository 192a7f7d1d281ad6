//! `s2v eval --checkpoint PATH`: the deterministic policy on fresh evaluation episodes, and
//! optionally a video of one episode at a size of the user's choosing.
//!
//! The video is rendered by a second env that takes the same seed and the same actions as the
//! env the policy acts in, so a visual policy keeps seeing its own small frames while the video
//! is drawn at `--video-size`; the two envs are checked to stay in lockstep (same rewards and
//! episode end), since rendering never changes the physics.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use s2v_envs::{Env, EnvOptions, Observation, PixelConfig};
use s2v_learn::algos::sac::registry_factory;
use s2v_learn::eval::{evaluate, evaluate_with};
use s2v_learn::nets::visual::{observations_to_input, VisualInput};
use s2v_learn::policy::StatePolicy;
use s2v_learn::policy::VisualCheckpoint;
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
    /// Also render one episode (the first evaluation seed) and write it as a video into --out.
    #[arg(long)]
    pixels: bool,
    /// Video frame height and width per camera, in pixels (default: the task's default image
    /// for a state policy, the policy's own input size for a visual one).
    #[arg(long, requires = "pixels")]
    video_size: Option<usize>,
    /// `gif`, `mp4` (needs `ffmpeg` on PATH, e.g. `apt install ffmpeg`) or `both`.
    #[arg(long, value_enum, default_value = "gif", requires = "pixels")]
    video_format: VideoFormat,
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

/// Which files `--pixels` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum VideoFormat {
    Gif,
    Mp4,
    Both,
}

pub fn run(args: Args) -> Result<()> {
    anyhow::ensure!(args.episodes > 0, "--episodes must be at least 1");
    if let Some(size) = args.video_size {
        anyhow::ensure!(
            (16..=2048).contains(&size),
            "--video-size {size} is out of range: choose 16 to 2048 pixels"
        );
    }
    if args.pixels && args.video_format != VideoFormat::Gif && media::ffmpeg().is_none() {
        bail!(
            "--video-format {:?} needs ffmpeg on PATH to encode MP4 (install it with `apt install ffmpeg`), \
             or use --video-format gif",
            args.video_format
        );
    }
    let rt = s2v_learn::runtime::init(&args.device, args.threads).map_err(anyhow::Error::msg)?;
    if let Some(msg) = &rt.fallback {
        eprintln!("warning: {msg}");
    }
    if s2v_learn::policy::is_visual_checkpoint(&args.checkpoint) {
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
        let video = video_pixels(&side.task_id, args.video_size, args.preset)?;
        let mut act = |obs: &Observation| -> Result<Vec<f64>> {
            let state: Vec<f32> = obs.state.iter().map(|&x| x as f32).collect();
            let s = Tensor::from_slice(&state).reshape([1, state.len() as i64]);
            Ok(Vec::try_from(
                policy.act(&s).to_kind(tch::Kind::Double).flatten(0, -1),
            )?)
        };
        let policy_env = EnvOptions {
            pixels: None,
            action_repeat,
            frame_stack: 1,
        };
        write_episode_video(&side.task_id, &policy_env, video, &args, &mut act)?;
    }
    Ok(())
}

/// The video's pixel settings: the task's default cameras at `size` (or the task's default
/// image size when none is given).
fn video_pixels(task: &str, size: Option<usize>, preset: VisualPreset) -> Result<PixelConfig> {
    let probe = s2v_envs::make(task)?;
    let mut pixels = PixelConfig::task_default(probe.spec(), preset);
    if let Some(n) = size {
        (pixels.width, pixels.height) = (n, n);
    }
    Ok(pixels)
}

/// Runs one episode from `args.seed` with `act` choosing actions from the policy env's
/// observations, renders it in a lockstep video env and writes the requested files.
fn write_episode_video(
    task: &str,
    policy_env: &EnvOptions,
    video: PixelConfig,
    args: &Args,
    act: &mut dyn FnMut(&Observation) -> Result<Vec<f64>>,
) -> Result<()> {
    let mut acting = s2v_envs::make_with(task, policy_env)?;
    let cameras = video.cameras.len();
    let video_options = EnvOptions {
        pixels: Some(video),
        action_repeat: policy_env.action_repeat,
        frame_stack: 1,
    };
    let mut filming = s2v_envs::make_with(task, &video_options)?;
    let cameras = if cameras == 0 {
        filming.spec().default_image.cameras.len().max(1)
    } else {
        cameras
    };
    let frames = film(acting.as_mut(), filming.as_mut(), cameras, args.seed, act)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let fps = 1.0 / filming.spec().control_timestep;
    let formats: &[&str] = match args.video_format {
        VideoFormat::Gif => &["gif"],
        VideoFormat::Mp4 => &["mp4"],
        VideoFormat::Both => &["gif", "mp4"],
    };
    for ext in formats {
        let path = args.out.join(format!("episode.{ext}"));
        write_video(&path, &frames, fps)?;
        println!(
            "wrote {} ({} frames, {}x{})",
            path.display(),
            frames.len(),
            frames[0].width(),
            frames[0].height()
        );
    }
    Ok(())
}

fn write_video(path: &Path, frames: &[image::RgbImage], fps: f64) -> Result<()> {
    if path.extension().is_some_and(|e| e == "mp4") {
        media::write_mp4(path, frames, fps)
    } else {
        let delay = (1000.0 / fps).round().max(20.0) as u32;
        media::write_gif(path, frames, delay)
    }
}

/// Steps both envs with the same actions; the frames come from `filming`.
fn film(
    acting: &mut dyn Env,
    filming: &mut dyn Env,
    cameras: usize,
    seed: u64,
    act: &mut dyn FnMut(&Observation) -> Result<Vec<f64>>,
) -> Result<Vec<image::RgbImage>> {
    let mut ts = acting.reset(seed)?;
    let mut shot = filming.reset(seed)?;
    let mut frames = Vec::new();
    for step in 0.. {
        let pixels = shot
            .obs
            .pixels
            .as_ref()
            .context("the video env gave no pixels")?;
        frames.push(media::to_image(pixels, cameras));
        if ts.done() != shot.done() || ts.reward != shot.reward {
            bail!(
                "the video env left the policy env's trajectory at step {step} (reward {} vs {}): \
                 rendering must not change the physics",
                shot.reward,
                ts.reward
            );
        }
        if ts.done() {
            break;
        }
        let a = act(&ts.obs)?;
        ts = acting.step(&a)?;
        shot = filming.step(&a)?;
    }
    Ok(frames)
}

/// A DAgger student or AAC actor: pixels in, actions out, on its own image settings.
fn run_visual(args: &Args, device: tch::Device) -> Result<()> {
    let ckpt = VisualCheckpoint::load(&args.checkpoint, device)?;
    let side = &ckpt.sidecar;
    let factory = ckpt.pixels.factory(&side.task_id);
    let probe = factory(0)?;
    ckpt.check_task(probe.spec())?;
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
        let own = ckpt.pixels.env_options();
        let mut video = own
            .pixels
            .clone()
            .context("a visual checkpoint has pixel settings")?;
        if let Some(n) = args.video_size {
            (video.width, video.height) = (n, n);
        }
        video.depth = false;
        let mut act = |obs: &Observation| -> Result<Vec<f64>> {
            let pixels = obs.pixels.clone().context("pixel env gave no pixels")?;
            let states = tch::Tensor::from_slice(&obs.state).reshape([1, -1]);
            let x = VisualInput::new(
                observations_to_input(&[pixels], device),
                &states,
                ckpt.policy.state_inputs(),
            );
            Ok(Vec::try_from(
                tch::no_grad(|| ckpt.policy.act(&x))
                    .to_kind(tch::Kind::Double)
                    .flatten(0, -1),
            )?)
        };
        write_episode_video(&side.task_id, &own, video, args, &mut act)?;
    }
    Ok(())
}
