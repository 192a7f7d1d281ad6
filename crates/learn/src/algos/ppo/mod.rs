//! Proximal Policy Optimisation for state teachers: many parallel envs, GAE(λ), the clipped
//! surrogate, minibatch epochs. It follows the behaviour of CleanRL's
//! `ppo_continuous_action.py` and of ManiSkill3's PPO baseline built on it
//! (`examples/baselines/ppo/ppo.py`). Read top to bottom: hyperparameters, the pure maths
//! (GAE and the two losses), the running normalisers, the rollout, the agent (acting, the
//! update) and its named tensors.
//!
//! **Action bounds are handled by clipping** (CleanRL's choice, not SAC's tanh): the policy
//! is an unbounded Gaussian; the sample is clipped to `[action_low, action_high]` only when it
//! is sent to the env, while the rollout keeps the unclipped sample and its log-probability,
//! so the ratio in the surrogate compares densities of the same point. The deterministic
//! action (evaluation, DAgger labels) is the mean, clipped the same way.
//!
//! **Observation normalisation** (optional) keeps running mean/variance statistics of the raw
//! state; every forward pass of the policy — acting, the value of a final observation,
//! deterministic actions for evaluation or as a DAgger teacher — goes through
//! [`PpoAgent::normalize_obs`], and the statistics are part of [`PpoAgent::state_tensors`].
//!
//! **Where this differs from the references, on purpose**: linear layers start from the
//! project's PyTorch-default uniform initialisation ([`crate::nets`]) rather than orthogonal;
//! the policy's output layer is scaled by `network.actor_out_scale` (0.01, CleanRL's `std=0.01`
//! for that layer) so the initial mean is near zero. GAE is the standard recursion, not
//! ManiSkill3's `finite_horizon_gae` variant; whether a terminated episode bootstraps from its
//! final observation (ManiSkill3) or not (CleanRL) is [`BootstrapAtDone`]. Minibatch order comes from a ChaCha8 stream
//! derived from (seed, update count) so a resumed run shuffles exactly as an uninterrupted one.

use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::nets::MlpConfig;

mod agent;
mod maths;
mod normalize;
mod rollout;
mod teacher;

pub use agent::*;
pub use maths::*;
pub use normalize::*;
pub use rollout::*;
pub use teacher::*;

/// Normalised observations (and scaled rewards) are clipped to ±this, as SB3's
/// `VecNormalize` and gymnasium's normalisation wrappers in CleanRL.
pub const NORM_CLIP: f64 = 10.0;
/// Added to the variance before the square root.
pub const NORM_EPS: f64 = 1e-8;
/// Adam's epsilon in CleanRL's and ManiSkill3's PPO (PyTorch's default is 1e-8).
pub const ADAM_EPS: f64 = 1e-5;

// ---------------------------------------------------------------------------------------
// Hyperparameters
// ---------------------------------------------------------------------------------------

/// Every PPO hyperparameter. Presets per benchmark live in `s2v-exp` (`ppo_preset`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoParams {
    /// Parallel training envs.
    pub num_envs: usize,
    /// Steps per env in one rollout; a rollout is `num_envs * rollout_steps` transitions.
    pub rollout_steps: usize,
    pub gamma: f64,
    pub gae_lambda: f64,
    /// Surrogate clip range ε (the ratio is clipped to [1 − ε, 1 + ε]); also the value clip.
    pub clip_coef: f64,
    /// Clip the value update around the rollout's values (PPO paper's variant).
    pub clip_vloss: bool,
    pub ent_coef: f64,
    pub vf_coef: f64,
    /// Global L2 norm the gradient of all parameters is clipped to before each Adam step.
    pub max_grad_norm: f64,
    /// Passes over the rollout per update.
    pub update_epochs: usize,
    /// Minibatches per pass; must divide the rollout size.
    pub num_minibatches: usize,
    pub lr: f64,
    /// Decay the learning rate linearly to 0 ([`PpoAgent::anneal_lr`]) over
    /// `anneal_env_steps`.
    pub anneal_lr: bool,
    /// The decay's own horizon in env steps, so that a run's curve does not depend on its
    /// budget; absent = the run's `run.total_env_steps` (CleanRL's rule: then runs of
    /// different budgets differ from their first update, and extending one is refused).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anneal_env_steps: Option<u64>,
    /// Normalise advantages per minibatch (mean 0, std 1).
    pub norm_adv: bool,
    /// Running observation normalisation ([`RunningMeanStd`]).
    pub norm_obs: bool,
    /// Divide rewards by the running std of the discounted return ([`RewardScaler`]).
    pub norm_reward: bool,
    /// Stop the epochs of an update early once the approximate KL of the last minibatch
    /// of an epoch exceeds this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_kl: Option<f64>,
    /// Which ended episodes bootstrap from V(final observation) ([`BootstrapAtDone`]).
    #[serde(default)]
    pub bootstrap_at_done: BootstrapAtDone,
    pub network: PpoNetwork,
}

/// Which ended episodes are bootstrapped from the value of their final observation.
///
/// Tasks that end an episode on success (ManiSkill) and pay a dense reward every step make
/// the choice matter: without a bootstrap a success is worth its one last reward, while a
/// state just short of it keeps paying nearly as much every step, so with `truncated` the
/// policy is taught to hover next to success rather than reach it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BootstrapAtDone {
    /// Only time-limit truncations; a terminated episode is worth nothing after its last
    /// reward (CleanRL's and the textbook choice).
    #[default]
    Truncated,
    /// Every ended episode, terminated ones too: ManiSkill3's PPO baseline
    /// (`examples/baselines/ppo/ppo.py` sets `final_values` from `final_observation` at every
    /// done and never multiplies the bootstrap by `1 − terminated`).
    Always,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoNetwork {
    /// The policy mean's MLP (state → action mean).
    pub actor: MlpConfig,
    /// The value MLP (state → V).
    pub critic: MlpConfig,
    /// Initial value of the state-independent log-std (every action dim).
    pub init_log_std: f64,
    /// The policy's last linear layer is multiplied by this at init (small: mean ≈ 0).
    pub actor_out_scale: f64,
}

impl PpoParams {
    /// Transitions per rollout.
    pub fn batch_size(&self) -> usize {
        self.num_envs * self.rollout_steps
    }
    pub fn minibatch_size(&self) -> usize {
        self.batch_size() / self.num_minibatches.max(1)
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::Invalid(m));
        let finite_pos = |x: f64| x.is_finite() && x > 0.0;
        if self.num_envs == 0 {
            return bad("ppo.num_envs must be at least 1".into());
        }
        if self.rollout_steps == 0 {
            return bad("ppo.rollout_steps must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad(format!("ppo.gamma must be in [0, 1], got {}", self.gamma));
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return bad(format!(
                "ppo.gae_lambda must be in [0, 1], got {}",
                self.gae_lambda
            ));
        }
        if !finite_pos(self.clip_coef) {
            return bad(format!(
                "ppo.clip_coef must be positive, got {}",
                self.clip_coef
            ));
        }
        if !(self.ent_coef.is_finite() && self.ent_coef >= 0.0) {
            return bad(format!(
                "ppo.ent_coef must be non-negative, got {}",
                self.ent_coef
            ));
        }
        if !finite_pos(self.vf_coef) {
            return bad(format!(
                "ppo.vf_coef must be positive, got {}",
                self.vf_coef
            ));
        }
        if !finite_pos(self.max_grad_norm) {
            return bad(format!(
                "ppo.max_grad_norm must be positive, got {}",
                self.max_grad_norm
            ));
        }
        if self.update_epochs == 0 {
            return bad("ppo.update_epochs must be at least 1".into());
        }
        if self.num_minibatches == 0 {
            return bad("ppo.num_minibatches must be at least 1".into());
        }
        if !self.batch_size().is_multiple_of(self.num_minibatches) {
            return bad(format!(
                "ppo.num_envs x ppo.rollout_steps (= {}) must be a multiple of \
                 ppo.num_minibatches ({})",
                self.batch_size(),
                self.num_minibatches
            ));
        }
        if self.norm_adv && self.minibatch_size() < 2 {
            return bad(format!(
                "ppo.norm_adv needs minibatches of at least 2 transitions, got {} \
                 ({} x {} / {})",
                self.minibatch_size(),
                self.num_envs,
                self.rollout_steps,
                self.num_minibatches
            ));
        }
        if !finite_pos(self.lr) {
            return bad(format!("ppo.lr must be positive, got {}", self.lr));
        }
        if let Some(kl) = self.target_kl {
            if !finite_pos(kl) {
                return bad(format!("ppo.target_kl must be positive when set, got {kl}"));
            }
        }
        if !self.network.init_log_std.is_finite() {
            return bad("ppo.network.init_log_std must be finite".into());
        }
        if !finite_pos(self.network.actor_out_scale) {
            return bad(format!(
                "ppo.network.actor_out_scale must be positive, got {}",
                self.network.actor_out_scale
            ));
        }
        Ok(())
    }
}
