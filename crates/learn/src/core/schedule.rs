//! The off-policy schedule, written once for every off-policy learner (the state SAC teacher,
//! AAC, and any later one): uniform random warm-up actions for the first `learning_starts`
//! env steps, then a burst of `round(training_freq × utd)` updates for **every**
//! `training_freq` boundary the env-step counter crosses (SB3's `collect_rollouts` /
//! `_sample_action` shape: the schedule is shared, each algorithm supplies only its update).
//!
//! Counting every crossed boundary is what keeps the configured updates-to-data ratio when
//! one loop iteration (`num_envs × action_repeat` env steps) spans several boundaries; AAC
//! used to run a single burst however many had passed, and so silently got a fraction of it.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Where an off-policy learner is in its update schedule (saved in its checkpoint).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct OffPolicySchedule {
    /// The env-step count at which the next burst falls due.
    pub next_burst_at: u64,
    /// Bursts run so far.
    pub bursts: u64,
}

impl OffPolicySchedule {
    /// A fresh schedule whose first boundary is at `training_freq` env steps.
    pub fn new(training_freq: u64) -> Self {
        Self {
            next_burst_at: training_freq.max(1),
            bursts: 0,
        }
    }

    /// The bursts due at `env_steps`: one for each `training_freq` boundary crossed since the
    /// last call. Boundaries crossed before `learning_starts` env steps, or while the replay
    /// cannot yet fill a batch (`replay_ready` false), pass without a burst (they are not
    /// made up later, as in SB3).
    pub fn bursts_due(
        &mut self,
        env_steps: u64,
        training_freq: u64,
        learning_starts: u64,
        replay_ready: bool,
    ) -> u64 {
        let mut crossed = 0;
        while env_steps >= self.next_burst_at {
            self.next_burst_at += training_freq.max(1);
            crossed += 1;
        }
        if env_steps < learning_starts || !replay_ready {
            return 0;
        }
        self.bursts += crossed;
        crossed
    }
}

/// `n` envs' uniform random actions in `[low, high]`, drawn in f32 (as the replays store
/// them) and widened, so that what the env executes is exactly what is replayed.
pub fn warmup_actions<R: Rng>(rng: &mut R, n: usize, low: &[f64], high: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(n * low.len());
    for _ in 0..n {
        for (lo, hi) in low.iter().zip(high) {
            out.push(rng.gen_range(*lo..=*hi) as f32 as f64);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_crossed_boundary_is_a_burst() {
        let mut s = OffPolicySchedule::new(2);
        // One loop iteration of 8 env steps crosses the boundaries at 2, 4, 6 and 8.
        assert_eq!(s.bursts_due(8, 2, 0, true), 4);
        assert_eq!(s.next_burst_at, 10);
        assert_eq!(s.bursts_due(9, 2, 0, true), 0);
        assert_eq!(s.bursts_due(16, 2, 0, true), 4);
        assert_eq!(s.bursts, 8);
    }

    #[test]
    fn boundaries_before_learning_starts_or_a_full_batch_pass_without_a_burst() {
        let mut s = OffPolicySchedule::new(4);
        assert_eq!(s.bursts_due(8, 4, 10, true), 0);
        assert_eq!(s.bursts_due(12, 4, 10, true), 1);
        assert_eq!(s.bursts_due(16, 4, 10, false), 0);
        assert_eq!(s.bursts_due(20, 4, 10, true), 1);
        assert_eq!(s.bursts, 2);
    }

    #[test]
    fn warmup_actions_are_f32_values_in_bounds() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let a = warmup_actions(&mut rng, 5, &[-1.0, 0.0], &[1.0, 0.5]);
        assert_eq!(a.len(), 10);
        for pair in a.chunks(2) {
            assert!((-1.0..=1.0).contains(&pair[0]) && (0.0..=0.5).contains(&pair[1]));
        }
        assert!(a.iter().all(|&x| x == x as f32 as f64));
    }
}
