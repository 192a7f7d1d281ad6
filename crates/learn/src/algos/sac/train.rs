//! Stage 1: the state SAC teacher, as an [`Algorithm`] of the shared run loop — its collection
//! rule and its update schedule; the maths is [`crate::algos::sac`].
//!
//! Collection and update schedule: the shared off-policy one ([`crate::schedule`]): uniform
//! random actions for the first `sac.learning_starts` env steps, then the stochastic policy;
//! a burst of `round(training_freq × utd)` updates for every `sac.training_freq` boundary
//! crossed, once `learning_starts` env steps and a batch are collected. The replay (and the sampling RNG's position) is saved with every checkpoint
//! when `run.save_buffer` (the default), so a resumed run reproduces the uninterrupted one.

use std::sync::Arc;

use anyhow::Result;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::Tensor;

use s2v_envs::{BatchStep, EnvFactory, EnvOptions};

use super::config::SacConfig;
use crate::algos::sac::{AgentShape, SacAgent, UpdateStats};
use crate::checkpoint::{CheckpointKind, Loaded, PolicySpec};
use crate::data::replay::ReplayBuffer;
use crate::record::{Method, MetricsRow, RunMeta};
use crate::run_loop::{
    AlgoState, Algorithm, BuildCtx, RngPosition, RunOptions, RunSummary, StepCtx, TrainConfig,
};
use crate::schedule::{warmup_actions, OffPolicySchedule};

/// The registry's task with the configured action repeat, state only.
pub fn registry_factory(task: &str, action_repeat: usize) -> EnvFactory {
    let task = task.to_string();
    Arc::new(move |_| {
        s2v_envs::make_with(
            &task,
            &EnvOptions {
                pixels: None,
                action_repeat,
                frame_stack: 1,
            },
        )
    })
}

impl TrainConfig for SacConfig {
    const METHOD: Method = Method::Sac;
    crate::config_accessors!();
    fn num_envs(&self) -> usize {
        self.env.num_envs
    }
    fn action_repeat(&self) -> usize {
        self.env.action_repeat
    }
    fn factory(&self) -> EnvFactory {
        registry_factory(&self.task, self.env.action_repeat)
    }
}

/// The state SAC teacher.
pub struct SacTeacher {
    pub agent: SacAgent,
    cfg: SacConfig,
    buffer: ReplayBuffer,
    rng: ChaCha8Rng,
    state_dim: usize,
    action_low: Vec<f64>,
    action_high: Vec<f64>,
    schedule: OffPolicySchedule,
    pub last: UpdateStats,
}

/// SAC's counters in a checkpoint.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SacState {
    next_burst_at: u64,
    bursts: u64,
    /// The sampling RNG's position.
    rng: RngPosition,
    last: UpdateStats,
}

impl Algorithm for SacTeacher {
    type Config = SacConfig;
    const KIND: CheckpointKind = CheckpointKind::SacTeacher;

    fn build(cfg: &SacConfig, ctx: &BuildCtx) -> Result<Self> {
        let spec = ctx.spec;
        let shape = AgentShape {
            obs_dim: spec.state_dim,
            action_low: spec.action_low.clone(),
            action_high: spec.action_high.clone(),
        };
        Ok(Self {
            agent: SacAgent::new(&shape, cfg, ctx.device),
            buffer: ReplayBuffer::new(cfg.sac.buffer_size, spec.state_dim, spec.action_dim)?,
            rng: ChaCha8Rng::seed_from_u64(cfg.run.seed),
            state_dim: spec.state_dim,
            action_low: spec.action_low.clone(),
            action_high: spec.action_high.clone(),
            schedule: OffPolicySchedule::new(cfg.sac.training_freq),
            last: UpdateStats::default(),
            cfg: cfg.clone(),
        })
    }

    fn act(&mut self, obs: &BatchStep, ctx: &StepCtx) -> Result<Vec<f64>> {
        let n = obs.states.len() / self.state_dim;
        if ctx.env_steps < self.cfg.sac.learning_starts {
            return Ok(warmup_actions(
                &mut self.rng,
                n,
                &self.action_low,
                &self.action_high,
            ));
        }
        let s = Tensor::from_slice(&obs.states).reshape([n as i64, self.state_dim as i64]);
        let a: Vec<f32> = Vec::try_from(
            self.agent
                .act(&s, false)
                .to_device(tch::Device::Cpu)
                .flatten(0, -1),
        )?;
        Ok(a.into_iter().map(f64::from).collect())
    }

    fn observe(
        &mut self,
        obs: &BatchStep,
        actions: &[f64],
        next: &BatchStep,
        _: &StepCtx,
    ) -> Result<()> {
        let (sd, ad) = (self.state_dim, self.action_low.len());
        let n = obs.states.len() / sd;
        let actions: Vec<f32> = actions.iter().map(|&a| a as f32).collect();
        for i in 0..n {
            let final_row: Vec<f32>;
            let next_state = match &next.final_obs[i] {
                Some(o) => {
                    final_row = o.state.iter().map(|&x| x as f32).collect();
                    &final_row[..]
                }
                None => &next.states[i * sd..(i + 1) * sd],
            };
            self.buffer.push(
                &obs.states[i * sd..(i + 1) * sd],
                &actions[i * ad..(i + 1) * ad],
                next.rewards[i] as f32,
                next_state,
                next.terminated[i],
                next.truncated[i],
            );
        }
        Ok(())
    }

    fn update(&mut self, ctx: &StepCtx) -> Result<u64> {
        let s = &self.cfg.sac;
        let bursts = self.schedule.bursts_due(
            ctx.env_steps,
            s.training_freq,
            s.learning_starts,
            self.buffer.len() >= s.batch_size,
        );
        let updates = bursts * s.updates_per_burst();
        for _ in 0..updates {
            let batch = self.buffer.sample(s.batch_size, &mut self.rng, ctx.device);
            self.last = self.agent.update(&batch.as_sac(), &self.last);
        }
        Ok(updates)
    }

    fn eval_action(&self, obs: &BatchStep) -> Tensor {
        let n = (obs.states.len() / self.state_dim) as i64;
        let s = Tensor::from_slice(&obs.states).reshape([n, self.state_dim as i64]);
        self.agent.act(&s, true)
    }

    fn fill_row(&mut self, row: &mut MetricsRow) {
        // No losses before the first update: absent, not zeros that never happened.
        if self.agent.updates > 0 {
            self.last.fill_row(row);
        }
    }

    fn policy_spec(&self) -> PolicySpec {
        PolicySpec::StateSac {
            network: self.cfg.network.clone(),
        }
    }

    fn save(&self, save_replay: bool) -> AlgoState {
        AlgoState {
            tensors: self.agent.state_tensors(),
            replay: save_replay.then(|| self.buffer.to_tensors()),
            state: serde_json::to_value(SacState {
                next_burst_at: self.schedule.next_burst_at,
                bursts: self.schedule.bursts,
                rng: RngPosition::of(&self.rng),
                last: self.last,
            })
            .expect("serialisable"),
        }
    }

    fn restore(&mut self, loaded: &Loaded, state: &serde_json::Value) -> Result<()> {
        self.agent
            .load_state(&|n, s| loaded.get(n, s))
            .map_err(|r| loaded.corrupt(r))?;
        if let Some(tensors) = loaded.replay_tensors()? {
            self.buffer
                .load_tensors(&tensors)
                .map_err(|r| loaded.corrupt(r))?;
        }
        let s: SacState = serde_json::from_value(state.clone())?;
        self.schedule = OffPolicySchedule {
            next_burst_at: s.next_burst_at,
            bursts: s.bursts,
        };
        s.rng.restore(&mut self.rng)?;
        self.last = s.last;
        Ok(())
    }

    fn describe(&self, meta: &mut RunMeta) {
        meta.replay_bytes = self.buffer.bytes() as u64;
    }
}

/// Trains a state SAC teacher: `run_loop::run::<SacTeacher>`.
pub fn train(opts: RunOptions<SacConfig>) -> Result<RunSummary> {
    Ok(crate::run_loop::run::<SacTeacher>(opts)?.0)
}
