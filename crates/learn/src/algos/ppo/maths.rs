//! PPO's maths as pure functions on tensors: GAE(λ), the clipped surrogate, the value loss,
//! gradient-norm clipping and explained variance.

use tch::{Kind, Tensor};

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
