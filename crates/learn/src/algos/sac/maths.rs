//! Soft Actor-Critic, once: twin critics with target copies, a tanh-Gaussian actor, a learned
//! temperature. The actor is anything that implements [`SacActor`] — the state MLP of a
//! stage-1 teacher, or AAC's pixel actor — and the critics read their own observation
//! (`critic_obs`), which for AAC is the privileged state while the actor reads pixels.

use tch::{Device, Kind, Reduction, Tensor};

use super::config::{SacConfig, SacParams};
use crate::data::replay::Batch;
use crate::nets::adam::{Adam, TensorLookup};
use crate::nets::{init_rng, ActionSample, GaussianActor, Params, TwinCritic};

/// A policy SAC can train: reparameterised samples with their log-density.
pub trait SacActor {
    /// What the actor reads: a state tensor, or a visual policy's images (and state).
    type Obs: ActorObs;
    fn sample(&self, obs: &Self::Obs) -> ActionSample;
    fn deterministic(&self, obs: &Self::Obs) -> Tensor;
    /// Trainable parameters, named as the checkpoint stores them.
    fn params(&self) -> &Params;
}

/// An actor observation that can move to the agent's device.
pub trait ActorObs {
    fn to_device(&self, device: Device) -> Self;
}

impl ActorObs for Tensor {
    fn to_device(&self, device: Device) -> Self {
        Tensor::to_device(self, device)
    }
}

impl ActorObs for crate::nets::visual::VisualInput {
    fn to_device(&self, device: Device) -> Self {
        crate::nets::visual::VisualInput::to_device(self, device)
    }
}

impl SacActor for GaussianActor {
    type Obs = Tensor;
    fn sample(&self, obs: &Tensor) -> ActionSample {
        GaussianActor::sample(self, obs)
    }
    fn deterministic(&self, obs: &Tensor) -> Tensor {
        GaussianActor::deterministic(self, obs)
    }
    fn params(&self) -> &Params {
        &self.params
    }
}

/// Shapes a state SAC agent is built for.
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

/// One minibatch as SAC reads it: the actor's and the critics' views of each observation.
pub struct SacBatch<'a, O = Tensor> {
    pub actor_obs: &'a O,
    pub next_actor_obs: &'a O,
    pub critic_obs: &'a Tensor,
    pub next_critic_obs: &'a Tensor,
    pub actions: &'a Tensor,
    pub rewards: &'a Tensor,
    /// 1.0 where the episode reached a terminal state (no bootstrap).
    pub terminated: &'a Tensor,
}

impl Batch {
    /// A state batch: actor and critics see the same observation.
    pub fn as_sac(&self) -> SacBatch<'_> {
        SacBatch {
            actor_obs: &self.obs,
            next_actor_obs: &self.next_obs,
            critic_obs: &self.obs,
            next_critic_obs: &self.next_obs,
            actions: &self.actions,
            rewards: &self.rewards,
            terminated: &self.terminated,
        }
    }
}

pub struct SacAgent<A: SacActor = GaussianActor> {
    pub actor: A,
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
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct UpdateStats {
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub alpha_loss: f64,
    pub alpha: f64,
    /// Mean of -log pi over the batch (an entropy estimate).
    pub entropy: f64,
    pub q_mean: f64,
}

impl UpdateStats {
    /// SAC's losses into a metrics row (the teacher's and AAC's rows alike).
    pub fn fill_row(&self, row: &mut crate::record::MetricsRow) {
        row.critic_loss = Some(self.critic_loss);
        row.actor_loss = Some(self.actor_loss);
        row.alpha_loss = Some(self.alpha_loss);
        row.alpha = Some(self.alpha);
        row.entropy = Some(self.entropy);
        row.q_mean = Some(self.q_mean);
    }
}

impl SacAgent<GaussianActor> {
    /// A state SAC agent (stage-1 teacher) for `shape` with `cfg`'s networks.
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
        Self::from_parts(actor, critic, &cfg.sac, shape.action_dim(), device)
    }
}

impl<A: SacActor> SacAgent<A> {
    /// SAC around a given actor and critics, with `params`' optimisers and temperature.
    pub fn from_parts(
        actor: A,
        critic: TwinCritic,
        s: &SacParams,
        action_dim: usize,
        device: Device,
    ) -> Self {
        let log_alpha = Tensor::from_slice(&[s.init_alpha.max(1e-30).ln() as f32])
            .to_device(device)
            .set_requires_grad(true);
        Self {
            actor_opt: Adam::new(actor.params().tensors(), s.lr_actor),
            critic_opt: Adam::new(critic.online_params(), s.lr_critic),
            alpha_opt: Adam::new(vec![log_alpha.shallow_clone()], s.lr_alpha),
            actor,
            critic,
            log_alpha,
            target_entropy: s.target_entropy.unwrap_or(-(action_dim as f64)),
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
        self.log_alpha.exp().double_value(&[0])
    }

    /// Critic target: r * scale + gamma * (1 - terminated) * (min Q' - alpha log pi').
    /// Truncated transitions keep their bootstrap (their `terminated` is 0).
    pub fn critic_target(&self, b: &SacBatch<A::Obs>, alpha: f64) -> Tensor {
        tch::no_grad(|| {
            let next = self.actor.sample(b.next_actor_obs);
            let soft_q =
                self.critic.min_target(b.next_critic_obs, &next.action) - next.log_prob * alpha;
            b.rewards * self.reward_scale + (1.0 - b.terminated) * soft_q * self.gamma
        })
    }

    /// The critics' loss alone (for tests and diagnostics).
    pub fn critic_loss(&self, b: &SacBatch<A::Obs>) -> Tensor {
        let target = self.critic_target(b, self.alpha());
        let q1 = self.critic.q1.forward(b.critic_obs, b.actions);
        let q2 = self.critic.q2.forward(b.critic_obs, b.actions);
        q1.mse_loss(&target, Reduction::Mean) + q2.mse_loss(&target, Reduction::Mean)
    }

    /// One gradient update of critics, then (on schedule) actor and temperature, then targets.
    pub fn update(&mut self, b: &SacBatch<A::Obs>, last: &UpdateStats) -> UpdateStats {
        let mut stats = *last;
        let alpha = self.alpha();
        let target = self.critic_target(b, alpha);
        let q1 = self.critic.q1.forward(b.critic_obs, b.actions);
        let q2 = self.critic.q2.forward(b.critic_obs, b.actions);
        let critic_loss =
            q1.mse_loss(&target, Reduction::Mean) + q2.mse_loss(&target, Reduction::Mean);
        self.critic_opt.minimize(&critic_loss);
        stats.critic_loss = critic_loss.double_value(&[]);
        stats.q_mean = tch::no_grad(|| q1.mean(Kind::Float).double_value(&[]));
        self.updates += 1;

        if self.updates.is_multiple_of(self.actor_update_every) {
            let sample = self.actor.sample(b.actor_obs);
            let q = self
                .critic
                .q1
                .forward(b.critic_obs, &sample.action)
                .minimum(&self.critic.q2.forward(b.critic_obs, &sample.action));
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

    /// Actions for a batch of actor observations (on any device).
    pub fn act(&self, obs: &A::Obs, deterministic: bool) -> Tensor {
        tch::no_grad(|| {
            let obs = obs.to_device(self.device);
            if deterministic {
                self.actor.deterministic(&obs)
            } else {
                self.actor.sample(&obs).action
            }
        })
    }

    fn networks(&self) -> Params {
        let mut all = Params::default();
        all.extend("", self.actor.params());
        all.extend("", &self.critic.q1.params);
        all.extend("", &self.critic.q2.params);
        all.extend("target.", &self.critic.q1_target.params);
        all.extend("target.", &self.critic.q2_target.params);
        all
    }

    /// Every tensor that defines the training state, by name.
    pub fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out: Vec<(String, Tensor)> = self
            .networks()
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
        for (name, t) in self.networks().named() {
            let src = get(name, &t.size())?;
            tch::no_grad(|| t.shallow_clone().copy_(&src.to_device(self.device)));
        }
        let la = get("log_alpha", &[1])?;
        tch::no_grad(|| {
            self.log_alpha
                .shallow_clone()
                .copy_(&la.to_device(self.device))
        });
        self.actor_opt.load_state("opt.actor", get)?;
        self.critic_opt.load_state("opt.critic", get)?;
        self.alpha_opt.load_state("opt.alpha", get)?;
        self.updates = get("updates", &[1])?.int64_value(&[0]) as u64;
        Ok(())
    }
}
