//! A linear layer `y = x Wᵀ + b` as one candle op with a hand-written
//! backward: one gemm forward, two backward, read through strides, and the
//! bias gradient as a vectorised column sum.
//!
//! Composed, a layer is a matmul, a transposed view and a broadcast add;
//! backward, candle materialises the transposes and reduces the bias
//! gradient over rows with a strided loop (its `sum` over dim 0 was ~7% of
//! a PPO update). The heads, the graph encoder's own-state layer and the
//! GRU's input projection go through this op.

use super::cpu_gemm::gemm_layouts;
use super::fused_agg::contiguous;
use candle_core::{CpuStorage, CustomOp3, DType, Layout, Result, Shape, Storage, Tensor};

/// How the weight is stored.
#[derive(Clone, Copy, Debug, PartialEq)]
enum WeightLayout {
    /// `[out, in]` (candle's and PyTorch's `Linear`).
    OutIn,
    /// `[in, out]` (the GRU's input projection).
    InOut,
}

struct LinearOp(WeightLayout);

impl LinearOp {
    /// `(rows, in, out)` from the shapes, or an error naming them.
    fn dims(&self, x: &[usize], w: &[usize], b: &[usize]) -> Result<(usize, usize, usize)> {
        let (r, i) = match x {
            &[r, i] => (r, i),
            _ => candle_core::bail!("fused linear: input must be [R, in], got {x:?}"),
        };
        let o = match (self.0, w) {
            (WeightLayout::OutIn, &[o, wi]) if wi == i => o,
            (WeightLayout::InOut, &[wi, o]) if wi == i => o,
            _ => candle_core::bail!("fused linear: weight {w:?} does not fit input {x:?} ({:?})", self.0),
        };
        if b != [o] {
            candle_core::bail!("fused linear: bias {b:?} does not fit {o} outputs");
        }
        Ok((r, i, o))
    }
}

impl CustomOp3 for LinearOp {
    fn name(&self) -> &'static str {
        "fused-linear"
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
        let (r, i, o) = self.dims(l1.shape().dims(), l2.shape().dims(), l3.shape().dims())?;
        let b = contiguous(s3, l3, "bias")?;
        // The gemm reads x and W in place, through their layouts.
        let wl = match self.0 {
            WeightLayout::OutIn => l2.transpose(0, 1)?,
            WeightLayout::InOut => l2.clone(),
        };
        let mut y = gemm_layouts(s1, l1, s2, &wl, r, i, o)?;
        for row in y.chunks_exact_mut(o.max(1)) {
            for (v, bv) in row.iter_mut().zip(b) {
                *v += bv;
            }
        }
        Ok((CpuStorage::F32(y), Shape::from((r, o))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (r, i, o) = self.dims(x.dims(), w.dims(), b.dims())?;
        let grad = grad.contiguous()?;
        // The gemms read x, W and the gradient in place, through their
        // layouts (copying them out was a third of an update's memmoves).
        let (xs, xl) = x.storage_and_layout();
        let (ws, wl) = w.storage_and_layout();
        let (gs, gl) = grad.storage_and_layout();
        let (Storage::Cpu(xs), Storage::Cpu(ws), Storage::Cpu(gs)) = (&*xs, &*ws, &*gs) else {
            candle_core::bail!("fused linear: backward needs CPU tensors")
        };
        let gv = contiguous(gs, gl, "gradient")?;
        let mut db = vec![0f32; o];
        for row in gv.chunks_exact(o.max(1)) {
            for (d, g) in db.iter_mut().zip(row) {
                *d += g;
            }
        }
        let (dx, dw) = match self.0 {
            // y = x Wᵀ: dx = g W, dW = gᵀ x.
            WeightLayout::OutIn => (
                gemm_layouts(gs, gl, ws, wl, r, o, i)?,
                gemm_layouts(gs, &gl.transpose(0, 1)?, xs, xl, o, r, i)?,
            ),
            // y = x W: dx = g Wᵀ, dW = xᵀ g.
            WeightLayout::InOut => (
                gemm_layouts(gs, gl, ws, &wl.transpose(0, 1)?, r, o, i)?,
                gemm_layouts(xs, &xl.transpose(0, 1)?, gs, gl, i, r, o)?,
            ),
        };
        let dev = x.device();
        Ok((
            Some(Tensor::from_vec(dx, (r, i), dev)?),
            Some(Tensor::from_vec(dw, w.shape(), dev)?),
            Some(Tensor::from_vec(db, o, dev)?),
        ))
    }
}

fn fused_ok(x: &Tensor) -> bool {
    x.dtype() == DType::F32 && x.device().is_cpu()
}

/// `x Wᵀ + b` for a weight `[out, in]` (candle's `Linear` layout) and a
/// bias `[out]`, `x [R, in]`.
pub fn linear(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
    if !fused_ok(x) {
        return x.matmul(&w.t()?)?.broadcast_add(b);
    }
    if !w.is_contiguous() && w.t()?.is_contiguous() {
        return linear_in_out(x, &w.t()?, b);
    }
    x.contiguous()?
        .apply_op3(&w.contiguous()?, &b.contiguous()?, LinearOp(WeightLayout::OutIn))
}

/// `x W + b` for a weight `[in, out]` and a bias `[out]`, `x [R, in]`.
pub fn linear_in_out(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
    if !fused_ok(x) {
        return x.matmul(w)?.broadcast_add(b);
    }
    if !w.is_contiguous() && w.t()?.is_contiguous() {
        return linear(x, &w.t()?, b);
    }
    x.contiguous()?
        .apply_op3(&w.contiguous()?, &b.contiguous()?, LinearOp(WeightLayout::InOut))
}

/// A `candle_nn::Linear` through [`linear`] (which needs its bias).
pub fn forward(layer: &candle_nn::Linear, x: &Tensor) -> Result<Tensor> {
    match layer.bias() {
        Some(b) => linear(x, layer.weight(), b),
        None => candle_core::Module::forward(layer, x),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::test_util::{max_abs, seeded_normal};
    use candle_core::Var;

    #[test]
    fn matches_the_composed_layer_forward_and_backward() {
        let mut rng = crate::rng::Rng::new(5);
        let (r, i, o) = (9, 7, 5);
        let x = Var::from_tensor(&seeded_normal(&mut rng, &[r, i], 1.0)).unwrap();
        let w = Var::from_tensor(&seeded_normal(&mut rng, &[o, i], 1.0)).unwrap();
        let b = Var::from_tensor(&seeded_normal(&mut rng, &[o], 1.0)).unwrap();
        let g = seeded_normal(&mut rng, &[r, o], 1.0);
        let loss = |y: &Tensor| (y * &g).unwrap().sum_all().unwrap();
        let composed = x
            .as_tensor()
            .matmul(&w.as_tensor().t().unwrap())
            .unwrap()
            .broadcast_add(b.as_tensor())
            .unwrap();
        let gc = loss(&composed).backward().unwrap();
        // Both weight layouts, the second through a transposed weight.
        let wt = w.as_tensor().t().unwrap();
        for (name, y) in [
            (
                "[out, in]",
                linear(x.as_tensor(), w.as_tensor(), b.as_tensor()).unwrap(),
            ),
            (
                "[in, out] view",
                linear_in_out(x.as_tensor(), &wt, b.as_tensor()).unwrap(),
            ),
            (
                "[in, out] contiguous",
                linear_in_out(x.as_tensor(), &wt.contiguous().unwrap(), b.as_tensor()).unwrap(),
            ),
        ] {
            assert!(max_abs(&(&y - &composed).unwrap()) < 1e-5, "{name}: forward");
            if name == "[in, out] contiguous" {
                // The weight here is a copy, not the variable.
                continue;
            }
            let gf = loss(&y).backward().unwrap();
            for (v, what) in [(&x, "x"), (&w, "w"), (&b, "b")] {
                let (a, c) = (gf.get(v.as_tensor()).unwrap(), gc.get(v.as_tensor()).unwrap());
                assert_eq!(a.dims(), c.dims(), "{name}: gradient shape of {what}");
                assert!(max_abs(&(a - c).unwrap()) < 1e-4, "{name}: gradient of {what}");
            }
        }
        // The [in, out] layout's own weight gradient.
        let w2 = Var::from_tensor(&wt.contiguous().unwrap()).unwrap();
        let y = linear_in_out(x.as_tensor(), w2.as_tensor(), b.as_tensor()).unwrap();
        let g2 = loss(&y).backward().unwrap();
        let want = gc.get(w.as_tensor()).unwrap().t().unwrap();
        assert!(max_abs(&(g2.get(w2.as_tensor()).unwrap() - want).unwrap()) < 1e-4);
        // Shapes that do not fit are errors: a [in, out] weight given as
        // [out, in] (in ≠ o here), a bias of the wrong length.
        assert_ne!(i, o);
        assert!(linear(x.as_tensor(), &wt.contiguous().unwrap(), b.as_tensor()).is_err());
        assert!(
            linear(
                x.as_tensor(),
                w.as_tensor(),
                &x.as_tensor().narrow(0, 0, 1).unwrap().squeeze(0).unwrap()
            )
            .is_err()
        );
    }
}
