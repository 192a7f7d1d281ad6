//! Reading run directories (`meta.json` + `metrics.jsonl`) into what the metrics need.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::metrics::EvalPoint;

/// The three kinds of run a comparison is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Stage 1: state SAC (the teacher; a reference curve, not a visual method).
    Sac,
    /// Stage 2: State-to-Visual DAgger student.
    Dagger,
    /// Visual RL baseline: asymmetric actor-critic.
    Aac,
}

impl Method {
    pub fn label(self) -> &'static str {
        match self {
            Method::Sac => "State SAC (stage 1)",
            Method::Dagger => "S2V DAgger (stage 1 + 2)",
            Method::Aac => "Visual RL (AAC)",
        }
    }
    pub fn parse(kind: &str) -> Option<Self> {
        match kind {
            "sac" => Some(Method::Sac),
            "dagger" => Some(Method::Dagger),
            "aac" => Some(Method::Aac),
            _ => None,
        }
    }
}

/// Cumulative seconds per phase at the end of a run.
pub type Phases = BTreeMap<String, f64>;

/// One finished (or partial) run.
#[derive(Clone, Debug)]
pub struct RunRecord {
    pub path: PathBuf,
    pub method: Method,
    pub task: String,
    pub seed: u64,
    /// Success-rate task (percent) or return task.
    pub reports_success: bool,
    /// Evaluation curve in the task's own unit (return, or success rate in percent).
    pub curve: Vec<EvalPoint>,
    pub total_env_steps: u64,
    pub wall_s: f64,
    pub phases: Phases,
    /// For a DAgger run: the env steps and wall-clock of its teacher's run.
    pub teacher_cost: Option<(u64, f64)>,
}

impl RunRecord {
    /// The paper's cross-benchmark score: success rate, or DMC return / 1000.
    pub fn normalise(&self, value: f64) -> f64 {
        if self.reports_success {
            value / 100.0
        } else {
            value / 1000.0
        }
    }
}

fn read_json(path: &Path) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))
}

/// Loads one run directory.
pub fn load_run(dir: &Path) -> Result<RunRecord> {
    let meta = read_json(&dir.join("meta.json"))?;
    let kind = meta["kind"].as_str().unwrap_or_default();
    let Some(method) = Method::parse(kind) else {
        bail!("{}: unknown run kind '{kind}' in meta.json", dir.display());
    };
    let task = meta["task"]["id"]
        .as_str()
        .context("meta.json has no task.id")?
        .to_string();
    let reports_success = meta["task"]["reports_success"].as_bool().unwrap_or(false);
    let seed = meta["seed"].as_u64().unwrap_or(0);
    let teacher_cost = meta
        .get("teacher")
        .and_then(|t| Some((t["env_steps"].as_u64()?, t["wall_s"].as_f64()?)));
    let metrics_path = dir.join("metrics.jsonl");
    let text = std::fs::read_to_string(&metrics_path)
        .with_context(|| format!("reading {}", metrics_path.display()))?;
    let mut curve = Vec::new();
    let (mut total, mut wall) = (0u64, 0.0f64);
    let mut phases = Phases::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let Ok(v) = serde_json::from_str::<Value>(line) else {
            // A run killed mid-write can leave a torn last line; anything else is corrupt.
            if i + 1 == text.lines().count() {
                continue;
            }
            bail!("{} line {}: not valid JSON", metrics_path.display(), i + 1);
        };
        let steps = v["env_steps"].as_u64().unwrap_or(0);
        let w = v["wall_s"].as_f64().unwrap_or(0.0);
        total = total.max(steps);
        wall = wall.max(w);
        if let Some(obj) = v.as_object() {
            for (k, x) in obj {
                if let (Some(name), Some(x)) = (
                    k.strip_prefix("time_").and_then(|k| k.strip_suffix("_s")),
                    x.as_f64(),
                ) {
                    phases.insert(name.to_string(), x);
                }
            }
        }
        let value = if reports_success {
            v["eval_success"].as_f64().map(|s| s * 100.0)
        } else {
            v["eval_return"].as_f64()
        };
        if let Some(value) = value {
            curve.push(EvalPoint {
                env_steps: steps,
                wall_s: w,
                value,
            });
        }
    }
    Ok(RunRecord {
        path: dir.to_path_buf(),
        method,
        task,
        seed,
        reports_success,
        curve,
        total_env_steps: total,
        wall_s: wall,
        phases,
        teacher_cost,
    })
}

/// Every run directory (a folder with `meta.json` and `metrics.jsonl`) under `root`.
pub fn find_runs(root: &Path) -> Result<Vec<RunRecord>> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if dir.join("meta.json").is_file() && dir.join("metrics.jsonl").is_file() {
            out.push(load_run(&dir)?);
            continue;
        }
        let entries =
            std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))?;
        for e in entries {
            let p = e?.path();
            if p.is_dir()
                && p.file_name()
                    .is_some_and(|n| n != "checkpoints" && n != "report")
            {
                stack.push(p);
            }
        }
    }
    out.sort_by(|a, b| (&a.task, a.method, a.seed).cmp(&(&b.task, b.method, b.seed)));
    Ok(out)
}
