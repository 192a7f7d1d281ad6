//! The PPO agent: acting, the update, and its named tensors.

use rand::seq::SliceRandom;
use tch::{Device, Kind, Tensor};

use s2v_envs::BatchStep;

use super::{
    clip_grad_norm, clipped_policy_loss, explained_variance, value_loss, BootstrapAtDone, PpoAct,
    PpoParams, RewardScaler, Rollout, RolloutBuilder, RunningMeanStd, ADAM_EPS, NORM_CLIP,
};
use crate::algos::sac::AgentShape;
use crate::nets::adam::{Adam, TensorLookup};
use crate::nets::{gaussian_log_prob, init_rng, Mlp, Params};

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
