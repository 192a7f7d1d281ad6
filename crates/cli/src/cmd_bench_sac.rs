//! `s2v bench sac`: SAC updates per second on libtorch for the stack.md shapes (MLP 256x256,
//! batch 256, obs 24, act 6), and the same update in PyTorch (tools/bench_sac_pytorch.py)
//! when a Python with torch is available, with their ratio, at each requested thread count.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;

use crate::cmd_bench::Spread;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_learn::algos::sac::SacConfig;
use s2v_learn::algos::sac::{AgentShape, SacAgent, UpdateStats};
use s2v_learn::data::replay::ReplayBuffer;
use s2v_learn::nets::{Activation, MlpConfig};

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value_t = 24)]
    obs: usize,
    #[arg(long, default_value_t = 6)]
    act: usize,
    #[arg(long, default_value_t = 256)]
    batch: usize,
    #[arg(long, default_value_t = 256)]
    hidden: usize,
    /// Seconds per measurement.
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    /// Interleaved repetitions of (libtorch, PyTorch); the median of each is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Torch intra-op thread counts to measure, in turn (0 = the runtime's default rule).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// The PyTorch script (default: `tools/bench_sac_pytorch.py` in the checkout that holds
    /// the binary, else in the current directory or one above it).
    #[arg(long)]
    script: Option<PathBuf>,
    /// Python with torch installed (default: $S2V_TORCH_PYTHON, then the checkout's
    /// .deps/pyvenv-py/bin/python that `make setup` installs, then python3).
    #[arg(long)]
    python: Option<PathBuf>,
}

fn bench_tch(a: &Args) -> f64 {
    let mut cfg = SacConfig::defaults("bench");
    let mlp = MlpConfig {
        hidden: vec![a.hidden, a.hidden],
        activation: Activation::Relu,
        layer_norm: false,
    };
    cfg.network.actor = mlp.clone();
    cfg.network.critic = mlp;
    cfg.sac.batch_size = a.batch;
    let shape = AgentShape {
        obs_dim: a.obs,
        action_low: vec![-1.0; a.act],
        action_high: vec![1.0; a.act],
    };
    let mut agent = SacAgent::new(&shape, &cfg, tch::Device::Cpu);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut buffer =
        ReplayBuffer::new(100_000, a.obs, a.act).expect("a 100k-transition replay fits");
    for _ in 0..100_000 {
        let o: Vec<f32> = (0..a.obs).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let n: Vec<f32> = (0..a.obs).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let ac: Vec<f32> = (0..a.act).map(|_| rng.gen_range(-1.0..1.0)).collect();
        buffer.push(
            &o,
            &ac,
            rng.gen_range(0.0..1.0),
            &n,
            rng.gen_bool(0.01),
            false,
        );
    }
    let mut last = UpdateStats::default();
    let mut step = |last: &mut UpdateStats| {
        let batch = buffer.sample(a.batch, &mut rng, tch::Device::Cpu);
        *last = agent.update(&batch.as_sac(), last);
    };
    for _ in 0..20 {
        step(&mut last);
    }
    let start = Instant::now();
    let mut n = 0u64;
    while start.elapsed().as_secs_f64() < a.seconds {
        step(&mut last);
        n += 1;
    }
    n as f64 / start.elapsed().as_secs_f64()
}

fn python(a: &Args) -> PathBuf {
    if let Some(p) = &a.python {
        return p.clone();
    }
    if let Some(p) = std::env::var_os("S2V_TORCH_PYTHON") {
        return PathBuf::from(p);
    }
    // The checkout's test venv (tools/setup.sh installs torch 2.13.0 there).
    find_tool_script(PROJECT_TORCH_PYTHON, None).unwrap_or_else(|_| PathBuf::from("python3"))
}

const SCRIPT: &str = "tools/bench_sac_pytorch.py";
/// The Python of the venv `tools/setup.sh` builds from `crates/py/requirements-test.txt`.
const PROJECT_TORCH_PYTHON: &str = ".deps/pyvenv-py/bin/python";

/// The PyTorch script: `--script`, else found by [`find_tool_script`].
fn find_script(a: &Args) -> Result<PathBuf, String> {
    find_tool_script(SCRIPT, a.script.as_deref())
}

/// A script of the checkout: `explicit` when given, else `rel` (such as `tools/x.py`) in an
/// ancestor of the binary's folder (`target/release/s2v` sits two below the checkout), else of
/// the current directory, so that no absolute path is compiled in.
pub(crate) fn find_tool_script(
    rel: &str,
    explicit: Option<&std::path::Path>,
) -> Result<PathBuf, String> {
    if let Some(p) = explicit {
        return if p.is_file() {
            Ok(p.to_path_buf())
        } else {
            Err(format!("--script {}: no such file", p.display()))
        };
    }
    let exe = std::env::current_exe().and_then(|p| p.canonicalize());
    let cwd = std::env::current_dir();
    let roots: Vec<PathBuf> = [
        exe.ok().and_then(|p| p.parent().map(PathBuf::from)),
        cwd.ok(),
    ]
    .into_iter()
    .flatten()
    .collect();
    roots
        .iter()
        .flat_map(|r| r.ancestors())
        .map(|d| d.join(rel))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            format!(
                "{rel} not found above {} (pass --script)",
                roots
                    .iter()
                    .map(|r| r.display().to_string())
                    .collect::<Vec<_>>()
                    .join(" or ")
            )
        })
}

fn bench_pytorch(a: &Args, script: &std::path::Path, threads: usize) -> Result<f64, String> {
    let py = python(a);
    let out = std::process::Command::new(&py)
        .arg(script)
        .args(["--obs", &a.obs.to_string(), "--act", &a.act.to_string()])
        .args([
            "--batch",
            &a.batch.to_string(),
            "--hidden",
            &a.hidden.to_string(),
        ])
        .args([
            "--seconds",
            &a.seconds.to_string(),
            "--threads",
            &threads.to_string(),
        ])
        .output()
        .map_err(|e| format!("could not run {}: {e}", py.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(format!(
            "{} {} failed: {}",
            py.display(),
            script.display(),
            err.lines().last().unwrap_or("")
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = text
        .lines()
        .last()
        .and_then(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| format!("unreadable output from the PyTorch script: {text}"))?;
    if v["torch"].as_str() != Some("2.13.0")
        && !v["torch"].as_str().unwrap_or("").starts_with("2.13.0")
    {
        eprintln!(
            "note: the Python side runs torch {} (libtorch here is 2.13.0)",
            v["torch"]
        );
    }
    v["updates_per_s"]
        .as_f64()
        .ok_or_else(|| "the PyTorch script printed no updates_per_s".into())
}

pub fn run(a: Args) -> Result<()> {
    let script = find_script(&a);
    println!(
        "SAC update: MLP {h}x{h}, batch {b}, obs {o}, act {c}, torch threads {t:?}, {s} s per run, \
         libtorch and PyTorch runs alternate; median (min-max) of {r}",
        h = a.hidden,
        b = a.batch,
        o = a.obs,
        c = a.act,
        t = a.threads,
        s = a.seconds,
        r = a.repeats.max(1)
    );
    let mut py_error = script.as_ref().err().cloned();
    // runs[k] = (libtorch, PyTorch) rates at a.threads[k]; thread counts alternate too.
    let mut runs: Vec<(Vec<f64>, Vec<f64>)> = vec![(vec![], vec![]); a.threads.len()];
    let mut actual = vec![0; a.threads.len()];
    for _ in 0..a.repeats.max(1) {
        for (k, &threads) in a.threads.iter().enumerate() {
            let rt = s2v_learn::runtime::init("cpu", threads).map_err(anyhow::Error::msg)?;
            actual[k] = rt.threads;
            runs[k].0.push(bench_tch(&a));
            if let (None, Ok(script)) = (&py_error, &script) {
                match bench_pytorch(&a, script, rt.threads) {
                    Ok(r) => runs[k].1.push(r),
                    Err(e) => py_error = Some(e),
                }
            }
        }
    }
    let mut medians = Vec::new();
    for ((tch_runs, py_runs), threads) in runs.iter().zip(actual) {
        let tch_rate = Spread::of(tch_runs);
        print!(
            "  {threads} thread(s): libtorch (tch 0.26, libtorch 2.13.0) {tch_rate:.1} updates/s"
        );
        if py_runs.len() == tch_runs.len() {
            let py_rate = Spread::of(py_runs);
            let ratio = Spread::of(
                &tch_runs
                    .iter()
                    .zip(py_runs)
                    .map(|(t, p)| t / p)
                    .collect::<Vec<_>>(),
            );
            println!("; PyTorch {py_rate:.1}; libtorch / PyTorch (per pair) {ratio:.2}");
            medians.push((threads, tch_rate.median, Some(py_rate.median)));
        } else {
            println!();
            medians.push((threads, tch_rate.median, None));
        }
    }
    if let [(t1, l1, p1), (t2, l2, p2), ..] = medians[..] {
        print!("  {t2} / {t1} threads: libtorch {:.2}", l2 / l1);
        match (p1, p2) {
            (Some(p1), Some(p2)) => println!(", PyTorch {:.2}", p2 / p1),
            _ => println!(),
        }
    }
    if let Some(e) = py_error {
        println!(
            "PyTorch: skipped ({e}); `make setup` installs torch (with the nvidia-* wheels it \
             needs even on the CPU) into the checkout's {PROJECT_TORCH_PYTHON}, or pass --python"
        );
    }
    Ok(())
}
