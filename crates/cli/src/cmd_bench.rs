use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_envs::{EnvFactory, EnvOptions, PixelConfig, VecEnv};
use s2v_sim::{Data, VisualPreset};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Physics, env stepping, rendering and vectorised throughput.
    Env(EnvArgs),
    /// SAC updates/s on libtorch, beside the same update in PyTorch.
    Sac(crate::cmd_bench_sac::Args),
    /// Pixel env steps/s and student updates/s for each of the paper's encoders.
    Visual(VisualArgs),
}

#[derive(clap::Args)]
pub struct EnvArgs {
    #[arg(long, default_value = "dmc/walker-run")]
    task: String,
    /// Agent steps per stepping measurement.
    #[arg(long, default_value_t = 20000)]
    steps: usize,
    /// Frames per rendering measurement.
    #[arg(long, default_value_t = 200)]
    frames: usize,
    /// Repetitions; the best of each is reported (other load only slows a run down).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
}

pub fn run(args: Args) -> Result<()> {
    match args.what {
        What::Env(a) => bench_env(a),
        What::Sac(a) => crate::cmd_bench_sac::run(a),
        What::Visual(a) => bench_visual(a),
    }
}

fn best_rate(repeats: usize, mut f: impl FnMut() -> Result<f64>) -> Result<f64> {
    let mut best: f64 = 0.0;
    for _ in 0..repeats.max(1) {
        best = best.max(f()?);
    }
    Ok(best)
}

fn bench_env(args: EnvArgs) -> Result<()> {
    let mut env = s2v_envs::make(&args.task)?;
    let spec = env.spec().clone();
    env.reset(0)?;
    let start_state = env.physics_state();
    let physics = env
        .physics()
        .context("this task exposes no physics to benchmark")?;
    let model = physics.model().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let actions: Vec<Vec<f64>> = (0..args.steps)
        .map(|_| {
            spec.action_low
                .iter()
                .zip(&spec.action_high)
                .map(|(&l, &h)| rng.gen_range(l..=h))
                .collect()
        })
        .collect();
    let n_sub = spec.substeps;
    println!(
        "s2v bench env: task {} ({} physics steps per env step, {} env steps per run, best of {})",
        spec.id, n_sub, args.steps, args.repeats
    );

    // Raw MuJoCo: the same actions and episode restarts, nothing but ctrl writes and mj_step.
    let mut data = Data::new(model.clone());
    let restore = |data: &mut Data| {
        data.qpos_mut().copy_from_slice(&start_state.qpos);
        data.qvel_mut().copy_from_slice(&start_state.qvel);
        data.act_mut().copy_from_slice(&start_state.act);
        data.set_time(start_state.time);
        data.forward();
    };
    let raw = best_rate(args.repeats, || {
        restore(&mut data);
        let t = Instant::now();
        for (i, a) in actions.iter().enumerate() {
            if i > 0 && i % spec.episode_len == 0 {
                restore(&mut data);
            }
            data.ctrl_mut().copy_from_slice(a);
            for _ in 0..n_sub {
                data.step();
            }
        }
        Ok((args.steps * n_sub) as f64 / t.elapsed().as_secs_f64())
    })?;

    let stepped = best_rate(args.repeats, || {
        env.reset(0)?;
        let t = Instant::now();
        for a in &actions {
            if env.step(a)?.done() {
                env.reset(0)?;
            }
        }
        Ok(args.steps as f64 / t.elapsed().as_secs_f64())
    })?;
    let env_physics = stepped * n_sub as f64;
    println!(
        "  raw mj_step                    {:>12.0} physics steps/s",
        raw
    );
    println!(
        "  s2v env, state only            {:>12.0} env steps/s = {:.0} physics steps/s",
        stepped, env_physics
    );
    println!(
        "  env / raw                      {:>12.3}   (overhead {:+.1}%)",
        env_physics / raw,
        (raw / env_physics - 1.0) * 100.0
    );

    for preset in [
        VisualPreset::Fast,
        VisualPreset::FastAa,
        VisualPreset::Reference,
    ] {
        let cfg = PixelConfig {
            width: 84,
            height: 84,
            cameras: vec![],
            depth: false,
            preset,
        };
        let mut penv = s2v_envs::make_with(
            &args.task,
            &EnvOptions {
                pixels: Some(cfg),
                ..Default::default()
            },
        )?;
        penv.reset(0)?;
        for a in actions.iter().take(20) {
            penv.step_state_only(a)?;
        }
        let fps = best_rate(args.repeats, || {
            let t = Instant::now();
            for _ in 0..args.frames {
                penv.render()?;
            }
            Ok(args.frames as f64 / t.elapsed().as_secs_f64())
        })?;
        println!(
            "  render 84x84 {:<10}        {:>12.1} frames/s",
            preset.as_str(),
            fps
        );
    }

    let num_envs = 4;
    for (label, pixels) in [
        ("state", None),
        (
            "pixels 84x84 fast",
            Some(PixelConfig {
                width: 84,
                height: 84,
                cameras: vec![],
                depth: false,
                preset: VisualPreset::Fast,
            }),
        ),
    ] {
        for threads in [1, 2] {
            let task = args.task.clone();
            let options = EnvOptions {
                pixels: pixels.clone(),
                ..Default::default()
            };
            let factory: EnvFactory = Arc::new(move |_| s2v_envs::make_with(&task, &options));
            let mut venv = VecEnv::new(factory, num_envs, threads, 0)?;
            venv.reset()?;
            let batches = if pixels.is_some() {
                (args.frames / num_envs).max(10)
            } else {
                args.steps / num_envs
            };
            let rate = best_rate(args.repeats, || {
                let t = Instant::now();
                for b in 0..batches {
                    let batch: Vec<f64> = (0..num_envs)
                        .flat_map(|i| actions[(b * num_envs + i) % actions.len()].clone())
                        .collect();
                    venv.step(&batch)?;
                }
                Ok((batches * num_envs) as f64 / t.elapsed().as_secs_f64())
            })?;
            println!("  VecEnv {num_envs} envs, {threads} thread(s), {label:<18} {rate:>10.0} env steps/s");
        }
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct VisualArgs {
    /// Timed updates per encoder (after one warm-up).
    #[arg(long, default_value_t = 3)]
    updates: usize,
    /// Agent steps per pixel-throughput measurement.
    #[arg(long, default_value_t = 100)]
    steps: usize,
}

/// Each paper encoder on its benchmark's image at the paper's DAgger batch size: env steps/s
/// with pixels (state + rendered observation, fast preset) and student updates/s.
fn bench_visual(a: VisualArgs) -> Result<()> {
    use s2v_learn::encoders::EncoderKind;
    use s2v_learn::visual::{
        observations_to_input, PixelEnvConfig, VisualPolicy, VisualPolicyConfig,
    };
    let rt = s2v_learn::runtime::init("cpu", 0).map_err(anyhow::Error::msg)?;
    let device = rt.torch_device;
    println!(
        "s2v bench visual: {} torch threads on {}",
        rt.threads, rt.device
    );
    let cases: [(&str, EncoderKind, usize); 5] = [
        ("dmc/walker-run", EncoderKind::Dmc84, 100),
        ("adroit/hammer-v1", EncoderKind::Adroit128, 512),
        ("maniskill/pick-cube-v1", EncoderKind::ManiskillRgbd64, 128),
        ("maniskill/pick-cube-v1", EncoderKind::AacManiskill, 512),
        (
            "maniskill/open-cabinet-drawer-v1",
            EncoderKind::ManiskillPanoramic,
            64,
        ),
    ];
    for (task, kind, batch) in cases {
        let spec = s2v_envs::make(task)?.spec().clone();
        let pix = PixelEnvConfig::for_task(&spec);
        let mut env = s2v_envs::make_with(task, &pix.env_options())?;
        let mut ts = env.reset(0)?;
        let t = Instant::now();
        for i in 0..a.steps {
            let action: Vec<f64> = spec
                .action_low
                .iter()
                .zip(&spec.action_high)
                .map(|(l, h)| l + (h - l) * ((i % 7) as f64 / 6.0))
                .collect();
            ts = if ts.done() {
                env.reset(i as u64)?
            } else {
                env.step(&action)?
            };
        }
        let env_rate = a.steps as f64 / t.elapsed().as_secs_f64();
        let pixels = ts.obs.pixels.clone().context("no pixels")?;
        let (c, h, w) = pix.input_shape(&spec);
        let cfg = VisualPolicyConfig {
            encoder: kind,
            head: s2v_learn::nets::MlpConfig {
                hidden: vec![256, 256],
                activation: s2v_learn::nets::Activation::Relu,
                layer_norm: false,
            },
        };
        let policy = VisualPolicy::new(
            &cfg,
            (c, h, w),
            &spec.action_low,
            &spec.action_high,
            false,
            0,
            device,
        )?;
        let mut opt = s2v_learn::adam::Adam::new(policy.params.tensors(), 3e-4);
        let x = observations_to_input(&vec![pixels; batch], device);
        let target = tch::Tensor::zeros(
            [batch as i64, spec.action_dim as i64],
            (tch::Kind::Float, device),
        );
        let mut step = || {
            let loss = (policy.act(&x) - &target).square().mean(tch::Kind::Float);
            opt.minimize(&loss);
        };
        step();
        let t = Instant::now();
        for _ in 0..a.updates {
            step();
        }
        let upd_rate = a.updates as f64 / t.elapsed().as_secs_f64();
        println!(
            "  {task:<34} {kind:?} input {c}x{h}x{w}: env with pixels {env_rate:>7.1} steps/s; BC update at batch {batch}: {upd_rate:>6.2} updates/s"
        );
    }
    Ok(())
}
