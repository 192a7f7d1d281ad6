use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_envs::{episode_seed, EnvOptions, PixelConfig};
use s2v_learn::run_dir::{DirLock, LOCK_FILE, MARKER};
use s2v_sim::VisualPreset;
use serde_json::json;

use crate::media;

#[derive(clap::Args)]
pub struct Args {
    /// Task id, e.g. dmc/cartpole-swingup (see `s2v envs`).
    #[arg(long)]
    task: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Agent steps; episodes restart (with the next episode seed) when they end.
    #[arg(long, default_value_t = 1000)]
    steps: usize,
    /// Also render the task's default cameras and write the frames.
    #[arg(long)]
    pixels: bool,
    /// Image size (default: the task's).
    #[arg(long)]
    size: Option<usize>,
    #[arg(long, default_value = "fast")]
    preset: VisualPreset,
    /// Output folder: a new one, an empty one, or one s2v created that holds nothing yet; a
    /// folder with an earlier rollout (or anything else) in it is refused, never overwritten.
    #[arg(long, default_value = "out/rollout")]
    out: PathBuf,
}

/// Takes `out` for a rollout, by the rules `s2v train` follows for a run directory
/// (crates/learn/src/run_dir.rs): it must not exist yet, be empty, or hold only s2v's own
/// marker (a folder s2v created where nothing was written yet). Anything else, an earlier
/// rollout's `trace.jsonl`, frames or GIF included, is refused before a byte is written, so
/// a second rollout never overwrites the first. The returned lock is held while writing, so
/// two rollouts into one folder cannot interleave.
///
/// `run_dir::RunDir::create` is not used: it opens a `metrics.jsonl` (a rollout has none),
/// counts only metrics and checkpoints as a started run (so it would take a folder with a
/// finished rollout in it) and its refusals point to `--resume`, which rollout does not have.
fn claim_out_dir(out: &Path) -> Result<DirLock> {
    match std::fs::metadata(out) {
        Ok(m) if !m.is_dir() => bail!(
            "--out {} exists and is not a directory; choose a new --out (a path that does not \
             exist yet)",
            out.display()
        ),
        Ok(_) => {}
        Err(_) => std::fs::create_dir_all(out).with_context(|| {
            format!("creating --out {} (choose a writable --out)", out.display())
        })?,
    }
    let held = |out: &Path| -> Result<Vec<String>> {
        let mut names: Vec<String> = std::fs::read_dir(out)
            .with_context(|| format!("listing --out {}", out.display()))?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != LOCK_FILE && n != MARKER)
            .collect();
        names.sort();
        Ok(names)
    };
    let refuse = |names: &[String]| -> anyhow::Error {
        let what = if names.iter().any(|n| n.starts_with("trace.jsonl")) {
            "already holds a rollout"
        } else if out.join(MARKER).is_file() {
            "already holds s2v output"
        } else {
            "is not empty and was not created by s2v"
        };
        let shown: Vec<&str> = names.iter().take(5).map(String::as_str).collect();
        anyhow::anyhow!(
            "--out {} {what} ({}{}); refusing to write into it, nothing there was changed; \
             choose a new --out",
            out.display(),
            shown.join(", "),
            if names.len() > shown.len() {
                ", ..."
            } else {
                ""
            }
        )
    };
    let names = held(out)?;
    if !names.is_empty() {
        return Err(refuse(&names));
    }
    let lock = DirLock::acquire(out)?;
    // Again under the lock: another rollout may have written in between.
    let names = held(out)?;
    if !names.is_empty() {
        return Err(refuse(&names));
    }
    let marker = json!({
        "written_by": "s2v rollout",
        "note": "this folder is s2v output; s2v refuses to write into a folder without this file",
        "pid": std::process::id(),
    });
    s2v_learn::fsutil::atomic_write(&out.join(MARKER), marker.to_string().as_bytes())
        .with_context(|| {
            format!(
                "writing in --out {} (choose a writable --out)",
                out.display()
            )
        })?;
    Ok(lock)
}

/// Random actions, uniform in the task's bounds, from their own seeded stream.
fn random_action(rng: &mut ChaCha8Rng, low: &[f64], high: &[f64]) -> Vec<f64> {
    low.iter()
        .zip(high)
        .map(|(&l, &h)| rng.gen_range(l..=h))
        .collect()
}

pub fn run(args: Args) -> Result<()> {
    let summary = rollout(&args)?;
    println!("{summary}");
    Ok(())
}

fn rollout(args: &Args) -> Result<String> {
    let probe = s2v_envs::make(&args.task)?;
    let pixels = args.pixels.then(|| {
        let mut cfg = PixelConfig::task_default(probe.spec(), args.preset);
        if let Some(s) = args.size {
            cfg.width = s;
            cfg.height = s;
        }
        cfg
    });
    drop(probe);
    let mut env = s2v_envs::make_with(
        &args.task,
        &EnvOptions {
            pixels: pixels.clone(),
            ..Default::default()
        },
    )?;
    let spec = env.spec().clone();
    let _lock = claim_out_dir(&args.out)?;
    let frames_dir = args.out.join("frames");
    if args.pixels {
        std::fs::create_dir_all(&frames_dir)?;
    }
    let trace_path = args.out.join("trace.jsonl");
    let tmp_path = args.out.join("trace.jsonl.part");
    let mut trace = std::io::BufWriter::new(
        std::fs::File::create(&tmp_path)
            .with_context(|| format!("creating {}", tmp_path.display()))?,
    );
    writeln!(
        trace,
        "{}",
        json!({
            "type": "header",
            "task": spec.id,
            "seed": args.seed,
            "spec": spec,
            "mujoco_version": s2v_sim::mujoco_version(),
            "pixels": pixels,
            "s2v_version": env!("CARGO_PKG_VERSION"),
        })
    )?;

    let mut action_rng = ChaCha8Rng::seed_from_u64(args.seed ^ 0xAC71_0000_0000_0000);
    let mut images = Vec::new();
    let (mut episode, mut total_return, mut episodes_done) = (0u64, 0.0, 0usize);
    let mut reset_seed = episode_seed(args.seed, 0, episode);
    let mut ts = env.reset(reset_seed)?;
    let write_reset = |trace: &mut dyn Write,
                       env: &dyn s2v_envs::Env,
                       ts: &s2v_envs::TimeStep,
                       seed: u64,
                       step: usize|
     -> Result<()> {
        writeln!(
            trace,
            "{}",
            json!({"type": "reset", "step": step, "episode_seed": seed, "state": ts.obs.state,
                   "physics": env.physics_state(), "task": env.task_state()})
        )?;
        Ok(())
    };
    write_reset(&mut trace, env.as_ref(), &ts, reset_seed, 0)?;
    let cameras = spec.default_image.cameras.len();
    let start = Instant::now();
    for step in 1..=args.steps {
        if let Some(p) = ts.obs.pixels.as_ref() {
            let img = media::to_image(p, cameras);
            media::write_png(&frames_dir.join(format!("frame_{:06}.png", step - 1)), &img)?;
            images.push(img);
        }
        let action = random_action(&mut action_rng, &spec.action_low, &spec.action_high);
        ts = env.step(&action)?;
        total_return += ts.reward;
        writeln!(
            trace,
            "{}",
            json!({"type": "step", "step": step, "action": action, "reward": ts.reward, "state": ts.obs.state,
                   "terminated": ts.terminated, "truncated": ts.truncated, "success": ts.success,
                   "physics": env.physics_state(), "task": env.task_state()})
        )?;
        if ts.done() && step < args.steps {
            episodes_done += 1;
            episode += 1;
            reset_seed = episode_seed(args.seed, 0, episode);
            ts = env.reset(reset_seed)?;
            write_reset(&mut trace, env.as_ref(), &ts, reset_seed, step)?;
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    trace.flush()?;
    drop(trace);
    std::fs::rename(&tmp_path, &trace_path)?;
    if !images.is_empty() {
        media::write_gif(
            &args.out.join("rollout.gif"),
            &images,
            (spec.control_timestep * 1000.0).max(20.0) as u32,
        )?;
        media::write_strip(&args.out.join("strip.png"), &images, 8)?;
    }
    Ok(format!(
        "{}: {} steps ({} finished episodes), return {:.3}, {:.0} steps/s{}; trace {}{}",
        spec.id,
        args.steps,
        episodes_done,
        total_return,
        args.steps as f64 / elapsed.max(1e-9),
        if args.pixels { " with pixels" } else { "" },
        trace_path.display(),
        if images.is_empty() {
            String::new()
        } else {
            format!(
                ", frames {}, animation {}",
                frames_dir.display(),
                args.out.join("rollout.gif").display()
            )
        }
    ))
}
