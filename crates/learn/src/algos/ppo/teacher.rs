//! Stage 1 by PPO: the state teacher over many parallel envs, as an [`Algorithm`] of the shared
//! run loop. The maths is [`crate::algos::ppo`]; this file is the collection rule: act on every env,
//! record the transitions into a rollout, and after `ppo.rollout_steps` vectorised steps run
//! the minibatch epochs on it (learning rate annealed over the run's env-step budget when
//! `ppo.anneal_lr`).
//!
//! A checkpoint must fall between rollouts (the rollout itself is not saved), so
//! `run.checkpoint_every` must be a multiple of one rollout's env steps
//! (`num_envs × rollout_steps × action_repeat`); the config says so when it is not. A run
//! stopped by a signal mid-rollout resumes with a fresh rollout.

use anyhow::Result;
use serde::{Deserialize, Serialize};
use tch::Tensor;

use std::sync::Arc;

use s2v_envs::{ActionRepeat, BatchStep, Env, EnvError, EnvFactory, TimeLimit};
use s2v_envs::{ControlMode, RewardMode, TaskOptions};

use crate::algos::ppo::{PpoAct, PpoAgent, PpoParams, RolloutBuilder};
use crate::algos::sac::AgentShape;
use crate::checkpoint::{CheckpointKind, Loaded, PolicySpec};
use crate::config::{ConfigError, EvalConfig, RunConfig};
use crate::record::{Method, MetricsRow};
use crate::run_loop::{
    AlgoState, Algorithm, BuildCtx, RunOptions, RunSummary, StepCtx, TrainConfig,
};
use crate::toml_config::TomlConfig;

/// The state envs PPO trains and evaluates on. The three options beyond action repeat change
/// how the teacher *learns* (reward scale, episode cut), never what a student sees: a
/// teacher trained on them labels the registry's default env. `None`: the task's own.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoEnvConfig {
    /// Agent action repeat (1 = the suite's own control step).
    pub action_repeat: usize,
    /// ManiSkill only: the arm's control mode. A teacher for DAgger must keep the task's
    /// default, which the students' envs use.
    #[serde(default)]
    pub control_mode: Option<ControlMode>,
    /// ManiSkill only: `dense`, `normalized_dense` (dense / the task's constant) or `sparse`.
    #[serde(default)]
    pub reward_mode: Option<RewardMode>,
    /// Episodes cut (truncated) after this many control steps, shorter than the task's own.
    #[serde(default)]
    pub time_limit: Option<usize>,
    /// pick-cube only: goals up to this many metres above the resting cube (the port's
    /// default 0.5 m is ManiSkill2's; ManiSkill3's PickCube-v1 uses 0.3 m). A DAgger student
    /// of such a teacher sees the default goals unless its env is given the same range.
    #[serde(default)]
    pub goal_max_height: Option<f64>,
    /// pick-cube only: the dense reward counts a grasp only when each finger pushes with at
    /// least this many newtons (ManiSkill3's `is_grasping`, 0.5 N; the port's default is
    /// ManiSkill2's touch). Rewards only: success, and so a DAgger student's task, is the same.
    #[serde(default)]
    pub grasp_min_force: Option<f64>,
}

impl PpoEnvConfig {
    /// Builds env `index`'s factory for `task` with these options.
    pub fn factory(&self, task: &str) -> EnvFactory {
        let (task, env) = (task.to_string(), self.clone());
        Arc::new(move |_| env.build(&task))
    }

    fn build(&self, task: &str) -> Result<Box<dyn Env>, EnvError> {
        let options = TaskOptions {
            control: self.control_mode,
            reward_mode: self.reward_mode,
            goal_max_height: self.goal_max_height,
            grasp_min_force: self.grasp_min_force,
        };
        let mut base: Box<dyn Env> = if !options.is_empty() {
            s2v_envs::make_with_task_options(task, None, &options)?
        } else {
            s2v_envs::make(task)?
        };
        if let Some(limit) = self.time_limit {
            base = Box::new(TimeLimit::new(base, limit)?);
        }
        if self.action_repeat > 1 {
            base = Box::new(ActionRepeat::new(base, self.action_repeat)?);
        }
        Ok(base)
    }
}

/// Every hyperparameter of a PPO teacher run (the env count is `ppo.num_envs`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    pub task: String,
    pub run: RunConfig,
    pub env: PpoEnvConfig,
    pub ppo: PpoParams,
    pub eval: EvalConfig,
}

impl PpoConfig {
    /// The env steps over which `ppo.anneal_lr` decays the learning rate to 0.
    pub fn anneal_horizon(&self) -> u64 {
        self.ppo
            .anneal_env_steps
            .unwrap_or(self.run.total_env_steps)
    }

    /// Env steps in one rollout.
    pub fn rollout_env_steps(&self) -> u64 {
        (self.ppo.num_envs * self.ppo.rollout_steps * self.env.action_repeat) as u64
    }
}

impl TomlConfig for PpoConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.run.validate()?;
        self.eval.validate()?;
        self.ppo.validate()?;
        match (self.ppo.anneal_lr, self.ppo.anneal_env_steps) {
            (false, Some(h)) => {
                return Err(ConfigError::Value {
                    key: "ppo.anneal_env_steps".into(),
                    message: format!(
                        "{h} is set but ppo.anneal_lr is false, so it would do nothing"
                    ),
                })
            }
            (true, Some(h)) if h < self.run.total_env_steps => {
                return Err(ConfigError::Value {
                    key: "ppo.anneal_env_steps".into(),
                    message: format!(
                        "{h} is below run.total_env_steps = {}: the learning rate would be 0 \
                         for the last {} env steps",
                        self.run.total_env_steps,
                        self.run.total_env_steps - h
                    ),
                })
            }
            _ => {}
        }
        let maniskill = s2v_envs::takes_task_options(&self.task);
        for (key, set) in [
            ("env.control_mode", self.env.control_mode.is_some()),
            ("env.reward_mode", self.env.reward_mode.is_some()),
            ("env.goal_max_height", self.env.goal_max_height.is_some()),
            ("env.grasp_min_force", self.env.grasp_min_force.is_some()),
        ] {
            if set && !maniskill {
                return Err(ConfigError::Invalid(format!(
                    "{key} is a ManiSkill option; task {} is not a ManiSkill task",
                    self.task
                )));
            }
        }
        for (name, value) in [
            ("goal_max_height", self.env.goal_max_height),
            ("grasp_min_force", self.env.grasp_min_force),
        ] {
            if let Some(v) = value {
                s2v_envs::check_task_option(&self.task, name, v)
                    .map_err(|reason| ConfigError::Invalid(format!("env.{reason}")))?;
            }
        }
        if self.env.time_limit == Some(0) {
            return Err(ConfigError::Invalid(
                "env.time_limit must be at least 1 control step".into(),
            ));
        }
        if self.env.action_repeat == 0 {
            return Err(ConfigError::Invalid(
                "env.action_repeat must be at least 1".into(),
            ));
        }
        let rollout = self.rollout_env_steps();
        if !self.run.checkpoint_every.is_multiple_of(rollout) {
            return Err(ConfigError::Invalid(format!(
                "run.checkpoint_every = {} is not a multiple of one rollout ({} env steps = \
                 ppo.num_envs {} x ppo.rollout_steps {} x env.action_repeat {}); a checkpoint \
                 must fall between rollouts",
                self.run.checkpoint_every,
                rollout,
                self.ppo.num_envs,
                self.ppo.rollout_steps,
                self.env.action_repeat
            )));
        }
        Ok(())
    }
}

impl TrainConfig for PpoConfig {
    const METHOD: Method = Method::Ppo;
    crate::config_accessors!();
    fn check_budget_extension(&self, total_env_steps: u64) -> Result<(), String> {
        if self.ppo.anneal_lr
            && self.ppo.anneal_env_steps.is_none()
            && total_env_steps != self.run.total_env_steps
        {
            return Err(format!(
                "ppo.anneal_lr decays this run's learning rate over its budget \
                 (run.total_env_steps = {}), so a new budget of {total_env_steps} would raise the \
                 learning rate again mid-run; a PPO run that may be extended needs \
                 ppo.anneal_env_steps (the decay's own horizon) set when it starts, or \
                 ppo.anneal_lr = false",
                self.run.total_env_steps
            ));
        }
        Ok(())
    }
    fn num_envs(&self) -> usize {
        self.ppo.num_envs
    }
    fn action_repeat(&self) -> usize {
        self.env.action_repeat
    }
    fn factory(&self) -> EnvFactory {
        self.env.factory(&self.task)
    }
}

/// The losses of the last update, for metrics rows (and checkpoints).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Losses {
    policy_loss: f64,
    value_loss: f64,
    entropy: f64,
    approx_kl: f64,
    clip_fraction: f64,
}

/// The PPO teacher: agent, the rollout being collected, the last losses.
pub struct PpoTeacher {
    pub agent: PpoAgent,
    cfg: PpoConfig,
    rollout: RolloutBuilder,
    pending: Option<PpoAct>,
    /// The states the next action is taken on (they close a finished rollout).
    next_states: Vec<f32>,
    last: Losses,
}

impl PpoTeacher {
    fn states(&self, flat: &[f32]) -> Tensor {
        let d = self.agent.obs_dim() as i64;
        Tensor::from_slice(flat).reshape([flat.len() as i64 / d, d])
    }
}

impl Algorithm for PpoTeacher {
    type Config = PpoConfig;
    const KIND: CheckpointKind = CheckpointKind::PpoTeacher;

    fn build(cfg: &PpoConfig, ctx: &BuildCtx) -> Result<Self> {
        let shape = AgentShape {
            obs_dim: ctx.spec.state_dim,
            action_low: ctx.spec.action_low.clone(),
            action_high: ctx.spec.action_high.clone(),
        };
        Ok(Self {
            agent: PpoAgent::new(&shape, &cfg.ppo, cfg.run.seed, ctx.device),
            cfg: cfg.clone(),
            rollout: RolloutBuilder::default(),
            pending: None,
            next_states: Vec::new(),
            last: Losses::default(),
        })
    }

    fn act(&mut self, obs: &BatchStep, _: &StepCtx) -> Result<Vec<f64>> {
        let act = self.agent.act(&self.states(&obs.states));
        let actions = act.env_action.clone();
        self.pending = Some(act);
        Ok(actions)
    }

    fn observe(
        &mut self,
        _obs: &BatchStep,
        _a: &[f64],
        next: &BatchStep,
        _: &StepCtx,
    ) -> Result<()> {
        let act = self.pending.take().expect("act before observe");
        self.agent.record(&mut self.rollout, &act, next);
        self.next_states.clone_from(&next.states);
        Ok(())
    }

    fn update(&mut self, ctx: &StepCtx) -> Result<u64> {
        if self.rollout.len() < self.cfg.ppo.rollout_steps {
            return Ok(0);
        }
        let rollout = std::mem::take(&mut self.rollout);
        let rollout = self.agent.finish(rollout, &self.states(&self.next_states));
        let fraction = ctx.env_steps as f64 / self.cfg.anneal_horizon().max(1) as f64;
        self.agent.anneal_lr(fraction);
        let s = self.agent.update(&rollout);
        for (name, v) in [("policy loss", s.policy_loss), ("value loss", s.value_loss)] {
            anyhow::ensure!(
                v.is_finite(),
                "PPO {name} is {v} at env step {}",
                ctx.env_steps
            );
        }
        self.last = Losses {
            policy_loss: s.policy_loss,
            value_loss: s.value_loss,
            entropy: s.entropy,
            approx_kl: s.approx_kl,
            clip_fraction: s.clip_fraction,
        };
        Ok(s.minibatches as u64)
    }

    fn eval_action(&self, obs: &BatchStep) -> Tensor {
        self.agent.deterministic(&self.states(&obs.states))
    }

    fn fill_row(&mut self, row: &mut MetricsRow) {
        // No losses before the first update: absent, not zeros that never happened.
        if self.agent.updates == 0 {
            return;
        }
        let l = &self.last;
        row.policy_loss = Some(l.policy_loss);
        row.value_loss = Some(l.value_loss);
        row.entropy = Some(l.entropy);
        row.approx_kl = Some(l.approx_kl);
        row.clip_fraction = Some(l.clip_fraction);
    }

    fn policy_spec(&self) -> PolicySpec {
        PolicySpec::StatePpo {
            params: serde_json::to_value(&self.cfg.ppo).expect("serialisable"),
        }
    }

    fn save(&self, _save_replay: bool) -> AlgoState {
        AlgoState {
            tensors: self.agent.state_tensors(),
            replay: None,
            state: serde_json::to_value(self.last).expect("serialisable"),
        }
    }

    fn restore(&mut self, loaded: &Loaded, state: &serde_json::Value) -> Result<()> {
        self.agent
            .load_state(&|n, s| loaded.get(n, s))
            .map_err(|r| loaded.corrupt(r))?;
        self.last = serde_json::from_value(state.clone())?;
        Ok(())
    }
}

/// Trains a state PPO teacher: `run_loop::run::<PpoTeacher>`.
pub fn train_ppo(opts: RunOptions<PpoConfig>) -> Result<RunSummary> {
    Ok(crate::run_loop::run::<PpoTeacher>(opts)?.0)
}
