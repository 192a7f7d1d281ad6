//! Rollout storage: what one policy step produced, and the `[T, N]` rollout an update reads.

use tch::Tensor;

use super::{gae, BootstrapAtDone};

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
