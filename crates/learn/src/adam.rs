//! Adam written out on tensors (PyTorch's algorithm and defaults: betas 0.9/0.999, eps 1e-8,
//! no weight decay) so that its moments can be checkpointed and a resumed run continues
//! exactly; tch's C++ optimizers do not expose their state.

use tch::{Kind, Tensor};

/// Looks a checkpoint tensor up by name and expected shape.
pub type TensorLookup<'a> = dyn Fn(&str, &[i64]) -> Result<Tensor, String> + 'a;

pub struct Adam {
    params: Vec<Tensor>,
    exp_avg: Vec<Tensor>,
    exp_avg_sq: Vec<Tensor>,
    pub steps: i64,
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl Adam {
    pub fn new(params: Vec<Tensor>, lr: f64) -> Self {
        let zeros = |p: &Tensor| p.zeros_like().set_requires_grad(false);
        Self {
            exp_avg: params.iter().map(zeros).collect(),
            exp_avg_sq: params.iter().map(zeros).collect(),
            params,
            steps: 0,
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }

    pub fn zero_grad(&mut self) {
        for p in &mut self.params {
            p.zero_grad();
        }
    }

    /// `zero_grad`, `loss.backward()`, then one Adam step.
    pub fn minimize(&mut self, loss: &Tensor) {
        self.zero_grad();
        loss.backward();
        self.step();
    }

    pub fn step(&mut self) {
        self.steps += 1;
        let t = self.steps as f64;
        let bias1 = 1.0 - self.beta1.powf(t);
        let bias2_sqrt = (1.0 - self.beta2.powf(t)).sqrt();
        tch::no_grad(|| {
            for ((p, m), v) in self.params.iter().zip(&self.exp_avg).zip(&self.exp_avg_sq) {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let _ = m.shallow_clone().lerp_(&g, 1.0 - self.beta1);
                let mut v_mut = v.shallow_clone();
                v_mut *= self.beta2;
                let _ = v.shallow_clone().addcmul_(&(&g * (1.0 - self.beta2)), &g);
                let denom = (v.sqrt() / bias2_sqrt) + self.eps;
                let _ = p
                    .shallow_clone()
                    .addcdiv_(&(m * (-self.lr / bias1)), &denom);
            }
        });
    }

    /// Moments and step count as named tensors, for checkpoints.
    pub fn state(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = vec![(
            format!("{prefix}.steps"),
            Tensor::from_slice(&[self.steps]).to_kind(Kind::Int64),
        )];
        for (i, (m, v)) in self.exp_avg.iter().zip(&self.exp_avg_sq).enumerate() {
            out.push((format!("{prefix}.exp_avg.{i}"), m.shallow_clone()));
            out.push((format!("{prefix}.exp_avg_sq.{i}"), v.shallow_clone()));
        }
        out
    }

    /// Restores [`Adam::state`]; `get` looks a tensor up by name.
    pub fn load_state(&mut self, prefix: &str, get: &TensorLookup) -> Result<(), String> {
        let steps = get(&format!("{prefix}.steps"), &[1])?;
        self.steps = steps.int64_value(&[0]);
        for (i, (m, v)) in self.exp_avg.iter().zip(&self.exp_avg_sq).enumerate() {
            let shape = m.size();
            let src_m = get(&format!("{prefix}.exp_avg.{i}"), &shape)?;
            let src_v = get(&format!("{prefix}.exp_avg_sq.{i}"), &shape)?;
            tch::no_grad(|| {
                m.shallow_clone().copy_(&src_m);
                v.shallow_clone().copy_(&src_v);
            });
        }
        Ok(())
    }
}
