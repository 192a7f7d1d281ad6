//! Replay storage for image observations that keeps every rendered frame exactly once.
//!
//! A frame-stacked observation is a list of frame ids, not a copy of pixels (DrQ-style index
//! stacking): a transition stores the `stack` ids of its observation, and its next
//! observation is the same list shifted by one with the newest frame appended. Frames are u8
//! RGB (CHW) plus, for RGBD, depth as u16 millimetres. State vectors (for the teacher or an
//! asymmetric critic) are stored beside the frames.
//!
//! Frames live in their own ring, a little larger than the transition ring (each episode adds
//! one reset frame). When a frame is overwritten, the transitions that still referred to it
//! become invalid and are never sampled; in steady state that is only ever the oldest few.
//!
//! Each transition also links to its successor in the same episode, so that
//! [`ImageReplay::sample_n_step`] can build n-step returns (DrQ-v2) without copying frames.

use rand::Rng;
use s2v_envs::BatchStep;

/// The shape of one rendered frame (all cameras of one step, no stacking).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameShape {
    pub rgb_channels: usize,
    pub depth_channels: usize,
    pub height: usize,
    pub width: usize,
}

impl FrameShape {
    pub fn plane(&self) -> usize {
        self.height * self.width
    }
    /// Bytes one stored frame takes (u8 RGB + u16 depth).
    pub fn bytes(&self) -> u64 {
        (self.plane() * (self.rgb_channels + 2 * self.depth_channels)) as u64
    }
}

/// What to size the storage for.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageReplayConfig {
    /// Transitions kept.
    pub capacity: usize,
    /// Frames per observation.
    pub stack: usize,
    pub frame: FrameShape,
    pub state_dim: usize,
    pub action_dim: usize,
    /// Environments pushing interleaved transitions.
    pub num_envs: usize,
    /// Typical episode length, to size the extra room for reset frames.
    pub episode_len_hint: usize,
}

impl ImageReplayConfig {
    fn checked_frame_capacity(&self) -> Option<usize> {
        self.capacity
            .checked_add(self.capacity.div_ceil(self.episode_len_hint.max(1)))?
            .checked_add(self.num_envs.checked_mul(self.stack.checked_add(1)?)?)
    }

    fn frame_capacity(&self) -> usize {
        self.checked_frame_capacity()
            .expect("checked in ImageReplay::new")
    }

    /// Bytes the storage needs, or `None` when that number does not even fit in a `u64`.
    pub fn checked_required_bytes(&self) -> Option<u64> {
        let frame = (self.frame.height as u64)
            .checked_mul(self.frame.width as u64)?
            .checked_mul(
                (self.frame.rgb_channels as u64)
                    .checked_add((self.frame.depth_channels as u64).checked_mul(2)?)?,
            )?;
        let frames = (self.checked_frame_capacity()? as u64).checked_mul(frame)?;
        // f32 states, action, reward; terminated; round; frame ids of obs + the next frame;
        // the successor's slot.
        let per_transition = (self.state_dim as u64)
            .checked_mul(2)?
            .checked_add(self.action_dim as u64)?
            .checked_add(1)?
            .checked_mul(4)?
            .checked_add(1 + 4)?
            .checked_add((self.stack as u64).checked_add(2)?.checked_mul(8)?)?;
        frames.checked_add((self.capacity as u64).checked_mul(per_transition)?)
    }

    /// Bytes the storage allocates for this configuration, computed before allocating
    /// (`u64::MAX` when it overflows).
    pub fn required_bytes(&self) -> u64 {
        self.checked_required_bytes().unwrap_or(u64::MAX)
    }

    /// The largest capacity whose storage fits in `bytes`.
    pub fn largest_capacity_within(&self, bytes: u64) -> usize {
        let fits = |capacity: usize| {
            (Self {
                capacity,
                ..self.clone()
            })
            .checked_required_bytes()
            .is_some_and(|b| b <= bytes)
        };
        let (mut lo, mut hi) = (0usize, self.capacity.max(1));
        while fits(hi) {
            lo = hi;
            hi = hi.saturating_mul(2);
            if hi == lo {
                return lo;
            }
        }
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if fits(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ImageReplayError {
    #[error(
        "image replay of {capacity} transitions needs {need_gib:.2} GiB but only {avail_gib:.2} GiB \
         of memory is available; the largest capacity that fits is {fits} (set the buffer size to at most that)"
    )]
    TooLarge {
        capacity: usize,
        need_gib: f64,
        avail_gib: f64,
        fits: usize,
    },
    #[error("frame has {got} bytes of pixels, expected {expected} ({what})")]
    FrameShape {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("environment {0} pushed a transition before starting an episode")]
    NoEpisode(usize),
    #[error("a vectorised step without pixels (env {0}); the replay needs a pixel env")]
    NoPixels(usize),
}

/// A sampled minibatch, laid out `[batch, ...]`, ready to become tensors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ImageBatch {
    /// `[B, stack * rgb_channels, H, W]` u8.
    pub obs_rgb: Vec<u8>,
    pub next_obs_rgb: Vec<u8>,
    /// `[B, stack * depth_channels, H, W]` metres (empty without depth).
    pub obs_depth_m: Vec<f32>,
    pub next_obs_depth_m: Vec<f32>,
    pub states: Vec<f32>,
    pub next_states: Vec<f32>,
    pub actions: Vec<f32>,
    pub rewards: Vec<f32>,
    pub terminated: Vec<f32>,
    /// Ring slots sampled (for tests and diagnostics).
    pub slots: Vec<usize>,
}

/// An n-step minibatch ([`ImageReplay::sample_n_step`]): `batch.rewards` hold the discounted
/// sums of up to n rewards, `batch.next_*` the observation after the last of them, and
/// `discounts` what bootstraps from it: γ^m, or 0 where the m-th transition terminated.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NStepBatch {
    pub batch: ImageBatch,
    pub discounts: Vec<f32>,
    /// Transitions summed per sample (m ≤ n: fewer where the episode ended or its next
    /// steps are not stored yet).
    pub steps: Vec<usize>,
}

/// No successor (yet) in the same episode.
const NO_SUCCESSOR: u64 = u64::MAX;

/// Per-environment episode bookkeeping: the ids of the current observation's frames, and the
/// slot and push count of the episode's last transition (to link its successor).
#[derive(Clone, Debug)]
struct Cursor {
    stack_ids: Vec<u64>,
    state: Vec<f32>,
    last: Option<(usize, u64)>,
}

pub struct ImageReplay {
    cfg: ImageReplayConfig,
    frame_capacity: usize,
    rgb: Vec<u8>,
    depth_mm: Vec<u16>,
    frames_written: u64,
    // Transition ring.
    obs_ids: Vec<u64>,
    next_ids: Vec<u64>,
    states: Vec<f32>,
    next_states: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<u8>,
    rounds: Vec<u32>,
    successors: Vec<u64>,
    /// Transitions pushed in total.
    pushed: u64,
    len: usize,
    head: usize,
    cursors: Vec<Option<Cursor>>,
}

/// Bytes of memory the OS reports as available (Linux `MemAvailable`), if known.
pub fn available_memory_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

impl ImageReplay {
    /// Allocates the storage, refusing before allocation if it would not fit in `available`
    /// bytes (pass [`available_memory_bytes`] in real runs).
    pub fn new(cfg: ImageReplayConfig, available: Option<u64>) -> Result<Self, ImageReplayError> {
        // Without a figure from the OS, still refuse what no allocation can hold.
        let avail = available
            .unwrap_or(isize::MAX as u64)
            .min(isize::MAX as u64);
        let need = cfg.checked_required_bytes();
        if need.is_none_or(|n| n > avail) {
            return Err(ImageReplayError::TooLarge {
                capacity: cfg.capacity,
                need_gib: need.unwrap_or(u64::MAX) as f64 / (1u64 << 30) as f64,
                avail_gib: avail as f64 / (1u64 << 30) as f64,
                fits: cfg.largest_capacity_within(avail),
            });
        }
        let fc = cfg.frame_capacity();
        let plane = cfg.frame.plane();
        let c = cfg.capacity;
        Ok(Self {
            rgb: vec![0; fc * cfg.frame.rgb_channels * plane],
            depth_mm: vec![0; fc * cfg.frame.depth_channels * plane],
            frames_written: 0,
            obs_ids: vec![0; c * cfg.stack],
            next_ids: vec![0; c],
            states: vec![0.0; c * cfg.state_dim],
            next_states: vec![0.0; c * cfg.state_dim],
            actions: vec![0.0; c * cfg.action_dim],
            rewards: vec![0.0; c],
            terminated: vec![0; c],
            rounds: vec![0; c],
            successors: vec![NO_SUCCESSOR; c],
            pushed: 0,
            len: 0,
            head: 0,
            cursors: vec![None; cfg.num_envs],
            frame_capacity: fc,
            cfg,
        })
    }

    /// Bytes actually allocated (equals [`ImageReplayConfig::required_bytes`]).
    pub fn allocated_bytes(&self) -> u64 {
        (self.rgb.len()
            + 2 * self.depth_mm.len()
            + 8 * (self.obs_ids.len() + self.next_ids.len() + self.successors.len())
            + 4 * (self.states.len()
                + self.next_states.len()
                + self.actions.len()
                + self.rewards.len())
            + self.terminated.len()
            + 4 * self.rounds.len()) as u64
    }

    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn config(&self) -> &ImageReplayConfig {
        &self.cfg
    }
    /// Frames stored in total (each rendered frame once).
    pub fn frames_written(&self) -> u64 {
        self.frames_written
    }

    /// Stores the newest frame of a (possibly stacked) observation and returns its id.
    fn write_frame(&mut self, rgb: &[u8], depth_m: &[f32]) -> Result<u64, ImageReplayError> {
        let f = self.cfg.frame;
        let (rgb_len, depth_len) = (f.rgb_channels * f.plane(), f.depth_channels * f.plane());
        if rgb.len() < rgb_len || !rgb.len().is_multiple_of(rgb_len) {
            return Err(ImageReplayError::FrameShape {
                what: "rgb",
                expected: rgb_len,
                got: rgb.len(),
            });
        }
        if depth_len > 0 && (depth_m.len() < depth_len || !depth_m.len().is_multiple_of(depth_len))
        {
            return Err(ImageReplayError::FrameShape {
                what: "depth",
                expected: depth_len,
                got: depth_m.len(),
            });
        }
        let id = self.frames_written;
        let slot = (id % self.frame_capacity as u64) as usize;
        self.rgb[slot * rgb_len..(slot + 1) * rgb_len].copy_from_slice(&rgb[rgb.len() - rgb_len..]);
        if depth_len > 0 {
            let newest = &depth_m[depth_m.len() - depth_len..];
            for (o, &d) in self.depth_mm[slot * depth_len..(slot + 1) * depth_len]
                .iter_mut()
                .zip(newest)
            {
                *o = (d * 1000.0).round().clamp(0.0, u16::MAX as f32) as u16;
            }
        }
        self.frames_written += 1;
        Ok(id)
    }

    /// Begins an episode of environment `env` from its first observation.
    pub fn start_episode(
        &mut self,
        env: usize,
        rgb: &[u8],
        depth_m: &[f32],
        state: &[f32],
    ) -> Result<(), ImageReplayError> {
        let id = self.write_frame(rgb, depth_m)?;
        self.cursors[env] = Some(Cursor {
            stack_ids: vec![id; self.cfg.stack],
            state: state.to_vec(),
            last: None,
        });
        Ok(())
    }

    /// Adds the transition of environment `env` into the observation `next_*`.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        env: usize,
        action: &[f32],
        reward: f32,
        terminated: bool,
        next_rgb: &[u8],
        next_depth_m: &[f32],
        next_state: &[f32],
        round: u32,
    ) -> Result<(), ImageReplayError> {
        if self.cursors[env].is_none() {
            return Err(ImageReplayError::NoEpisode(env));
        }
        let next_id = self.write_frame(next_rgb, next_depth_m)?;
        let cursor = self.cursors[env].as_mut().unwrap();
        let (s, sd, ad) = (self.head, self.cfg.state_dim, self.cfg.action_dim);
        self.obs_ids[s * self.cfg.stack..(s + 1) * self.cfg.stack]
            .copy_from_slice(&cursor.stack_ids);
        self.next_ids[s] = next_id;
        self.states[s * sd..(s + 1) * sd].copy_from_slice(&cursor.state);
        self.next_states[s * sd..(s + 1) * sd].copy_from_slice(next_state);
        self.actions[s * ad..(s + 1) * ad].copy_from_slice(action);
        self.rewards[s] = reward;
        self.terminated[s] = terminated as u8;
        self.rounds[s] = round;
        self.successors[s] = NO_SUCCESSOR;
        // Link the episode's previous transition, unless the ring has overwritten it since.
        if let Some((prev, at)) = cursor.last {
            if self.pushed - at < self.cfg.capacity as u64 {
                self.successors[prev] = s as u64;
            }
        }
        cursor.last = Some((s, self.pushed));
        self.pushed += 1;
        cursor.stack_ids.remove(0);
        cursor.stack_ids.push(next_id);
        cursor.state.copy_from_slice(next_state);
        self.head = (self.head + 1) % self.cfg.capacity;
        self.len = (self.len + 1).min(self.cfg.capacity);
        Ok(())
    }

    /// Starts an episode in every env of a vectorised reset.
    pub fn start_batch(&mut self, batch: &BatchStep) -> Result<(), ImageReplayError> {
        let pixels = batch.pixels.as_ref().ok_or(ImageReplayError::NoPixels(0))?;
        let sd = self.cfg.state_dim;
        for (i, px) in pixels.iter().enumerate() {
            self.start_episode(i, &px.rgb, &px.depth_m, &batch.states[i * sd..(i + 1) * sd])?;
        }
        Ok(())
    }

    /// Adds one vectorised step: env `i`'s transition into its next (or, where the episode
    /// ended, its final) observation, stored with row `i` of `actions` (the taken action, or
    /// DAgger's label); auto-reset envs then start their new episode.
    pub fn push_batch(
        &mut self,
        next: &BatchStep,
        actions: &[f32],
        round: u32,
    ) -> Result<(), ImageReplayError> {
        let pixels = next.pixels.as_ref().ok_or(ImageReplayError::NoPixels(0))?;
        let (sd, ad) = (self.cfg.state_dim, self.cfg.action_dim);
        for (i, px) in pixels.iter().enumerate() {
            let state = &next.states[i * sd..(i + 1) * sd];
            let action = &actions[i * ad..(i + 1) * ad];
            let (reward, terminated) = (next.rewards[i] as f32, next.terminated[i]);
            match &next.final_obs[i] {
                Some(fin) => {
                    let fin_px = fin.pixels.as_ref().ok_or(ImageReplayError::NoPixels(i))?;
                    let fin_state: Vec<f32> = fin.state.iter().map(|&x| x as f32).collect();
                    self.push(
                        i,
                        action,
                        reward,
                        terminated,
                        &fin_px.rgb,
                        &fin_px.depth_m,
                        &fin_state,
                        round,
                    )?;
                    self.start_episode(i, &px.rgb, &px.depth_m, state)?;
                }
                None => self.push(
                    i,
                    action,
                    reward,
                    terminated,
                    &px.rgb,
                    &px.depth_m,
                    state,
                    round,
                )?,
            }
        }
        Ok(())
    }

    /// A transition is valid while every frame it refers to is still stored.
    fn valid(&self, slot: usize) -> bool {
        let oldest = self.obs_ids[slot * self.cfg.stack];
        oldest + self.frame_capacity as u64 >= self.frames_written
    }

    /// Slots in insertion order, oldest first.
    fn slot_of(&self, age_index: usize) -> usize {
        let start = if self.len < self.cfg.capacity {
            0
        } else {
            self.head
        };
        (start + age_index) % self.cfg.capacity
    }

    /// Samples `batch` valid transitions uniformly (with replacement).
    pub fn sample<R: Rng>(&self, batch: usize, rng: &mut R) -> ImageBatch {
        assert!(self.len > 0, "sampling from an empty replay");
        let mut slots = Vec::with_capacity(batch);
        while slots.len() < batch {
            let s = self.slot_of(rng.gen_range(0..self.len));
            if self.valid(s) {
                slots.push(s);
            }
        }
        self.gather(slots)
    }

    /// Samples only transitions pushed in `round` (DAgger's on-policy ablation).
    pub fn sample_round<R: Rng>(&self, batch: usize, round: u32, rng: &mut R) -> ImageBatch {
        let candidates: Vec<usize> = (0..self.len)
            .map(|i| self.slot_of(i))
            .filter(|&s| self.rounds[s] == round && self.valid(s))
            .collect();
        assert!(
            !candidates.is_empty(),
            "no stored transitions from round {round}"
        );
        let slots = (0..batch)
            .map(|_| candidates[rng.gen_range(0..candidates.len())])
            .collect();
        self.gather(slots)
    }

    /// Samples `batch` n-step transitions: from a uniformly drawn valid transition, follow
    /// its episode for up to `n` transitions, summing `γ^k r_k`. A chain stops early where
    /// the episode terminated or was truncated, or where its next transitions are not stored
    /// yet (the newest steps of a running episode): an m-step target is as valid a Bellman
    /// target as an n-step one, so no sample is thrown away for it.
    pub fn sample_n_step<R: Rng>(
        &self,
        batch: usize,
        n: usize,
        gamma: f64,
        rng: &mut R,
    ) -> NStepBatch {
        assert!(self.len > 0, "sampling from an empty replay");
        assert!(n >= 1, "n-step returns need n >= 1");
        let mut pairs = Vec::with_capacity(batch);
        let (mut rewards, mut discounts, mut steps, mut terminated) = (
            Vec::with_capacity(batch),
            Vec::with_capacity(batch),
            Vec::with_capacity(batch),
            Vec::with_capacity(batch),
        );
        while pairs.len() < batch {
            let first = self.slot_of(rng.gen_range(0..self.len));
            if !self.valid(first) {
                continue;
            }
            let (mut last, mut sum, mut scale, mut m) = (first, 0.0f64, 1.0f64, 0);
            loop {
                sum += scale * self.rewards[last] as f64;
                scale *= gamma;
                m += 1;
                let next = self.successors[last];
                if m == n || self.terminated[last] != 0 || next == NO_SUCCESSOR {
                    break;
                }
                last = next as usize;
            }
            let term = self.terminated[last] != 0;
            pairs.push((first, last));
            rewards.push(sum as f32);
            discounts.push(if term { 0.0 } else { scale as f32 });
            terminated.push(term as u8 as f32);
            steps.push(m);
        }
        let mut out = self.gather_pairs(&pairs);
        out.rewards = rewards;
        out.terminated = terminated;
        NStepBatch {
            batch: out,
            discounts,
            steps,
        }
    }

    /// The round each sampled slot came from.
    pub fn round_of(&self, slot: usize) -> u32 {
        self.rounds[slot]
    }

    fn gather(&self, slots: Vec<usize>) -> ImageBatch {
        let pairs: Vec<(usize, usize)> = slots.iter().map(|&s| (s, s)).collect();
        self.gather_pairs(&pairs)
    }

    /// Observation, state and action of each pair's first slot; next observation and state,
    /// reward and termination of its last.
    fn gather_pairs(&self, pairs: &[(usize, usize)]) -> ImageBatch {
        let f = self.cfg.frame;
        let (k, sd, ad) = (self.cfg.stack, self.cfg.state_dim, self.cfg.action_dim);
        let (rgb_len, depth_len) = (f.rgb_channels * f.plane(), f.depth_channels * f.plane());
        let b = pairs.len();
        let mut out = ImageBatch {
            obs_rgb: Vec::with_capacity(b * k * rgb_len),
            next_obs_rgb: Vec::with_capacity(b * k * rgb_len),
            obs_depth_m: Vec::with_capacity(b * k * depth_len),
            next_obs_depth_m: Vec::with_capacity(b * k * depth_len),
            ..Default::default()
        };
        let frame = |id: u64| (id % self.frame_capacity as u64) as usize;
        for &(s, last) in pairs {
            let ids = &self.obs_ids[s * k..(s + 1) * k];
            let last_ids = &self.obs_ids[last * k..(last + 1) * k];
            let next: Vec<u64> = last_ids[1..]
                .iter()
                .copied()
                .chain([self.next_ids[last]])
                .collect();
            for (dst_rgb, dst_depth, list) in [
                (&mut out.obs_rgb, &mut out.obs_depth_m, ids),
                (
                    &mut out.next_obs_rgb,
                    &mut out.next_obs_depth_m,
                    next.as_slice(),
                ),
            ] {
                for &id in list {
                    let fs = frame(id);
                    dst_rgb.extend_from_slice(&self.rgb[fs * rgb_len..(fs + 1) * rgb_len]);
                    dst_depth.extend(
                        self.depth_mm[fs * depth_len..(fs + 1) * depth_len]
                            .iter()
                            .map(|&d| d as f32 / 1000.0),
                    );
                }
            }
            out.states
                .extend_from_slice(&self.states[s * sd..(s + 1) * sd]);
            out.next_states
                .extend_from_slice(&self.next_states[last * sd..(last + 1) * sd]);
            out.actions
                .extend_from_slice(&self.actions[s * ad..(s + 1) * ad]);
            out.rewards.push(self.rewards[last]);
            out.terminated.push(self.terminated[last] as f32);
        }
        out.slots = pairs.iter().map(|&(s, _)| s).collect();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    const SHAPE: FrameShape = FrameShape {
        rgb_channels: 3,
        depth_channels: 1,
        height: 2,
        width: 2,
    };

    /// A frame whose every byte encodes (env, step) so stacks can be checked exactly.
    fn frame(env: usize, t: usize) -> (Vec<u8>, Vec<f32>) {
        (
            vec![(env * 100 + t) as u8; 12],
            vec![(env * 100 + t) as f32 * 0.01; 4],
        )
    }

    fn cfg(capacity: usize, num_envs: usize) -> ImageReplayConfig {
        ImageReplayConfig {
            capacity,
            stack: 3,
            frame: SHAPE,
            state_dim: 2,
            action_dim: 1,
            num_envs,
            episode_len_hint: 5,
        }
    }

    /// Expected stacked frame values for step `t` of an episode: t-2, t-1, t, clamped at 0.
    fn stack_values(env: usize, t: usize) -> Vec<u8> {
        (0..3)
            .map(|k| (env * 100 + (t + k).saturating_sub(2)) as u8)
            .collect()
    }

    #[test]
    fn allocated_memory_equals_the_computed_figure() {
        for (cap, envs) in [(10, 1), (1000, 4), (77, 3)] {
            let c = cfg(cap, envs);
            let r = ImageReplay::new(c.clone(), None).unwrap();
            assert_eq!(r.allocated_bytes(), c.required_bytes());
        }
    }

    #[test]
    fn too_large_is_refused_with_the_capacity_that_fits() {
        let c = cfg(10_000, 1);
        let need = c.required_bytes();
        let err = ImageReplay::new(c.clone(), Some(need / 3)).err().unwrap();
        let ImageReplayError::TooLarge { fits, .. } = err else {
            panic!("{err}")
        };
        assert!(
            ImageReplayConfig {
                capacity: fits,
                ..c.clone()
            }
            .required_bytes()
                <= need / 3
        );
        assert!(
            ImageReplayConfig {
                capacity: fits + 1,
                ..c
            }
            .required_bytes()
                > need / 3
        );
        assert!(err_text(10_000).contains("largest capacity that fits"));
    }

    #[test]
    fn capacities_whose_size_overflows_are_refused_not_a_panic() {
        for cap in [usize::MAX / 2, usize::MAX] {
            let c = cfg(cap, 2);
            assert_eq!(c.checked_required_bytes(), None);
            for avail in [Some(1u64 << 34), None] {
                let err = ImageReplay::new(c.clone(), avail).err().expect("refused");
                let ImageReplayError::TooLarge { fits, .. } = err else {
                    panic!("{err}")
                };
                let limit = avail.unwrap_or(isize::MAX as u64);
                assert!(cfg(fits, 2).required_bytes() <= limit);
                assert!(cfg(fits + 1, 2).required_bytes() > limit);
            }
        }
    }

    fn err_text(cap: usize) -> String {
        ImageReplay::new(cfg(cap, 1), Some(1000))
            .err()
            .unwrap()
            .to_string()
    }

    #[test]
    fn returns_exactly_the_observed_stacks_across_episodes_envs_and_wraparound() {
        // Two envs, episodes of 5 steps, a ring that wraps several times.
        let mut r = ImageReplay::new(cfg(12, 2), None).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut expected = std::collections::HashMap::new();
        for ep in 0..6 {
            for env in 0..2 {
                let (rgb, d) = frame(env, 0);
                r.start_episode(env, &rgb, &d, &[ep as f32, 0.0]).unwrap();
            }
            for t in 1..=5 {
                for env in 0..2 {
                    let (rgb, d) = frame(env, t);
                    let a = (env * 10 + t) as f32;
                    r.push(env, &[a], a, t == 5, &rgb, &d, &[ep as f32, t as f32], ep)
                        .unwrap();
                    expected.insert((ep, env, t), ());
                }
            }
        }
        assert_eq!(r.len(), 12);
        let batch = r.sample(200, &mut rng);
        let plane = 4;
        for b in 0..200 {
            let action = batch.actions[b] as usize;
            let (env, t) = (action / 10, action % 10);
            let obs = &batch.obs_rgb[b * 36..(b + 1) * 36];
            let next = &batch.next_obs_rgb[b * 36..(b + 1) * 36];
            let firsts: Vec<u8> = (0..3).map(|k| obs[k * 3 * plane]).collect();
            let next_firsts: Vec<u8> = (0..3).map(|k| next[k * 3 * plane]).collect();
            assert_eq!(
                firsts,
                stack_values(env, t - 1),
                "obs stack of env {env} step {t}"
            );
            assert_eq!(
                next_firsts,
                stack_values(env, t),
                "next stack of env {env} step {t}"
            );
            let depth = batch.next_obs_depth_m[b * 12 + 8];
            assert!((depth - (env * 100 + t) as f32 * 0.01).abs() < 1e-3);
            assert_eq!(batch.terminated[b], (t == 5) as u8 as f32);
            assert_eq!(batch.next_states[b * 2 + 1], t as f32);
            // The ring holds only the newest 12 transitions: episode 5 (both envs) and part of 4.
            assert!(batch.states[b * 2] >= 4.0);
        }
        // Every frame was stored once: 6 episodes x 2 envs x (1 reset + 5 steps).
        assert_eq!(r.frames_written(), 72);
    }

    #[test]
    fn on_policy_sampling_never_returns_an_older_round() {
        let mut r = ImageReplay::new(cfg(100, 1), None).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (rgb, d) = frame(0, 0);
        r.start_episode(0, &rgb, &d, &[0.0, 0.0]).unwrap();
        for round in 0..4u32 {
            for t in 0..7 {
                let (rgb, d) = frame(0, t);
                r.push(0, &[round as f32], 0.0, false, &rgb, &d, &[0.0, 0.0], round)
                    .unwrap();
            }
        }
        let batch = r.sample_round(500, 3, &mut rng);
        assert!(batch.slots.iter().all(|&s| r.round_of(s) == 3));
        assert!(batch.actions.iter().all(|&a| a == 3.0));
        let all = r.sample(500, &mut rng);
        assert!(
            all.actions.contains(&0.0),
            "off-policy sampling sees old rounds"
        );
    }

    /// The n-step target against hand-computed values: two envs pushing interleaved, an
    /// episode that terminates, one that is truncated (a new episode starts without a
    /// terminal flag) and one still running, γ = 0.5, n = 3.
    #[test]
    fn n_step_returns_match_hand_computed_sums_across_episode_ends() {
        let mut r = ImageReplay::new(cfg(100, 2), None).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // env 0: steps 1..=4, terminated at 4; env 1: steps 1..=4 truncated, then 1..=2 running.
        for env in 0..2 {
            let (rgb, d) = frame(env, 0);
            r.start_episode(env, &rgb, &d, &[0.0, 0.0]).unwrap();
        }
        for t in 1..=4 {
            for env in 0..2 {
                let (rgb, d) = frame(env, t);
                let a = (env * 10 + t) as f32;
                let terminated = env == 0 && t == 4;
                r.push(
                    env,
                    &[a],
                    t as f32,
                    terminated,
                    &rgb,
                    &d,
                    &[0.0, t as f32],
                    0,
                )
                .unwrap();
            }
        }
        let (rgb, d) = frame(1, 50);
        r.start_episode(1, &rgb, &d, &[0.0, 0.0]).unwrap();
        for t in 1..=2 {
            let (rgb, d) = frame(1, 50 + t);
            let a = (10 + 5 + t) as f32; // actions 16, 17: env 1's second episode
            r.push(
                1,
                &[a],
                10.0 * t as f32,
                false,
                &rgb,
                &d,
                &[0.0, (50 + t) as f32],
                0,
            )
            .unwrap();
        }
        // (reward sum, discount, steps, next state's step) per first transition's action.
        let g = 0.5f32;
        let expect = |a: usize| -> (f32, f32, usize, f32) {
            match a {
                1 => (1.0 + 2.0 * g + 3.0 * g * g, g.powi(3), 3, 3.0),
                2 => (2.0 + 3.0 * g + 4.0 * g * g, 0.0, 3, 4.0), // step 4 terminates
                3 => (3.0 + 4.0 * g, 0.0, 2, 4.0),
                4 => (4.0, 0.0, 1, 4.0),
                11 => (1.0 + 2.0 * g + 3.0 * g * g, g.powi(3), 3, 3.0),
                12 => (2.0 + 3.0 * g + 4.0 * g * g, g.powi(3), 3, 4.0),
                13 => (3.0 + 4.0 * g, g * g, 2, 4.0), // truncated after step 4: bootstrap
                14 => (4.0, g, 1, 4.0),
                16 => (10.0 + 20.0 * g, g * g, 2, 52.0), // running: step 3 not stored yet
                17 => (20.0, g, 1, 52.0),
                _ => panic!("unexpected action {a}"),
            }
        };
        let nb = r.sample_n_step(400, 3, 0.5, &mut rng);
        let mut seen = std::collections::BTreeSet::new();
        for i in 0..400 {
            let a = nb.batch.actions[i] as usize;
            seen.insert(a);
            let (sum, disc, steps, next_t) = expect(a);
            assert!((nb.batch.rewards[i] - sum).abs() < 1e-6, "reward of {a}");
            assert!((nb.discounts[i] - disc).abs() < 1e-7, "discount of {a}");
            assert_eq!(nb.steps[i], steps, "steps of {a}");
            assert_eq!(nb.batch.next_states[i * 2 + 1], next_t, "next state of {a}");
            assert_eq!(nb.batch.terminated[i], (disc == 0.0) as u8 as f32);
            // The next observation's newest frame is the last summed transition's.
            let next = &nb.batch.next_obs_rgb[i * 36..(i + 1) * 36];
            let env = a / 10;
            let newest = if a >= 16 {
                50 + (a - 15) + steps - 1
            } else {
                a % 10 + steps - 1
            };
            assert_eq!(
                next[2 * 3 * 4] as usize,
                env * 100 + newest,
                "next frame of {a}"
            );
        }
        assert_eq!(seen.len(), 10, "every transition is sampled: {seen:?}");
        // n = 1 is the one-step batch.
        let one = r.sample_n_step(50, 1, 0.5, &mut rng);
        assert!(one.steps.iter().all(|&m| m == 1));
        for i in 0..50 {
            let a = one.batch.actions[i] as usize;
            let reward = if a >= 16 {
                10.0 * (a - 15) as f32
            } else {
                (a % 10) as f32
            };
            assert_eq!(one.batch.rewards[i], reward);
        }
    }

    #[test]
    fn pushing_before_an_episode_or_a_wrong_frame_is_an_error() {
        let mut r = ImageReplay::new(cfg(10, 1), None).unwrap();
        let (rgb, d) = frame(0, 0);
        assert!(matches!(
            r.push(0, &[0.0], 0.0, false, &rgb, &d, &[0.0, 0.0], 0),
            Err(ImageReplayError::NoEpisode(0))
        ));
        assert!(matches!(
            r.start_episode(0, &rgb[..5], &d, &[0.0, 0.0]),
            Err(ImageReplayError::FrameShape { .. })
        ));
    }
}
