//! AdamW (decoupled weight decay) whose moments can be saved and restored:
//! the VAE's optimiser. Its arithmetic is candle's `AdamW` step for step
//! (a test holds them bit for bit equal), so the VAE trains as it did with
//! candle's, and a killed run resumes with the moments it had.

use anyhow::Result;
use candle_core::backprop::GradStore;
use candle_core::{Tensor, Var};
use std::collections::HashMap;

/// AdamW's settings (candle's `ParamsAdamW` defaults).
#[derive(Clone, Copy, Debug)]
pub struct AdamWConfig {
    /// Learning rate.
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Added to the root of the second moment.
    pub eps: f64,
    /// Decoupled weight decay.
    pub weight_decay: f64,
}

impl Default for AdamWConfig {
    fn default() -> Self {
        Self {
            lr: 0.001,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.01,
        }
    }
}

/// AdamW over named variables, in name order.
#[derive(Debug)]
pub struct AdamW {
    /// Settings; `cfg.lr` may change between steps (a schedule).
    pub cfg: AdamWConfig,
    /// Steps taken.
    pub t: u64,
    vars: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

impl AdamW {
    /// Fresh moments for `vars` (sorted by name here, so their saved state
    /// does not depend on the order they came in).
    pub fn new(mut vars: Vec<(String, Var)>, cfg: AdamWConfig) -> Result<Self> {
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let zeros = |(_, v): &(String, Var)| v.as_tensor().zeros_like();
        Ok(Self {
            cfg,
            t: 0,
            m: vars.iter().map(zeros).collect::<candle_core::Result<_>>()?,
            v: vars.iter().map(zeros).collect::<candle_core::Result<_>>()?,
            vars,
        })
    }

    /// The variables, in name order.
    pub fn vars(&self) -> Vec<Var> {
        self.vars.iter().map(|(_, v)| v.clone()).collect()
    }

    /// Back-propagates `loss` and takes one step.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<()> {
        let grads = loss.backward()?;
        self.step(&grads)
    }

    /// One step on `grads`.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.t += 1;
        let c = self.cfg;
        let scale_m = 1f64 / (1f64 - c.beta1.powi(self.t as i32));
        let scale_v = 1f64 / (1f64 - c.beta2.powi(self.t as i32));
        for (i, (_, theta)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(theta) else { continue };
            let next_m = ((&self.m[i] * c.beta1)? + (g * (1.0 - c.beta1))?)?;
            let next_v = ((&self.v[i] * c.beta2)? + (g.sqr()? * (1.0 - c.beta2))?)?;
            let m_hat = (&next_m * scale_m)?;
            let v_hat = (&next_v * scale_v)?;
            let next_theta = (theta.as_tensor() * (1f64 - c.lr * c.weight_decay))?;
            let adjusted = (m_hat / (v_hat.sqrt()? + c.eps)?)?;
            theta.set(&(next_theta - (adjusted * c.lr)?)?)?;
            self.m[i] = next_m.detach();
            self.v[i] = next_v.detach();
        }
        Ok(())
    }

    /// The moments as named tensors (`adamw.m.{var}`, `adamw.v.{var}`).
    pub fn state(&self) -> HashMap<String, Tensor> {
        let mut out = HashMap::new();
        for ((name, _), (m, v)) in self.vars.iter().zip(self.m.iter().zip(&self.v)) {
            out.insert(format!("adamw.m.{name}"), m.clone());
            out.insert(format!("adamw.v.{name}"), v.clone());
        }
        out
    }

    /// Restores moments saved by [`state`](Self::state) after `t` steps;
    /// every one must be there with its shape.
    pub fn restore(&mut self, state: &HashMap<String, Tensor>, t: u64) -> Result<()> {
        let mut m = Vec::with_capacity(self.vars.len());
        let mut v = Vec::with_capacity(self.vars.len());
        for (name, var) in &self.vars {
            for (key, out) in [(format!("adamw.m.{name}"), &mut m), (format!("adamw.v.{name}"), &mut v)] {
                let s = state
                    .get(&key)
                    .ok_or_else(|| anyhow::anyhow!("resume state lacks {key}"))?;
                anyhow::ensure!(s.dims() == var.dims(), "resume state {key} has the wrong shape");
                out.push(s.clone());
            }
        }
        (self.m, self.v, self.t) = (m, v, t);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use candle_nn::Optimizer;

    fn loss_of(x: &Var, y: &Var) -> Tensor {
        let a = (x.as_tensor().sqr().unwrap() * 3.0).unwrap().sum_all().unwrap();
        let b = (y.as_tensor() - x.as_tensor().sum_all().unwrap().broadcast_as(2).unwrap())
            .unwrap()
            .sqr()
            .unwrap()
            .sum_all()
            .unwrap();
        (a + b).unwrap()
    }

    #[test]
    fn it_steps_as_candles_adamw_does_bit_for_bit_and_resumes_exactly() {
        let dev = Device::Cpu;
        let new = || {
            (
                Var::from_slice(&[0.7f32, -1.3, 2.1], 3, &dev).unwrap(),
                Var::from_slice(&[0.2f32, 5.0], 2, &dev).unwrap(),
            )
        };
        let cfg = AdamWConfig {
            lr: 3e-3,
            weight_decay: 1e-2,
            ..AdamWConfig::default()
        };
        let (x1, y1) = new();
        let mut theirs = candle_nn::AdamW::new(
            vec![x1.clone(), y1.clone()],
            candle_nn::ParamsAdamW {
                lr: cfg.lr,
                weight_decay: cfg.weight_decay,
                ..Default::default()
            },
        )
        .unwrap();
        let (x2, y2) = new();
        let mut ours = AdamW::new(vec![("y".into(), y2.clone()), ("x".into(), x2.clone())], cfg).unwrap();
        for k in 0..7 {
            let lr = cfg.lr * (1.0 - k as f64 / 10.0);
            theirs.set_learning_rate(lr);
            ours.cfg.lr = lr;
            theirs.backward_step(&loss_of(&x1, &y1)).unwrap();
            ours.backward_step(&loss_of(&x2, &y2)).unwrap();
        }
        let bits = |v: &Var| {
            v.as_tensor()
                .to_vec1::<f32>()
                .unwrap()
                .iter()
                .map(|f| f.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&x1), bits(&x2));
        assert_eq!(bits(&y1), bits(&y2));

        // Saved after 7 steps and restored into a fresh optimiser, it goes on
        // as the one never stopped.
        let (x3, y3) = (
            Var::from_tensor(x2.as_tensor()).unwrap(),
            Var::from_tensor(y2.as_tensor()).unwrap(),
        );
        let mut resumed = AdamW::new(vec![("x".into(), x3.clone()), ("y".into(), y3.clone())], ours.cfg).unwrap();
        resumed.restore(&ours.state(), ours.t).unwrap();
        ours.backward_step(&loss_of(&x2, &y2)).unwrap();
        resumed.backward_step(&loss_of(&x3, &y3)).unwrap();
        assert_eq!(bits(&x2), bits(&x3));
        assert_eq!(bits(&y2), bits(&y3));
        let mut partial = ours.state();
        partial.remove("adamw.v.y");
        assert!(resumed.restore(&partial, 1).is_err());
    }
}
