//! `s2v bench sac`: SAC updates per second on libtorch for the stack.md shapes (MLP 256x256,
//! batch 256, obs 24, act 6), and the same update in PyTorch (tools/bench_sac_pytorch.py)
//! when a Python with torch is available, with their ratio.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2v_learn::config::SacConfig;
use s2v_learn::nets::{Activation, MlpConfig};
use s2v_learn::replay::ReplayBuffer;
use s2v_learn::sac::{AgentShape, SacAgent, UpdateStats};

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
    /// Torch intra-op threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Python with torch installed (default: $S2V_TORCH_PYTHON, then /tmp/venv-torch/bin/python,
    /// then python3).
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
    let venv = PathBuf::from("/tmp/venv-torch/bin/python");
    if venv.is_file() {
        return venv;
    }
    PathBuf::from("python3")
}

fn bench_pytorch(a: &Args, threads: usize) -> Result<f64, String> {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tools/bench_sac_pytorch.py");
    let py = python(a);
    let out = std::process::Command::new(&py)
        .arg(&script)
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

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

pub fn run(a: Args) -> Result<()> {
    let rt = s2v_learn::runtime::init("cpu", a.threads).map_err(anyhow::Error::msg)?;
    println!(
        "SAC update: MLP {h}x{h}, batch {b}, obs {o}, act {c}, {t} torch threads, {s} s per run",
        h = a.hidden,
        b = a.batch,
        o = a.obs,
        c = a.act,
        t = rt.threads,
        s = a.seconds
    );
    let mut tch_runs = Vec::new();
    let mut py_runs = Vec::new();
    let mut py_error = None;
    for _ in 0..a.repeats.max(1) {
        tch_runs.push(bench_tch(&a));
        if py_error.is_none() {
            match bench_pytorch(&a, rt.threads) {
                Ok(r) => py_runs.push(r),
                Err(e) => py_error = Some(e),
            }
        }
    }
    let tch_rate = median(tch_runs.clone());
    println!("libtorch (tch 0.26, libtorch 2.13.0): {tch_rate:.1} updates/s (runs {tch_runs:.1?})");
    match py_error {
        Some(e) => println!(
            "PyTorch: skipped ({e}); create one with `python3 -m venv /tmp/venv-torch && \
             /tmp/venv-torch/bin/pip install numpy && /tmp/venv-torch/bin/pip install --no-deps \
             .deps/wheels/torch-2.13.0-*.whl` or pass --python"
        ),
        None => {
            let py_rate = median(py_runs.clone());
            println!("PyTorch: {py_rate:.1} updates/s (runs {py_runs:.1?})");
            println!("ratio libtorch / PyTorch: {:.2}", tch_rate / py_rate);
        }
    }
    Ok(())
}
