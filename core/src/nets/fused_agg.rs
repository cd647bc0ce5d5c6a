//! A fused candle op for the hot part of the graph encoder: from node
//! messages `src [R, N, H]`, the observer's term `dst [R, H]` and the
//! presence mask `mask [R, N]`, it computes `m = relu(src + dst)` on present
//! nodes and returns `[max_n m, Σ_n m / N]` as `[R, 2H]`, with a hand-written
//! backward (gradient-checked in the tests).
//!
//! Composed from candle's generic ops this took ~10 broadcast/reduce kernels
//! and their backward passes, about 80% of a PPO update; fused it is one pass
//! over the data forward and one backward.

use candle_core::{CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};

struct MaskedMaxMean;

/// The f32 data of a contiguous CPU tensor (custom ops' inputs).
pub(crate) fn contiguous<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let data = s.as_slice::<f32>()?;
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&data[a..b]),
        None => candle_core::bail!("custom op input `{what}` must be contiguous"),
    }
}

impl CustomOp3 for MaskedMaxMean {
    fn name(&self) -> &'static str {
        "masked-max-mean"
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
        let (r, n, h) = l1.shape().dims3()?;
        if l2.shape().dims() != [r, h] || l3.shape().dims() != [r, n] {
            candle_core::bail!(
                "masked aggregation: shapes {:?} {:?} {:?}",
                l1.shape(),
                l2.shape(),
                l3.shape()
            );
        }
        let (src, dst, mask) = (
            contiguous(s1, l1, "src")?,
            contiguous(s2, l2, "dst")?,
            contiguous(s3, l3, "mask")?,
        );
        let (present, starts) = present_runs(mask, r, n);
        let compact: Vec<f32> = present
            .iter()
            .flat_map(|&k| &src[k * h..(k + 1) * h])
            .copied()
            .collect();
        let out = max_mean_forward(&compact, &starts, dst, n, h);
        Ok((CpuStorage::F32(out), Shape::from((r, 2 * h))))
    }

    fn bwd(
        &self,
        src: &Tensor,
        dst: &Tensor,
        mask: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (r, n, h) = src.dims3()?;
        let s = src.flatten_all()?.to_vec1::<f32>()?;
        let d = dst.flatten_all()?.to_vec1::<f32>()?;
        let m = mask.flatten_all()?.to_vec1::<f32>()?;
        let g = grad.flatten_all()?.to_vec1::<f32>()?;
        let (present, starts) = present_runs(&m, r, n);
        let compact: Vec<f32> = present.iter().flat_map(|&k| &s[k * h..(k + 1) * h]).copied().collect();
        let (gc, gd) = max_mean_backward(&compact, &starts, &d, &g, n, h);
        let mut gs = vec![0f32; r * n * h];
        for (row, &k) in present.iter().enumerate() {
            gs[k * h..(k + 1) * h].copy_from_slice(&gc[row * h..(row + 1) * h]);
        }
        let dev = src.device();
        Ok((
            Some(Tensor::from_vec(gs, (r, n, h), dev)?),
            Some(Tensor::from_vec(gd, (r, h), dev)?),
            None,
        ))
    }
}

/// The present nodes of a `[R, N]` mask in compact form: their flat indices
/// (i·N + j, in order) and, per row, where its run starts (`R + 1` entries).
pub(crate) fn present_runs(mask: &[f32], r: usize, n: usize) -> (Vec<usize>, Vec<usize>) {
    let mut present = Vec::with_capacity(r * n);
    let mut starts = Vec::with_capacity(r + 1);
    for i in 0..r {
        starts.push(present.len());
        present.extend((i * n..(i + 1) * n).filter(|&k| mask[k] > 0.0));
    }
    starts.push(present.len());
    (present, starts)
}

/// The aggregation forward on compact rows: `src [P, H]` holds the present
/// nodes, row i's from `starts[i]` to `starts[i + 1]`; `dst [R, H]` →
/// `[R, 2H]`: the max, then the sum over the `n` slots divided by `n`.
pub(crate) fn max_mean_forward(src: &[f32], starts: &[usize], dst: &[f32], n: usize, h: usize) -> Vec<f32> {
    let r = starts.len() - 1;
    let mut out = vec![0f32; r * 2 * h];
    let inv_n = 1.0 / n as f32;
    for (i, o) in out.chunks_exact_mut(2 * h).enumerate() {
        let d = &dst[i * h..(i + 1) * h];
        let (mx, mean) = o.split_at_mut(h);
        for s in src[starts[i] * h..starts[i + 1] * h].chunks_exact(h) {
            for ((m, a), (&sv, &dv)) in mx.iter_mut().zip(mean.iter_mut()).zip(s.iter().zip(d)) {
                let v = (sv + dv).max(0.0);
                *m = m.max(v);
                *a += v;
            }
        }
        mean.iter_mut().for_each(|v| *v *= inv_n);
    }
    out
}

/// All ones where `on`, else all zeros: a lane mask for branch-free selects.
/// The loops store every lane unconditionally; written as `if`, LLVM made
/// the stores conditional and the loops scalar.
#[inline(always)]
pub(crate) fn lane_mask(on: bool) -> u32 {
    (on as u32).wrapping_neg()
}

/// One node's step of the argmax scan, per lane: where `v` is strictly
/// above the running best `b`, it becomes the best and `p` its node. Masks,
/// not branches, for the reason [`lane_mask`] gives.
#[inline(always)]
fn argmax_step(b: &mut f32, a: &mut u32, v: f32, p: u32) {
    let keep = lane_mask(v > *b);
    *b = f32::from_bits((v.to_bits() & keep) | (b.to_bits() & !keep));
    *a = (p & keep) | (*a & !keep);
}

/// [`max_mean_forward`] and [`argmax_runs`] in one pass over the data (the
/// same outputs as the two calls): the forward of a pass that will be
/// differentiated, which then reads `src` once instead of twice.
pub(crate) fn max_mean_forward_arg(
    src: &[f32],
    starts: &[usize],
    dst: &[f32],
    n: usize,
    h: usize,
) -> (Vec<f32>, Vec<u32>) {
    let r = starts.len() - 1;
    let mut out = vec![0f32; r * 2 * h];
    let mut args = vec![u32::MAX; r * h];
    let mut best = vec![0f32; h];
    let inv_n = 1.0 / n as f32;
    for (i, (o, arg)) in out
        .chunks_exact_mut(2 * h)
        .zip(args.chunks_exact_mut(h.max(1)))
        .enumerate()
    {
        let d = &dst[i * h..(i + 1) * h];
        let (mx, mean) = o.split_at_mut(h);
        best.fill(0.0);
        for (p, s) in src[starts[i] * h..starts[i + 1] * h].chunks_exact(h).enumerate() {
            let p = p as u32;
            let lanes = mx
                .iter_mut()
                .zip(mean.iter_mut())
                .zip(best.iter_mut().zip(arg.iter_mut()));
            for (((m, a), (b, ag)), (&sv, &dv)) in lanes.zip(s.iter().zip(d)) {
                let v = sv + dv;
                let relu = v.max(0.0);
                *m = m.max(relu);
                *a += relu;
                // As in `argmax_runs`.
                argmax_step(b, ag, v, p);
            }
        }
        mean.iter_mut().for_each(|v| *v *= inv_n);
    }
    (out, args)
}

/// The aggregation backward on compact rows (as [`max_mean_forward`]):
/// from the output gradient `g [R, 2H]`, the gradients of `src [P, H]` and
/// of `dst [R, H]`. The max's gradient goes to the first node attaining it
/// (none when the max is 0, where the ReLU is flat).
pub(crate) fn max_mean_backward(
    src: &[f32],
    starts: &[usize],
    dst: &[f32],
    g: &[f32],
    n: usize,
    h: usize,
) -> (Vec<f32>, Vec<f32>) {
    let args = argmax_runs(src, starts, dst, h);
    max_mean_backward_with_arg(src, starts, dst, g, n, h, &args)
}

/// Per row and unit, the position in its run of the first present node
/// attaining the max of `relu(src + dst)`, `u32::MAX` where that max is 0
/// (`[R, H]`): which node the max's gradient goes to.
pub(crate) fn argmax_runs(src: &[f32], starts: &[usize], dst: &[f32], h: usize) -> Vec<u32> {
    let r = starts.len() - 1;
    let mut best = vec![0f32; h];
    // u32 like the f32 lanes, and masks instead of branches, so that the
    // loop vectorises (this backward was 8% of an update with branches).
    let mut args = vec![u32::MAX; r * h];
    for (i, arg) in args.chunks_exact_mut(h.max(1)).enumerate() {
        best.fill(0.0);
        let di = &dst[i * h..(i + 1) * h];
        let (lo, hi) = (starts[i], starts[i + 1]);
        for (p, s) in src[lo * h..hi * h].chunks_exact(h).enumerate() {
            let p = p as u32;
            for ((b, a), (&sv, &dv)) in best.iter_mut().zip(arg.iter_mut()).zip(s.iter().zip(di)) {
                argmax_step(b, a, sv + dv, p);
            }
        }
    }
    args
}

/// [`max_mean_backward`] with the max's nodes already known (`args` from
/// [`argmax_runs`], or from the forward pass that found them).
pub(crate) fn max_mean_backward_with_arg(
    src: &[f32],
    starts: &[usize],
    dst: &[f32],
    g: &[f32],
    n: usize,
    h: usize,
    args: &[u32],
) -> (Vec<f32>, Vec<f32>) {
    let r = starts.len() - 1;
    let mut gs = vec![0f32; src.len()];
    let mut gd = vec![0f32; r * h];
    let inv_n = 1.0 / n as f32;
    for i in 0..r {
        let arg = &args[i * h..(i + 1) * h];
        let di = &dst[i * h..(i + 1) * h];
        let (lo, hi) = (starts[i], starts[i + 1]);
        let gmax = &g[i * 2 * h..i * 2 * h + h];
        let gmean = &g[i * 2 * h + h..(i + 1) * 2 * h];
        let gdi = &mut gd[i * h..(i + 1) * h];
        let rows = src[lo * h..hi * h]
            .chunks_exact(h)
            .zip(gs[lo * h..hi * h].chunks_exact_mut(h));
        for (p, (s, gsp)) in rows.enumerate() {
            let p = p as u32;
            let lanes = gsp.iter_mut().zip(gdi.iter_mut()).zip(s.iter().zip(di));
            for (((gs, gd), (&sv, &dv)), ((&gm, &gx), &a)) in lanes.zip(gmean.iter().zip(gmax).zip(arg)) {
                // Masks, not branches (+0 where a lane is off), so that the
                // loop vectorises.
                let v = gm * inv_n + f32::from_bits(gx.to_bits() & lane_mask(a == p));
                // Where the ReLU is flat the gradient is +0, and adding +0
                // leaves every partial sum of `gdi` (which starts at +0) as is.
                let v = f32::from_bits(v.to_bits() & lane_mask(sv + dv > 0.0));
                *gs = v;
                *gd += v;
            }
        }
    }
    (gs, gd)
}

/// `[max_n relu(src + dst)·mask, Σ_n relu(src + dst)·mask / N]` → `[R, 2H]`.
pub fn masked_max_mean(src: &Tensor, dst: &Tensor, mask: &Tensor) -> Result<Tensor> {
    src.contiguous()?
        .apply_op3(&dst.contiguous()?, &mask.contiguous()?, MaskedMaxMean)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::test_util::{max_abs, seeded_normal};
    use candle_core::{D, Device, Var};

    /// The same function composed from candle's generic ops.
    fn reference(src: &Tensor, dst: &Tensor, mask: &Tensor) -> Tensor {
        let n = src.dim(1).unwrap();
        let msg = src.broadcast_add(&dst.unsqueeze(1).unwrap()).unwrap().relu().unwrap();
        let msg = msg.broadcast_mul(&mask.unsqueeze(D::Minus1).unwrap()).unwrap();
        let max = msg.max(1).unwrap();
        let mean = (msg.sum(1).unwrap() / n as f64).unwrap();
        Tensor::cat(&[max, mean], D::Minus1).unwrap()
    }

    #[test]
    fn the_one_pass_forward_gives_the_two_passes_outputs_bit_for_bit() {
        let mut rng = crate::rng::Rng::new(11);
        let (h, n) = (16, 12);
        // Runs of 0..=12 nodes, one of them empty; values rounded to quarters
        // so that ties (the first node must win) and exact zeros occur.
        let lens = [3usize, 0, 12, 1, 7, 5];
        let mut starts = vec![0];
        for l in lens {
            starts.push(starts.last().unwrap() + l);
        }
        let p = *starts.last().unwrap();
        let src: Vec<f32> = (0..p * h).map(|_| (rng.normal() * 4.0).round() as f32 / 4.0).collect();
        let dst: Vec<f32> = (0..lens.len() * h)
            .map(|_| (rng.normal() * 4.0).round() as f32 / 4.0)
            .collect();
        let (out, args) = max_mean_forward_arg(&src, &starts, &dst, n, h);
        let out2 = max_mean_forward(&src, &starts, &dst, n, h);
        let args2 = argmax_runs(&src, &starts, &dst, h);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&out), bits(&out2));
        assert_eq!(args, args2);
        assert!(args.contains(&u32::MAX) && args.iter().any(|&a| a > 0 && a != u32::MAX));
    }

    #[test]
    fn forward_matches_composed_ops_and_gradients_match_finite_differences() {
        let dev = Device::Cpu;
        // Seeded data (candle's randn is not): a finite difference that
        // straddles a relu kink or a change of the max would fail at random.
        let mut rng = crate::rng::Rng::new(7);
        let mut randn = |shape: &[usize]| seeded_normal(&mut rng, shape, 1.0);
        let src = Var::from_tensor(&randn(&[3, 4, 5])).unwrap();
        let dst = Var::from_tensor(&randn(&[3, 5])).unwrap();
        let w = randn(&[3, 10]);
        let mask = Tensor::new(&[[1f32, 0., 1., 1.], [0., 0., 0., 0.], [1., 1., 1., 1.]], &dev).unwrap();
        let fused = masked_max_mean(src.as_tensor(), dst.as_tensor(), &mask).unwrap();
        let refd = reference(src.as_tensor(), dst.as_tensor(), &mask);
        let diff = max_abs(&(&fused - &refd).unwrap());
        assert!(diff < 1e-6, "{diff}");
        // Gradients of a weighted sum, fused vs composed.
        let loss = |t: Tensor| (t * &w).unwrap().sum_all().unwrap();
        let gf = loss(fused).backward().unwrap();
        let gr = loss(refd).backward().unwrap();
        for v in [&src, &dst] {
            let a = gf.get(v.as_tensor()).unwrap();
            let b = gr.get(v.as_tensor()).unwrap();
            let d = max_abs(&(a - b).unwrap());
            assert!(d < 1e-5, "gradient mismatch {d}");
        }
        // And against finite differences on a few entries of src.
        let base = src.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let analytic = gf
            .get(src.as_tensor())
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let eps = 1e-3f32;
        for idx in [0usize, 7, 13, 42, 59] {
            let eval = |delta: f32| {
                let mut x = base.clone();
                x[idx] += delta;
                let t = Tensor::from_vec(x, (3, 4, 5), &dev).unwrap();
                loss(masked_max_mean(&t, dst.as_tensor(), &mask).unwrap())
                    .to_scalar::<f32>()
                    .unwrap()
            };
            let numeric = (eval(eps) - eval(-eps)) / (2.0 * eps);
            assert!(
                (numeric - analytic[idx]).abs() < 1e-2,
                "entry {idx}: {numeric} vs {}",
                analytic[idx]
            );
        }
    }
}
