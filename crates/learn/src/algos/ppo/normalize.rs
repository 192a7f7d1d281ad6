//! The running normalisers: observation mean/variance (Welford, SB3's `RunningMeanStd`) and
//! the discounted-return reward scaler.

use tch::{Device, Kind, Tensor};

use super::{NORM_CLIP, NORM_EPS};
use crate::nets::adam::TensorLookup;

/// Running mean and (population) variance per dimension, merged batch by batch with the
/// parallel form of Welford's update (Chan et al.), in f64. Starts as SB3's `RunningMeanStd`:
/// mean 0, var 1, count 1e-4 (so the first batch dominates at once).
#[derive(Clone, Debug, PartialEq)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Adds a batch given as rows of `dim` numbers.
    pub fn update(&mut self, rows: &[f64]) {
        let d = self.dim();
        if d == 0 || rows.is_empty() {
            return;
        }
        assert!(
            rows.len().is_multiple_of(d),
            "{} numbers are not rows of {d}",
            rows.len()
        );
        let n = rows.len() / d;
        let mut mean = vec![0.0; d];
        for row in rows.chunks_exact(d) {
            for (m, x) in mean.iter_mut().zip(row) {
                *m += x;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0.0; d];
        for row in rows.chunks_exact(d) {
            for ((v, x), m) in var.iter_mut().zip(row).zip(&mean) {
                *v += (x - m) * (x - m);
            }
        }
        var.iter_mut().for_each(|v| *v /= n as f64);
        self.merge(&mean, &var, n as f64);
    }

    /// Merges the moments of a batch of `count` samples.
    pub fn merge(&mut self, batch_mean: &[f64], batch_var: &[f64], count: f64) {
        let total = self.count + count;
        for i in 0..self.dim() {
            let delta = batch_mean[i] - self.mean[i];
            let m2 = self.var[i] * self.count
                + batch_var[i] * count
                + delta * delta * self.count * count / total;
            self.mean[i] += delta * count / total;
            self.var[i] = m2 / total;
        }
        self.count = total;
    }

    /// `clip((x − mean) / sqrt(var + 1e-8), ±clip)` computed in f64, returned as f32 on the
    /// input's device.
    pub fn normalize(&self, x: &Tensor, clip: f64) -> Tensor {
        let mean = Tensor::from_slice(&self.mean).to_device(x.device());
        let std = (Tensor::from_slice(&self.var) + NORM_EPS)
            .sqrt()
            .to_device(x.device());
        ((x.to_kind(Kind::Double) - mean) / std)
            .clamp(-clip, clip)
            .to_kind(Kind::Float)
    }

    /// `{prefix}.mean`, `{prefix}.var` (`[dim]`) and `{prefix}.count` (`[1]`), all f64, so a
    /// restore is exact.
    pub fn state(&self, prefix: &str) -> Vec<(String, Tensor)> {
        vec![
            (format!("{prefix}.mean"), Tensor::from_slice(&self.mean)),
            (format!("{prefix}.var"), Tensor::from_slice(&self.var)),
            (format!("{prefix}.count"), Tensor::from_slice(&[self.count])),
        ]
    }

    pub fn load_state(&mut self, prefix: &str, get: &TensorLookup) -> Result<(), String> {
        let d = self.dim() as i64;
        let read = |name: &str, len: i64| -> Result<Vec<f64>, String> {
            let t = get(&format!("{prefix}.{name}"), &[len])?;
            if t.kind() != Kind::Double {
                return Err(format!(
                    "{prefix}.{name} must be f64 (an exact copy), found {:?}",
                    t.kind()
                ));
            }
            Vec::<f64>::try_from(t.to_device(Device::Cpu).flatten(0, -1))
                .map_err(|e| format!("{prefix}.{name}: {e}"))
        };
        let mean = read("mean", d)?;
        let var = read("var", d)?;
        let count = read("count", 1)?[0];
        if var.iter().any(|v| !v.is_finite() || *v < 0.0) || !(count.is_finite() && count > 0.0) {
            return Err(format!("{prefix}: variance or count out of range"));
        }
        self.mean = mean;
        self.var = var;
        self.count = count;
        Ok(())
    }
}

/// Reward scaling as gymnasium's `NormalizeReward` (used by CleanRL for MuJoCo): each env
/// keeps its discounted return `R ← γ R + r`, a [`RunningMeanStd`] tracks R's variance, and
/// rewards are divided by its std (then clipped to ±[`NORM_CLIP`]); R restarts at 0 after an
/// episode ends. The mean is not subtracted (that would change the optimal policy).
#[derive(Clone, Debug, PartialEq)]
pub struct RewardScaler {
    pub rms: RunningMeanStd,
    pub returns: Vec<f64>,
    pub gamma: f64,
}

impl RewardScaler {
    pub fn new(num_envs: usize, gamma: f64) -> Self {
        Self {
            rms: RunningMeanStd::new(1),
            returns: vec![0.0; num_envs],
            gamma,
        }
    }

    /// Updates the statistics with this step's rewards and returns them scaled.
    pub fn scale(&mut self, rewards: &[f64], dones: &[bool]) -> Vec<f64> {
        assert_eq!(
            (rewards.len(), dones.len()),
            (self.returns.len(), self.returns.len()),
            "reward scaling was built for {} envs",
            self.returns.len()
        );
        for (ret, r) in self.returns.iter_mut().zip(rewards) {
            *ret = *ret * self.gamma + r;
        }
        self.rms.update(&self.returns);
        let std = (self.rms.var[0] + NORM_EPS).sqrt();
        let out = rewards
            .iter()
            .map(|r| (r / std).clamp(-NORM_CLIP, NORM_CLIP))
            .collect();
        for (ret, &done) in self.returns.iter_mut().zip(dones) {
            if done {
                *ret = 0.0;
            }
        }
        out
    }

    pub fn state(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = self.rms.state(prefix);
        out.push((
            format!("{prefix}.returns"),
            Tensor::from_slice(&self.returns),
        ));
        out
    }

    pub fn load_state(&mut self, prefix: &str, get: &TensorLookup) -> Result<(), String> {
        self.rms.load_state(prefix, get)?;
        let t = get(&format!("{prefix}.returns"), &[self.returns.len() as i64])?;
        if t.kind() != Kind::Double {
            return Err(format!("{prefix}.returns must be f64"));
        }
        self.returns = Vec::<f64>::try_from(t.to_device(Device::Cpu).flatten(0, -1))
            .map_err(|e| format!("{prefix}.returns: {e}"))?;
        Ok(())
    }
}
