//! Recurrent PPO (`method.md` §6, [L] §10.1): clipped surrogate, clipped
//! value loss, entropy bonus, global grad-norm clipping and Adam, over
//! minibatches of whole `[T, B_mb]` sequences so the GRU is trained by
//! backpropagation through each rollout chunk. An optional extra loss term
//! (the guided meta-policy's KL regulariser) hooks in per minibatch.

use crate::adam::Adam;
use anyhow::{Context, Result, bail};
use candle_core::{D, DType, Device, Tensor, Var};
use tjunction_core::nets::policy_net::{NetInputs, PolicyNet};
use tjunction_core::rng::Rng;

use crate::rollout::Rollout;

/// PPO hyper-parameters.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct PpoConfig {
    /// Discount.
    pub gamma: f32,
    /// GAE λ.
    pub lambda: f32,
    /// Surrogate and value clipping.
    pub clip: f32,
    /// Passes over each rollout.
    pub epochs: usize,
    /// Minibatches per pass (the agents are split between them).
    pub minibatches: usize,
    /// Value loss weight.
    pub value_coef: f32,
    /// Entropy bonus weight.
    pub entropy_coef: f32,
    /// Global gradient-norm limit.
    pub max_grad_norm: f32,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            epochs: 5,
            minibatches: 2,
            value_coef: 0.5,
            entropy_coef: 0.01,
            max_grad_norm: 0.5,
        }
    }
}

/// Statistics of one update (means over minibatches).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct UpdateStats {
    /// Surrogate policy loss.
    pub policy_loss: f32,
    /// Value loss.
    pub value_loss: f32,
    /// Policy entropy.
    pub entropy: f32,
    /// Approximate KL(old ‖ new).
    pub approx_kl: f32,
    /// Fraction of samples whose ratio was clipped.
    pub clip_frac: f32,
    /// Extra loss term (0 when unused).
    pub extra_loss: f32,
    /// Gradient norm before clipping.
    pub grad_norm: f32,
}

/// Builds network inputs from `(obs rows, extra)` tensors of a minibatch.
pub type InputFn<'a> = dyn Fn(&Tensor, &Tensor) -> candle_core::Result<NetInputs> + 'a;

/// An extra loss on a minibatch: gets the minibatch inputs, GRU outputs
/// `[R, H]`, the new logits and the validity mask, returns a scalar.
pub type ExtraLossFn<'a> = dyn Fn(&NetInputs, &Tensor, &Tensor, &Tensor) -> candle_core::Result<Tensor> + 'a;

fn masked_mean(x: &Tensor, valid: &Tensor, count: f64) -> candle_core::Result<Tensor> {
    (x * valid)?.sum_all()? / count
}

/// The whole rollout as tensors (built once per update).
struct RolloutTensors {
    obs: Tensor,
    extra: Tensor,
    actions: Tensor,
    logp: Tensor,
    values: Tensor,
    adv: Tensor,
    ret: Tensor,
    keep: Tensor,
    valid: Tensor,
    h0: Tensor,
}

fn tensors(r: &Rollout, hidden: usize, dev: &Device) -> Result<RolloutTensors> {
    let n = r.len();
    // Normalise advantages over the valid samples of the whole rollout.
    let count = r.valid.iter().sum::<f32>().max(1.0);
    let mean = r.adv.iter().zip(&r.valid).map(|(a, v)| a * v).sum::<f32>() / count;
    let var = r
        .adv
        .iter()
        .zip(&r.valid)
        .map(|(a, v)| v * (a - mean).powi(2))
        .sum::<f32>()
        / count;
    let std = var.sqrt() + 1e-8;
    let adv: Vec<f32> = r.adv.iter().zip(&r.valid).map(|(a, v)| v * (a - mean) / std).collect();
    Ok(RolloutTensors {
        obs: Tensor::from_slice(&r.obs, (n, r.obs_dim), dev)?,
        extra: if r.extra_dim > 0 {
            Tensor::from_slice(&r.extra, (n, r.extra_dim), dev)?
        } else {
            Tensor::zeros((n, 0), DType::F32, dev)?
        },
        actions: Tensor::from_slice(&r.actions, n, dev)?,
        logp: Tensor::from_slice(&r.logp, n, dev)?,
        values: Tensor::from_slice(&r.values, n, dev)?,
        adv: Tensor::from_vec(adv, n, dev)?,
        ret: Tensor::from_slice(&r.ret, n, dev)?,
        keep: Tensor::from_slice(&r.keep, (n, 1), dev)?,
        valid: Tensor::from_slice(&r.valid, n, dev)?,
        h0: Tensor::from_slice(&r.h0, (r.b, hidden), dev)?,
    })
}

/// Runs the PPO epochs on `rollout` (after GAE), updating `vars` with `opt`.
#[allow(clippy::too_many_arguments)]
pub fn update(
    net: &PolicyNet,
    vars: &[Var],
    opt: &mut Adam,
    rollout: &Rollout,
    cfg: &PpoConfig,
    inputs: &InputFn,
    extra_loss: Option<&ExtraLossFn>,
    rng: &mut Rng,
) -> Result<UpdateStats> {
    let dev = Device::Cpu;
    let t_len = rollout.t_len;
    let b = rollout.b;
    let mb = cfg.minibatches.clamp(1, b);
    let per = b / mb;
    let rt = tensors(rollout, net.hidden(), &dev)?;
    let mut stats = UpdateStats::default();
    let mut n_mb = 0f32;
    let mut order: Vec<usize> = (0..b).collect();
    for _ in 0..cfg.epochs {
        // A seeded shuffle of the agents into minibatches.
        for i in (1..b).rev() {
            order.swap(i, rng.below(i as u64 + 1) as usize);
        }
        for m in 0..mb {
            let cols = &order[m * per..if m + 1 == mb { b } else { (m + 1) * per }];
            let bm = cols.len();
            let idx: Vec<u32> = (0..t_len)
                .flat_map(|t| cols.iter().map(move |&c| (t * b + c) as u32))
                .collect();
            let idx = Tensor::from_vec(idx, t_len * bm, &dev)?;
            let cols_t = Tensor::from_vec(cols.iter().map(|&c| c as u32).collect::<Vec<_>>(), bm, &dev)?;
            let sel = |x: &Tensor| x.index_select(&idx, 0);
            let valid = sel(&rt.valid)?;
            let count = valid.sum_all()?.to_scalar::<f32>()?.max(1.0) as f64;
            let inp = inputs(&sel(&rt.obs)?, &sel(&rt.extra)?)?;
            let ((gru_out, _), _) =
                net.unroll_features(&inp, &sel(&rt.keep)?, &rt.h0.index_select(&cols_t, 0)?, t_len)?;
            let (logits, values) = net.heads_on(&gru_out, inp.cond.as_ref())?;
            let logp_all = candle_nn::ops::log_softmax(&logits, D::Minus1)?;
            let actions = sel(&rt.actions)?;
            let logp = logp_all.gather(&actions.unsqueeze(1)?, 1)?.squeeze(1)?;
            let old_logp = sel(&rt.logp)?;
            let adv = sel(&rt.adv)?;
            let log_ratio = (&logp - &old_logp)?;
            let ratio = log_ratio.exp()?;
            let clip = cfg.clip as f64;
            let s1 = (&ratio * &adv)?;
            let s2 = (ratio.clamp(1.0 - clip, 1.0 + clip)? * &adv)?;
            let policy_loss = masked_mean(&s1.minimum(&s2)?.neg()?, &valid, count)?;
            let old_v = sel(&rt.values)?;
            let ret = sel(&rt.ret)?;
            let v_clip = (&old_v + (&values - &old_v)?.clamp(-clip, clip)?)?;
            let vl = (&values - &ret)?.sqr()?.maximum(&(v_clip - &ret)?.sqr()?)?;
            let value_loss = (masked_mean(&vl, &valid, count)? * 0.5)?;
            let probs = logp_all.exp()?;
            let entropy = masked_mean(&(probs * &logp_all)?.sum(D::Minus1)?.neg()?, &valid, count)?;
            let mut loss =
                ((&policy_loss + (&value_loss * cfg.value_coef as f64)?)? - (&entropy * cfg.entropy_coef as f64)?)?;
            let mut extra_val = 0.0;
            if let Some(f) = extra_loss {
                let e = f(&inp, &gru_out, &logits, &valid)?;
                extra_val = e.to_scalar::<f32>()?;
                loss = (loss + e)?;
            }
            let loss_val = loss.to_scalar::<f32>()?;
            if !loss_val.is_finite() {
                bail!(
                    "the PPO loss became {loss_val} (policy {}, value {}): stopping; the last checkpoint is kept",
                    policy_loss.to_scalar::<f32>()?,
                    value_loss.to_scalar::<f32>()?
                );
            }
            let mut grads = loss.backward().context("backward pass")?;
            let norm = opt.clip_grad_norm(vars, &mut grads, cfg.max_grad_norm)?;
            opt.step(vars, &grads)?;
            // Statistics (cheap scalars).
            let kl = masked_mean(&((log_ratio.exp()? - 1.0)? - &log_ratio)?, &valid, count)?;
            let clipped = ((&ratio - 1.0)?.abs()?.gt(clip)?.to_dtype(DType::F32)? * &valid)?.sum_all()? / count;
            stats.policy_loss += policy_loss.to_scalar::<f32>()?;
            stats.value_loss += value_loss.to_scalar::<f32>()?;
            stats.entropy += entropy.to_scalar::<f32>()?;
            stats.approx_kl += kl.to_scalar::<f32>()?;
            stats.clip_frac += clipped?.to_scalar::<f32>()?;
            stats.extra_loss += extra_val;
            stats.grad_norm += norm;
            n_mb += 1.0;
        }
    }
    let k = n_mb.max(1.0);
    stats.policy_loss /= k;
    stats.value_loss /= k;
    stats.entropy /= k;
    stats.approx_kl /= k;
    stats.clip_frac /= k;
    stats.extra_loss /= k;
    stats.grad_norm /= k;
    Ok(stats)
}
