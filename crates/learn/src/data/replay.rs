//! Preallocated ring buffer of state transitions.
//!
//! `terminated` is stored apart from `truncated`: a time-limit cut must bootstrap from the
//! next state, a true terminal state must not. Sampling draws indices from the caller's seeded
//! generator.

use rand::Rng;
use tch::{Device, Tensor};

pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    action_dim: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<f32>,
    truncated: Vec<f32>,
    next: usize,
    len: usize,
}

/// One minibatch on the training device.
pub struct Batch {
    pub obs: Tensor,
    pub actions: Tensor,
    pub rewards: Tensor,
    pub next_obs: Tensor,
    /// 1.0 where the episode reached a terminal state (no bootstrap).
    pub terminated: Tensor,
}

/// Why a replay buffer could not be allocated.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("replay capacity must be positive (sac.buffer_size)")]
    Empty,
    #[error(
        "state replay of {capacity} transitions needs {need} but only {avail_gib:.2} GiB of memory \
         is available; the largest capacity that fits is {fits} (set sac.buffer_size to at most that)"
    )]
    TooLarge {
        capacity: usize,
        /// `"N.NN GiB"`, or "more bytes than the address space holds".
        need: String,
        avail_gib: f64,
        fits: usize,
    },
}

/// Bytes the arrays of a buffer of this shape take, if that is representable.
pub fn required_bytes(capacity: usize, obs_dim: usize, action_dim: usize) -> Option<u64> {
    let per_row = 2u64
        .checked_mul(obs_dim as u64)?
        .checked_add(action_dim as u64)?
        .checked_add(3)?
        .checked_mul(4)?;
    per_row.checked_mul(capacity as u64)
}

impl ReplayBuffer {
    /// Allocates the buffer, refusing (before allocating) a capacity that does not fit in the
    /// memory the OS reports available.
    pub fn new(capacity: usize, obs_dim: usize, action_dim: usize) -> Result<Self, ReplayError> {
        Self::with_memory(
            capacity,
            obs_dim,
            action_dim,
            crate::data::image_replay::available_memory_bytes(),
        )
    }

    /// As [`ReplayBuffer::new`] with the available memory given (`None`: unknown, only
    /// overflow is checked).
    pub fn with_memory(
        capacity: usize,
        obs_dim: usize,
        action_dim: usize,
        available: Option<u64>,
    ) -> Result<Self, ReplayError> {
        if capacity == 0 {
            return Err(ReplayError::Empty);
        }
        let need =
            required_bytes(capacity, obs_dim, action_dim).filter(|&b| b <= isize::MAX as u64);
        let avail = available.unwrap_or(isize::MAX as u64);
        if need.is_none_or(|b| b > avail) {
            let per_row = required_bytes(1, obs_dim, action_dim)
                .unwrap_or(u64::MAX)
                .max(1);
            return Err(ReplayError::TooLarge {
                capacity,
                need: need
                    .map(|b| format!("{:.2} GiB", b as f64 / (1u64 << 30) as f64))
                    .unwrap_or_else(|| "more bytes than the address space holds".into()),
                avail_gib: avail as f64 / (1u64 << 30) as f64,
                fits: (avail / per_row).min(usize::MAX as u64) as usize,
            });
        }
        Ok(Self {
            capacity,
            obs_dim,
            action_dim,
            obs: vec![0.0; capacity * obs_dim],
            next_obs: vec![0.0; capacity * obs_dim],
            actions: vec![0.0; capacity * action_dim],
            rewards: vec![0.0; capacity],
            terminated: vec![0.0; capacity],
            truncated: vec![0.0; capacity],
            next: 0,
            len: 0,
        })
    }

    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Bytes held by the preallocated arrays.
    pub fn bytes(&self) -> usize {
        // Checked at construction: this fits.
        required_bytes(self.capacity, self.obs_dim, self.action_dim).unwrap_or(u64::MAX) as usize
    }

    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        obs: &[f32],
        action: &[f32],
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
        truncated: bool,
    ) {
        debug_assert_eq!(obs.len(), self.obs_dim);
        debug_assert_eq!(action.len(), self.action_dim);
        let i = self.next;
        let (o, a) = (self.obs_dim, self.action_dim);
        self.obs[i * o..(i + 1) * o].copy_from_slice(obs);
        self.next_obs[i * o..(i + 1) * o].copy_from_slice(next_obs);
        self.actions[i * a..(i + 1) * a].copy_from_slice(action);
        self.rewards[i] = reward;
        self.terminated[i] = f32::from(u8::from(terminated));
        self.truncated[i] = f32::from(u8::from(truncated));
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Row `i` (in storage order): (obs, action, reward, next_obs, terminated, truncated).
    pub fn get(&self, i: usize) -> (&[f32], &[f32], f32, &[f32], bool, bool) {
        let (o, a) = (self.obs_dim, self.action_dim);
        (
            &self.obs[i * o..(i + 1) * o],
            &self.actions[i * a..(i + 1) * a],
            self.rewards[i],
            &self.next_obs[i * o..(i + 1) * o],
            self.terminated[i] > 0.5,
            self.truncated[i] > 0.5,
        )
    }

    /// `batch_size` transitions drawn uniformly with replacement.
    pub fn sample<R: Rng>(&self, batch_size: usize, rng: &mut R, device: Device) -> Batch {
        assert!(self.len > 0, "sampling from an empty replay buffer");
        let (o, a) = (self.obs_dim, self.action_dim);
        let mut obs = Vec::with_capacity(batch_size * o);
        let mut next_obs = Vec::with_capacity(batch_size * o);
        let mut actions = Vec::with_capacity(batch_size * a);
        let mut rewards = Vec::with_capacity(batch_size);
        let mut terminated = Vec::with_capacity(batch_size);
        for _ in 0..batch_size {
            let i = rng.gen_range(0..self.len);
            obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            next_obs.extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            actions.extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            rewards.push(self.rewards[i]);
            terminated.push(self.terminated[i]);
        }
        let n = batch_size as i64;
        let to = |v: &[f32], cols: usize| {
            let t = Tensor::from_slice(v);
            let t = if cols > 0 {
                t.reshape([n, cols as i64])
            } else {
                t
            };
            t.to_device(device)
        };
        Batch {
            obs: to(&obs, o),
            actions: to(&actions, a),
            rewards: to(&rewards, 0),
            next_obs: to(&next_obs, o),
            terminated: to(&terminated, 0),
        }
    }

    /// The filled part as named tensors plus the ring position, for checkpoints.
    pub fn to_tensors(&self) -> Vec<(String, Tensor)> {
        let n = self.len;
        let (o, a) = (self.obs_dim as i64, self.action_dim as i64);
        let rows = n as i64;
        vec![
            (
                "obs".into(),
                Tensor::from_slice(&self.obs[..n * self.obs_dim]).reshape([rows, o]),
            ),
            (
                "next_obs".into(),
                Tensor::from_slice(&self.next_obs[..n * self.obs_dim]).reshape([rows, o]),
            ),
            (
                "actions".into(),
                Tensor::from_slice(&self.actions[..n * self.action_dim]).reshape([rows, a]),
            ),
            ("rewards".into(), Tensor::from_slice(&self.rewards[..n])),
            (
                "terminated".into(),
                Tensor::from_slice(&self.terminated[..n]),
            ),
            ("truncated".into(), Tensor::from_slice(&self.truncated[..n])),
            (
                "position".into(),
                Tensor::from_slice(&[self.next as i64, self.len as i64, self.capacity as i64]),
            ),
        ]
    }

    /// Restores [`ReplayBuffer::to_tensors`] into a buffer of the same shape.
    pub fn load_tensors(&mut self, tensors: &[(String, Tensor)]) -> Result<(), String> {
        let find = |name: &str| {
            tensors
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, t)| t.shallow_clone())
                .ok_or_else(|| format!("replay file lacks '{name}'"))
        };
        let pos = find("position")?;
        let pos: Vec<i64> = Vec::try_from(pos.to_kind(tch::Kind::Int64))
            .map_err(|e: tch::TchError| e.to_string())?;
        if pos.len() != 3 || pos[2] as usize != self.capacity {
            return Err(format!(
                "replay file was saved with capacity {:?}, this run has {}",
                pos.get(2),
                self.capacity
            ));
        }
        let (next, len) = (pos[0] as usize, pos[1] as usize);
        let read = |name: &str, cols: usize, dst: &mut [f32]| -> Result<(), String> {
            let t = find(name)?;
            let v: Vec<f32> =
                Vec::try_from(t.flatten(0, -1)).map_err(|e: tch::TchError| e.to_string())?;
            if v.len() != len * cols {
                return Err(format!(
                    "replay '{name}' has {} values, expected {}",
                    v.len(),
                    len * cols
                ));
            }
            dst[..v.len()].copy_from_slice(&v);
            Ok(())
        };
        read("obs", self.obs_dim, &mut self.obs)?;
        read("next_obs", self.obs_dim, &mut self.next_obs)?;
        read("actions", self.action_dim, &mut self.actions)?;
        read("rewards", 1, &mut self.rewards)?;
        read("terminated", 1, &mut self.terminated)?;
        read("truncated", 1, &mut self.truncated)?;
        self.next = next;
        self.len = len;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_capacities_are_refused_with_the_largest_that_fits() {
        let gib = 1u64 << 30;
        // 1e9 transitions of a 5-dim state, 1-dim action: 56 GB, on a 24 GiB machine.
        let err = ReplayBuffer::with_memory(1_000_000_000, 5, 1, Some(24 * gib))
            .err()
            .expect("refused");
        let fits = match &err {
            ReplayError::TooLarge { fits, .. } => *fits,
            other => panic!("{other}"),
        };
        assert!(required_bytes(fits, 5, 1).unwrap() <= 24 * gib);
        assert!(required_bytes(fits + 1, 5, 1).unwrap() > 24 * gib);
        assert!(err.to_string().contains(&fits.to_string()), "{err}");
        // Sizes whose byte count overflows are refused, not a panic or an abort.
        for (cap, avail) in [
            (10_000_000_000_000usize, Some(24 * gib)),
            (usize::MAX, None),
        ] {
            let err = ReplayBuffer::with_memory(cap, 5, 1, avail)
                .err()
                .expect("refused");
            assert!(matches!(err, ReplayError::TooLarge { .. }), "{err}");
        }
        assert!(ReplayBuffer::with_memory(1000, 5, 1, Some(gib)).is_ok());
    }
}
