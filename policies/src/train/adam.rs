//! Adam with global grad-norm clipping, over candle `Var`s, whose moments
//! can be saved and restored (so a killed training run resumes exactly
//! where its last checkpoint left it).

use anyhow::Result;
use candle_core::backprop::GradStore;
use candle_core::{Tensor, Var};
use std::collections::HashMap;

/// Adam state.
#[derive(Debug)]
pub struct Adam {
    /// Learning rate.
    pub lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    /// Steps taken.
    pub t: u64,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

impl Adam {
    /// Fresh moments for `vars`.
    pub fn new(vars: &[Var], lr: f64, eps: f64) -> Result<Self> {
        let zeros = |v: &Var| v.as_tensor().zeros_like();
        Ok(Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
            t: 0,
            m: vars.iter().map(zeros).collect::<candle_core::Result<_>>()?,
            v: vars.iter().map(zeros).collect::<candle_core::Result<_>>()?,
        })
    }

    /// Scales `grads` so their global norm is at most `max_norm`; returns the
    /// norm before scaling.
    pub fn clip_grad_norm(&self, vars: &[Var], grads: &mut GradStore, max_norm: f32) -> Result<f32> {
        let mut sq = 0f32;
        for var in vars {
            if let Some(g) = grads.get(var.as_tensor()) {
                sq += g.sqr()?.sum_all()?.to_scalar::<f32>()?;
            }
        }
        let norm = sq.sqrt();
        let scale = if norm.is_finite() && norm > max_norm {
            (max_norm / (norm + 1e-6)) as f64
        } else {
            1.0
        };
        for var in vars {
            if let Some(g) = grads.remove(var.as_tensor()) {
                grads.insert(var.as_tensor(), (g.detach() * scale)?);
            }
        }
        Ok(norm)
    }

    /// One Adam step.
    pub fn step(&mut self, vars: &[Var], grads: &GradStore) -> Result<()> {
        self.t += 1;
        let bc1 = 1.0 - self.beta1.powi(self.t as i32);
        let bc2 = 1.0 - self.beta2.powi(self.t as i32);
        let step = self.lr * bc2.sqrt() / bc1;
        for (i, var) in vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            // Gradients carry the autograd graph of their minibatch; detach
            // them, or the moments would keep every past graph alive.
            let g = g.detach();
            let m = ((&self.m[i] * self.beta1)? + (&g * (1.0 - self.beta1))?)?;
            let v = ((&self.v[i] * self.beta2)? + (g.sqr()? * (1.0 - self.beta2))?)?;
            let upd = (&m / (v.sqrt()? + self.eps * bc2.sqrt())?)?;
            var.set(&(var.as_tensor().detach() - (upd * step)?)?)?;
            self.m[i] = m;
            self.v[i] = v;
        }
        Ok(())
    }

    /// The moments as named tensors (`adam.m.{i}`, `adam.v.{i}`).
    pub fn state(&self) -> HashMap<String, Tensor> {
        let mut out = HashMap::new();
        for (i, (m, v)) in self.m.iter().zip(&self.v).enumerate() {
            out.insert(format!("adam.m.{i}"), m.clone());
            out.insert(format!("adam.v.{i}"), v.clone());
        }
        out
    }

    /// Restores moments saved by [`state`](Self::state); shapes must match.
    pub fn restore(&mut self, state: &HashMap<String, Tensor>, t: u64) -> Result<()> {
        for i in 0..self.m.len() {
            for (name, slot) in [
                (format!("adam.m.{i}"), &mut self.m[i]),
                (format!("adam.v.{i}"), &mut self.v[i]),
            ] {
                let s = state
                    .get(&name)
                    .ok_or_else(|| anyhow::anyhow!("resume state lacks {name}"))?;
                anyhow::ensure!(s.dims() == slot.dims(), "resume state {name} has the wrong shape");
                *slot = s.clone();
            }
        }
        self.t = t;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn adam_minimises_a_quadratic_and_clipping_bounds_the_norm() {
        let dev = Device::Cpu;
        let x = Var::from_tensor(&Tensor::new(&[3f32, -2.0], &dev).unwrap()).unwrap();
        let vars = vec![x.clone()];
        let mut opt = Adam::new(&vars, 0.1, 1e-8).unwrap();
        for _ in 0..300 {
            let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
            let mut g = loss.backward().unwrap();
            let n = opt.clip_grad_norm(&vars, &mut g, 1.0).unwrap();
            assert!(n.is_finite());
            let clipped = g
                .get(x.as_tensor())
                .unwrap()
                .sqr()
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap();
            assert!(clipped.sqrt() <= 1.0 + 1e-4);
            opt.step(&vars, &g).unwrap();
        }
        let v = x.as_tensor().to_vec1::<f32>().unwrap();
        assert!(v.iter().all(|a| a.abs() < 0.05), "{v:?}");
    }
}
