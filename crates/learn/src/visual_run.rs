//! Bookkeeping shared by the visual trainers (DAgger, AAC): counters that a checkpoint
//! carries, the wall-clock across resumes, non-overlapping phase timers, training-episode
//! statistics, and the schedule of logs, evaluations and checkpoints.

use std::time::Instant;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use s2v_envs::BatchStep;

use crate::eval::EvalResult;
use crate::train::Timers;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Counters {
    /// Environment control steps (agent steps × action repeat), summed over envs.
    pub env_steps: u64,
    /// Agent decisions, summed over envs.
    pub agent_steps: u64,
    pub updates: u64,
    pub next_log_at: u64,
    pub next_eval_at: u64,
    pub next_ckpt_at: u64,
    pub train_episodes: u64,
    pub pending_returns: Vec<f64>,
    pub pending_lengths: Vec<f64>,
    pub pending_success: Vec<f64>,
    pub last_eval: Option<EvalResult>,
    pub timers: Timers,
}

impl Counters {
    pub fn new(log_every: u64, eval_every: u64, ckpt_every: u64) -> Self {
        let at = |every: u64| if every == 0 { u64::MAX } else { every };
        Self {
            next_log_at: log_every.max(1),
            next_eval_at: at(eval_every),
            next_ckpt_at: at(ckpt_every),
            ..Default::default()
        }
    }

    /// Accounts one vectorised step taken in `step_wall_s` seconds: its physics/render split
    /// and the training episodes it finished.
    pub fn record_collect(
        &mut self,
        batch: &BatchStep,
        step_wall_s: f64,
        act_wall_s: f64,
        num_envs: usize,
        action_repeat: usize,
    ) {
        let render_share = if batch.env_seconds > 0.0 {
            (batch.render_seconds / batch.env_seconds).clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.timers.render += step_wall_s * render_share;
        self.timers.collect += step_wall_s * (1.0 - render_share) + act_wall_s;
        self.agent_steps += num_envs as u64;
        self.env_steps += (num_envs * action_repeat) as u64;
        for e in &batch.episodes {
            self.train_episodes += 1;
            self.pending_returns.push(e.episode_return);
            self.pending_lengths.push(e.length as f64);
            self.pending_success.push(e.success as u8 as f64);
        }
    }

    /// The common part of a metrics line; drains the pending training-episode statistics.
    pub fn log_line(&mut self) -> Value {
        let t = &self.timers;
        let mut line = json!({
            "env_steps": self.env_steps,
            "agent_steps": self.agent_steps,
            "updates": self.updates,
            "wall_s": t.wall,
            "time_collect_s": t.collect,
            "time_update_s": t.update,
            "time_eval_s": t.eval,
            "time_render_s": t.render,
            "time_checkpoint_s": t.checkpoint,
            "train_episodes": self.train_episodes,
        });
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        if !self.pending_returns.is_empty() {
            line["train_return"] = json!(mean(&self.pending_returns));
            line["train_length"] = json!(mean(&self.pending_lengths));
            line["train_success"] = json!(mean(&self.pending_success));
        }
        self.pending_returns.clear();
        self.pending_lengths.clear();
        self.pending_success.clear();
        line
    }
}

/// Adds an evaluation's results to a metrics line (separate keys from training episodes).
pub fn add_eval(line: &mut Value, e: &EvalResult) {
    line["eval_return"] = json!(e.mean_return);
    line["eval_return_std"] = json!(e.std_return);
    line["eval_success"] = json!(e.success_rate);
    line["eval_success_any"] = json!(e.success_any_rate);
    line["eval_length"] = json!(e.mean_length);
    line["eval_episodes"] = json!(e.episodes);
}

/// Wall-clock that continues across resumes.
pub struct Clock {
    start: Instant,
    base: f64,
}

impl Clock {
    pub fn resume_from(base: f64) -> Self {
        Self {
            start: Instant::now(),
            base,
        }
    }
    pub fn now(&self) -> f64 {
        self.base + self.start.elapsed().as_secs_f64()
    }
}

/// Times `f` and adds its seconds to `slot`.
pub fn timed<T>(slot: &mut f64, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    *slot += t.elapsed().as_secs_f64();
    out
}

/// Moves a schedule point past `steps` in strides of `every` (at least 1).
pub fn advance(next_at: &mut u64, steps: u64, every: u64) {
    while *next_at <= steps {
        *next_at = next_at.saturating_add(every.max(1));
    }
}
