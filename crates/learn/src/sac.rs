//! Soft Actor-Critic: twin critics with target copies, tanh-Gaussian actor, learned temperature.

use tch::{Device, Kind, Reduction, Tensor};

use crate::adam::{Adam, TensorLookup};
use crate::config::SacConfig;
use crate::nets::{init_rng, GaussianActor, Params, TwinCritic};
use crate::replay::Batch;

/// Shapes a SAC agent is built for.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentShape {
    pub obs_dim: usize,
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
}

impl AgentShape {
    pub fn action_dim(&self) -> usize {
        self.action_low.len()
    }
}

pub struct SacAgent {
    pub actor: GaussianActor,
    pub critic: TwinCritic,
    pub log_alpha: Tensor,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    pub alpha_opt: Adam,
    pub target_entropy: f64,
    pub updates: u64,
    gamma: f64,
    tau: f64,
    reward_scale: f64,
    autotune: bool,
    actor_update_every: u64,
    target_update_every: u64,
    pub device: Device,
}

/// Losses of one update (actor/alpha entries repeat the last value on critic-only updates).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub alpha_loss: f64,
    pub alpha: f64,
    /// Mean of -log pi over the batch (an entropy estimate).
    pub entropy: f64,
    pub q_mean: f64,
}

impl SacAgent {
    pub fn new(shape: &AgentShape, cfg: &SacConfig, device: Device) -> Self {
        let net = &cfg.network;
        let mut rng = init_rng(cfg.run.seed, "actor");
        let actor = GaussianActor::new(
            shape.obs_dim,
            &shape.action_low,
            &shape.action_high,
            &net.actor,
            (net.log_std_min, net.log_std_max),
            &mut rng,
            device,
        );
        let critic = TwinCritic::new(
            shape.obs_dim,
            shape.action_dim(),
            &net.critic,
            cfg.run.seed,
            device,
        );
        let s = &cfg.sac;
        let log_alpha = Tensor::from_slice(&[s.init_alpha.max(1e-30).ln() as f32])
            .to_device(device)
            .set_requires_grad(true);
        let actor_opt = Adam::new(actor.params.tensors(), s.lr_actor);
        let critic_opt = Adam::new(critic.online_params(), s.lr_critic);
        let alpha_opt = Adam::new(vec![log_alpha.shallow_clone()], s.lr_alpha);
        Self {
            actor,
            critic,
            log_alpha,
            actor_opt,
            critic_opt,
            alpha_opt,
            target_entropy: s.target_entropy.unwrap_or(-(shape.action_dim() as f64)),
            updates: 0,
            gamma: s.gamma,
            tau: s.tau,
            reward_scale: s.reward_scale,
            autotune: s.autotune,
            actor_update_every: s.actor_update_every,
            target_update_every: s.target_update_every,
            device,
        }
    }

    pub fn alpha(&self) -> f64 {
        if self.autotune {
            self.log_alpha.exp().double_value(&[0])
        } else {
            self.log_alpha.exp().double_value(&[0]).max(0.0)
        }
    }

    /// Critic target: r * scale + gamma * (1 - terminated) * (min Q' - alpha log pi').
    /// Truncated transitions keep their bootstrap (their `terminated` is 0).
    pub fn critic_target(&self, batch: &Batch, alpha: f64) -> Tensor {
        tch::no_grad(|| {
            let next = self.actor.sample(&batch.next_obs);
            let soft_q =
                self.critic.min_target(&batch.next_obs, &next.action) - next.log_prob * alpha;
            &batch.rewards * self.reward_scale + (1.0 - &batch.terminated) * soft_q * self.gamma
        })
    }

    /// The critics' loss alone (for tests and diagnostics).
    pub fn critic_loss(&self, batch: &Batch) -> Tensor {
        let target = self.critic_target(batch, self.alpha());
        let q1 = self.critic.q1.forward(&batch.obs, &batch.actions);
        let q2 = self.critic.q2.forward(&batch.obs, &batch.actions);
        q1.mse_loss(&target, Reduction::Mean) + q2.mse_loss(&target, Reduction::Mean)
    }

    /// One gradient update of critics, then (on schedule) actor and temperature, then targets.
    pub fn update(&mut self, batch: &Batch, last: &UpdateStats) -> UpdateStats {
        let mut stats = *last;
        let alpha = self.alpha();
        let target = self.critic_target(batch, alpha);
        let q1 = self.critic.q1.forward(&batch.obs, &batch.actions);
        let q2 = self.critic.q2.forward(&batch.obs, &batch.actions);
        let critic_loss =
            q1.mse_loss(&target, Reduction::Mean) + q2.mse_loss(&target, Reduction::Mean);
        self.critic_opt.minimize(&critic_loss);
        stats.critic_loss = critic_loss.double_value(&[]);
        stats.q_mean = tch::no_grad(|| q1.mean(Kind::Float).double_value(&[]));
        self.updates += 1;

        if self.updates.is_multiple_of(self.actor_update_every) {
            let sample = self.actor.sample(&batch.obs);
            let q = self
                .critic
                .q1
                .forward(&batch.obs, &sample.action)
                .minimum(&self.critic.q2.forward(&batch.obs, &sample.action));
            let actor_loss = (&sample.log_prob * alpha - q).mean(Kind::Float);
            self.actor_opt.minimize(&actor_loss);
            stats.actor_loss = actor_loss.double_value(&[]);
            let log_prob = sample.log_prob.detach();
            stats.entropy = -log_prob.mean(Kind::Float).double_value(&[]);
            if self.autotune {
                // The loss uses alpha = exp(log_alpha) (as the paper's code), not log_alpha.
                let alpha_loss =
                    (-self.log_alpha.exp() * (log_prob + self.target_entropy)).mean(Kind::Float);
                self.alpha_opt.minimize(&alpha_loss);
                stats.alpha_loss = alpha_loss.double_value(&[]);
            }
        }
        if self.updates.is_multiple_of(self.target_update_every) {
            self.critic.update_targets(self.tau);
        }
        stats.alpha = self.alpha();
        stats
    }

    /// Actions for a batch of observations (`[n, obs_dim]`, f32 on any device).
    pub fn act(&self, obs: &Tensor, deterministic: bool) -> Tensor {
        tch::no_grad(|| {
            let obs = obs.to_device(self.device);
            if deterministic {
                self.actor.deterministic(&obs)
            } else {
                self.actor.sample(&obs).action
            }
        })
    }

    /// Every tensor that defines the training state, by name.
    pub fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut all = Params::default();
        all.extend("", &self.actor.params);
        all.extend("", &self.critic.q1.params);
        all.extend("", &self.critic.q2.params);
        all.extend("target.", &self.critic.q1_target.params);
        all.extend("target.", &self.critic.q2_target.params);
        let mut out: Vec<(String, Tensor)> = all
            .named()
            .iter()
            .map(|(n, t)| (n.clone(), t.shallow_clone()))
            .collect();
        out.push(("log_alpha".into(), self.log_alpha.shallow_clone()));
        out.extend(self.actor_opt.state("opt.actor"));
        out.extend(self.critic_opt.state("opt.critic"));
        out.extend(self.alpha_opt.state("opt.alpha"));
        out.push(("updates".into(), Tensor::from_slice(&[self.updates as i64])));
        out
    }

    /// Restores [`SacAgent::state_tensors`] (shapes checked).
    pub fn load_state(&mut self, get: &TensorLookup) -> Result<(), String> {
        let mut all = Params::default();
        all.extend("", &self.actor.params);
        all.extend("", &self.critic.q1.params);
        all.extend("", &self.critic.q2.params);
        all.extend("target.", &self.critic.q1_target.params);
        all.extend("target.", &self.critic.q2_target.params);
        for (name, t) in all.named() {
            let src = get(name, &t.size())?;
            tch::no_grad(|| t.shallow_clone().copy_(&src));
        }
        let la = get("log_alpha", &[1])?;
        tch::no_grad(|| self.log_alpha.shallow_clone().copy_(&la));
        self.actor_opt.load_state("opt.actor", get)?;
        self.critic_opt.load_state("opt.critic", get)?;
        self.alpha_opt.load_state("opt.alpha", get)?;
        self.updates = get("updates", &[1])?.int64_value(&[0]) as u64;
        Ok(())
    }
}
