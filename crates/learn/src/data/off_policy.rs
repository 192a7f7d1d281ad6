//! The collection side every off-policy visual-RL method shares (AAC, DrQ-v2): the image
//! replay sized for a pixel config, its RNG and the shared off-policy schedule.

use s2v_envs::{BatchStep, TaskSpec};

use crate::config::PixelEnvConfig;
use crate::data::image_replay::{
    available_memory_bytes, ImageReplay, ImageReplayConfig, ImageReplayError,
};

/// Sizes, announces and allocates the image replay for a pixel config (refusing, before any
/// allocation, a capacity that does not fit in memory).
pub fn open_image_replay(
    pix: &PixelEnvConfig,
    spec: &TaskSpec,
    capacity: usize,
    num_envs: usize,
) -> Result<ImageReplay, ImageReplayError> {
    let frame = pix.frame_shape(spec);
    let cfg = ImageReplayConfig {
        capacity,
        stack: pix.frame_stack,
        frame,
        state_dim: spec.state_dim,
        action_dim: spec.action_dim,
        num_envs,
        // `spec` is the wrapped env's: its episode length is already in agent steps.
        episode_len_hint: spec.episode_len.max(1),
    };
    eprintln!(
        "image replay: {:.3} GiB for {} transitions of {}x{}x{} frames (stack {})",
        cfg.required_bytes() as f64 / (1u64 << 30) as f64,
        capacity,
        frame.rgb_channels + frame.depth_channels,
        frame.height,
        frame.width,
        pix.frame_stack
    );
    ImageReplay::new(cfg, available_memory_bytes())
}

/// The collection side every off-policy visual-RL method shares (AAC, DrQ-v2): its image
/// replay, the RNG that draws its warm-up actions and minibatches, and its update schedule
/// ([`crate::schedule`]). Each method adds only its networks and its update.
pub struct OffPolicyImages {
    pub replay: ImageReplay,
    pub rng: rand_chacha::ChaCha8Rng,
    pub schedule: crate::schedule::OffPolicySchedule,
    training_freq: u64,
    learning_starts: u64,
    batch_size: usize,
}

impl OffPolicyImages {
    #[allow(clippy::too_many_arguments)]
    pub fn open(
        pix: &PixelEnvConfig,
        spec: &TaskSpec,
        capacity: usize,
        num_envs: usize,
        rng_seed: u64,
        training_freq: u64,
        learning_starts: u64,
        batch_size: usize,
    ) -> Result<Self, ImageReplayError> {
        use rand::SeedableRng;
        Ok(Self {
            replay: open_image_replay(pix, spec, capacity, num_envs)?,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(rng_seed),
            schedule: crate::schedule::OffPolicySchedule::new(training_freq),
            training_freq,
            learning_starts,
            batch_size,
        })
    }

    /// A vectorised reset: every env starts an episode in the replay.
    pub fn start(&mut self, obs: &BatchStep) -> Result<(), ImageReplayError> {
        self.replay.start_batch(obs)
    }

    /// One vectorised step, stored with the actions taken (as f32, as they were drawn).
    pub fn record(&mut self, actions: &[f64], next: &BatchStep) -> Result<(), ImageReplayError> {
        let taken: Vec<f32> = actions.iter().map(|&x| x as f32).collect();
        self.replay.push_batch(next, &taken, 0)
    }

    /// Uniform random actions for `n` envs while `env_steps` is before `learning_starts`.
    pub fn warmup(&mut self, env_steps: u64, n: usize, spec: &TaskSpec) -> Option<Vec<f64>> {
        (env_steps < self.learning_starts).then(|| {
            crate::schedule::warmup_actions(&mut self.rng, n, &spec.action_low, &spec.action_high)
        })
    }

    /// The update bursts due at `env_steps` (none until a batch is stored).
    pub fn bursts_due(&mut self, env_steps: u64) -> u64 {
        let ready = self.replay.len() >= self.batch_size;
        self.schedule
            .bursts_due(env_steps, self.training_freq, self.learning_starts, ready)
    }

    /// Restores the schedule and the RNG from a checkpoint's counters.
    pub fn restore(
        &mut self,
        next_burst_at: u64,
        bursts: u64,
        rng: &crate::run_loop::RngPosition,
    ) -> anyhow::Result<()> {
        self.schedule = crate::schedule::OffPolicySchedule {
            next_burst_at,
            bursts,
        };
        rng.restore(&mut self.rng)
    }
}
