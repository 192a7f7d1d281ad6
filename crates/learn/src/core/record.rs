//! Typed run records: `meta.json` ([`RunMeta`]) and each line of `metrics.jsonl`
//! ([`MetricsRow`]). The trainers write them and `s2v-exp` (runs, report, compare) reads them
//! through these same types, so a renamed or missing field is a parse error that names the file
//! and line, never a silent zero. Every metrics row carries its task, method and seed, so one
//! `pandas.read_json(path, lines=True)` over many runs needs no path parsing.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use s2v_envs::TaskSpec;

use crate::checkpoint::CheckpointKind;

use crate::eval::EvalResult;

/// What a run trains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Stage 1: state SAC (a teacher).
    Sac,
    /// Stage 1: state PPO (a teacher).
    Ppo,
    /// Stage 2: the State-to-Visual DAgger student.
    Dagger,
    /// The visual-RL baseline: asymmetric actor-critic.
    Aac,
    /// The second visual-RL method: DrQ-v2.
    Drqv2,
}

/// What a method is in the comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Stage 1: a state policy that labels a student's data.
    Teacher,
    /// Stage 2: the S2V student, trained from a teacher.
    Student,
    /// A visual-RL baseline: learns from pixels by RL, with no teacher.
    VisualRl,
}

/// One row of the method table: what the CLI, `compare`, the report, the Slurm launcher and
/// the checkpoint loader know about a method. Adding a method is its folder, its row here
/// (and in [`Method`]), its preset and its tests.
#[derive(Clone, Copy, Debug)]
pub struct MethodInfo {
    pub method: Method,
    /// Its name in paths, records, `s2v train <name>` and `--methods`.
    pub name: &'static str,
    /// Its label in reports and figures.
    pub label: &'static str,
    /// Its name in verdict prose ("S2V ahead", "AAC ahead").
    pub short: &'static str,
    pub role: Role,
    /// The checkpoint kind its runs write.
    pub checkpoint: CheckpointKind,
    /// What such a checkpoint holds, for messages ("a state SAC teacher").
    pub checkpoint_holds: &'static str,
    /// Its colour in the report's figures: an index into the report's palette.
    pub palette: usize,
}

/// The method table, in [`Method`]'s order (a test checks it; [`Method::info`] indexes it).
pub const METHODS: [MethodInfo; 5] = [
    MethodInfo {
        method: Method::Sac,
        name: "sac",
        label: "State SAC (stage 1)",
        short: "teacher",
        role: Role::Teacher,
        checkpoint: CheckpointKind::SacTeacher,
        checkpoint_holds: "a state SAC teacher",
        palette: 2,
    },
    MethodInfo {
        method: Method::Ppo,
        name: "ppo",
        label: "State PPO (stage 1)",
        short: "teacher",
        role: Role::Teacher,
        checkpoint: CheckpointKind::PpoTeacher,
        checkpoint_holds: "a state PPO teacher",
        palette: 2,
    },
    MethodInfo {
        method: Method::Dagger,
        name: "dagger",
        label: "S2V DAgger (stage 1 + 2)",
        short: "S2V",
        role: Role::Student,
        checkpoint: CheckpointKind::DaggerStudent,
        checkpoint_holds: "a DAgger student (visual policy)",
        palette: 0,
    },
    MethodInfo {
        method: Method::Aac,
        name: "aac",
        label: "Visual RL (AAC)",
        short: "AAC",
        role: Role::VisualRl,
        checkpoint: CheckpointKind::AacActor,
        checkpoint_holds: "an AAC actor (visual policy)",
        palette: 1,
    },
    MethodInfo {
        method: Method::Drqv2,
        name: "drqv2",
        label: "Visual RL (DrQ-v2)",
        short: "DrQ-v2",
        role: Role::VisualRl,
        checkpoint: CheckpointKind::Drqv2Actor,
        checkpoint_holds: "a DrQ-v2 actor (visual policy)",
        palette: 3,
    },
];

impl Method {
    /// This method's row of [`METHODS`].
    pub fn info(self) -> &'static MethodInfo {
        &METHODS[self as usize]
    }
    pub fn as_str(self) -> &'static str {
        self.info().name
    }
    pub fn parse(name: &str) -> Option<Self> {
        METHODS.iter().find(|m| m.name == name).map(|m| m.method)
    }
    /// The visual-RL methods S2V is compared with: the table's [`Role::VisualRl`] rows, in
    /// table order.
    pub fn visual_rl() -> impl Iterator<Item = Method> {
        Self::with_role(Role::VisualRl)
    }
    /// The table's rows of one role, in table order (the stage-1 teachers: SAC, PPO).
    pub fn with_role(role: Role) -> impl Iterator<Item = Method> {
        METHODS
            .iter()
            .filter(move |r| r.role == role)
            .map(|r| r.method)
    }
    /// The S2V student: the table's one [`Role::Student`] row.
    pub fn student() -> Method {
        Self::with_role(Role::Student)
            .next()
            .expect("the method table has a student row")
    }
    pub fn role(self) -> Role {
        self.info().role
    }
    /// Whether this is a stage-1 (state) teacher.
    pub fn is_teacher(self) -> bool {
        self.role() == Role::Teacher
    }
    /// Whether this is a visual-RL baseline (learns from pixels by RL, no teacher).
    pub fn is_visual_rl(self) -> bool {
        self.role() == Role::VisualRl
    }
    pub fn label(self) -> &'static str {
        self.info().label
    }
    /// Its name in verdict prose: "S2V", "AAC", "DrQ-v2", "teacher".
    pub fn short(self) -> &'static str {
        self.info().short
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("reading {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path} line {line}: {message}")]
    Line {
        path: String,
        line: usize,
        message: String,
    },
}

/// Non-overlapping wall-clock per phase, seconds, cumulative across resumes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseTimers {
    pub collect: f64,
    pub update: f64,
    pub eval: f64,
    pub render: f64,
    pub checkpoint: f64,
    /// Wall-clock of the whole run so far, across resumes.
    pub wall: f64,
}

/// The stage-1 run a DAgger student learns from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeacherInfo {
    /// The teacher's checkpoint sidecar, or `scripted` for a task's scripted solution.
    pub checkpoint: String,
    pub method: Option<Method>,
    pub task: String,
    /// The teacher run's own env steps and wall-clock (stage-1 cost; 0 for a script).
    pub env_steps: u64,
    pub wall_s: f64,
}

/// `meta.json`: what a run is and where it ran.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunMeta {
    pub method: Method,
    pub task: TaskSpec,
    pub seed: u64,
    /// The budget the run was started (or last extended) with.
    pub total_env_steps: u64,
    pub max_wall_s: f64,
    pub teacher: Option<TeacherInfo>,
    pub versions: serde_json::Value,
    pub git_commit: String,
    pub machine: serde_json::Value,
    pub real_assets: serde_json::Value,
    pub runtime: serde_json::Value,
    pub env_threads: usize,
    pub visual_preset: Option<String>,
    pub replay_bytes: u64,
    pub started_unix: u64,
}

impl RunMeta {
    pub fn read(run_dir: &Path) -> Result<Self, RecordError> {
        let path = run_dir.join("meta.json");
        let text = std::fs::read_to_string(&path).map_err(|source| RecordError::Read {
            path: path.display().to_string(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| RecordError::Parse {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

/// One line of `metrics.jsonl`. Fields every trainer writes are required; the losses are
/// those of the run's method (absent for the others). Unknown keys are refused on reading.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsRow {
    pub task: String,
    pub method: Option<Method>,
    pub seed: u64,
    /// Environment control steps (agent steps × action repeat), summed over envs.
    pub env_steps: u64,
    pub agent_steps: u64,
    pub updates: u64,
    pub wall_s: f64,
    pub time_collect_s: f64,
    pub time_update_s: f64,
    pub time_eval_s: f64,
    pub time_render_s: f64,
    pub time_checkpoint_s: f64,
    pub train_episodes: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_return: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_length: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_success: Option<f64>,
    // Evaluation (present on rows logged right after an evaluation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_return: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_return_std: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_success: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_success_any: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_length: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_episodes: Option<usize>,
    // SAC and AAC.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critic_loss: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actor_loss: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_loss: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub entropy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_mean: Option<f64>,
    /// DrQ-v2's exploration σ at the latest update.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explore_std: Option<f64>,
    /// DrQ-v2's mean |actor output before tanh| on the latest batch: above about 3 the tanh is
    /// saturated and the actor's gradient vanishes (docs/benchmarks.md, issue 29).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actor_pre_tanh: Option<f64>,
    // PPO.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_loss: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value_loss: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approx_kl: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_fraction: Option<f64>,
    // DAgger.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rounds: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bc_loss: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub updates_per_round: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub update_fraction_used: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teacher_env_steps: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub s2v_total_env_steps: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub s2v_total_wall_s: Option<f64>,
}

impl MetricsRow {
    pub fn set_eval(&mut self, e: &EvalResult) {
        self.eval_return = Some(e.mean_return);
        self.eval_return_std = Some(e.std_return);
        self.eval_success = Some(e.success_rate);
        self.eval_success_any = Some(e.success_any_rate);
        self.eval_length = Some(e.mean_length);
        self.eval_episodes = Some(e.episodes);
    }

    /// The phase timers of this row, keyed by phase name (`collect`, `update`, ...).
    pub fn phases(&self) -> [(&'static str, f64); 5] {
        [
            ("collect", self.time_collect_s),
            ("update", self.time_update_s),
            ("eval", self.time_eval_s),
            ("render", self.time_render_s),
            ("checkpoint", self.time_checkpoint_s),
        ]
    }

    /// The losses this row carries, by name (for progress lines and TensorBoard).
    pub fn losses(&self) -> Vec<(&'static str, f64)> {
        [
            ("critic_loss", self.critic_loss),
            ("actor_loss", self.actor_loss),
            ("alpha_loss", self.alpha_loss),
            ("alpha", self.alpha),
            ("entropy", self.entropy),
            ("q_mean", self.q_mean),
            ("policy_loss", self.policy_loss),
            ("value_loss", self.value_loss),
            ("approx_kl", self.approx_kl),
            ("clip_fraction", self.clip_fraction),
            ("bc_loss", self.bc_loss),
            ("update_fraction_used", self.update_fraction_used),
        ]
        .into_iter()
        .filter_map(|(k, v)| v.map(|v| (k, v)))
        .collect()
    }
}

/// What [`read_metrics`] found besides the rows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MetricsIssues {
    /// A last line cut short (a run killed mid-write): left out, with its line number.
    pub torn_last_line: Option<usize>,
}

pub fn metrics_path(run_dir: &Path) -> PathBuf {
    run_dir.join("metrics.jsonl")
}

/// Reads every row of a run's `metrics.jsonl`. A last line that is not complete JSON (a
/// kill mid-write) is reported in [`MetricsIssues`] and left out; any other bad line is an
/// error naming the file and line.
pub fn read_metrics(run_dir: &Path) -> Result<(Vec<MetricsRow>, MetricsIssues), RecordError> {
    let path = metrics_path(run_dir);
    let text = std::fs::read_to_string(&path).map_err(|source| RecordError::Read {
        path: path.display().to_string(),
        source,
    })?;
    parse_rows(&text, &path)
}

fn parse_rows(text: &str, path: &Path) -> Result<(Vec<MetricsRow>, MetricsIssues), RecordError> {
    let lines: Vec<&str> = text.lines().collect();
    let mut rows = Vec::new();
    let mut issues = MetricsIssues::default();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<MetricsRow>(line) {
            Ok(row) => rows.push(row),
            Err(e) => {
                let torn = i + 1 == lines.len() && !text.ends_with('\n') && e.is_eof();
                if torn {
                    issues.torn_last_line = Some(i + 1);
                    continue;
                }
                return Err(RecordError::Line {
                    path: path.display().to_string(),
                    line: i + 1,
                    message: e.to_string(),
                });
            }
        }
    }
    Ok((rows, issues))
}

/// Keeps the lines of a JSONL file whose `env_steps` is at most `env_steps` (a resumed run
/// logs the rest again from its checkpoint). A line without `env_steps` is an error.
pub fn retain_jsonl_until(path: &Path, env_steps: u64) -> Result<(), RecordError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(source) => {
            return Err(RecordError::Read {
                path: path.display().to_string(),
                source,
            })
        }
    };
    let mut kept = String::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        #[derive(Deserialize)]
        struct Steps {
            env_steps: u64,
        }
        match serde_json::from_str::<Steps>(line) {
            Ok(s) if s.env_steps <= env_steps => {
                kept.push_str(line);
                kept.push('\n');
            }
            Ok(_) => {}
            // A torn last line from the kill is dropped with the lines after the checkpoint.
            Err(e) if e.is_eof() && i + 1 == text.lines().count() => {}
            Err(e) => {
                return Err(RecordError::Line {
                    path: path.display().to_string(),
                    line: i + 1,
                    message: e.to_string(),
                })
            }
        }
    }
    crate::fsutil::atomic_write(path, kept.as_bytes()).map_err(|source| RecordError::Read {
        path: path.display().to_string(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_method_table_has_one_row_per_method_in_order_and_agrees_with_its_lists() {
        // Every variant (the match stops compiling when one is added) has its row, in order.
        let all = [
            Method::Sac,
            Method::Ppo,
            Method::Dagger,
            Method::Aac,
            Method::Drqv2,
        ];
        for m in all {
            match m {
                Method::Sac | Method::Ppo | Method::Dagger | Method::Aac | Method::Drqv2 => {}
            }
        }
        assert_eq!(METHODS.len(), all.len());
        for (i, (row, m)) in METHODS.iter().zip(all).enumerate() {
            assert_eq!(row.method, m, "row {i}");
            assert_eq!(m as usize, i);
            assert_eq!(Method::parse(row.name), Some(m));
            assert_eq!(row.checkpoint.method(), m, "{}", row.name);
            // The serialised name is the table's name.
            assert_eq!(serde_json::to_value(m).unwrap(), row.name);
        }
        let visual: Vec<Method> = Method::visual_rl().collect();
        assert_eq!(visual, [Method::Aac, Method::Drqv2]);
        let kinds: std::collections::BTreeSet<String> = METHODS
            .iter()
            .map(|r| format!("{:?}", r.checkpoint))
            .collect();
        assert_eq!(kinds.len(), METHODS.len(), "one checkpoint kind per method");
        assert_eq!(Method::parse("drq"), None);
    }

    fn row() -> MetricsRow {
        MetricsRow {
            task: "dmc/cartpole-swingup".into(),
            method: Some(Method::Sac),
            seed: 3,
            env_steps: 100,
            ..Default::default()
        }
    }

    #[test]
    fn a_row_round_trips_and_a_misspelt_or_missing_field_is_an_error_naming_the_line() {
        let text = serde_json::to_string(&row()).unwrap();
        let (rows, _) = parse_rows(&format!("{text}\n"), Path::new("m.jsonl")).unwrap();
        assert_eq!(rows, vec![row()]);
        let misspelt = text.replace("\"updates\"", "\"updatse\"");
        let err = parse_rows(&format!("{text}\n{misspelt}\n"), Path::new("m.jsonl"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("m.jsonl line 2") && err.contains("updatse"),
            "{err}"
        );
        let missing = text.replace("\"seed\":3,", "");
        let err = parse_rows(&format!("{missing}\n"), Path::new("m.jsonl"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 1") && err.contains("seed"), "{err}");
    }

    #[test]
    fn a_torn_last_line_is_reported_not_read() {
        let text = serde_json::to_string(&row()).unwrap();
        let torn = format!("{text}\n{}", &text[..text.len() / 2]);
        let (rows, issues) = parse_rows(&torn, Path::new("m.jsonl")).unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(issues.torn_last_line, Some(2));
    }
}
