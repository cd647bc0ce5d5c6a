//! The graph encoder's whole per-node path as one fused candle op: the
//! node encoder `a = relu(x W₁ + b₁)`, the message projection
//! `s = a W₂ + b₂` and the masked max/mean aggregation of
//! `relu(s + dst)` ([`super::fused_agg`]), forward and backward.
//!
//! Composed from candle ops, each of these makes a `[R·N, ·]` tensor (R
//! agents × 12 slots), and the backward pass adds more (ReLU masks, bias
//! reductions, gradient accumulation), each a fresh allocation: the
//! node-level tensors were the largest part of a PPO update. Fused, only the
//! present nodes are computed (absent slots are ~40% of them), the biases
//! ride in the matmuls as a row of ones, and everything is two gemms forward
//! and four backward. The node features are data (no gradient).

use super::cpu_gemm::{gemm, gemm_t};
use super::fused_agg::{
    argmax_runs, contiguous, lane_mask, max_mean_backward_with_arg, max_mean_forward, max_mean_forward_arg,
    present_runs,
};
use candle_core::{CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};

/// Sizes of the fused node path; the presence mask is data, not an input.
struct NodePath {
    /// `[R·N]`, 1 = present.
    mask: Vec<f32>,
    nodes: usize,
    feat: usize,
    node_hidden: usize,
    hidden: usize,
    /// The forward pass's intermediates and the max's nodes, kept for the
    /// backward pass (which otherwise recomputes them: two gemms and a scan).
    saved: std::sync::Mutex<Option<(Parts, Vec<u32>)>>,
    /// Whether the output takes part in an autograd graph (then the forward
    /// keeps what the backward needs).
    keep_for_backward: bool,
}

/// Forward intermediates on the present nodes.
struct Parts {
    /// Indices (i·N + j) of the present nodes, P of them.
    present: Vec<usize>,
    /// Where each agent's present nodes start in the compact rows (R + 1).
    starts: Vec<usize>,
    /// `[P, F + 1]`: the features with a trailing 1.
    x: Vec<f32>,
    /// `[P, NH + 1]`: relu(x W₁ + b₁) with a trailing 1.
    a: Vec<f32>,
    /// `[P, H]`: the messages' pre-activations.
    src: Vec<f32>,
}

impl NodePath {
    fn dims(&self, nodes: &[usize], dst: &[usize], w: &[usize]) -> Result<usize> {
        let (n, f, nh, h) = (self.nodes, self.feat, self.node_hidden, self.hidden);
        let r = dst.first().copied().unwrap_or(0);
        let wlen = (f + 1) * nh + (nh + 1) * h;
        if nodes != [r, n, f] || dst != [r, h] || w != [wlen] || self.mask.len() != r * n {
            candle_core::bail!(
                "fused node path: nodes {nodes:?}, dst {dst:?}, weights {w:?}, mask {} do not fit \
                 [R, {n}, {f}], [R, {h}], [{wlen}]",
                self.mask.len()
            );
        }
        Ok(r)
    }

    /// The packed weights split into `W₁b [F + 1, NH]` and `W₂b [NH + 1, H]`.
    fn split<'a>(&self, w: &'a [f32]) -> (&'a [f32], &'a [f32]) {
        w.split_at((self.feat + 1) * self.node_hidden)
    }

    fn parts(&self, nodes: &[f32], w: &[f32], r: usize) -> Result<Parts> {
        let (n, f, nh, h) = (self.nodes, self.feat, self.node_hidden, self.hidden);
        let (present, starts) = present_runs(&self.mask, r, n);
        let p = present.len();
        if p == 0 {
            return Ok(Parts {
                present,
                starts,
                x: Vec::new(),
                a: Vec::new(),
                src: Vec::new(),
            });
        }
        let mut x = vec![1f32; p * (f + 1)];
        for (row, &k) in present.iter().enumerate() {
            x[row * (f + 1)..row * (f + 1) + f].copy_from_slice(&nodes[k * f..(k + 1) * f]);
        }
        let (w1, w2) = self.split(w);
        // The gemm takes its operands as storages: x and a go in and come
        // back out, never copied (a forward pass without a backward one
        // would only drop them).
        let xs = CpuStorage::F32(x);
        let z = gemm(&xs, &CpuStorage::F32(w1.to_vec()), p, f + 1, nh)?;
        let mut a = vec![1f32; p * (nh + 1)];
        for (ar, zr) in a.chunks_exact_mut(nh + 1).zip(z.chunks_exact(nh)) {
            for (av, &zv) in ar.iter_mut().zip(zr) {
                *av = zv.max(0.0);
            }
        }
        let a_s = CpuStorage::F32(a);
        let src = gemm(&a_s, &CpuStorage::F32(w2.to_vec()), p, nh + 1, h)?;
        let (CpuStorage::F32(x), CpuStorage::F32(a)) = (xs, a_s) else {
            candle_core::bail!("fused node path: its own f32 storages changed type");
        };
        Ok(Parts {
            present,
            starts,
            x,
            a,
            src,
        })
    }
}

impl CustomOp3 for NodePath {
    fn name(&self) -> &'static str {
        "fused-node-path"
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
        let r = self.dims(l1.shape().dims(), l2.shape().dims(), l3.shape().dims())?;
        let (nodes, dst, w) = (
            contiguous(s1, l1, "nodes")?,
            contiguous(s2, l2, "dst")?,
            contiguous(s3, l3, "weights")?,
        );
        let parts = self.parts(nodes, w, r)?;
        // Kept for the backward pass, when there will be one (inference
        // skips the argmax).
        let out = if self.keep_for_backward {
            let (out, args) = max_mean_forward_arg(&parts.src, &parts.starts, dst, self.nodes, self.hidden);
            if let Ok(mut saved) = self.saved.lock() {
                *saved = Some((parts, args));
            }
            out
        } else {
            max_mean_forward(&parts.src, &parts.starts, dst, self.nodes, self.hidden)
        };
        Ok((CpuStorage::F32(out), Shape::from((r, 2 * self.hidden))))
    }

    fn bwd(
        &self,
        nodes: &Tensor,
        dst: &Tensor,
        w: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let r = self.dims(nodes.dims(), dst.dims(), w.dims())?;
        let (f, nh, h) = (self.feat, self.node_hidden, self.hidden);
        let dst_v = dst.flatten_all()?.to_vec1::<f32>()?;
        let w_v = w.flatten_all()?.to_vec1::<f32>()?;
        let g = grad.flatten_all()?.to_vec1::<f32>()?;
        let saved = self.saved.lock().ok().and_then(|mut s| s.take());
        let (parts, args) = match saved {
            Some(s) => s,
            None => {
                let nodes_v = nodes.flatten_all()?.to_vec1::<f32>()?;
                let parts = self.parts(&nodes_v, &w_v, r)?;
                let args = argmax_runs(&parts.src, &parts.starts, &dst_v, h);
                (parts, args)
            }
        };
        let (gs, gd) = max_mean_backward_with_arg(&parts.src, &parts.starts, &dst_v, &g, self.nodes, h, &args);
        let p = parts.present.len();
        let mut gw = vec![0f32; w_v.len()];
        if p > 0 {
            let (_, w2) = self.split(&w_v);
            // Transposed operands are read through strides (gemm_t), not copied.
            let a = CpuStorage::F32(parts.a);
            let gs = CpuStorage::F32(gs);
            // W₂b's gradient (bias in its last row) = aᵀ gs.
            let gw2 = gemm_t(&a, true, &gs, false, nh + 1, p, h)?;
            // Through W₂ (without its bias row) and the first ReLU.
            let w2 = CpuStorage::F32(w2[..nh * h].to_vec());
            let mut gz = gemm_t(&gs, false, &w2, true, p, h, nh)?;
            let a = a.as_slice::<f32>()?;
            for (gzr, ar) in gz.chunks_exact_mut(nh.max(1)).zip(a.chunks_exact(nh + 1)) {
                // A mask, not a conditional store (which kept this loop
                // scalar): +0 where the ReLU was off, as before.
                for (g, &av) in gzr.iter_mut().zip(ar) {
                    *g = f32::from_bits(g.to_bits() & lane_mask(av > 0.0));
                }
            }
            let gw1 = gemm_t(
                &CpuStorage::F32(parts.x),
                true,
                &CpuStorage::F32(gz),
                false,
                f + 1,
                p,
                nh,
            )?;
            let (g1, g2) = gw.split_at_mut(gw1.len());
            g1.copy_from_slice(&gw1);
            g2.copy_from_slice(&gw2);
        }
        let dev = dst.device();
        Ok((
            None,
            Some(Tensor::from_vec(gd, (r, h), dev)?),
            Some(Tensor::from_vec(gw, w_v.len(), dev)?),
        ))
    }
}

/// The weights of `node_enc` and `msg_src` (candle `Linear` layout,
/// `[out, in]` and `[out]`) packed as the op takes them: `[W₁ᵀ; b₁]` then
/// `[W₂ᵀ; b₂]`, flattened. Built with candle ops, so gradients flow back to
/// the layers' variables.
pub fn pack_weights(w1: &Tensor, b1: &Tensor, w2: &Tensor, b2: &Tensor) -> Result<Tensor> {
    let w1b = Tensor::cat(&[&w1.t()?, &b1.unsqueeze(0)?], 0)?.flatten_all()?;
    let w2b = Tensor::cat(&[&w2.t()?, &b2.unsqueeze(0)?], 0)?.flatten_all()?;
    Tensor::cat(&[&w1b, &w2b], 0)
}

/// `[max, mean]` over the present nodes of `relu(relu(x W₁ + b₁) W₂ + b₂ + dst)`
/// → `[R, 2H]`, from `nodes [R, N, F]`, `dst [R, H]`, `mask [R, N]` and the
/// [`pack_weights`] of `node_hidden` and `hidden` units.
pub fn node_path(nodes: &Tensor, dst: &Tensor, mask: &Tensor, packed: &Tensor, node_hidden: usize) -> Result<Tensor> {
    let (_, n, f) = nodes.dims3()?;
    let (_, h) = dst.dims2()?;
    let op = NodePath {
        mask: mask.flatten_all()?.to_vec1::<f32>()?,
        nodes: n,
        feat: f,
        node_hidden,
        hidden: h,
        saved: std::sync::Mutex::new(None),
        keep_for_backward: dst.track_op() || packed.track_op(),
    };
    nodes
        .contiguous()?
        .apply_op3(&dst.contiguous()?, &packed.contiguous()?, op)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::fused_agg::masked_max_mean;
    use crate::nets::test_util::{max_abs, seeded_normal};
    use candle_core::{Device, Var};

    /// The same function composed from candle's ops (the graph encoder's
    /// previous implementation).
    fn reference(nodes: &Tensor, dst: &Tensor, mask: &Tensor, w: [&Tensor; 4]) -> Tensor {
        let (r, n, f) = nodes.dims3().unwrap();
        let x = nodes.reshape((r * n, f)).unwrap();
        let a = x
            .matmul(&w[0].t().unwrap())
            .unwrap()
            .broadcast_add(w[1])
            .unwrap()
            .relu()
            .unwrap();
        let s = a.matmul(&w[2].t().unwrap()).unwrap().broadcast_add(w[3]).unwrap();
        let h = dst.dim(1).unwrap();
        masked_max_mean(&s.reshape((r, n, h)).unwrap(), dst, mask).unwrap()
    }

    #[test]
    fn matches_the_composed_ops_forward_and_backward() {
        let dev = Device::Cpu;
        let mut rng = crate::rng::Rng::new(11);
        let mut randn = |shape: &[usize]| seeded_normal(&mut rng, shape, 1.0);
        let (r, n, f, nh, h) = (3, 4, 5, 6, 7);
        let nodes = randn(&[r, n, f]);
        let dst = Var::from_tensor(&randn(&[r, h])).unwrap();
        let vars: Vec<Var> = [vec![nh, f], vec![nh], vec![h, nh], vec![h]]
            .iter()
            .map(|s| Var::from_tensor(&randn(s)).unwrap())
            .collect();
        let wts: [&Tensor; 4] = [0, 1, 2, 3].map(|i| vars[i].as_tensor());
        // Row 1 has no present node; row 2 all of them.
        let mask = Tensor::new(&[[1f32, 0., 1., 1.], [0., 0., 0., 0.], [1., 1., 1., 1.]], &dev).unwrap();
        let packed = pack_weights(wts[0], wts[1], wts[2], wts[3]).unwrap();
        let fused = node_path(&nodes, dst.as_tensor(), &mask, &packed, nh).unwrap();
        let refd = reference(&nodes, dst.as_tensor(), &mask, wts);
        let d = max_abs(&(&fused - &refd).unwrap());
        assert!(d < 1e-5, "forward {d}");
        let w = randn(&[r, 2 * h]);
        let loss = |t: &Tensor| (t * &w).unwrap().sum_all().unwrap();
        let gf = loss(&fused).backward().unwrap();
        let gr = loss(&refd).backward().unwrap();
        for v in vars.iter().chain([&dst]) {
            let a = gf.get(v.as_tensor()).expect("fused gradient");
            let b = gr.get(v.as_tensor()).expect("composed gradient");
            let d = max_abs(&(a - b).unwrap());
            assert!(d < 1e-4, "gradient of {:?}: {d}", v.dims());
        }
        // And a finite difference on one weight of each layer.
        for (vi, idx) in [(0usize, 3usize), (2, 10), (3, 2)] {
            let base = vars[vi].as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let shape = vars[vi].shape().clone();
            let eval = |delta: f32| {
                let mut x = base.clone();
                x[idx] += delta;
                let t = Tensor::from_vec(x, shape.clone(), &dev).unwrap();
                let mut ws = wts;
                ws[vi] = &t;
                let p = pack_weights(ws[0], ws[1], ws[2], ws[3]).unwrap();
                loss(&node_path(&nodes, dst.as_tensor(), &mask, &p, nh).unwrap())
                    .to_scalar::<f32>()
                    .unwrap()
            };
            let eps = 1e-3f32;
            let numeric = (eval(eps) - eval(-eps)) / (2.0 * eps);
            let analytic = gf
                .get(vars[vi].as_tensor())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()[idx];
            assert!(
                (numeric - analytic).abs() < 1e-2,
                "var {vi}[{idx}]: {numeric} vs {analytic}"
            );
        }
    }

    #[test]
    fn shapes_that_do_not_fit_are_errors() {
        let dev = Device::Cpu;
        let nodes = Tensor::zeros((2, 3, 4), candle_core::DType::F32, &dev).unwrap();
        let dst = Tensor::zeros((2, 5), candle_core::DType::F32, &dev).unwrap();
        let mask = Tensor::ones((2, 3), candle_core::DType::F32, &dev).unwrap();
        let short = Tensor::zeros(7, candle_core::DType::F32, &dev).unwrap();
        assert!(node_path(&nodes, &dst, &mask, &short, 6).is_err());
    }
}
