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

use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use s2v_envs::BatchStep;

use crate::adam::{Adam, TensorLookup};
use crate::config::ConfigError;
use crate::nets::{gaussian_log_prob, init_rng, Mlp, MlpConfig, Params};
use crate::sac::AgentShape;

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

// ---------------------------------------------------------------------------------------
// The maths, as pure functions on tensors
// ---------------------------------------------------------------------------------------

/// Generalised advantage estimation over a `[T, N]` rollout (T steps of N envs).
///
/// `next_values[t]` is V of the observation that followed step t: the next step's value
/// inside an episode, and V(final observation) where step t ended the episode (a truncated
/// step bootstraps from it). `terminated[t]` (0/1) removes the bootstrap: the episode truly
/// ended. `dones[t]` (0/1) = terminated or truncated: the advantage recursion is cut there,
/// so no advantage leaks across an episode boundary (the next row is a new episode).
///
/// ```text
/// δ_t = r_t + γ (1 − terminated_t) next_values_t − values_t
/// A_t = δ_t + γ λ (1 − done_t) A_{t+1},   A_T = 0
/// returns_t = A_t + values_t
/// ```
pub fn gae(
    rewards: &Tensor,
    values: &Tensor,
    next_values: &Tensor,
    terminated: &Tensor,
    dones: &Tensor,
    gamma: f64,
    lambda: f64,
) -> (Tensor, Tensor) {
    tch::no_grad(|| {
        let steps = rewards.size()[0];
        let deltas: Tensor = rewards + (1.0 - terminated) * next_values * gamma - values;
        let continues: Tensor = (1.0 - dones) * (gamma * lambda);
        let mut rows: Vec<Tensor> = Vec::with_capacity(steps as usize);
        let mut next_adv = deltas.get(0).zeros_like();
        for t in (0..steps).rev() {
            let adv = deltas.get(t) + continues.get(t) * &next_adv;
            rows.push(adv.shallow_clone());
            next_adv = adv;
        }
        rows.reverse();
        let advantages = Tensor::stack(&rows, 0);
        let returns = &advantages + values;
        (advantages, returns)
    })
}

/// The clipped surrogate (to minimise): mean over the batch of
/// `max(−A r, −A clip(r, 1 − ε, 1 + ε))` with `r = exp(new_logp − old_logp)`.
pub fn clipped_policy_loss(
    new_logp: &Tensor,
    old_logp: &Tensor,
    advantages: &Tensor,
    clip: f64,
) -> Tensor {
    let ratio = (new_logp - old_logp).exp();
    let unclipped = -advantages * &ratio;
    let clipped = -advantages * ratio.clamp(1.0 - clip, 1.0 + clip);
    unclipped.maximum(&clipped).mean(Kind::Float)
}

/// The value loss `0.5 · mean((V − R)²)`; with `clip_vloss`, the pessimistic maximum of that
/// and the loss of `V_old + clip(V − V_old, −ε, ε)` (the PPO paper's clipped variant).
pub fn value_loss(
    new_v: &Tensor,
    old_v: &Tensor,
    returns: &Tensor,
    clip: f64,
    clip_vloss: bool,
) -> Tensor {
    let unclipped = (new_v - returns).square();
    if !clip_vloss {
        return unclipped.mean(Kind::Float) * 0.5;
    }
    let v_clipped = old_v + (new_v - old_v).clamp(-clip, clip);
    let clipped = (v_clipped - returns).square();
    unclipped.maximum(&clipped).mean(Kind::Float) * 0.5
}

/// Scales every gradient so that their global L2 norm is at most `max_norm`
/// (PyTorch's `clip_grad_norm_`, epsilon 1e-6); returns the norm before clipping.
/// The project's [`Adam`] does not clip, so this runs between `backward` and `step`.
pub fn clip_grad_norm(params: &[Tensor], max_norm: f64) -> f64 {
    tch::no_grad(|| {
        let grads: Vec<Tensor> = params
            .iter()
            .map(|p| p.grad())
            .filter(|g| g.defined())
            .collect();
        if grads.is_empty() {
            return 0.0;
        }
        let squares: Vec<Tensor> = grads
            .iter()
            .map(|g| g.square().sum(Kind::Float).reshape([1]))
            .collect();
        let total = Tensor::cat(&squares, 0).sum(Kind::Float).sqrt();
        let norm = total.double_value(&[]);
        let coef = max_norm / (norm + 1e-6);
        if coef < 1.0 {
            for g in &grads {
                let _ = g.shallow_clone().g_mul_scalar_(coef);
            }
        }
        norm
    })
}

/// `1 − Var(returns − values) / Var(returns)`: how much of the return the critic explains
/// (NaN when the returns do not vary, as CleanRL reports).
pub fn explained_variance(values: &Tensor, returns: &Tensor) -> f64 {
    let var_y = returns.var(false).double_value(&[]);
    if var_y == 0.0 {
        return f64::NAN;
    }
    1.0 - (returns - values).var(false).double_value(&[]) / var_y
}

// ---------------------------------------------------------------------------------------
// Running normalisers
// ---------------------------------------------------------------------------------------

/// Running mean and (population) variance per dimension, merged batch by batch with the
/// parallel form of Welford's update (Chan et al.), in f64. Starts as SB3's `RunningMeanStd`:
/// mean 0, var 1, count 1e-4 (so the first batch dominates at once).
#[derive(Clone, Debug, PartialEq)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Adds a batch given as rows of `dim` numbers.
    pub fn update(&mut self, rows: &[f64]) {
        let d = self.dim();
        if d == 0 || rows.is_empty() {
            return;
        }
        assert!(
            rows.len().is_multiple_of(d),
            "{} numbers are not rows of {d}",
            rows.len()
        );
        let n = rows.len() / d;
        let mut mean = vec![0.0; d];
        for row in rows.chunks_exact(d) {
            for (m, x) in mean.iter_mut().zip(row) {
                *m += x;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0.0; d];
        for row in rows.chunks_exact(d) {
            for ((v, x), m) in var.iter_mut().zip(row).zip(&mean) {
                *v += (x - m) * (x - m);
            }
        }
        var.iter_mut().for_each(|v| *v /= n as f64);
        self.merge(&mean, &var, n as f64);
    }

    /// Merges the moments of a batch of `count` samples.
    pub fn merge(&mut self, batch_mean: &[f64], batch_var: &[f64], count: f64) {
        let total = self.count + count;
        for i in 0..self.dim() {
            let delta = batch_mean[i] - self.mean[i];
            let m2 = self.var[i] * self.count
                + batch_var[i] * count
                + delta * delta * self.count * count / total;
            self.mean[i] += delta * count / total;
            self.var[i] = m2 / total;
        }
        self.count = total;
    }

    /// `clip((x − mean) / sqrt(var + 1e-8), ±clip)` computed in f64, returned as f32 on the
    /// input's device.
    pub fn normalize(&self, x: &Tensor, clip: f64) -> Tensor {
        let mean = Tensor::from_slice(&self.mean).to_device(x.device());
        let std = (Tensor::from_slice(&self.var) + NORM_EPS)
            .sqrt()
            .to_device(x.device());
        ((x.to_kind(Kind::Double) - mean) / std)
            .clamp(-clip, clip)
            .to_kind(Kind::Float)
    }

    /// `{prefix}.mean`, `{prefix}.var` (`[dim]`) and `{prefix}.count` (`[1]`), all f64, so a
    /// restore is exact.
    pub fn state(&self, prefix: &str) -> Vec<(String, Tensor)> {
        vec![
            (format!("{prefix}.mean"), Tensor::from_slice(&self.mean)),
            (format!("{prefix}.var"), Tensor::from_slice(&self.var)),
            (format!("{prefix}.count"), Tensor::from_slice(&[self.count])),
        ]
    }

    pub fn load_state(&mut self, prefix: &str, get: &TensorLookup) -> Result<(), String> {
        let d = self.dim() as i64;
        let read = |name: &str, len: i64| -> Result<Vec<f64>, String> {
            let t = get(&format!("{prefix}.{name}"), &[len])?;
            if t.kind() != Kind::Double {
                return Err(format!(
                    "{prefix}.{name} must be f64 (an exact copy), found {:?}",
                    t.kind()
                ));
            }
            Vec::<f64>::try_from(t.to_device(Device::Cpu).flatten(0, -1))
                .map_err(|e| format!("{prefix}.{name}: {e}"))
        };
        let mean = read("mean", d)?;
        let var = read("var", d)?;
        let count = read("count", 1)?[0];
        if var.iter().any(|v| !v.is_finite() || *v < 0.0) || !(count.is_finite() && count > 0.0) {
            return Err(format!("{prefix}: variance or count out of range"));
        }
        self.mean = mean;
        self.var = var;
        self.count = count;
        Ok(())
    }
}

/// Reward scaling as gymnasium's `NormalizeReward` (used by CleanRL for MuJoCo): each env
/// keeps its discounted return `R ← γ R + r`, a [`RunningMeanStd`] tracks R's variance, and
/// rewards are divided by its std (then clipped to ±[`NORM_CLIP`]); R restarts at 0 after an
/// episode ends. The mean is not subtracted (that would change the optimal policy).
#[derive(Clone, Debug, PartialEq)]
pub struct RewardScaler {
    pub rms: RunningMeanStd,
    pub returns: Vec<f64>,
    pub gamma: f64,
}

impl RewardScaler {
    pub fn new(num_envs: usize, gamma: f64) -> Self {
        Self {
            rms: RunningMeanStd::new(1),
            returns: vec![0.0; num_envs],
            gamma,
        }
    }

    /// Updates the statistics with this step's rewards and returns them scaled.
    pub fn scale(&mut self, rewards: &[f64], dones: &[bool]) -> Vec<f64> {
        assert_eq!(
            (rewards.len(), dones.len()),
            (self.returns.len(), self.returns.len()),
            "reward scaling was built for {} envs",
            self.returns.len()
        );
        for (ret, r) in self.returns.iter_mut().zip(rewards) {
            *ret = *ret * self.gamma + r;
        }
        self.rms.update(&self.returns);
        let std = (self.rms.var[0] + NORM_EPS).sqrt();
        let out = rewards
            .iter()
            .map(|r| (r / std).clamp(-NORM_CLIP, NORM_CLIP))
            .collect();
        for (ret, &done) in self.returns.iter_mut().zip(dones) {
            if done {
                *ret = 0.0;
            }
        }
        out
    }

    pub fn state(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = self.rms.state(prefix);
        out.push((
            format!("{prefix}.returns"),
            Tensor::from_slice(&self.returns),
        ));
        out
    }

    pub fn load_state(&mut self, prefix: &str, get: &TensorLookup) -> Result<(), String> {
        self.rms.load_state(prefix, get)?;
        let t = get(&format!("{prefix}.returns"), &[self.returns.len() as i64])?;
        if t.kind() != Kind::Double {
            return Err(format!("{prefix}.returns must be f64"));
        }
        self.returns = Vec::<f64>::try_from(t.to_device(Device::Cpu).flatten(0, -1))
            .map_err(|e| format!("{prefix}.returns: {e}"))?;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Rollout storage
// ---------------------------------------------------------------------------------------

/// What one policy step produced for N envs.
pub struct PpoAct {
    /// `[N, obs_dim]`: the observations as the policy saw them (normalised when
    /// `norm_obs`), which the update trains on.
    pub obs: Tensor,
    /// `[N, action_dim]`: the unclipped Gaussian sample (its log-prob is `log_prob`).
    pub action: Tensor,
    /// `[N * action_dim]`: `action` clipped to the bounds, for `VecEnv::step`.
    pub env_action: Vec<f64>,
    /// `[N]`: log π(action | obs), summed over action dims.
    pub log_prob: Tensor,
    /// `[N]`: V(obs).
    pub value: Tensor,
}

/// T × N transitions and the values that close them, ready for [`PpoAgent::update`].
/// All on the agent's device; flags are 0/1 floats.
pub struct Rollout {
    /// `[T, N, obs_dim]`
    pub obs: Tensor,
    /// `[T, N, action_dim]`, unclipped samples.
    pub actions: Tensor,
    /// `[T, N]` each from here on.
    pub log_probs: Tensor,
    pub values: Tensor,
    /// Rewards as learned from (after reward scaling, when on).
    pub rewards: Tensor,
    pub terminated: Tensor,
    pub truncated: Tensor,
    /// V(final observation) where step t ended an episode that bootstraps
    /// ([`BootstrapAtDone`]); 0 elsewhere.
    pub final_values: Tensor,
    /// `[N]`: V of the observation after the last step (to bootstrap unfinished episodes).
    pub last_values: Tensor,
}

impl Rollout {
    pub fn steps(&self) -> i64 {
        self.rewards.size()[0]
    }
    pub fn num_envs(&self) -> i64 {
        self.rewards.size()[1]
    }

    /// `terminated | truncated`.
    pub fn dones(&self) -> Tensor {
        (&self.terminated + &self.truncated).clamp(0.0, 1.0)
    }

    /// V of the observation that followed each step: the next row's value, `last_values`
    /// after the last row, and `final_values` where the episode ended at that step.
    pub fn next_values(&self) -> Tensor {
        let t = self.steps();
        let shifted = Tensor::cat(
            &[
                self.values.narrow(0, 1, t - 1),
                self.last_values.unsqueeze(0),
            ],
            0,
        );
        let done = self.dones().gt(0.5);
        shifted.where_self(&done.logical_not(), &self.final_values)
    }

    /// Advantages and returns of this rollout ([`gae`]). With [`BootstrapAtDone::Always`] no
    /// step counts as terminated, so every ended episode bootstraps from `final_values`.
    pub fn advantages(
        &self,
        gamma: f64,
        lambda: f64,
        bootstrap: BootstrapAtDone,
    ) -> (Tensor, Tensor) {
        let terminated = match bootstrap {
            BootstrapAtDone::Truncated => self.terminated.shallow_clone(),
            BootstrapAtDone::Always => self.terminated.zeros_like(),
        };
        gae(
            &self.rewards,
            &self.values,
            &self.next_values(),
            &terminated,
            &self.dones(),
            gamma,
            lambda,
        )
    }
}

/// Collects a rollout step by step ([`PpoAgent::record`] pushes, [`PpoAgent::finish`] ends).
#[derive(Default)]
pub struct RolloutBuilder {
    obs: Vec<Tensor>,
    actions: Vec<Tensor>,
    log_probs: Vec<Tensor>,
    values: Vec<Tensor>,
    rewards: Vec<Tensor>,
    terminated: Vec<Tensor>,
    truncated: Vec<Tensor>,
    final_values: Vec<Tensor>,
}

impl RolloutBuilder {
    pub fn len(&self) -> usize {
        self.rewards.len()
    }
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Appends one step of N envs. `rewards` are the ones to learn from (already scaled);
    /// `final_values` `[N]` holds V(final observation) for truncated envs, 0 elsewhere.
    pub fn push(
        &mut self,
        act: &PpoAct,
        rewards: &[f64],
        terminated: &[bool],
        truncated: &[bool],
        final_values: Tensor,
    ) {
        let device = act.value.device();
        let flags = |f: &[bool]| {
            let v: Vec<f32> = f.iter().map(|&b| f32::from(u8::from(b))).collect();
            Tensor::from_slice(&v).to_device(device)
        };
        let r: Vec<f32> = rewards.iter().map(|&x| x as f32).collect();
        self.obs.push(act.obs.shallow_clone());
        self.actions.push(act.action.shallow_clone());
        self.log_probs.push(act.log_prob.shallow_clone());
        self.values.push(act.value.shallow_clone());
        self.rewards.push(Tensor::from_slice(&r).to_device(device));
        self.terminated.push(flags(terminated));
        self.truncated.push(flags(truncated));
        self.final_values.push(final_values.to_device(device));
    }

    pub fn build(self, last_values: Tensor) -> Rollout {
        let s = |v: &[Tensor]| Tensor::stack(v, 0);
        Rollout {
            obs: s(&self.obs),
            actions: s(&self.actions),
            log_probs: s(&self.log_probs),
            values: s(&self.values),
            rewards: s(&self.rewards),
            terminated: s(&self.terminated),
            truncated: s(&self.truncated),
            final_values: s(&self.final_values),
            last_values,
        }
    }
}

// ---------------------------------------------------------------------------------------
// The agent
// ---------------------------------------------------------------------------------------

/// Means over the minibatches of one update (the KL entries are of the last minibatch, as
/// CleanRL logs them).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PpoStats {
    pub policy_loss: f64,
    pub value_loss: f64,
    /// Entropy of the policy (nats, summed over action dims).
    pub entropy: f64,
    pub approx_kl: f64,
    pub old_approx_kl: f64,
    /// Fraction of samples whose ratio left [1 − ε, 1 + ε].
    pub clip_fraction: f64,
    pub explained_variance: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    pub lr: f64,
    /// Epochs run (fewer than `update_epochs` when `target_kl` stopped the update).
    pub epochs: usize,
    pub minibatches: usize,
    /// Mean of exp(log-std) over action dims after the update.
    pub action_std: f64,
}

/// Gaussian policy with a state-independent log-std and a separate value network, one Adam
/// over both (as CleanRL), the normalisers, and the update counter.
pub struct PpoAgent {
    pub actor: Mlp,
    pub critic: Mlp,
    /// `[action_dim]`
    pub log_std: Tensor,
    /// Every trainable tensor by checkpoint name (`actor.*`, `critic.*`, `log_std`).
    pub params: Params,
    pub opt: Adam,
    pub obs_rms: Option<RunningMeanStd>,
    pub reward_scaler: Option<RewardScaler>,
    /// Updates done (also seeds each update's minibatch order).
    pub updates: u64,
    pub cfg: PpoParams,
    seed: u64,
    obs_dim: usize,
    low: Tensor,
    high: Tensor,
    pub device: Device,
}

impl PpoAgent {
    pub fn new(shape: &AgentShape, cfg: &PpoParams, seed: u64, device: Device) -> Self {
        let net = &cfg.network;
        let action_dim = shape.action_dim();
        let mut params = Params::default();
        let mut rng = init_rng(seed, "ppo-actor");
        let actor = Mlp::new(
            &mut params,
            "actor",
            shape.obs_dim,
            action_dim,
            &net.actor,
            &mut rng,
            device,
        );
        let out_layer = format!("actor.{}.", net.actor.hidden.len());
        tch::no_grad(|| {
            for (name, t) in params.named() {
                if name.starts_with(&out_layer) {
                    let _ = t.shallow_clone().g_mul_scalar_(net.actor_out_scale);
                }
            }
        });
        let mut rng = init_rng(seed, "ppo-critic");
        let critic = Mlp::new(
            &mut params,
            "critic",
            shape.obs_dim,
            1,
            &net.critic,
            &mut rng,
            device,
        );
        let log_std = params.push(
            "log_std".into(),
            Tensor::full([action_dim as i64], net.init_log_std, (Kind::Float, device))
                .set_requires_grad(true),
        );
        let mut opt = Adam::new(params.tensors(), cfg.lr);
        opt.eps = ADAM_EPS;
        let bound = |v: &[f64]| {
            let f: Vec<f32> = v.iter().map(|&x| x as f32).collect();
            Tensor::from_slice(&f).to_device(device)
        };
        Self {
            actor,
            critic,
            log_std,
            params,
            opt,
            obs_rms: cfg.norm_obs.then(|| RunningMeanStd::new(shape.obs_dim)),
            reward_scaler: cfg
                .norm_reward
                .then(|| RewardScaler::new(cfg.num_envs, cfg.gamma)),
            updates: 0,
            cfg: cfg.clone(),
            seed,
            obs_dim: shape.obs_dim,
            low: bound(&shape.action_low),
            high: bound(&shape.action_high),
            device,
        }
    }

    /// Raw states `[n, obs_dim]` (f32, any device) as the networks see them: normalised with
    /// the current statistics when `norm_obs` (never updating them), on the agent's device.
    pub fn normalize_obs(&self, raw: &Tensor) -> Tensor {
        let x = raw.to_device(self.device).to_kind(Kind::Float);
        match &self.obs_rms {
            Some(rms) => rms.normalize(&x, NORM_CLIP),
            None => x,
        }
    }

    fn clip_action(&self, a: &Tensor) -> Tensor {
        a.clamp_tensor(Some(&self.low), Some(&self.high))
    }

    /// Log-probability (summed over dims) of `actions` and the entropy, under the policy at
    /// normalised observations `obs`.
    pub fn log_prob_and_entropy(&self, obs: &Tensor, actions: &Tensor) -> (Tensor, Tensor) {
        let mean = self.actor.forward(obs);
        let noise = (actions - &mean) / self.log_std.exp();
        let log_prob = gaussian_log_prob(&noise, &self.log_std.expand_as(&mean));
        let per_dim = 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln();
        let entropy = (&self.log_std + per_dim).sum(Kind::Float);
        (log_prob, entropy.expand([mean.size()[0]], false))
    }

    /// V at normalised observations.
    pub fn value_normalized(&self, obs: &Tensor) -> Tensor {
        self.critic.forward(obs).squeeze_dim(-1)
    }

    /// V of raw states `[n, obs_dim]` (statistics not updated): for final observations and
    /// the rollout's last values.
    pub fn value(&self, raw: &Tensor) -> Tensor {
        tch::no_grad(|| self.value_normalized(&self.normalize_obs(raw)))
    }

    /// One training step's actions for raw states `[N, obs_dim]`: updates the observation
    /// statistics with these states (when `norm_obs`), then samples from the policy.
    pub fn act(&mut self, raw: &Tensor) -> PpoAct {
        if let Some(rms) = &mut self.obs_rms {
            let rows = Vec::<f64>::try_from(
                raw.to_device(Device::Cpu)
                    .to_kind(Kind::Double)
                    .flatten(0, -1),
            )
            .expect("states are a numeric tensor");
            rms.update(&rows);
        }
        tch::no_grad(|| {
            let obs = self.normalize_obs(raw);
            let mean = self.actor.forward(&obs);
            let std = self.log_std.exp();
            let noise = mean.randn_like();
            let action = &mean + &noise * &std;
            let log_prob = gaussian_log_prob(&noise, &self.log_std.expand_as(&mean));
            let value = self.value_normalized(&obs);
            let env_action = Vec::<f64>::try_from(
                self.clip_action(&action)
                    .to_device(Device::Cpu)
                    .to_kind(Kind::Double)
                    .flatten(0, -1),
            )
            .expect("actions are a numeric tensor");
            PpoAct {
                obs,
                action,
                env_action,
                log_prob,
                value,
            }
        })
    }

    /// The evaluation / teacher action for raw states: the mean, clipped to the bounds
    /// (normalisation applied, statistics not updated). `[n, action_dim]` on the agent's
    /// device.
    pub fn deterministic(&self, raw: &Tensor) -> Tensor {
        tch::no_grad(|| self.clip_action(&self.actor.forward(&self.normalize_obs(raw))))
    }

    /// Rewards as learned from: scaled by the running return std when `norm_reward` (which
    /// updates that statistic), unchanged otherwise.
    pub fn scale_rewards(&mut self, rewards: &[f64], dones: &[bool]) -> Vec<f64> {
        match &mut self.reward_scaler {
            Some(s) => s.scale(rewards, dones),
            None => rewards.to_vec(),
        }
    }

    /// Records the env's answer to `act`: scales the rewards, evaluates V at the final
    /// observation of every episode that bootstraps (truncated ones; terminated ones too
    /// with [`BootstrapAtDone::Always`]), pushes.
    pub fn record(&mut self, rollout: &mut RolloutBuilder, act: &PpoAct, step: &BatchStep) {
        let n = step.rewards.len();
        let dones: Vec<bool> = (0..n)
            .map(|i| step.terminated[i] || step.truncated[i])
            .collect();
        let rewards = self.scale_rewards(&step.rewards, &dones);
        let mut final_values = vec![0f32; n];
        let always = self.cfg.bootstrap_at_done == BootstrapAtDone::Always;
        let boot: Vec<usize> = (0..n)
            .filter(|&i| dones[i] && (always || !step.terminated[i]))
            .collect();
        if !boot.is_empty() {
            let dim = self.obs_dim();
            let mut rows: Vec<f32> = Vec::with_capacity(boot.len() * dim);
            for &i in &boot {
                let fin = step.final_obs[i]
                    .as_ref()
                    .expect("a VecEnv keeps the final observation of every ended episode");
                rows.extend(fin.state.iter().map(|&x| x as f32));
            }
            let states = Tensor::from_slice(&rows).reshape([boot.len() as i64, dim as i64]);
            let v = Vec::<f32>::try_from(self.value(&states).to_device(Device::Cpu))
                .expect("values are f32");
            for (k, &i) in boot.iter().enumerate() {
                final_values[i] = v[k];
            }
        }
        rollout.push(
            act,
            &rewards,
            &step.terminated,
            &step.truncated,
            Tensor::from_slice(&final_values),
        );
    }

    /// Closes a rollout with V of the states the next rollout starts from.
    pub fn finish(&self, rollout: RolloutBuilder, next_states: &Tensor) -> Rollout {
        rollout.build(self.value(next_states))
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Sets the learning rate for a run that is `fraction_done` (0..1) through its budget:
    /// `lr · (1 − fraction_done)` when `anneal_lr`, `lr` otherwise.
    pub fn anneal_lr(&mut self, fraction_done: f64) {
        self.opt.lr = if self.cfg.anneal_lr {
            self.cfg.lr * (1.0 - fraction_done.clamp(0.0, 1.0))
        } else {
            self.cfg.lr
        };
    }

    /// Minibatch epochs of the clipped surrogate, value loss and entropy bonus on one rollout.
    pub fn update(&mut self, rollout: &Rollout) -> PpoStats {
        let cfg = self.cfg.clone();
        let (advantages, returns) =
            rollout.advantages(cfg.gamma, cfg.gae_lambda, cfg.bootstrap_at_done);
        let obs_dim = *rollout.obs.size().last().unwrap();
        let act_dim = *rollout.actions.size().last().unwrap();
        let b_obs = rollout.obs.reshape([-1, obs_dim]);
        let b_actions = rollout.actions.reshape([-1, act_dim]);
        let b_logp = rollout.log_probs.reshape([-1]);
        let b_values = rollout.values.reshape([-1]);
        let b_adv = advantages.reshape([-1]);
        let b_ret = returns.reshape([-1]);
        let batch = b_logp.size()[0] as usize;
        let mb_size = (batch / cfg.num_minibatches).max(1);

        let mut order: Vec<i64> = (0..batch as i64).collect();
        let mut rng = init_rng(self.seed ^ self.updates, "ppo-minibatches");
        let params = self.params.tensors();
        let mut stats = PpoStats {
            lr: self.opt.lr,
            ..Default::default()
        };
        let (mut sum_pg, mut sum_v, mut sum_ent, mut sum_clip, mut sum_norm) =
            (0.0, 0.0, 0.0, 0.0, 0.0);
        for _epoch in 0..cfg.update_epochs {
            order.shuffle(&mut rng);
            let mut approx_kl = 0.0;
            for chunk in order.chunks(mb_size) {
                let idx = Tensor::from_slice(chunk).to_device(self.device);
                let obs = b_obs.index_select(0, &idx);
                let (new_logp, entropy) =
                    self.log_prob_and_entropy(&obs, &b_actions.index_select(0, &idx));
                let new_v = self.value_normalized(&obs);
                let old_logp = b_logp.index_select(0, &idx);
                tch::no_grad(|| {
                    let logratio = &new_logp - &old_logp;
                    let ratio = logratio.exp();
                    stats.old_approx_kl = (-&logratio).mean(Kind::Float).double_value(&[]);
                    approx_kl = ((&ratio - 1.0) - &logratio)
                        .mean(Kind::Float)
                        .double_value(&[]);
                    sum_clip += (&ratio - 1.0)
                        .abs()
                        .gt(cfg.clip_coef)
                        .to_kind(Kind::Float)
                        .mean(Kind::Float)
                        .double_value(&[]);
                });
                let mut adv = b_adv.index_select(0, &idx);
                if cfg.norm_adv {
                    adv = (&adv - adv.mean(Kind::Float)) / (adv.std(true) + 1e-8);
                }
                let pg = clipped_policy_loss(&new_logp, &old_logp, &adv, cfg.clip_coef);
                let vl = value_loss(
                    &new_v,
                    &b_values.index_select(0, &idx),
                    &b_ret.index_select(0, &idx),
                    cfg.clip_coef,
                    cfg.clip_vloss,
                );
                let ent = entropy.mean(Kind::Float);
                let loss = &pg - &ent * cfg.ent_coef + &vl * cfg.vf_coef;
                self.opt.zero_grad();
                loss.backward();
                sum_norm += clip_grad_norm(&params, cfg.max_grad_norm);
                self.opt.step();
                sum_pg += pg.double_value(&[]);
                sum_v += vl.double_value(&[]);
                sum_ent += ent.double_value(&[]);
                stats.minibatches += 1;
            }
            stats.approx_kl = approx_kl;
            stats.epochs += 1;
            if cfg.target_kl.is_some_and(|kl| approx_kl > kl) {
                break;
            }
        }
        let m = stats.minibatches.max(1) as f64;
        stats.policy_loss = sum_pg / m;
        stats.value_loss = sum_v / m;
        stats.entropy = sum_ent / m;
        stats.clip_fraction = sum_clip / m;
        stats.grad_norm = sum_norm / m;
        stats.explained_variance = explained_variance(&b_values, &b_ret);
        stats.action_std = tch::no_grad(|| self.log_std.exp().mean(Kind::Float).double_value(&[]));
        self.updates += 1;
        stats
    }

    /// Every tensor that defines the training state, by name: the networks and log-std
    /// (`actor.*`, `critic.*`, `log_std`), Adam (`opt.*`, with the learning rate in force as
    /// `opt.lr`), the normalisers (`obs_rms.*`,
    /// `reward_rms.*`, f64), `updates` and `shuffle_seed` (the minibatch order of update k
    /// is drawn from (shuffle_seed, k)).
    pub fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out: Vec<(String, Tensor)> = self
            .params
            .named()
            .iter()
            .map(|(n, t)| (n.clone(), t.shallow_clone()))
            .collect();
        out.extend(self.opt.state("opt"));
        // The annealed learning rate in force, f64 (Adam's state does not carry it).
        out.push(("opt.lr".into(), Tensor::from_slice(&[self.opt.lr])));
        if let Some(rms) = &self.obs_rms {
            out.extend(rms.state("obs_rms"));
        }
        if let Some(s) = &self.reward_scaler {
            out.extend(s.state("reward_rms"));
        }
        out.push(("updates".into(), Tensor::from_slice(&[self.updates as i64])));
        out.push((
            "shuffle_seed".into(),
            Tensor::from_slice(&[self.seed as i64]),
        ));
        out
    }

    /// Restores [`PpoAgent::state_tensors`] (shapes checked by `get`).
    pub fn load_state(&mut self, get: &TensorLookup) -> Result<(), String> {
        for (name, t) in self.params.named() {
            let src = get(name, &t.size())?;
            tch::no_grad(|| t.shallow_clone().copy_(&src));
        }
        self.opt.load_state("opt", get)?;
        self.opt.lr = get("opt.lr", &[1])?.double_value(&[0]);
        if let Some(rms) = &mut self.obs_rms {
            rms.load_state("obs_rms", get)?;
        }
        if let Some(s) = &mut self.reward_scaler {
            s.load_state("reward_rms", get)?;
        }
        self.updates = get("updates", &[1])?.int64_value(&[0]) as u64;
        self.seed = get("shuffle_seed", &[1])?.int64_value(&[0]) as u64;
        Ok(())
    }

    /// Only what acting needs (networks, log-std, observation statistics): for a PPO run
    /// loaded as a DAgger teacher or for evaluation, where the optimiser state is absent.
    pub fn load_policy(&mut self, get: &TensorLookup) -> Result<(), String> {
        for (name, t) in self.params.named() {
            let src = get(name, &t.size())?;
            tch::no_grad(|| t.shallow_clone().copy_(&src));
        }
        if let Some(rms) = &mut self.obs_rms {
            rms.load_state("obs_rms", get)?;
        }
        Ok(())
    }
}
