//! Wrappers that change how an agent sees an environment, not what the task is.

use std::collections::VecDeque;

use crate::{Env, EnvError, PhysicsState, Pixels, TaskSpec, TimeStep};

/// Repeats each agent action `k` times, summing rewards and stopping early when the episode
/// ends. Pixels are rendered once, after the last inner step.
pub struct ActionRepeat<E: Env> {
    inner: E,
    k: usize,
    spec: TaskSpec,
}

impl<E: Env> ActionRepeat<E> {
    pub fn new(inner: E, k: usize) -> Result<Self, EnvError> {
        if k == 0 {
            return Err(EnvError::BadOption {
                task: inner.spec().id.clone(),
                reason: "action repeat must be at least 1".into(),
            });
        }
        let mut spec = inner.spec().clone();
        spec.episode_len = spec.episode_len.div_ceil(k);
        spec.control_timestep *= k as f64;
        spec.substeps *= k;
        Ok(Self { inner, k, spec })
    }
    pub fn inner(&self) -> &E {
        &self.inner
    }
}

impl<E: Env> Env for ActionRepeat<E> {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        self.inner.reset(seed)
    }
    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        let mut total = 0.0;
        let mut ts = TimeStep::default();
        for _ in 0..self.k {
            ts = self.inner.step_state_only(action)?;
            total += ts.reward;
            if ts.done() {
                break;
            }
        }
        ts.reward = total;
        Ok(ts)
    }
    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        self.inner.render()
    }
    fn physics_state(&self) -> PhysicsState {
        self.inner.physics_state()
    }
    fn task_state(&self) -> serde_json::Value {
        self.inner.task_state()
    }
    fn physics(&self) -> Option<&s2v_sim::Data> {
        self.inner.physics()
    }
}

/// Stacks the last `k` pixel observations along channels (oldest first). At reset the first
/// frame fills the whole stack, as in DrQ.
pub struct FrameStack<E: Env> {
    inner: E,
    k: usize,
    frames: VecDeque<Pixels>,
}

impl<E: Env> FrameStack<E> {
    pub fn new(inner: E, k: usize) -> Result<Self, EnvError> {
        if k == 0 {
            return Err(EnvError::BadOption {
                task: inner.spec().id.clone(),
                reason: "frame stack must be at least 1".into(),
            });
        }
        Ok(Self {
            inner,
            k,
            frames: VecDeque::with_capacity(k),
        })
    }

    fn stacked(&self) -> Option<Pixels> {
        let first = self.frames.front()?;
        let mut out = Pixels {
            width: first.width,
            height: first.height,
            rgb: Vec::with_capacity(first.rgb.len() * self.k),
            depth_m: Vec::with_capacity(first.depth_m.len() * self.k),
        };
        for f in &self.frames {
            out.rgb.extend_from_slice(&f.rgb);
            out.depth_m.extend_from_slice(&f.depth_m);
        }
        Some(out)
    }
}

impl<E: Env> Env for FrameStack<E> {
    fn spec(&self) -> &TaskSpec {
        self.inner.spec()
    }
    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        let mut ts = self.inner.reset(seed)?;
        self.frames.clear();
        if let Some(p) = ts.obs.pixels.take() {
            for _ in 0..self.k {
                self.frames.push_back(p.clone());
            }
        }
        ts.obs.pixels = self.stacked();
        Ok(ts)
    }
    fn step(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        let mut ts = self.inner.step(action)?;
        if let Some(p) = ts.obs.pixels.take() {
            if self.frames.len() == self.k {
                self.frames.pop_front();
            }
            self.frames.push_back(p);
        }
        ts.obs.pixels = self.stacked();
        Ok(ts)
    }
    /// A stack must see every agent step's frame, so this renders too.
    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        self.step(action)
    }
    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        Ok(self.stacked())
    }
    fn physics_state(&self) -> PhysicsState {
        self.inner.physics_state()
    }
    fn task_state(&self) -> serde_json::Value {
        self.inner.task_state()
    }
    fn physics(&self) -> Option<&s2v_sim::Data> {
        self.inner.physics()
    }
}

/// Cuts episodes after `max_steps` steps of the wrapped env (marked `truncated`, so learners
/// bootstrap), when the env's own limit is longer: a training option, e.g. ManiSkill3's
/// 50-step PickCube episodes on a port whose ManiSkill2 episodes last 200 steps.
pub struct TimeLimit<E: Env> {
    inner: E,
    max_steps: usize,
    steps: usize,
    spec: TaskSpec,
}

impl<E: Env> TimeLimit<E> {
    pub fn new(inner: E, max_steps: usize) -> Result<Self, EnvError> {
        let mut spec = inner.spec().clone();
        if max_steps == 0 || max_steps > spec.episode_len {
            return Err(EnvError::BadOption {
                task: spec.id.clone(),
                reason: format!(
                    "time limit {max_steps} must be between 1 and the task's episode length {}",
                    spec.episode_len
                ),
            });
        }
        spec.episode_len = max_steps;
        Ok(Self {
            inner,
            max_steps,
            steps: 0,
            spec,
        })
    }
    fn count(&mut self, mut ts: TimeStep) -> TimeStep {
        self.steps += 1;
        if self.steps >= self.max_steps && !ts.terminated {
            ts.truncated = true;
        }
        ts
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        self.steps = 0;
        self.inner.reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        let ts = self.inner.step(action)?;
        Ok(self.count(ts))
    }
    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        let ts = self.inner.step_state_only(action)?;
        Ok(self.count(ts))
    }
    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        self.inner.render()
    }
    fn physics_state(&self) -> PhysicsState {
        self.inner.physics_state()
    }
    fn task_state(&self) -> serde_json::Value {
        self.inner.task_state()
    }
    fn physics(&self) -> Option<&s2v_sim::Data> {
        self.inner.physics()
    }
}
