//! A GRU shaped for speed in candle: the input projection of a whole
//! `[T·B, in]` sequence is one matmul outside the time loop, and the whole
//! recurrence over the `T` steps is one fused op (`GruSeq`) with a
//! hand-written backward (BPTT), so an unroll costs a handful of candle ops
//! instead of ~10 per step (the per-op overhead dominated PPO updates).
//! Episode boundaries inside a sequence reset the hidden state through a mask.
//! The step-by-step unroll ([`Gru::unroll_stepwise`]) is kept as the
//! reference the fused op is tested and benchmarked against.
//!
//! Gates follow the standard GRU (as PyTorch's):
//! r = σ(x W_r + h U_r), z = σ(x W_z + h U_z), n = tanh(x W_n + r ⊙ (h U_n)),
//! h' = (1 − z) ⊙ n + z ⊙ h. The fused ops' σ and tanh are the vectorisable
//! approximations of [`super::fast_math`]; the reference unroll uses candle's.

use super::cpu_gemm::{gemm, gemm_t};
use super::fast_math::{sigmoid, tanh};
use super::fused_agg::contiguous;
use candle_core::{CpuStorage, CustomOp3, D, Layout, Module, Result, Shape, Tensor};
use candle_nn::{Init, VarBuilder};

/// The GRU's gate arithmetic fused into one op: from the projected input
/// `xi [B, 3H]`, the projected state `hh [B, 3H]` and the state `h [B, H]`
/// to the new state, with a hand-written backward. It replaces about 14
/// generic candle ops (and their backward passes) per time step.
struct GruGates;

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
        let rows = out
            .chunks_exact_mut(h.max(1))
            .zip(xi.chunks_exact(3 * h.max(1)))
            .zip(hh.chunks_exact(3 * h.max(1)))
            .zip(hp.chunks_exact(h.max(1)));
        for (((o, x), g), hr) in rows {
            // The three gates as slices of their own, zipped: no index to
            // check, so the loop vectorises (the same arithmetic per element).
            let (xr, xz, xn) = (&x[..h], &x[h..2 * h], &x[2 * h..]);
            let (gr, gz, gn) = (&g[..h], &g[h..2 * h], &g[2 * h..]);
            let gates = xr.iter().zip(gr).zip(xz.iter().zip(gz)).zip(xn.iter().zip(gn)).zip(hr);
            for (o, ((((xr, gr), (xz, gz)), (xn, gn)), hk)) in o.iter_mut().zip(gates) {
                let r = sigmoid(xr + gr);
                let z = sigmoid(xz + gz);
                let n = tanh(xn + r * gn);
                *o = n + z * (hk - n);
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
                let n = tanh(x[o + 2 * h + k] + r * g[o + 2 * h + k]);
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

/// Slots of the fused sequence op's output `[SEQ_SLOTS, T·B, H]`: the states
/// and the gate values the backward pass needs (stored rather than recomputed,
/// which would cost a third matmul per step).
const SEQ_SLOTS: usize = 5;
const SLOT_H: usize = 0;
const SLOT_R: usize = 1;
const SLOT_Z: usize = 2;
const SLOT_N: usize = 3;
/// The recurrent projection's n-part `h U_n + b_n` (r multiplies it).
const SLOT_GN: usize = 4;

/// The whole GRU recurrence over `T` steps as one op. Inputs: the projected
/// input `xi [T·B, 3H]` (row t·B + b), the start state `h0 [B, H]` and the
/// recurrent weights with their bias as a last row, `wb [H + 1, 3H]`. The
/// keep mask is data, not an input: nothing differentiates it.
///
/// The output is `[SEQ_SLOTS, T·B, H]`; only slot [`SLOT_H`] (the states) is
/// differentiable: the wrapper never exposes the gate slots, and the backward
/// ignores their gradients.
struct GruSeq {
    /// `[T·B]`: the state is multiplied by this before step t (0 = reset).
    keep: Vec<f32>,
    t_len: usize,
}

impl GruSeq {
    /// `(T, B, H)` from the inputs' shapes, or an error naming them.
    fn dims(&self, xi: &[usize], h0: &[usize], wb: &[usize]) -> Result<(usize, usize, usize)> {
        let (t, b, h) = match h0 {
            &[b, h] => (self.t_len, b, h),
            _ => candle_core::bail!("gru sequence: h0 must be [B, H], got {h0:?}"),
        };
        if t == 0 || xi != [t * b, 3 * h] || wb != [h + 1, 3 * h] || self.keep.len() != t * b {
            candle_core::bail!(
                "gru sequence: xi {xi:?}, h0 {h0:?}, wb {wb:?}, keep {} do not fit {t} steps",
                self.keep.len()
            );
        }
        Ok((t, b, h))
    }

    /// The masked previous state of row `i` at step `t`.
    fn prev_state<'a>(t: usize, b: usize, h: usize, i: usize, h0: &'a [f32], states: &'a [f32]) -> &'a [f32] {
        if t == 0 {
            &h0[i * h..(i + 1) * h]
        } else {
            let row = (t - 1) * b + i;
            &states[row * h..(row + 1) * h]
        }
    }
}

/// One row's lanes of the sequence backward: from the state's gradient
/// `dh = go + carry` and the forward's gates, the gate gradients (into
/// `dx`, the input projection's, and `dg`, the recurrent one's), the masked
/// previous state `hp` and `dh ⊙ z`. Its own function so that its slices are
/// arguments, which LLVM knows do not overlap: inline, the loop stayed
/// scalar.
#[inline(never)]
fn bwd_lanes(
    kp: f32,
    prev: &[f32],
    [go, carry, r, z, n, gn]: [&[f32]; 6],
    hp: &mut [f32],
    [xr, xz, xn]: [&mut [f32]; 3],
    [gr, gz, gnn]: [&mut [f32]; 3],
    dzh: &mut [f32],
) {
    let h = hp.len();
    let (prev, go, carry, r, z, n, gn) = (&prev[..h], &go[..h], &carry[..h], &r[..h], &z[..h], &n[..h], &gn[..h]);
    let (xr, xz, xn, gr, gz, gnn, dzh) = (
        &mut xr[..h],
        &mut xz[..h],
        &mut xn[..h],
        &mut gr[..h],
        &mut gz[..h],
        &mut gnn[..h],
        &mut dzh[..h],
    );
    for k in 0..h {
        let dh = go[k] + carry[k];
        let (r, z, n, gn) = (r[k], z[k], n[k], gn[k]);
        let hpk = kp * prev[k];
        hp[k] = hpk;
        let dz = dh * (hpk - n);
        let dn = dh * (1.0 - z) * (1.0 - n * n);
        let dr = dn * gn * r * (1.0 - r);
        let dzp = dz * z * (1.0 - z);
        xr[k] = dr;
        xz[k] = dzp;
        xn[k] = dn;
        gr[k] = dr;
        gz[k] = dzp;
        gnn[k] = dn * r;
        dzh[k] = dh * z;
    }
}

impl CustomOp3 for GruSeq {
    fn name(&self) -> &'static str {
        "gru-sequence"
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
        let (t_len, b, h) = self.dims(l1.shape().dims(), l2.shape().dims(), l3.shape().dims())?;
        let (xi, h0, wb) = (
            contiguous(s1, l1, "xi")?,
            contiguous(s2, l2, "h0")?,
            contiguous(s3, l3, "wb")?,
        );
        let h3 = 3 * h;
        let (w, bias) = wb.split_at(h * h3);
        let rows = t_len * b;
        let mut out = vec![0f32; SEQ_SLOTS * rows * h];
        let (states, gates) = out.split_at_mut(rows * h);
        let (rs, gates) = gates.split_at_mut(rows * h);
        let (zs, gates) = gates.split_at_mut(rows * h);
        let (ns, gns) = gates.split_at_mut(rows * h);
        let w = CpuStorage::F32(w.to_vec());
        for t in 0..t_len {
            let mut hp = vec![0f32; b * h];
            for i in 0..b {
                let k = self.keep[t * b + i];
                let prev = GruSeq::prev_state(t, b, h, i, h0, states);
                for (d, s) in hp[i * h..(i + 1) * h].iter_mut().zip(prev) {
                    *d = k * s;
                }
            }
            let hp = CpuStorage::F32(hp);
            // g = hp U (+ the bias below).
            let g = gemm(&hp, &w, b, h, h3)?;
            let hp = hp.as_slice::<f32>()?;
            let (b_r, b_z, b_n) = (&bias[..h], &bias[h..2 * h], &bias[2 * h..h3]);
            for i in 0..b {
                let row = t * b + i;
                let x = &xi[row * h3..(row + 1) * h3];
                let gi = &g[i * h3..(i + 1) * h3];
                let (x_r, x_z, x_n) = (&x[..h], &x[h..2 * h], &x[2 * h..h3]);
                let (g_r, g_z, g_n) = (&gi[..h], &gi[h..2 * h], &gi[2 * h..h3]);
                let hpi = &hp[i * h..(i + 1) * h];
                let o = row * h..(row + 1) * h;
                let (st, r_o, z_o) = (&mut states[o.clone()], &mut rs[o.clone()], &mut zs[o.clone()]);
                let (n_o, gn_o) = (&mut ns[o.clone()], &mut gns[o]);
                // Equal-length slices: no bounds checks, so this vectorises.
                for k in 0..h {
                    let r = sigmoid(x_r[k] + g_r[k] + b_r[k]);
                    let z = sigmoid(x_z[k] + g_z[k] + b_z[k]);
                    let gn = g_n[k] + b_n[k];
                    let n = tanh(x_n[k] + r * gn);
                    st[k] = n + z * (hpi[k] - n);
                    r_o[k] = r;
                    z_o[k] = z;
                    n_o[k] = n;
                    gn_o[k] = gn;
                }
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((SEQ_SLOTS, rows, h))))
    }

    fn bwd(
        &self,
        xi: &Tensor,
        h0: &Tensor,
        wb: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (t_len, b, h) = self.dims(xi.dims(), h0.dims(), wb.dims())?;
        let (h3, rows) = (3 * h, t_len * b);
        let h0v = h0.flatten_all()?.to_vec1::<f32>()?;
        let wbv = wb.flatten_all()?.to_vec1::<f32>()?;
        // The forward's output (states and gates) read in place: copying it
        // out was a sixth of an update's memmoves.
        let res = res.contiguous()?;
        let (res_storage, res_layout) = res.storage_and_layout();
        let candle_core::Storage::Cpu(res_cpu) = &*res_storage else {
            candle_core::bail!("gru sequence: backward needs CPU tensors")
        };
        let outv = super::fused_agg::contiguous(res_cpu, res_layout, "gru sequence output")?;
        // Only the states' gradient: the gate slots are never exposed.
        let go = grad.narrow(0, SLOT_H, 1)?.flatten_all()?.to_vec1::<f32>()?;
        let slot = |s: usize| &outv[s * rows * h..(s + 1) * rows * h];
        let (states, rs, zs, ns, gns) = (slot(SLOT_H), slot(SLOT_R), slot(SLOT_Z), slot(SLOT_N), slot(SLOT_GN));
        let mut wt = vec![0f32; h3 * h];
        for k in 0..h {
            for j in 0..h3 {
                wt[j * h + k] = wbv[k * h3 + j];
            }
        }
        let wt = CpuStorage::F32(wt);
        let mut dxi = vec![0f32; rows * h3];
        // The recurrent weights' gradient Σ_t hp_tᵀ dg_t is one gemm after
        // the loop, from every step's hp ([T·B, H], read transposed) and dg.
        let mut hp_all = vec![0f32; rows * h];
        let mut dg_all = vec![0f32; rows * h3];
        // carry: dL/dh_t from the later steps, already through their keep mask.
        let mut carry = vec![0f32; b * h];
        let mut dz_h = vec![0f32; b * h];
        for t in (0..t_len).rev() {
            let mut dg = vec![0f32; b * h3];
            for i in 0..b {
                let row = t * b + i;
                let kp = self.keep[row];
                let prev = &GruSeq::prev_state(t, b, h, i, &h0v, states)[..h];
                let (o, c) = (row * h, i * h);
                let (xr, x) = dxi[row * h3..][..h3].split_at_mut(h);
                let (xz, xn) = x.split_at_mut(h);
                let (gr, g) = dg[i * h3..][..h3].split_at_mut(h);
                let (gz, gnn) = g.split_at_mut(h);
                bwd_lanes(
                    kp,
                    prev,
                    [
                        &go[o..][..h],
                        &carry[c..][..h],
                        &rs[o..][..h],
                        &zs[o..][..h],
                        &ns[o..][..h],
                        &gns[o..][..h],
                    ],
                    &mut hp_all[o..][..h],
                    [xr, xz, xn],
                    [gr, gz, gnn],
                    &mut dz_h[c..][..h],
                );
            }
            dg_all[t * b * h3..(t + 1) * b * h3].copy_from_slice(&dg);
            // dL/dhp = dh ⊙ z + dg Uᵀ, then through this step's keep mask.
            let dgu = gemm(&CpuStorage::F32(dg), &wt, b, h3, h)?;
            for i in 0..b {
                let kp = self.keep[t * b + i];
                for k in 0..h {
                    carry[i * h + k] = kp * (dz_h[i * h + k] + dgu[i * h + k]);
                }
            }
        }
        let mut db = vec![0f32; h3];
        for row in dg_all.chunks_exact(h3) {
            for (d, g) in db.iter_mut().zip(row) {
                *d += g;
            }
        }
        let mut dwb = gemm_t(
            &CpuStorage::F32(hp_all),
            true,
            &CpuStorage::F32(dg_all),
            false,
            h,
            rows,
            h3,
        )?;
        dwb.extend_from_slice(&db);
        let dev = xi.device();
        Ok((
            Some(Tensor::from_vec(dxi, (rows, h3), dev)?),
            Some(Tensor::from_vec(carry, (b, h), dev)?),
            Some(Tensor::from_vec(dwb, (h + 1, h3), dev)?),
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
    /// `[W_hh; b_hh]` as the sequence op takes it, packed once by
    /// [`Gru::freeze`] for weights that no longer change.
    frozen_wb: Option<Tensor>,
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
            frozen_wb: None,
        })
    }

    /// A GRU over existing weights in PyTorch's (and `candle_nn::rnn::GRU`'s)
    /// layout: `w_ih [3H, in]`, `w_hh [3H, H]`, biases `[3H]`, gates in the
    /// same r, z, n order. The weights are used as transposed views, so a
    /// model whose variables train in place sees their current values.
    pub fn from_torch_layout(w_ih: &Tensor, b_ih: &Tensor, w_hh: &Tensor, b_hh: &Tensor) -> Result<Self> {
        let (h3, _) = w_ih.dims2()?;
        let hidden = h3 / 3;
        if h3 % 3 != 0 || w_hh.dims() != [h3, hidden] || b_ih.dims() != [h3] || b_hh.dims() != [h3] {
            candle_core::bail!(
                "gru weights: w_ih {:?}, w_hh {:?}, b_ih {:?}, b_hh {:?} are not one GRU",
                w_ih.dims(),
                w_hh.dims(),
                b_ih.dims(),
                b_hh.dims()
            );
        }
        Ok(Self {
            w_ih: w_ih.t()?,
            b_ih: b_ih.clone(),
            w_hh: w_hh.t()?,
            b_hh: b_hh.clone(),
            hidden,
            frozen_wb: None,
        })
    }

    /// Packs the recurrent weights for [`unroll`](Self::unroll) once, for a
    /// network whose weights no longer change (a loaded checkpoint), instead
    /// of on every call. A network that still trains must not be frozen: it
    /// would keep unrolling with the weights it had here.
    pub fn freeze(&mut self) -> Result<()> {
        self.frozen_wb = Some(self.recurrent_packed()?.detach());
        Ok(())
    }

    fn recurrent_packed(&self) -> Result<Tensor> {
        Tensor::cat(&[&self.w_hh, &self.b_hh.unsqueeze(0)?], 0)
    }

    /// Hidden size.
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// The input projection `x W + b` for any number of rows.
    pub fn project_input(&self, x: &Tensor) -> Result<Tensor> {
        super::fused_linear::linear_in_out(x, &self.w_ih, &self.b_ih)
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

    /// Unrolls over a time-major sequence with the fused `GruSeq` op.
    /// `xi` is the projected input `[T·B, 3H]` (row t·B + b), `keep` is
    /// `[T·B, 1]` with 0 where an episode starts at that step (the state is
    /// multiplied by it before the step), `h0` is `[B, H]`. Returns all states
    /// `[T·B, H]` and the last one.
    pub fn unroll(&self, xi: &Tensor, keep: &Tensor, h0: &Tensor, t_len: usize) -> Result<(Tensor, Tensor)> {
        let b = h0.dim(0)?;
        if keep.elem_count() != t_len * b {
            candle_core::bail!("gru unroll: keep {:?} does not fit {t_len} steps of {b}", keep.dims());
        }
        let op = GruSeq {
            keep: keep.flatten_all()?.to_vec1::<f32>()?,
            t_len,
        };
        let wb = match &self.frozen_wb {
            Some(wb) => wb.clone(),
            None => self.recurrent_packed()?,
        };
        let out = xi.contiguous()?.apply_op3(&h0.contiguous()?, &wb, op)?;
        // Slot 0 of a contiguous [slots, T·B, H] is itself contiguous.
        let all = out.narrow(0, SLOT_H, 1)?.squeeze(0)?;
        let last = all.narrow(0, (t_len - 1) * b, b)?;
        Ok((all, last))
    }

    /// The same unroll step by step (one matmul and one fused gate op per
    /// step): the reference [`unroll`](Self::unroll) is tested and
    /// benchmarked against.
    pub fn unroll_stepwise(&self, xi: &Tensor, keep: &Tensor, h0: &Tensor, t_len: usize) -> Result<(Tensor, Tensor)> {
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
#[path = "gru_tests.rs"]
mod tests;
