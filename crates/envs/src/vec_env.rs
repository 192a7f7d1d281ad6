//! N environments stepped on a pool of threads, with independent seeds and auto-reset.
//!
//! Environments are built *on* their worker thread (renderers are bound to threads) and never
//! move. Env `i` runs episode `e` with seed [`episode_seed`]`(base_seed, i, e)`, so results do
//! not depend on the number of threads: a `VecEnv` equals N sequential environments.

use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

use crate::pixels::render_seconds_on_this_thread;
use crate::{episode_seed, Env, EnvError, Observation, Pixels, TaskSpec, TimeStep};

/// Builds environment `i` of a vectorised set.
pub type EnvFactory = Arc<dyn Fn(usize) -> Result<Box<dyn Env>, EnvError> + Send + Sync>;

/// One finished episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeStats {
    pub env_index: usize,
    pub episode_return: f64,
    pub length: usize,
    /// `success` at the final step (false for tasks without success).
    pub success: bool,
    /// `success` at any step of the episode.
    pub success_any: bool,
}

/// The result of a vectorised reset or step, laid out for learning.
#[derive(Clone, Debug, Default)]
pub struct BatchStep {
    /// `[num_envs, state_dim]`, f32: the observation to act on next (after auto-reset).
    pub states: Vec<f32>,
    /// Per env, when pixels are enabled.
    pub pixels: Option<Vec<Pixels>>,
    pub rewards: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    pub success: Vec<Option<bool>>,
    /// For envs whose episode ended at this step: the episode's last observation (needed to
    /// bootstrap truncated episodes), before the auto-reset replaced it.
    pub final_obs: Vec<Option<Observation>>,
    /// Episodes that ended at this step.
    pub episodes: Vec<EpisodeStats>,
    /// Seconds spent inside the environments (summed over envs, so with several threads it
    /// can exceed the wall-clock), and the part of it spent rendering. Trainers use the ratio
    /// to split their collection time into physics and rendering.
    pub env_seconds: f64,
    pub render_seconds: f64,
}

struct Slot {
    env: Box<dyn Env>,
    index: usize,
    base_seed: u64,
    episode: u64,
    ret: f64,
    len: usize,
    success_any: bool,
}

struct SlotStep {
    ts: TimeStep,
    final_obs: Option<Observation>,
    stats: Option<EpisodeStats>,
    env_seconds: f64,
    render_seconds: f64,
}

impl Slot {
    fn reset(&mut self) -> Result<TimeStep, EnvError> {
        let seed = episode_seed(self.base_seed, self.index, self.episode);
        self.ret = 0.0;
        self.len = 0;
        self.success_any = false;
        self.env.reset(seed)
    }

    fn step(&mut self, action: &[f64]) -> Result<SlotStep, EnvError> {
        let (start, render0) = (Instant::now(), render_seconds_on_this_thread());
        let mut out = self.step_untimed(action)?;
        out.env_seconds = start.elapsed().as_secs_f64();
        out.render_seconds = render_seconds_on_this_thread() - render0;
        Ok(out)
    }

    fn step_untimed(&mut self, action: &[f64]) -> Result<SlotStep, EnvError> {
        let mut ts = self.env.step(action)?;
        self.ret += ts.reward;
        self.len += 1;
        self.success_any |= ts.success == Some(true);
        if !ts.done() {
            return Ok(SlotStep {
                ts,
                final_obs: None,
                stats: None,
                env_seconds: 0.0,
                render_seconds: 0.0,
            });
        }
        let stats = EpisodeStats {
            env_index: self.index,
            episode_return: self.ret,
            length: self.len,
            success: ts.success == Some(true),
            success_any: self.success_any,
        };
        self.episode += 1;
        let next = self.reset()?;
        let final_obs = std::mem::replace(&mut ts.obs, next.obs);
        Ok(SlotStep {
            ts,
            final_obs: Some(final_obs),
            stats: Some(stats),
            env_seconds: 0.0,
            render_seconds: 0.0,
        })
    }
}

enum Command {
    Reset,
    Step(Vec<f64>),
}

type Reply = Result<Vec<SlotStep>, EnvError>;

struct Worker {
    commands: Sender<Command>,
    replies: Receiver<Reply>,
    env_count: usize,
    handle: Option<JoinHandle<()>>,
}

enum Backend {
    Inline(Vec<Slot>),
    Threads(Vec<Worker>),
}

/// A batch of environments of one task.
pub struct VecEnv {
    backend: Backend,
    spec: TaskSpec,
    num_envs: usize,
}

impl VecEnv {
    /// Builds `num_envs` environments on `num_threads` threads (1 = on the caller's thread).
    pub fn new(
        factory: EnvFactory,
        num_envs: usize,
        num_threads: usize,
        base_seed: u64,
    ) -> Result<Self, EnvError> {
        assert!(num_envs > 0, "a VecEnv needs at least one environment");
        let threads = num_threads.clamp(1, num_envs);
        let make_slot = move |index: usize, factory: &EnvFactory| -> Result<Slot, EnvError> {
            Ok(Slot {
                env: factory(index)?,
                index,
                base_seed,
                episode: 0,
                ret: 0.0,
                len: 0,
                success_any: false,
            })
        };
        if threads == 1 {
            let slots = (0..num_envs)
                .map(|i| make_slot(i, &factory))
                .collect::<Result<Vec<_>, _>>()?;
            let spec = slots[0].env.spec().clone();
            return Ok(Self {
                backend: Backend::Inline(slots),
                spec,
                num_envs,
            });
        }
        // Contiguous blocks of envs per thread.
        let mut workers = Vec::with_capacity(threads);
        let (spec_tx, spec_rx) = channel::<Result<TaskSpec, EnvError>>();
        let mut start = 0;
        for t in 0..threads {
            let count = num_envs / threads + usize::from(t < num_envs % threads);
            let indices: Vec<usize> = (start..start + count).collect();
            start += count;
            let (cmd_tx, cmd_rx) = channel::<Command>();
            let (rep_tx, rep_rx) = channel::<Reply>();
            let factory = factory.clone();
            let spec_tx = spec_tx.clone();
            let handle = std::thread::Builder::new()
                .name(format!("s2v-env-{t}"))
                .spawn(move || {
                    let built: Result<Vec<Slot>, EnvError> =
                        indices.iter().map(|&i| make_slot(i, &factory)).collect();
                    let mut slots = match built {
                        Ok(slots) => {
                            let _ = spec_tx.send(Ok(slots[0].env.spec().clone()));
                            slots
                        }
                        Err(e) => {
                            let _ = spec_tx.send(Err(e));
                            return;
                        }
                    };
                    drop(spec_tx);
                    while let Ok(cmd) = cmd_rx.recv() {
                        let reply = run_command(&mut slots, cmd);
                        if rep_tx.send(reply).is_err() {
                            break;
                        }
                    }
                })
                .map_err(|_| EnvError::WorkerDied(t))?;
            workers.push(Worker {
                commands: cmd_tx,
                replies: rep_rx,
                env_count: count,
                handle: Some(handle),
            });
        }
        drop(spec_tx);
        let mut spec = None;
        for _ in 0..threads {
            let s = spec_rx.recv().map_err(|_| EnvError::WorkerDied(0))??;
            spec.get_or_insert(s);
        }
        Ok(Self {
            backend: Backend::Threads(workers),
            spec: spec.unwrap(),
            num_envs,
        })
    }

    pub fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Resets every environment (episode counters continue; seeds stay unique).
    pub fn reset(&mut self) -> Result<BatchStep, EnvError> {
        let steps = match &mut self.backend {
            Backend::Inline(slots) => run_command(slots, Command::Reset)?,
            Backend::Threads(workers) => {
                for w in workers.iter() {
                    w.commands
                        .send(Command::Reset)
                        .map_err(|_| EnvError::WorkerDied(0))?;
                }
                collect(workers)?
            }
        };
        Ok(self.assemble(steps))
    }

    /// Steps every environment with its row of `actions` (`[num_envs, action_dim]`).
    pub fn step(&mut self, actions: &[f64]) -> Result<BatchStep, EnvError> {
        let dim = self.spec.action_dim;
        if actions.len() != self.num_envs * dim {
            return Err(EnvError::InvalidAction {
                task: self.spec.id.clone(),
                reason: format!(
                    "batch of {} numbers for {} envs x {} action dims",
                    actions.len(),
                    self.num_envs,
                    dim
                ),
            });
        }
        let steps = match &mut self.backend {
            Backend::Inline(slots) => run_command(slots, Command::Step(actions.to_vec()))?,
            Backend::Threads(workers) => {
                let mut offset = 0;
                for w in workers.iter() {
                    let chunk = actions[offset * dim..(offset + w.env_count) * dim].to_vec();
                    offset += w.env_count;
                    w.commands
                        .send(Command::Step(chunk))
                        .map_err(|_| EnvError::WorkerDied(0))?;
                }
                collect(workers)?
            }
        };
        Ok(self.assemble(steps))
    }

    fn assemble(&self, steps: Vec<SlotStep>) -> BatchStep {
        let n = steps.len();
        let mut batch = BatchStep {
            states: Vec::with_capacity(n * self.spec.state_dim),
            pixels: None,
            rewards: Vec::with_capacity(n),
            terminated: Vec::with_capacity(n),
            truncated: Vec::with_capacity(n),
            success: Vec::with_capacity(n),
            final_obs: Vec::with_capacity(n),
            episodes: Vec::new(),
            env_seconds: 0.0,
            render_seconds: 0.0,
        };
        let mut pixels = Vec::new();
        for s in steps {
            batch
                .states
                .extend(s.ts.obs.state.iter().map(|&x| x as f32));
            if let Some(p) = s.ts.obs.pixels {
                pixels.push(p);
            }
            batch.rewards.push(s.ts.reward);
            batch.terminated.push(s.ts.terminated);
            batch.truncated.push(s.ts.truncated);
            batch.success.push(s.ts.success);
            batch.final_obs.push(s.final_obs);
            batch.episodes.extend(s.stats);
            batch.env_seconds += s.env_seconds;
            batch.render_seconds += s.render_seconds;
        }
        if pixels.len() == n {
            batch.pixels = Some(pixels);
        }
        batch
    }
}

fn run_command(slots: &mut [Slot], cmd: Command) -> Reply {
    match cmd {
        Command::Reset => slots
            .iter_mut()
            .map(|s| {
                let (start, render0) = (Instant::now(), render_seconds_on_this_thread());
                let ts = s.reset()?;
                Ok(SlotStep {
                    ts,
                    final_obs: None,
                    stats: None,
                    env_seconds: start.elapsed().as_secs_f64(),
                    render_seconds: render_seconds_on_this_thread() - render0,
                })
            })
            .collect(),
        Command::Step(actions) => {
            let dim = actions.len() / slots.len().max(1);
            slots
                .iter_mut()
                .zip(actions.chunks_exact(dim.max(1)))
                .map(|(s, a)| s.step(a))
                .collect()
        }
    }
}

fn collect(workers: &mut [Worker]) -> Result<Vec<SlotStep>, EnvError> {
    let mut out = Vec::new();
    let mut first_error = None;
    for (t, w) in workers.iter().enumerate() {
        match w.replies.recv() {
            Ok(Ok(steps)) => out.extend(steps),
            Ok(Err(e)) => {
                first_error.get_or_insert(e);
            }
            Err(_) => {
                first_error.get_or_insert(EnvError::WorkerDied(t));
            }
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

impl Drop for VecEnv {
    fn drop(&mut self) {
        if let Backend::Threads(workers) = &mut self.backend {
            for w in workers.iter_mut() {
                // Closing the command channel ends the worker's loop.
                let (dead_tx, _) = channel();
                drop(std::mem::replace(&mut w.commands, dead_tx));
                if let Some(h) = w.handle.take() {
                    let _ = h.join();
                }
            }
        }
    }
}
