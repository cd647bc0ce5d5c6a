//! A GRU shaped for speed in candle: the input projection of a whole
//! `[T·B, in]` sequence is one matmul outside the time loop, and each step
//! does one `[B, H] × [H, 3H]` matmul plus the gate arithmetic. Episode
//! boundaries inside a sequence reset the hidden state through a mask.
//!
//! Gates follow the standard GRU (as PyTorch's):
//! r = σ(x W_r + h U_r), z = σ(x W_z + h U_z), n = tanh(x W_n + r ⊙ (h U_n)),
//! h' = (1 − z) ⊙ n + z ⊙ h.

use super::fused_agg::contiguous;
use candle_core::{CpuStorage, CustomOp3, D, Layout, Module, Result, Shape, Tensor};
use candle_nn::{Init, VarBuilder};

/// The GRU's gate arithmetic fused into one op: from the projected input
/// `xi [B, 3H]`, the projected state `hh [B, 3H]` and the state `h [B, H]`
/// to the new state, with a hand-written backward. It replaces about 14
/// generic candle ops (and their backward passes) per time step.
struct GruGates;

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl CustomOp3 for GruGates {
    fn name(&self) -> &'static str {
        "gru-gates"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (b, h) = l3.shape().dims2()?;
        if l1.shape().dims() != [b, 3 * h] || l2.shape().dims() != [b, 3 * h] {
            candle_core::bail!("gru gates: shapes {:?} {:?} {:?}", l1.shape(), l2.shape(), l3.shape());
        }
        let (xi, hh, hp) = (
            contiguous(s1, l1, "xi")?,
            contiguous(s2, l2, "hh")?,
            contiguous(s3, l3, "h")?,
        );
        let mut out = vec![0f32; b * h];
        for i in 0..b {
            let (x, g, hr) = (
                &xi[i * 3 * h..(i + 1) * 3 * h],
                &hh[i * 3 * h..(i + 1) * 3 * h],
                &hp[i * h..(i + 1) * h],
            );
            for k in 0..h {
                let r = sigmoid(x[k] + g[k]);
                let z = sigmoid(x[h + k] + g[h + k]);
                let n = (x[2 * h + k] + r * g[2 * h + k]).tanh();
                out[i * h + k] = n + z * (hr[k] - n);
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((b, h))))
    }

    fn bwd(
        &self,
        xi: &Tensor,
        hh: &Tensor,
        hp: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (b, h) = hp.dims2()?;
        let x = xi.flatten_all()?.to_vec1::<f32>()?;
        let g = hh.flatten_all()?.to_vec1::<f32>()?;
        let hr = hp.flatten_all()?.to_vec1::<f32>()?;
        let go = grad.flatten_all()?.to_vec1::<f32>()?;
        let mut dxi = vec![0f32; b * 3 * h];
        let mut dhh = vec![0f32; b * 3 * h];
        let mut dh = vec![0f32; b * h];
        for i in 0..b {
            let o = i * 3 * h;
            for k in 0..h {
                let r = sigmoid(x[o + k] + g[o + k]);
                let z = sigmoid(x[o + h + k] + g[o + h + k]);
                let n = (x[o + 2 * h + k] + r * g[o + 2 * h + k]).tanh();
                let gk = go[i * h + k];
                let dz = gk * (hr[i * h + k] - n);
                let dn = gk * (1.0 - z) * (1.0 - n * n);
                let dr = dn * g[o + 2 * h + k] * r * (1.0 - r);
                let dzp = dz * z * (1.0 - z);
                dxi[o + k] = dr;
                dxi[o + h + k] = dzp;
                dxi[o + 2 * h + k] = dn;
                dhh[o + k] = dr;
                dhh[o + h + k] = dzp;
                dhh[o + 2 * h + k] = dn * r;
                dh[i * h + k] = gk * z;
            }
        }
        let dev = hp.device();
        Ok((
            Some(Tensor::from_vec(dxi, (b, 3 * h), dev)?),
            Some(Tensor::from_vec(dhh, (b, 3 * h), dev)?),
            Some(Tensor::from_vec(dh, (b, h), dev)?),
        ))
    }
}

/// GRU weights: input and hidden projections of all three gates at once.
#[derive(Clone, Debug)]
pub struct Gru {
    w_ih: Tensor,
    b_ih: Tensor,
    w_hh: Tensor,
    b_hh: Tensor,
    hidden: usize,
}

impl Gru {
    /// A GRU from `input` to `hidden` units.
    pub fn new(input: usize, hidden: usize, vb: VarBuilder) -> Result<Self> {
        let k = 1.0 / (hidden as f64).sqrt();
        let init = Init::Uniform { lo: -k, up: k };
        Ok(Self {
            w_ih: vb.get_with_hints((input, 3 * hidden), "w_ih", init)?,
            b_ih: vb.get_with_hints(3 * hidden, "b_ih", init)?,
            w_hh: vb.get_with_hints((hidden, 3 * hidden), "w_hh", init)?,
            b_hh: vb.get_with_hints(3 * hidden, "b_hh", init)?,
            hidden,
        })
    }

    /// Hidden size.
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// The input projection `x W + b` for any number of rows.
    pub fn project_input(&self, x: &Tensor) -> Result<Tensor> {
        x.matmul(&self.w_ih)?.broadcast_add(&self.b_ih)
    }

    /// One step from a projected input `xi` (`[B, 3H]`) and state `h` (`[B, H]`).
    pub fn step_projected(&self, xi: &Tensor, h: &Tensor) -> Result<Tensor> {
        let hh = h.matmul(&self.w_hh)?.broadcast_add(&self.b_hh)?;
        xi.contiguous()?
            .apply_op3(&hh.contiguous()?, &h.contiguous()?, GruGates)
    }

    /// The same step composed from generic candle ops (the reference the
    /// fused op is tested against).
    pub fn step_projected_reference(&self, xi: &Tensor, h: &Tensor) -> Result<Tensor> {
        let hd = self.hidden;
        let hh = h.matmul(&self.w_hh)?.broadcast_add(&self.b_hh)?;
        let rz = candle_nn::ops::sigmoid(&(xi.narrow(D::Minus1, 0, 2 * hd)? + hh.narrow(D::Minus1, 0, 2 * hd)?)?)?;
        let r = rz.narrow(D::Minus1, 0, hd)?;
        let z = rz.narrow(D::Minus1, hd, hd)?;
        let n = (xi.narrow(D::Minus1, 2 * hd, hd)? + (r * hh.narrow(D::Minus1, 2 * hd, hd)?)?)?.tanh()?;
        // h' = n + z ⊙ (h − n)
        &n + (z * (h - &n)?)?
    }

    /// One step from a raw input.
    pub fn step(&self, x: &Tensor, h: &Tensor) -> Result<Tensor> {
        self.step_projected(&self.project_input(x)?, h)
    }

    /// Unrolls over a time-major sequence. `xi` is the projected input
    /// `[T·B, 3H]` (row t·B + b), `keep` is `[T·B, 1]` with 0 where an episode
    /// starts at that step (the state is zeroed before the step), `h0` is
    /// `[B, H]`. Returns all states `[T·B, H]` and the last one.
    pub fn unroll(&self, xi: &Tensor, keep: &Tensor, h0: &Tensor, t_len: usize) -> Result<(Tensor, Tensor)> {
        let b = h0.dim(0)?;
        let mut h = h0.clone();
        let mut outs = Vec::with_capacity(t_len);
        let mut steps = Vec::with_capacity(t_len);
        time_slices(xi, t_len, b, &mut steps)?;
        for (t, x) in steps.iter().enumerate() {
            let k = keep.narrow(0, t * b, b)?;
            h = self.step_projected(x, &h.broadcast_mul(&k)?)?;
            outs.push(h.clone());
        }
        Ok((Tensor::cat(&outs, 0)?, h))
    }
}

/// The `t_len` per-step `[B, ·]` slices of a time-major `[T·B, ·]` tensor,
/// cut by halving. The backward pass of a `narrow` pads its gradient to the full size of what it narrowed, so
/// cutting T steps straight off `x` costs T full-size gradients; halving
/// costs one full size per level, log₂ T in all. The gradients are the same
/// (each element receives exactly one nonzero term).
fn time_slices(x: &Tensor, t_len: usize, b: usize, out: &mut Vec<Tensor>) -> Result<()> {
    match t_len {
        0 => Ok(()),
        1 => {
            out.push(x.narrow(0, 0, b)?);
            Ok(())
        }
        _ => {
            let mid = t_len / 2;
            time_slices(&x.narrow(0, 0, mid * b)?, mid, b, out)?;
            time_slices(&x.narrow(0, mid * b, (t_len - mid) * b)?, t_len - mid, b, out)
        }
    }
}

impl Module for Gru {
    /// A single step with a zero state (mostly for tests).
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let h = Tensor::zeros((x.dim(0)?, self.hidden), x.dtype(), x.device())?;
        self.step(x, &h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    #[test]
    fn unroll_matches_stepping_and_resets() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let gru = Gru::new(3, 5, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let (t_len, b) = (4, 2);
        let x = Tensor::randn(0f32, 1.0, (t_len * b, 3), &dev).unwrap();
        // Env 1 starts a new episode at t = 2.
        let keep = Tensor::new(&[[1f32], [1.], [1.], [1.], [1.], [0.], [1.], [1.]], &dev).unwrap();
        let h0 = Tensor::ones((b, 5), DType::F32, &dev).unwrap();
        let (all, last) = gru.unroll(&gru.project_input(&x).unwrap(), &keep, &h0, t_len).unwrap();
        let mut h = h0.clone();
        for t in 0..t_len {
            let mut hs = h.to_vec2::<f32>().unwrap();
            if t == 2 {
                hs[1] = vec![0.0; 5];
            }
            h = gru
                .step(&x.narrow(0, t * b, b).unwrap(), &Tensor::new(hs, &dev).unwrap())
                .unwrap();
            let got = all.narrow(0, t * b, b).unwrap();
            let diff = (got - &h)
                .unwrap()
                .abs()
                .unwrap()
                .max_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap();
            assert!(diff < 1e-6, "step {t}: {diff}");
        }
        let diff = (last - h)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(diff < 1e-6);
    }

    #[test]
    fn fused_gates_match_the_composed_reference_forward_and_backward() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let gru = Gru::new(3, 4, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let x = candle_core::Var::from_tensor(&Tensor::randn(0f32, 1.0, (5, 3), &dev).unwrap()).unwrap();
        let h = candle_core::Var::from_tensor(&Tensor::randn(0f32, 1.0, (5, 4), &dev).unwrap()).unwrap();
        let w = Tensor::randn(0f32, 1.0, (5, 4), &dev).unwrap();
        let xi = gru.project_input(x.as_tensor()).unwrap();
        let a = gru.step_projected(&xi, h.as_tensor()).unwrap();
        let b = gru.step_projected_reference(&xi, h.as_tensor()).unwrap();
        let d = (&a - &b)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(d < 1e-6, "forward {d}");
        let ga = (a * &w).unwrap().sum_all().unwrap().backward().unwrap();
        let gb = (b * &w).unwrap().sum_all().unwrap().backward().unwrap();
        let data = vm.data().lock().unwrap();
        let params: Vec<&Tensor> = vec![
            x.as_tensor(),
            h.as_tensor(),
            data["w_hh"].as_tensor(),
            data["b_ih"].as_tensor(),
        ];
        for t in params {
            let d = (ga.get(t).unwrap() - gb.get(t).unwrap())
                .unwrap()
                .abs()
                .unwrap()
                .max_all()
                .unwrap();
            assert!(d.to_scalar::<f32>().unwrap() < 1e-5, "gradient mismatch");
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let gru = Gru::new(2, 3, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let x = Tensor::new(&[[0.3f32, -0.7], [1.1, 0.2], [-0.4, 0.9], [0.5, 0.5]], &dev).unwrap();
        let keep = Tensor::new(&[[1f32], [1.], [1.], [0.]], &dev).unwrap();
        let h0 = Tensor::new(&[[0.1f32, -0.2, 0.3], [0.0, 0.4, -0.1]], &dev).unwrap();
        let loss = |g: &Gru| -> Tensor {
            let (all, _) = g.unroll(&g.project_input(&x).unwrap(), &keep, &h0, 2).unwrap();
            all.sqr().unwrap().sum_all().unwrap()
        };
        let grads = loss(&gru).backward().unwrap();
        let var = vm.data().lock().unwrap()["w_hh"].clone();
        let analytic = grads.get(var.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
        let base = var.as_tensor().to_vec2::<f32>().unwrap();
        let eps = 1e-2f32;
        for (i, j) in [(0, 0), (1, 4), (2, 8), (0, 6)] {
            let mut plus = base.clone();
            plus[i][j] += eps;
            var.set(&Tensor::new(plus, &dev).unwrap()).unwrap();
            let lp = loss(&gru).to_scalar::<f32>().unwrap();
            let mut minus = base.clone();
            minus[i][j] -= eps;
            var.set(&Tensor::new(minus, &dev).unwrap()).unwrap();
            let lm = loss(&gru).to_scalar::<f32>().unwrap();
            var.set(&Tensor::new(base.clone(), &dev).unwrap()).unwrap();
            let numeric = (lp - lm) / (2.0 * eps);
            assert!(
                (numeric - analytic[i][j]).abs() < 2e-3,
                "({i},{j}): {numeric} vs {}",
                analytic[i][j]
            );
        }
    }
}
