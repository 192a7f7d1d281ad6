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
    Visual(crate::cmd_bench_visual::VisualArgs),
    /// PPO's state env steps/s on 1 and 2 threads and the collect / update split of an iteration.
    Ppo(crate::cmd_bench_ppo::Args),
    /// End-to-end env steps/s and phase shares of real training configurations, against a
    /// reference binary (`--against`), interleaved.
    E2e(crate::cmd_bench_e2e::E2eArgs),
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
    /// Timed repetitions after one warm-up; the median and range are reported. Compared runs
    /// (raw / env, 1 / 2 threads) alternate, so a load change hits both.
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Environments in the vectorised measurements.
    #[arg(long, default_value_t = 8)]
    num_envs: usize,
    /// Square frame sizes of the rendering measurement (every preset at each).
    #[arg(long, value_delimiter = ',', default_value = "48,64,84")]
    render_sizes: Vec<usize>,
}

pub fn run(args: Args) -> Result<()> {
    match args.what {
        What::Env(a) => bench_env(a),
        What::Sac(a) => crate::cmd_bench_sac::run(a),
        What::Visual(a) => crate::cmd_bench_visual::run(a),
        What::Ppo(a) => crate::cmd_bench_ppo::run(a),
        What::E2e(a) => crate::cmd_bench_e2e::run(a),
    }
}

/// Median and range of repeated measurements.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Spread {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    pub(crate) fn of(v: &[f64]) -> Self {
        let mut s = v.to_vec();
        s.sort_by(|a, b| a.total_cmp(b));
        let n = s.len();
        let median = if n % 2 == 1 {
            s[n / 2]
        } else {
            (s[n / 2 - 1] + s[n / 2]) / 2.0
        };
        Self {
            median,
            min: s[0],
            max: s[n - 1],
        }
    }
}

impl std::fmt::Display for Spread {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = f.precision().unwrap_or(0);
        let text = format!("{:.p$} ({:.p$}-{:.p$})", self.median, self.min, self.max);
        write!(f, "{text:>w$}", w = f.width().unwrap_or(0))
    }
}

/// Runs every closure once untimed (warm-up), then `repeats` rounds in which each runs once,
/// in order, so that compared measurements alternate. Returns the rates per closure.
fn alternate(
    repeats: usize,
    runs: &mut [&mut dyn FnMut() -> Result<f64>],
) -> Result<Vec<Vec<f64>>> {
    for r in runs.iter_mut() {
        r()?;
    }
    let mut out = vec![Vec::new(); runs.len()];
    for _ in 0..repeats.max(1) {
        for (i, r) in runs.iter_mut().enumerate() {
            out[i].push(r()?);
        }
    }
    Ok(out)
}

fn ratios(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x / y).collect()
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
    let actions: Vec<Vec<f64>> = (0..args.steps.max(1))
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
        "s2v bench env: task {} ({} physics steps per env step, {} env steps per run, \
         median (min-max) of {} runs after a warm-up; compared runs alternate)",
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
    let mut raw_run = || -> Result<f64> {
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
        Ok((actions.len() * n_sub) as f64 / t.elapsed().as_secs_f64())
    };
    let mut env_run = || -> Result<f64> {
        env.reset(0)?;
        let t = Instant::now();
        for a in &actions {
            if env.step(a)?.done() {
                env.reset(0)?;
            }
        }
        Ok((actions.len() * n_sub) as f64 / t.elapsed().as_secs_f64())
    };
    let rates = alternate(args.repeats, &mut [&mut raw_run, &mut env_run])?;
    let (raw, stepped) = (Spread::of(&rates[0]), Spread::of(&rates[1]));
    let per_env_step = Spread::of(
        &rates[1]
            .iter()
            .map(|r| r / n_sub as f64)
            .collect::<Vec<_>>(),
    );
    let ratio = Spread::of(&ratios(&rates[1], &rates[0]));
    println!("  raw mj_step                    {raw:>30} physics steps/s");
    println!("  s2v env, state only            {per_env_step:>30} env steps/s = {stepped} physics steps/s");
    println!(
        "  env / raw (per pair)           {ratio:>30.3}   (overhead {:+.1}% at the median)",
        (1.0 / ratio.median - 1.0) * 100.0
    );

    // Every preset at each size, alternated within a size so that the ratios to `fast-aa`
    // (the CPU presets' choice) are per pair, under the same load.
    for &size in &args.render_sizes {
        let mut envs = Vec::new();
        for preset in VisualPreset::ALL {
            let mut penv = s2v_envs::make_with(
                &args.task,
                &EnvOptions {
                    pixels: Some(square_pixels(size, preset)),
                    ..Default::default()
                },
            )?;
            penv.reset(0)?;
            for a in actions.iter().take(20) {
                penv.step_state_only(a)?;
            }
            envs.push(penv);
        }
        let frames = args.frames;
        let mut renders: Vec<Box<dyn FnMut() -> Result<f64>>> = envs
            .iter_mut()
            .map(|penv| {
                Box::new(move || -> Result<f64> {
                    let t = Instant::now();
                    for _ in 0..frames {
                        penv.render()?;
                    }
                    Ok(frames as f64 / t.elapsed().as_secs_f64())
                }) as Box<dyn FnMut() -> Result<f64>>
            })
            .collect();
        let mut runs: Vec<&mut dyn FnMut() -> Result<f64>> =
            renders.iter_mut().map(|r| r.as_mut() as _).collect();
        let fps = alternate(args.repeats, &mut runs)?;
        let aa = VisualPreset::ALL
            .iter()
            .position(|p| *p == VisualPreset::FastAa)
            .expect("fast-aa is a preset");
        for (preset, rates) in VisualPreset::ALL.iter().zip(&fps) {
            let vs_aa = Spread::of(&ratios(rates, &fps[aa]));
            println!(
                "  render {size}x{size} {:<17} {:>24.1} frames/s   x{vs_aa:.2} of fast-aa (per pair)",
                preset.as_str(),
                Spread::of(rates)
            );
        }
    }

    let n = args.num_envs.max(1);
    for (label, pixels) in [
        ("state only", None),
        (
            "pixels 84x84 fast",
            Some(square_pixels(84, VisualPreset::Fast)),
        ),
    ] {
        let task = args.task.clone();
        let options = EnvOptions {
            pixels: pixels.clone(),
            ..Default::default()
        };
        let factory: EnvFactory = Arc::new(move |_| s2v_envs::make_with(&task, &options));
        let batches = if pixels.is_some() {
            (args.frames / n).max(10)
        } else {
            (args.steps / n).max(10)
        };
        let mut venvs = vec![
            VecEnv::new(factory.clone(), n, 1, 0)?,
            VecEnv::new(factory.clone(), n, 2, 0)?,
            VecEnv::new_async(factory.clone(), n, n.div_ceil(2), 2, 0)?,
        ];
        let [one, two, asy] = venvs.as_mut_slice() else {
            unreachable!()
        };
        let per_thread = batches * n / 2;
        let (mut r1, mut r2, mut ra, mut i1, mut i2) = (
            || run_vec(one, &actions, batches),
            || run_vec(two, &actions, batches),
            || run_vec(asy, &actions, batches),
            || run_independent(&factory, 1, &actions, per_thread),
            || run_independent(&factory, 2, &actions, per_thread),
        );
        let rates = alternate(
            args.repeats,
            &mut [&mut r1, &mut r2, &mut ra, &mut i1, &mut i2],
        )?;
        let [s1, s2, sa, si1, si2] = [0, 1, 2, 3, 4].map(|i| Spread::of(&rates[i]));
        let ratio = Spread::of(&ratios(&rates[1], &rates[0]));
        let ceiling = Spread::of(&ratios(&rates[4], &rates[3]));
        println!("  VecEnv {n} envs, {label:<18} 1 thread  {s1:>26} env steps/s");
        println!("  VecEnv {n} envs, {label:<18} 2 threads {s2:>26} env steps/s");
        println!("  VecEnv {n} envs, {label:<18} 2 threads / 1 thread (per pair) {ratio:.2}");
        println!(
            "  VecEnv {n} envs, {label:<18} async, batch {}, 2 workers {sa:>15} env steps/s",
            n.div_ceil(2)
        );
        println!(
            "  ceiling, {label:<18} 1 env per thread, no sync: 1 thread {si1}, 2 threads {si2}; \
             2 / 1 (per pair) {ceiling:.2}"
        );
    }
    Ok(())
}

fn square_pixels(size: usize, preset: VisualPreset) -> PixelConfig {
    PixelConfig {
        width: size,
        height: size,
        cameras: vec![],
        depth: false,
        preset,
    }
}

/// Aggregate env steps/s of `threads` threads each stepping its own env `steps` times with
/// no synchronisation: how much a second thread can give on this machine right now (other
/// load and shared caches included), the ceiling for any VecEnv's 2-thread / 1-thread ratio.
fn run_independent(
    factory: &EnvFactory,
    threads: usize,
    actions: &[Vec<f64>],
    steps: usize,
) -> Result<f64> {
    let start = std::sync::Barrier::new(threads);
    let elapsed = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let (factory, start) = (factory.clone(), &start);
                scope.spawn(move || -> Result<f64> {
                    let mut env = factory(t)?;
                    let reset = env.reset(t as u64);
                    start.wait();
                    reset?;
                    let clock = Instant::now();
                    for k in 0..steps {
                        if env.step(&actions[(k + t * 7) % actions.len()])?.done() {
                            env.reset(k as u64)?;
                        }
                    }
                    Ok(clock.elapsed().as_secs_f64())
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("bench thread panicked"))
            .collect::<Result<Vec<f64>>>()
    })?;
    let slowest = elapsed.iter().cloned().fold(0.0, f64::max);
    Ok((threads * steps) as f64 / slowest)
}

/// Env steps/s of `batches` calls to `step` with the benchmark's actions (one row per row
/// of the last result, so the same code drives both modes). Starts from a reset.
fn run_vec(venv: &mut VecEnv, actions: &[Vec<f64>], batches: usize) -> Result<f64> {
    let mut last = venv.reset()?;
    let t = Instant::now();
    let mut steps = 0;
    for b in 0..batches {
        let rows = last.env_ids.len();
        let batch: Vec<f64> = (0..rows)
            .flat_map(|i| actions[(b * rows + i) % actions.len()].iter().copied())
            .collect();
        last = venv.step(&batch)?;
        steps += rows;
    }
    Ok(steps as f64 / t.elapsed().as_secs_f64())
}
