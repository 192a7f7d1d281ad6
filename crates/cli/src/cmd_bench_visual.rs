//! `s2v bench visual`: for each encoder, env steps/s of its task's pixel env and student BC
//! updates/s (encoder + 256x256 head, MSE, Adam) at the paper's DAgger batch size; with
//! `--python`, the same update in PyTorch (tools/bench_visual_pytorch.py, on the same input
//! image) and the ratio. The two sides alternate run by run so that a change of load hits both.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use s2v_learn::config::PixelEnvConfig;
use s2v_learn::nets::encoders::EncoderKind;
use s2v_learn::nets::visual::{
    observations_to_input, VisualInput, VisualPolicy, VisualPolicyConfig,
};

use crate::cmd_bench::Spread;
use s2v_learn::runtime::OMP_POLICY_SET_BY_S2V;

const SCRIPT: &str = "tools/bench_visual_pytorch.py";

#[derive(clap::Args)]
pub struct VisualArgs {
    /// Timed updates per run (each run starts with one untimed update).
    #[arg(long, default_value_t = 3)]
    updates: usize,
    /// Runs per encoder and thread count; the median and range are reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Torch intra-op thread counts to measure, in turn.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Agent steps per pixel-throughput measurement (0: skip it).
    #[arg(long, default_value_t = 100)]
    steps: usize,
    /// Where the updates run: cpu, cuda or cuda:N (tools/gpu_check.sh compares the two).
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Encoders to measure (dmc84, adroit128, maniskill_rgbd64, aac_maniskill,
    /// maniskill_panoramic, tiny); default all.
    #[arg(long, value_delimiter = ',')]
    encoders: Vec<String>,
    /// Python with torch: also run the same updates in PyTorch and print the ratio.
    #[arg(long)]
    python: Option<PathBuf>,
    /// The PyTorch script (default: `tools/bench_visual_pytorch.py` in the checkout that
    /// holds the binary, else in the current directory or one above it).
    #[arg(long)]
    script: Option<PathBuf>,
}

/// An encoder's benchmark: its name, the task whose image it reads, and its batch size.
struct Case {
    name: &'static str,
    task: &'static str,
    kind: EncoderKind,
    batch: usize,
}

const CASES: [Case; 6] = [
    Case {
        name: "dmc84",
        task: "dmc/walker-run",
        kind: EncoderKind::Dmc84,
        batch: 100,
    },
    Case {
        name: "adroit128",
        task: "adroit/hammer-v1",
        kind: EncoderKind::Adroit128,
        batch: 512,
    },
    Case {
        name: "maniskill_rgbd64",
        task: "maniskill/pick-cube-v1",
        kind: EncoderKind::ManiskillRgbd64,
        batch: 128,
    },
    Case {
        name: "aac_maniskill",
        task: "maniskill/pick-cube-v1",
        kind: EncoderKind::AacManiskill,
        batch: 512,
    },
    Case {
        name: "maniskill_panoramic",
        task: "maniskill/open-cabinet-drawer-v1",
        kind: EncoderKind::ManiskillPanoramic,
        batch: 64,
    },
    // Not a paper encoder: the tests' and CPU demo's, on cartpole's default image.
    Case {
        name: "tiny",
        task: "dmc/cartpole-swingup",
        kind: EncoderKind::Tiny,
        batch: 64,
    },
];

/// The PyTorch side of one encoder at one thread count: a `--serve` process of the script that
/// has built the same model and input and times `updates` updates per request.
struct PyServer {
    child: Child,
    /// `None` once closed (in `drop`), which ends the script's loop.
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    what: String,
}

impl PyServer {
    #[allow(clippy::too_many_arguments)]
    fn start(
        python: &Path,
        script: &Path,
        encoder: &str,
        (c, h, w): (usize, usize, usize),
        input: &Path,
        batch: usize,
        action_dim: usize,
        threads: usize,
        channels_last: bool,
    ) -> Result<Self> {
        let what = format!("{} {}", python.display(), script.display());
        let mut cmd = Command::new(python);
        // PyTorch as its users run it: without the OMP_WAIT_POLICY s2v gave itself.
        if std::env::var_os(OMP_POLICY_SET_BY_S2V).is_some() {
            cmd.env_remove("OMP_WAIT_POLICY")
                .env_remove(OMP_POLICY_SET_BY_S2V);
        }
        let mut child = cmd
            .arg(script)
            .args(["--serve", "--encoder", encoder])
            .arg("--input-shape")
            .arg(format!("{c},{h},{w}"))
            .arg("--input")
            .arg(input)
            .args(["--batch", &batch.to_string()])
            .args(["--action-dim", &action_dim.to_string()])
            .args(["--threads", &threads.to_string()])
            .args(channels_last.then_some("--channels-last"))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("--python: could not run {}", python.display()))?;
        let stdin = child.stdin.take().expect("piped stdin");
        let stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
        let mut server = Self {
            child,
            stdin: Some(stdin),
            stdout,
            what,
        };
        let ready = server.read_json()?;
        let torch = ready["torch"].as_str().unwrap_or("?");
        if !torch.starts_with(s2v_learn::runtime::VERSIONS.libtorch) {
            eprintln!(
                "note: the Python side runs torch {torch} (libtorch here is {})",
                s2v_learn::runtime::VERSIONS.libtorch
            );
        }
        Ok(server)
    }

    fn read_json(&mut self) -> Result<serde_json::Value> {
        let mut line = String::new();
        let n = self
            .stdout
            .read_line(&mut line)
            .with_context(|| format!("reading from {}", self.what))?;
        if n == 0 {
            let status = self.child.wait().ok();
            bail!(
                "{} exited ({}) before answering; its error is above",
                self.what,
                status.map_or("unknown status".into(), |s| s.to_string())
            );
        }
        serde_json::from_str(line.trim())
            .with_context(|| format!("unreadable line from {}: {line}", self.what))
    }

    /// Updates/s of one run of `updates` timed updates.
    fn run(&mut self, updates: usize) -> Result<f64> {
        let stdin = self.stdin.as_mut().expect("open until drop");
        writeln!(stdin, "{updates}")
            .and_then(|_| stdin.flush())
            .with_context(|| format!("writing to {}", self.what))?;
        let v = self.read_json()?;
        v["updates_per_s"]
            .as_f64()
            .with_context(|| format!("{} printed no updates_per_s: {v}", self.what))
    }
}

impl Drop for PyServer {
    fn drop(&mut self) {
        // Closing stdin ends the script's loop; wait so no zombie is left.
        drop(self.stdin.take());
        let _ = self.child.wait();
    }
}

pub fn run(a: VisualArgs) -> Result<()> {
    let cases: Vec<&Case> = if a.encoders.is_empty() {
        CASES.iter().collect()
    } else {
        a.encoders
            .iter()
            .map(|name| {
                CASES.iter().find(|c| c.name == name).with_context(|| {
                    format!(
                        "--encoders: unknown encoder '{name}'; known: {}",
                        CASES.map(|c| c.name).join(", ")
                    )
                })
            })
            .collect::<Result<_>>()?
    };
    let pytorch = match &a.python {
        None => None,
        Some(python) => {
            if a.device != "cpu" {
                bail!(
                    "--python compares CPU updates; it cannot be combined with --device {}",
                    a.device
                );
            }
            let script = crate::cmd_bench_sac::find_tool_script(SCRIPT, a.script.as_deref())
                .map_err(anyhow::Error::msg)?;
            Some((python.clone(), script))
        }
    };
    let rt = s2v_learn::runtime::init(&a.device, 0).map_err(anyhow::Error::msg)?;
    let device = rt.torch_device;
    // CUDA runs asynchronously: a timing ends only when the device has finished.
    let sync = || {
        if let tch::Device::Cuda(n) = device {
            tch::Cuda::synchronize(n as i64);
        }
    };
    println!(
        "s2v bench visual on {}: BC updates/s (encoder + 256x256 head, MSE, Adam) at torch threads \
         {:?}, {} timed updates per run after one untimed, median (min-max) of {} runs{}",
        rt.device,
        a.threads,
        a.updates,
        a.repeats.max(1),
        if pytorch.is_some() {
            "; s2v and PyTorch runs alternate"
        } else {
            "; PyTorch not compared (pass --python)"
        }
    );
    let omp = |v: Option<std::ffi::OsString>| {
        v.map_or("unset".to_string(), |v| v.to_string_lossy().into_owned())
    };
    let user_omp = if std::env::var_os(OMP_POLICY_SET_BY_S2V).is_some() {
        None
    } else {
        std::env::var_os("OMP_WAIT_POLICY")
    };
    println!(
        "  s2v: heap {} (S2V_MALLOC), OMP_WAIT_POLICY {}{}",
        s2v_learn::runtime::malloc_mode(),
        omp(std::env::var_os("OMP_WAIT_POLICY")),
        if pytorch.is_some() {
            format!(
                "; PyTorch: glibc's malloc, OMP_WAIT_POLICY {}",
                omp(user_omp)
            )
        } else {
            String::new()
        }
    );
    for case in cases {
        let spec = s2v_envs::make(case.task)?.spec().clone();
        let pix = PixelEnvConfig::for_task(&spec);
        let mut env = s2v_envs::make_with(case.task, &pix.env_options())?;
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
            encoder: case.kind,
            head: s2v_learn::nets::MlpConfig {
                hidden: vec![256, 256],
                activation: s2v_learn::nets::Activation::Relu,
                layer_norm: false,
            },
            state_input: false,
            trunk: None,
        };
        let policy = VisualPolicy::new(
            &cfg,
            (c, h, w),
            0,
            &spec.action_low,
            &spec.action_high,
            false,
            0,
            device,
        )?;
        let mut opt = s2v_learn::nets::adam::Adam::new(policy.params.tensors(), 3e-4);
        let x = VisualInput {
            pixels: observations_to_input(&vec![pixels; case.batch], device),
            state: None,
        };
        let target = tch::Tensor::zeros(
            [case.batch as i64, spec.action_dim as i64],
            (tch::Kind::Float, device),
        );
        let mut s2v_run = || -> f64 {
            let mut step = || {
                let loss = (policy.act(&x) - &target).square().mean(tch::Kind::Float);
                opt.minimize(&loss);
            };
            step();
            sync();
            let t = Instant::now();
            for _ in 0..a.updates {
                step();
            }
            sync();
            a.updates as f64 / t.elapsed().as_secs_f64()
        };
        let input_file = match &pytorch {
            Some(_) => Some(write_sample(&x.pixels, case.name)?),
            None => None,
        };
        let env_text = if a.steps > 0 {
            format!("env with pixels {env_rate:.1} steps/s")
        } else {
            "env not measured".into()
        };
        println!(
            "  {} ({}, input {c}x{h}x{w}, batch {}): {env_text}",
            case.name, case.task, case.batch
        );
        for &threads in &a.threads {
            let rt = s2v_learn::runtime::init(&a.device, threads).map_err(anyhow::Error::msg)?;
            // PyTorch in its default layout (NCHW) and in channels-last (NHWC), s2v's CPU one.
            let mut servers = Vec::new();
            if let (Some((python, script)), Some(input)) = (&pytorch, &input_file) {
                for channels_last in [false, true] {
                    servers.push(PyServer::start(
                        python,
                        script,
                        case.name,
                        (c, h, w),
                        input.path(),
                        case.batch,
                        spec.action_dim,
                        rt.threads,
                        channels_last,
                    )?);
                }
            }
            let mut ours = Vec::new();
            let mut theirs = vec![Vec::new(); servers.len()];
            for _ in 0..a.repeats.max(1) {
                ours.push(s2v_run());
                for (s, rates) in servers.iter_mut().zip(&mut theirs) {
                    rates.push(s.run(a.updates)?);
                }
            }
            let ours_s = Spread::of(&ours);
            // Three significant figures for the slow encoders (adroit128: ~0.1 updates/s).
            let p = |s: &Spread| if s.median < 1.0 { 3 } else { 2 };
            if servers.is_empty() {
                println!(
                    "    {} thread(s): s2v {ours_s:.po$} updates/s",
                    rt.threads,
                    po = p(&ours_s)
                );
            } else {
                let ratio = |rates: &[f64]| -> Spread {
                    Spread::of(
                        &ours
                            .iter()
                            .zip(rates)
                            .map(|(o, p)| o / p)
                            .collect::<Vec<_>>(),
                    )
                };
                let (nchw, nhwc) = (Spread::of(&theirs[0]), Spread::of(&theirs[1]));
                println!(
                    "    {} thread(s): s2v {ours_s:.po$}, PyTorch NCHW {nchw:.pa$}, PyTorch \
                     channels-last {nhwc:.pb$} updates/s; s2v / PyTorch (per pair) NCHW {:.2}, \
                     channels-last {:.2}",
                    rt.threads,
                    ratio(&theirs[0]),
                    ratio(&theirs[1]),
                    po = p(&ours_s),
                    pa = p(&nchw),
                    pb = p(&nhwc),
                );
            }
        }
    }
    Ok(())
}

/// A file in the temp folder, removed when dropped.
struct TempInput(PathBuf);

impl TempInput {
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempInput {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Writes one sample of the batch (they are all the same image) as raw f32 for the script,
/// to a new file of this process in the temp folder (never an existing one).
fn write_sample(x: &tch::Tensor, name: &str) -> Result<TempInput> {
    let sample: Vec<f32> = Vec::try_from(x.get(0).flatten(0, -1).to_device(tch::Device::Cpu))
        .context("reading the input image back")?;
    let path = std::env::temp_dir().join(format!(
        "s2v-bench-visual-{}-{name}.f32",
        std::process::id()
    ));
    let mut file = std::fs::File::create_new(&path)
        .with_context(|| format!("creating {} for the PyTorch script", path.display()))?;
    let input = TempInput(path);
    let bytes: Vec<u8> = sample.iter().flat_map(|v| v.to_le_bytes()).collect();
    file.write_all(&bytes)
        .with_context(|| format!("writing {}", input.path().display()))?;
    Ok(input)
}
