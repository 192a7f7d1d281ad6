//! The evaluation protocol: the deterministic policy on separate environments with their own
//! seeds, one episode each. Nothing here touches training statistics.

use serde::{Deserialize, Serialize};
use tch::Tensor;

use s2v_envs::{BatchStep, EnvError, EnvFactory, EpisodeStats, VecEnv};

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalResult {
    pub episodes: usize,
    pub mean_return: f64,
    pub std_return: f64,
    /// Fraction of episodes with `success` at their final step.
    pub success_rate: f64,
    /// Fraction of episodes with `success` at any step.
    pub success_any_rate: f64,
    pub mean_length: f64,
    pub returns: Vec<f64>,
}

/// Runs `episodes` episodes (one per eval env, seeded from `base_seed`) with `policy`, which
/// maps a `[n, state_dim]` f32 tensor of states to `[n, action_dim]` actions.
pub fn evaluate(
    factory: EnvFactory,
    episodes: usize,
    threads: usize,
    base_seed: u64,
    policy: &dyn Fn(&Tensor) -> Tensor,
) -> Result<EvalResult, EnvError> {
    evaluate_with(
        factory,
        episodes,
        threads,
        base_seed,
        &|batch: &BatchStep| {
            let state_dim = (batch.states.len() / episodes) as i64;
            policy(&Tensor::from_slice(&batch.states).reshape([episodes as i64, state_dim]))
        },
    )
}

/// The same protocol for any policy that reads the batch (states, or pixels for visual
/// policies).
pub fn evaluate_with(
    factory: EnvFactory,
    episodes: usize,
    threads: usize,
    base_seed: u64,
    policy: &dyn Fn(&BatchStep) -> Tensor,
) -> Result<EvalResult, EnvError> {
    let mut envs = VecEnv::new(factory, episodes, threads, base_seed)?;
    let mut batch = envs.reset()?;
    let mut done = vec![None; episodes];
    while done.iter().any(Option::is_none) {
        let actions: Vec<f64> = Vec::try_from(
            policy(&batch)
                .to_device(tch::Device::Cpu)
                .to_kind(tch::Kind::Double)
                .flatten(0, -1),
        )
        .expect("policy returns a numeric tensor");
        batch = envs.step(&actions)?;
        for ep in batch.episodes.drain(..) {
            let slot = ep.env_index;
            if done[slot].is_none() {
                done[slot] = Some(ep);
            }
        }
    }
    Ok(summarize(done.into_iter().map(Option::unwrap).collect()))
}

/// The protocol's statistics over finished evaluation episodes.
pub fn summarize(eps: Vec<EpisodeStats>) -> EvalResult {
    let n = eps.len().max(1) as f64;
    let returns: Vec<f64> = eps.iter().map(|e| e.episode_return).collect();
    let mean = returns.iter().sum::<f64>() / n;
    let var = returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
    EvalResult {
        episodes: eps.len(),
        mean_return: mean,
        std_return: var.sqrt(),
        success_rate: eps.iter().filter(|e| e.success).count() as f64 / n,
        success_any_rate: eps.iter().filter(|e| e.success_any).count() as f64 / n,
        mean_length: eps.iter().map(|e| e.length as f64).sum::<f64>() / n,
        returns,
    }
}
