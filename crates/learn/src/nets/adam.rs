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
    /// One work buffer per parameter, made at the first step and reused: the update
    /// allocates nothing (large temporaries cost a fresh mmap and page faults each time).
    scratch: Vec<Option<Tensor>>,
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
            scratch: params.iter().map(|_| None).collect(),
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

    /// One Adam step on the gradient of `loss` with respect to this optimiser's parameters.
    /// Same update as `zero_grad`, `loss.backward()`, `step`, but the gradients are returned by
    /// the autograd engine instead of being accumulated into zeroed `.grad` buffers (PyTorch's
    /// `zero_grad(set_to_none=True)`), and weight gradients of other networks the loss passes
    /// through (the critic, in an actor loss) are not computed at all. `.grad` is left as is.
    pub fn minimize(&mut self, loss: &Tensor) {
        let grads = Tensor::run_backward(&[loss], &self.params, false, false);
        self.apply(&grads);
    }

    /// One Adam step on the parameters' `.grad`.
    pub fn step(&mut self) {
        let grads: Vec<Tensor> = self.params.iter().map(Tensor::grad).collect();
        self.apply(&grads);
    }

    /// PyTorch's single-tensor Adam, in place: `m ← lerp(m, g, 1-β1)`, `v ← lerp(v, g², 1-β2)`,
    /// `p ← p − lr/(1-β1ᵗ) · m / (√v/√(1-β2ᵗ) + ε)`; the step size is folded into the
    /// denominator because tch's `addcdiv_` has no scale argument.
    fn apply(&mut self, grads: &[Tensor]) {
        self.steps += 1;
        let t = self.steps as f64;
        let bias1 = 1.0 - self.beta1.powf(t);
        let bias2_sqrt = (1.0 - self.beta2.powf(t)).sqrt();
        let (denom_scale, denom_shift) =
            (-bias1 / (self.lr * bias2_sqrt), -self.eps * bias1 / self.lr);
        tch::no_grad(|| {
            for (i, g) in grads.iter().enumerate() {
                if !g.defined() {
                    continue;
                }
                let (p, m, v) = (&self.params[i], &self.exp_avg[i], &self.exp_avg_sq[i]);
                let s = self.scratch[i].get_or_insert_with(|| v.empty_like());
                let _ = m.shallow_clone().lerp_(g, 1.0 - self.beta1);
                let _ = g.mul_out(s, g);
                let _ = v.shallow_clone().lerp_(s, 1.0 - self.beta2);
                let _ = v.sqrt_out(s);
                *s *= denom_scale;
                *s += denom_shift;
                let _ = p.shallow_clone().addcdiv_(m, s);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Adam on `f(p) = Σ c·p²` written out in f64, step by step.
    fn reference(p0: &[f64], c: f64, lr: f64, steps: usize) -> Vec<f64> {
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8);
        let mut p = p0.to_vec();
        let (mut m, mut v) = (vec![0.0; p.len()], vec![0.0; p.len()]);
        for t in 1..=steps {
            for j in 0..p.len() {
                let g = 2.0 * c * p[j];
                m[j] = b1 * m[j] + (1.0 - b1) * g;
                v[j] = b2 * v[j] + (1.0 - b2) * g * g;
                let mhat = m[j] / (1.0 - b1.powi(t as i32));
                let vhat = v[j] / (1.0 - b2.powi(t as i32));
                p[j] -= lr * mhat / (vhat.sqrt() + eps);
            }
        }
        p
    }

    #[test]
    fn minimize_and_step_follow_adam_and_agree() {
        let p0 = [0.5f64, -1.5, 2.0, 1e-3];
        let expect = reference(&p0, 3.0, 0.05, 20);
        let mut results = Vec::new();
        for use_step in [false, true] {
            let p = Tensor::from_slice(&p0.map(|x| x as f32)).set_requires_grad(true);
            let mut opt = Adam::new(vec![p.shallow_clone()], 0.05);
            for _ in 0..20 {
                let loss = (&p * &p * 3.0).sum(Kind::Float);
                if use_step {
                    opt.zero_grad();
                    loss.backward();
                    opt.step();
                } else {
                    opt.minimize(&loss);
                }
            }
            let got: Vec<f32> = Vec::try_from(&p).unwrap();
            for (g, e) in got.iter().zip(&expect) {
                assert!((*g as f64 - e).abs() < 1e-5, "{got:?} vs {expect:?}");
            }
            assert_eq!(opt.steps, 20);
            results.push(got);
        }
        assert_eq!(results[0], results[1]);
    }

    #[test]
    fn minimize_leaves_parameters_outside_the_loss_alone() {
        let used = Tensor::from_slice(&[1.0f32]).set_requires_grad(true);
        let unused = Tensor::from_slice(&[2.0f32]).set_requires_grad(true);
        let mut opt = Adam::new(vec![used.shallow_clone(), unused.shallow_clone()], 0.1);
        opt.minimize(&(&used * 2.0).sum(Kind::Float));
        assert!(used.double_value(&[0]) < 1.0);
        assert_eq!(unused.double_value(&[0]), 2.0);
    }
}
