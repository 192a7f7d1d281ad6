//! `s2v bench ppo`: how fast the PPO teacher can go on this CPU (issue 15, item 4). Two
//! measurements: the state-only env steps/s of N vectorised envs on 1 and 2 threads (uniform
//! random actions, auto-reset; nothing else runs), and whole PPO iterations (collect a
//! rollout with the policy, then its minibatch epochs) through the real run loop, split
//! into collect and update seconds, for each thread count.

use std::time::Instant;

use anyhow::{Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_envs::VecEnv;
use s2v_learn::algos::ppo::train_ppo;
use s2v_learn::run_loop::RunOptions;

use crate::cmd_bench::Spread;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value = "maniskill/pick-cube-v1")]
    task: String,
    /// Vectorised envs (default: the task's PPO preset's `ppo.num_envs`).
    #[arg(long)]
    num_envs: Option<usize>,
    /// Vectorised steps per env-throughput measurement (each steps every env once).
    #[arg(long, default_value_t = 200)]
    steps: usize,
    /// PPO iterations (rollouts + updates) timed per thread count, after one warm-up.
    #[arg(long, default_value_t = 3)]
    iterations: u64,
    /// Timed repetitions of the env-throughput measurement (median and range).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
}

pub fn run(a: Args) -> Result<()> {
    anyhow::ensure!(
        a.steps > 0 && a.iterations > 0 && a.repeats > 0,
        "--steps, --iterations and --repeats must be at least 1"
    );
    let mut cfg = s2v_exp::presets::ppo_config(&a.task).map_err(anyhow::Error::msg)?;
    if let Some(n) = a.num_envs {
        anyhow::ensure!(n > 0, "--num-envs must be at least 1");
        cfg.ppo.num_envs = n;
    }
    let n = cfg.ppo.num_envs;
    let factory = s2v_learn::run_loop::TrainConfig::factory(&cfg);
    let spec = factory(0).context("building the task")?.spec().clone();
    println!(
        "PPO speed on {} ({} envs, state only, {} action dims, libtorch threads 1)",
        spec.id, n, spec.action_dim
    );
    println!(
        "-- env stepping: random actions, {} vectorised steps x {} envs",
        a.steps, n
    );
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for threads in [1usize, 2] {
        let mut env = VecEnv::new(factory.clone(), n, threads, 0)?;
        env.reset()?;
        let mut rates = Vec::new();
        for rep in 0..=a.repeats {
            let t = Instant::now();
            for _ in 0..a.steps {
                let actions: Vec<f64> = (0..n * spec.action_dim)
                    .map(|k| {
                        let d = k % spec.action_dim;
                        rng.gen_range(spec.action_low[d]..=spec.action_high[d])
                    })
                    .collect();
                env.step(&actions)?;
            }
            if rep > 0 {
                rates.push((a.steps * n) as f64 / t.elapsed().as_secs_f64());
            }
        }
        println!("  {threads} thread(s): {} env steps/s", Spread::of(&rates));
    }
    let rollout = cfg.rollout_env_steps();
    println!(
        "-- PPO iterations: {} x ({} envs x {} steps = {} env steps, then {} epochs of {} minibatches)",
        a.iterations, n, cfg.ppo.rollout_steps, rollout, cfg.ppo.update_epochs, cfg.ppo.num_minibatches
    );
    // Throw-away run directories of this process, removed at the end.
    let tmp = std::env::temp_dir().join(format!("s2v-bench-ppo-{}", std::process::id()));
    anyhow::ensure!(!tmp.exists(), "{} exists already", tmp.display());
    for threads in [1usize, 2] {
        let time = |iterations: u64, name: &str| -> Result<s2v_learn::record::PhaseTimers> {
            let mut c = cfg.clone();
            c.run.total_env_steps = iterations * rollout;
            c.run.threads = 1;
            c.run.env_threads = threads;
            c.run.progress = false;
            c.run.checkpoint_every = 0;
            c.run.log_every = u64::MAX / 2;
            c.eval.every = 0;
            c.eval.episodes = 1;
            let dir = tmp.join(format!("{name}-t{threads}"));
            let summary = train_ppo(RunOptions::new(c, dir))?;
            Ok(summary.timers)
        };
        // One warm-up iteration's run is subtracted, so the run's set-up and final
        // evaluation cancel out.
        let warm = time(1, "warm")?;
        let full = time(a.iterations + 1, "timed")?;
        let (collect, update) = (full.collect - warm.collect, full.update - warm.update);
        let per = |x: f64| x / a.iterations as f64;
        println!(
            "  {threads} env thread(s): {:.2} s per iteration = collect {:.2} s ({:.0} env steps/s) + update {:.2} s ({:.0}% of the iteration)",
            per(collect + update),
            per(collect),
            (a.iterations * rollout) as f64 / collect.max(1e-9),
            per(update),
            100.0 * update / (collect + update).max(1e-9)
        );
    }
    std::fs::remove_dir_all(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
    Ok(())
}
