//! The parts of a run's config that every method shares: the run ([`RunConfig`]: seed,
//! budget, device, logging), the environments ([`EnvConfig`] for state learners,
//! [`VisualEnvConfig`] / [`PixelEnvConfig`] for pixel learners), the evaluation
//! ([`EvalConfig`]) and the one error type ([`ConfigError`]). Each method's own config (in its
//! folder under `algos/`) embeds these; presets per benchmark live in `s2v-exp`, and a file
//! (`--config`) and `--set key=value` overrides are applied on top. Validation is one path:
//! [`crate::toml_config::TomlConfig::check`].

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use s2v_envs::{ControlMode, EnvFactory, EnvOptions, PixelConfig, TaskOptions, TaskSpec};
use s2v_sim::VisualPreset;

use crate::data::image_replay::FrameShape;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("reading config {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("config {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("--set {assignment}: {message}")]
    Override { assignment: String, message: String },
    #[error("config key {key}: {message}")]
    Value { key: String, message: String },
    #[error("invalid config: {0}")]
    Invalid(String),
    /// Config layers that disagree (a file's or a `--set`'s task or seed against the flags).
    #[error("{0}")]
    Layer(String),
    /// A `--set task=...` naming a task that does not exist.
    #[error("--set {assignment}")]
    SetTask {
        assignment: String,
        #[source]
        source: s2v_envs::EnvError,
    },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    pub seed: u64,
    /// Environment control steps (agent steps × action repeat) summed over all training
    /// envs; every schedule (learning starts, bursts, logs, evals) counts these.
    pub total_env_steps: u64,
    /// Also stop (with a final evaluation and checkpoint, as at `total_env_steps`) once the
    /// run's wall-clock reaches this many seconds; 0 = no limit. For budgets set in time
    /// (a wall-clock-matched comparison, or what a machine allows); a run stopped by it is
    /// complete but, unlike a step budget, not reproducible in length.
    #[serde(default)]
    pub max_wall_s: f64,
    /// `cpu`, `cuda`, `cuda:N` (an error when CUDA is not usable) or `auto` (CUDA when usable,
    /// else the CPU, said in the log and `meta.json`).
    pub device: String,
    /// libtorch intra-op threads; 0 = all cores.
    pub threads: usize,
    /// Threads stepping the training envs; 0 = one per core not used by torch (at least 1).
    pub env_threads: usize,
    /// Metrics line every this many env steps (plus one at every evaluation).
    pub log_every: u64,
    /// Checkpoint every this many env steps (and at the end); 0 = only at the end.
    /// Training envs are rebuilt after each checkpoint (see `train`), so a multiple of
    /// `num_envs * episode_len` cuts no episode short.
    pub checkpoint_every: u64,
    /// Save the replay buffer with each checkpoint so `--resume` continues exactly.
    pub save_buffer: bool,
    /// Progress bar on the terminal.
    pub progress: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Parallel training environments.
    pub num_envs: usize,
    /// Agent action repeat (1 = the suite's own control step).
    pub action_repeat: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// Evaluate every this many env steps (and at the end); 0 = only at the end.
    pub every: u64,
    pub episodes: usize,
    /// Eval envs are seeded from `run.seed + seed_offset`, apart from the training envs.
    pub seed_offset: u64,
    /// Evaluations inside the last [`FINAL_EVAL_WINDOW`] of the env-step budget, the final
    /// one included (at `total × (1 − window × k / final_points)`, k < final_points), so the
    /// asymptote (the mean of the evaluations in that window, the paper's rule) averages
    /// several. 0 or 1: the final evaluation only. A run stopped by its wall-clock limit gets
    /// the points it reached before it stopped (its last step is not known in advance).
    #[serde(default)]
    pub final_points: usize,
    /// Evaluate a snapshot of the policy on a thread of its own while training goes on (the
    /// second core's work): the same episodes and results, and the training rows unchanged;
    /// each evaluation row is written once its evaluation ends. Off by default: with one core
    /// per run it only adds contention. Phases then overlap, so `time_eval_s` (the eval
    /// thread's own time) is not part of the wall-clock.
    #[serde(default)]
    pub background: bool,
}

/// The share of the env-step budget the asymptote averages over (the paper's last 3%).
pub const FINAL_EVAL_WINDOW: f64 = 0.03;

impl RunConfig {
    /// The generic run defaults (the released Adroit code's); presets refine them.
    pub fn defaults() -> Self {
        Self {
            seed: 0,
            total_env_steps: 1_000_000,
            max_wall_s: 0.0,
            device: "cpu".into(),
            threads: 0,
            env_threads: 0,
            log_every: 5_000,
            checkpoint_every: 100_000,
            save_buffer: true,
            progress: true,
        }
    }

    /// Whether the run has used its budget: all its env steps, or its wall-clock limit.
    pub fn budget_spent(&self, env_steps: u64, wall_s: f64) -> bool {
        env_steps >= self.total_env_steps || (self.max_wall_s > 0.0 && wall_s >= self.max_wall_s)
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.total_env_steps == 0 {
            return Err(ConfigError::Invalid(
                "run.total_env_steps must be at least 1 (a run of 0 env steps does nothing)".into(),
            ));
        }
        if !self.max_wall_s.is_finite() || self.max_wall_s < 0.0 {
            return Err(ConfigError::Invalid(
                "run.max_wall_s must be a non-negative number of seconds (0 = no limit)".into(),
            ));
        }
        crate::runtime::parse_device(&self.device).map_err(ConfigError::Invalid)?;
        Ok(())
    }
}

impl EvalConfig {
    /// Generic defaults: 10 episodes every 20k env steps, on seeds 1e6 apart from training's.
    pub fn defaults() -> Self {
        Self {
            every: 20_000,
            episodes: 10,
            seed_offset: 1_000_000,
            final_points: 0,
            background: false,
        }
    }

    /// The env steps of the evaluations [`EvalConfig::final_points`] adds before the final
    /// one, earliest first (none where they would round onto the budget's end or below 1).
    pub fn final_points_before(&self, total_env_steps: u64) -> Vec<u64> {
        let n = self.final_points as u64;
        let mut points: Vec<u64> = (1..n)
            .rev()
            .map(|k| {
                let back = FINAL_EVAL_WINDOW * total_env_steps as f64 * k as f64 / n as f64;
                total_env_steps.saturating_sub(back.round() as u64)
            })
            .filter(|&at| at >= 1 && at < total_env_steps)
            .collect();
        points.dedup();
        points
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.episodes == 0 {
            return Err(ConfigError::Invalid(
                "eval.episodes must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// Whether a loop step from `before` to `now` env steps passed one of `points` (the run loop
/// computes [`EvalConfig::final_points_before`] once per run and asks this every step).
pub fn passes_any(points: &[u64], before: u64, now: u64) -> bool {
    points.iter().any(|&at| before < at && at <= now)
}

/// The images a visual learner sees. Defaults come from the task's image spec.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PixelEnvConfig {
    pub width: usize,
    pub height: usize,
    /// Camera names; empty = the task's defaults.
    #[serde(default)]
    pub cameras: Vec<String>,
    pub depth: bool,
    pub frame_stack: usize,
    pub action_repeat: usize,
    pub preset: VisualPreset,
    /// ManiSkill only: the arm's control mode; `None`: the task's default. A scripted DAgger
    /// teacher needs `pd_ee_delta_pose`, the mode its scripts act in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_mode: Option<ControlMode>,
}

impl PixelEnvConfig {
    /// The paper's setting for the task (its default image, stack and action repeat).
    pub fn for_task(spec: &TaskSpec) -> Self {
        let img = &spec.default_image;
        Self {
            width: img.width,
            height: img.height,
            cameras: img.cameras.clone(),
            depth: img.depth,
            frame_stack: img.frame_stack.max(1),
            action_repeat: img.action_repeat.max(1),
            preset: VisualPreset::Fast,
            control_mode: None,
        }
    }

    pub fn env_options(&self) -> EnvOptions {
        EnvOptions {
            pixels: Some(PixelConfig {
                width: self.width,
                height: self.height,
                cameras: self.cameras.clone(),
                depth: self.depth,
                preset: self.preset,
            }),
            action_repeat: self.action_repeat,
            frame_stack: self.frame_stack,
        }
    }

    /// Builds pixel environments of `task`.
    pub fn factory(&self, task: &str) -> EnvFactory {
        let (task, options, control) = (task.to_string(), self.env_options(), self.control_mode);
        Arc::new(move |_| match control {
            None => s2v_envs::make_with(&task, &options),
            Some(mode) => {
                let base = s2v_envs::make_with_task_options(
                    &task,
                    options.pixels.clone(),
                    &TaskOptions {
                        control: Some(mode),
                        ..TaskOptions::default()
                    },
                )?;
                s2v_envs::wrap(base, &options)
            }
        })
    }

    /// Cameras actually used (the task's defaults when none are configured).
    pub fn camera_count(&self, spec: &TaskSpec) -> usize {
        if self.cameras.is_empty() {
            spec.default_image.cameras.len().max(1)
        } else {
            self.cameras.len()
        }
    }

    /// One unstacked frame as the replay stores it.
    pub fn frame_shape(&self, spec: &TaskSpec) -> FrameShape {
        let cams = self.camera_count(spec);
        FrameShape {
            rgb_channels: 3 * cams,
            depth_channels: if self.depth { cams } else { 0 },
            height: self.height,
            width: self.width,
        }
    }

    /// `(C, H, W)` of the network input (all stacked RGB channels, then depth).
    pub fn input_shape(&self, spec: &TaskSpec) -> (usize, usize, usize) {
        let f = self.frame_shape(spec);
        (
            (f.rgb_channels + f.depth_channels) * self.frame_stack,
            self.height,
            self.width,
        )
    }
}

/// The training environments of a visual learner (DAgger student or AAC).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisualEnvConfig {
    pub num_envs: usize,
    pub pixels: PixelEnvConfig,
}

impl VisualEnvConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.num_envs == 0 || self.pixels.frame_stack == 0 || self.pixels.action_repeat == 0 {
            return Err(ConfigError::Invalid(
                "env.num_envs, env.pixels.frame_stack and env.pixels.action_repeat must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn final_points_fall_inside_the_asymptotic_window() {
        let mut e = EvalConfig::defaults();
        assert!(e.final_points_before(24_000).is_empty(), "off by default");
        e.final_points = 3;
        // 98% and 99% of the budget, then the final evaluation at 100%.
        assert_eq!(e.final_points_before(24_000), [23_520, 23_760]);
        assert_eq!(e.final_points_before(1_000_000), [980_000, 990_000]);
        // A loop step of 16 env steps from 23 504 to 23 520 passes the first; the next does not.
        let points = e.final_points_before(24_000);
        assert!(passes_any(&points, 23_504, 23_520));
        assert!(!passes_any(&points, 23_520, 23_536));
        // A step that jumps over both points still evaluates once (the caller evaluates once).
        assert!(passes_any(&points, 23_000, 23_900));
        // Budgets too small for distinct points: none before the final one.
        assert!(e.final_points_before(10).is_empty());
        e.final_points = 1;
        assert!(e.final_points_before(24_000).is_empty());
    }
}
