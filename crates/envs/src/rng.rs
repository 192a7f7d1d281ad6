use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The random generator handed to tasks at reset. A reset with the same seed draws the same
/// numbers on every machine (ChaCha8 is portable and fully specified).
pub type TaskRng = ChaCha8Rng;

pub(crate) fn task_rng(seed: u64) -> TaskRng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Seed of episode `episode` of environment `env_index` in a run seeded `base`.
///
/// A fixed mixing function (SplitMix64 finaliser) so that the seed of every episode is known
/// up front and independent of thread count and scheduling.
pub fn episode_seed(base: u64, env_index: usize, episode: u64) -> u64 {
    let mut z = base
        ^ (env_index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ episode.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
