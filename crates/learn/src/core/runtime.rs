//! Where and how tensors run: device selection (an explicit CUDA request that cannot be met is an
//! error, never a silent CPU run; only `auto` may choose the CPU, and says so), the intra-op thread
//! count, and the library versions recorded in every run and checkpoint.
//!
//! Thread rule (chosen by measurement, see [`DEFAULT_TORCH_THREADS`] and
//! [`default_env_threads`]): torch gets 1 thread, the envs get every core. Training
//! alternates between stepping the envs and updating the networks, so the two never run at
//! once; `compare --jobs J` should give each job `cores / J` env threads and 1 torch thread.

use serde::{Deserialize, Serialize};
use tch::Device;

/// Versions written into `meta.json` and checkpoint sidecars.
pub struct Versions {
    pub s2v: &'static str,
    pub tch: &'static str,
    pub libtorch: &'static str,
}

pub const VERSIONS: Versions = Versions {
    s2v: env!("CARGO_PKG_VERSION"),
    tch: "0.26.0",
    libtorch: "2.13.0",
};

impl Versions {
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({"s2v": self.s2v, "tch": self.tch, "libtorch": self.libtorch})
    }
}

/// The device and threads a run actually got.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Runtime {
    /// What the config asked for (`cpu`, `cuda`, `cuda:N`).
    pub requested: String,
    /// What is used, after any fallback.
    pub device: String,
    pub threads: usize,
    /// Why the requested device was not used, if it was not.
    pub fallback: Option<String>,
    #[serde(skip, default = "cpu")]
    pub torch_device: Device,
}

fn cpu() -> Device {
    Device::Cpu
}

/// Cores this process may use.
pub fn available_cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Parses a device name; `Err` names the accepted forms.
pub fn parse_device(name: &str) -> Result<DeviceRequest, String> {
    let name = name.trim();
    match name {
        "cpu" => Ok(DeviceRequest::Cpu),
        "auto" => Ok(DeviceRequest::Auto),
        "cuda" => Ok(DeviceRequest::Cuda(0)),
        _ => match name.strip_prefix("cuda:").map(str::parse::<usize>) {
            Some(Ok(n)) => Ok(DeviceRequest::Cuda(n)),
            _ => Err(format!(
                "unknown device '{name}'; use cpu, cuda, cuda:N or auto"
            )),
        },
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeviceRequest {
    Cpu,
    Cuda(usize),
    /// CUDA device 0 when usable, else the CPU (said on stderr and in `meta.json`).
    Auto,
}

/// Default torch intra-op threads (`run.threads = 0`): 1. Measured on the 2-core machine
/// (`s2v bench sac`, docs/benchmarks.md): a SAC update of the 256x256 MLPs runs about 2x
/// *slower* on 2 threads than on 1, in libtorch and in PyTorch alike, because each op is too
/// small to split; the conv encoders gain little from a second thread and lose it as soon as
/// the envs or another process want the core.
pub const DEFAULT_TORCH_THREADS: usize = 1;

/// Default env threads (`run.env_threads = 0`): every core this process may use (the
/// `VecEnv` caps it at its number of envs). The caller's thread is one of them, and it does
/// no torch work while the envs step, so nothing is oversubscribed; measured with `s2v bench
/// env` (VecEnv 8 envs, 2 threads / 1 thread, docs/benchmarks.md).
pub fn default_env_threads() -> usize {
    available_cores()
}

/// [`init`] for a run's config, warning on stderr about any device fallback; also returns
/// the env threads (`run.env_threads`, or [`default_env_threads`]).
pub fn init_for_run(run: &crate::config::RunConfig) -> Result<(Runtime, usize), String> {
    let rt = init(&run.device, run.threads)?;
    if let Some(msg) = &rt.fallback {
        eprintln!("warning: {msg}");
    }
    let env_threads = if run.env_threads == 0 {
        default_env_threads()
    } else {
        run.env_threads
    };
    Ok((rt, env_threads))
}

/// Selects the device and sets libtorch's intra-op thread count (`threads == 0`:
/// [`DEFAULT_TORCH_THREADS`]). `cuda`/`cuda:N` without a usable GPU is an error saying why;
/// only `auto` chooses the CPU then, and says so.
pub fn init(device: &str, threads: usize) -> Result<Runtime, String> {
    let threads = if threads == 0 {
        DEFAULT_TORCH_THREADS
    } else {
        threads
    };
    tch::set_num_threads(threads as i32);
    let (torch_device, fallback) = match parse_device(device)? {
        DeviceRequest::Cpu => (Device::Cpu, None),
        // An explicit CUDA request never falls back: a CPU run on a GPU node would be
        // silently wrong (and slow).
        DeviceRequest::Cuda(n) => match cuda_usable(n) {
            Ok(()) => (Device::Cuda(n), None),
            Err(why) => {
                return Err(format!(
                    "run.device={device}: CUDA is not usable here: {why}. A GPU run needs an \
                     NVIDIA GPU with its driver (`nvidia-smi -L` lists it) and the CUDA \
                     libraries libtorch links against (cuBLAS, cuDNN, cuSPARSE, NCCL, ...: the \
                     nvidia-* wheels torch==2.13.0 declares): in a checkout \
                     `S2V_CUDA=1 make setup` installs them into .deps/nvidia (a GPU node gets \
                     them from plain `make setup`); with the s2v wheel, pip installs them with \
                     PyPI's torch==2.13.0 (a CUDA build) into site-packages/nvidia; \
                     use run.device=cpu, or run.device=auto to take a GPU only where one is \
                     usable"
                ))
            }
        },
        // `auto` is the one documented choice that may land on the CPU; it says so.
        DeviceRequest::Auto => match cuda_usable(0) {
            Ok(()) => (Device::Cuda(0), None),
            Err(why) => (
                Device::Cpu,
                Some(format!(
                    "run.device=auto: no usable CUDA ({why}); using the CPU"
                )),
            ),
        },
    };
    let name = match torch_device {
        Device::Cuda(n) => format!("cuda:{n}"),
        _ => "cpu".to_string(),
    };
    Ok(Runtime {
        requested: device.to_string(),
        device: name,
        threads,
        fallback,
        torch_device,
    })
}

/// Whether CUDA device `n` can run tensors, or why not.
fn cuda_usable(n: usize) -> Result<(), String> {
    load_torch_cuda().map_err(|why| format!("libtorch's CUDA part does not load ({why})"))?;
    let count = tch::Cuda::device_count();
    if !tch::Cuda::is_available() || count == 0 {
        return Err("libtorch sees no CUDA GPU".into());
    }
    if n as i64 >= count {
        return Err(format!(
            "only {count} CUDA device(s) exist, cuda:{n} was asked"
        ));
    }
    Ok(())
}

/// The binaries link only `libtorch_cpu` (the linker drops the unused `libtorch_cuda`), so the
/// CPU path loads without the CUDA libraries; the CUDA part is loaded on demand here. dlopen
/// searches the RUNPATH of the library calling it: the checkout's or install's libtorch folder
/// for the binaries, `site-packages/torch/lib` for the wheel's extension, whose
/// `libtorch_cuda.so` then finds the `nvidia-*` wheels through its own RUNPATH.
fn load_torch_cuda() -> Result<(), String> {
    let name = std::ffi::CString::new("libtorch_cuda.so").expect("no NUL");
    // SAFETY: dlopen/dlerror with a valid C string; the handle is kept for the process.
    unsafe {
        let handle = libc::dlopen(name.as_ptr(), libc::RTLD_NOW | libc::RTLD_GLOBAL);
        if handle.is_null() {
            let err = libc::dlerror();
            let msg = if err.is_null() {
                "unknown dlopen error".to_string()
            } else {
                std::ffi::CStr::from_ptr(err).to_string_lossy().into_owned()
            };
            return Err(msg);
        }
    }
    Ok(())
}

/// Set (to 1) in the environment of a process that [`ensure_passive_omp`] re-executed, so that
/// a child that should see the user's own environment (the PyTorch side of `s2v bench
/// visual`) can drop the `OMP_WAIT_POLICY` s2v added.
pub const OMP_POLICY_SET_BY_S2V: &str = "S2V_OMP_WAIT_POLICY_ADDED";

/// libgomp reads `OMP_WAIT_POLICY` when it is loaded, before `main`; spinning OpenMP threads
/// collapse throughput when another process holds a core. If the variable is unset, this
/// re-executes the current program with `OMP_WAIT_POLICY=PASSIVE` (once; the user's value
/// always wins). Returns only when no re-exec was needed or it failed.
pub fn ensure_passive_omp() {
    use std::os::unix::process::CommandExt;
    if std::env::var_os("OMP_WAIT_POLICY").is_some() {
        return;
    }
    let Ok(exe) = std::env::current_exe() else {
        return;
    };
    let args: Vec<_> = std::env::args_os().skip(1).collect();
    let err = std::process::Command::new(exe)
        .args(args)
        .env("OMP_WAIT_POLICY", "PASSIVE")
        .env(OMP_POLICY_SET_BY_S2V, "1")
        .exec();
    eprintln!("warning: could not re-execute with OMP_WAIT_POLICY=PASSIVE: {err}");
}

/// Seeds libtorch's generator (all devices) for one phase of the run, so that resumed runs
/// draw the same noise: the seed depends only on the run seed, the phase and its counter.
pub fn seed_torch(run_seed: u64, phase: u64, counter: u64) {
    let s = s2v_envs::episode_seed(run_seed ^ 0x5AC0_5AC0, phase as usize, counter);
    tch::manual_seed((s >> 1) as i64);
}

/// Whether [`retain_freed_memory`] took effect in this process (for the benchmarks' headers).
static MALLOC_RETAINED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// How freed heap memory is handled, as `S2V_MALLOC` chose: `retain` (the default) or `system`.
pub fn malloc_mode() -> &'static str {
    if MALLOC_RETAINED.load(std::sync::atomic::Ordering::Relaxed) {
        "retain"
    } else {
        "system"
    }
}

/// Keeps freed heap memory in the process for reuse instead of handing it back to the kernel.
///
/// Why: glibc's malloc serves every allocation above its mmap threshold (128 KiB, rising to at
/// most 32 MiB) with a fresh `mmap` and unmaps it on free, so each conv activation and gradient
/// of each update (tens to hundreds of MiB at the paper's batch sizes) is page-faulted and
/// zeroed by the kernel anew: about half of a conv update's time on the CPU, in libtorch and
/// PyTorch alike (docs/benchmarks.md, "Conv updates vs PyTorch"). With mmap off and trimming
/// off, the memory of one update is reused by the next; the process keeps its peak heap.
/// Results are unchanged (only where the bytes live changes).
///
/// `S2V_MALLOC=system` keeps glibc's defaults (to compare, or where memory must go back);
/// any other value than `retain` or `system` is an error naming the variable. Call it first
/// thing in `main`, before other threads exist.
pub fn retain_freed_memory() -> Result<(), String> {
    let mode = std::env::var("S2V_MALLOC").unwrap_or_else(|_| "retain".into());
    match mode.as_str() {
        "system" => Ok(()),
        "retain" => {
            // SAFETY: mallopt only sets allocator parameters; documented values: M_MMAP_MAX 0
            // disables mmap for large requests, M_TRIM_THRESHOLD -1 disables trimming.
            let ok = unsafe {
                libc::mallopt(libc::M_MMAP_MAX, 0) == 1
                    && libc::mallopt(libc::M_TRIM_THRESHOLD, -1) == 1
            };
            if !ok {
                return Err("S2V_MALLOC=retain: glibc's mallopt refused the setting".into());
            }
            MALLOC_RETAINED.store(true, std::sync::atomic::Ordering::Relaxed);
            Ok(())
        }
        other => Err(format!(
            "S2V_MALLOC={other}: expected `retain` (the default: freed memory is reused) or \
             `system` (glibc's defaults)"
        )),
    }
}
