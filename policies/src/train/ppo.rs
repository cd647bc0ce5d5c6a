//! Recurrent PPO (`method.md` §6, \[L\] §10.1): clipped surrogate, clipped
//! value loss, entropy bonus, global grad-norm clipping and Adam, over
//! minibatches of whole `[T, B_mb]` sequences so the GRU is trained by
//! backpropagation through each rollout chunk. An optional extra loss term
//! (the guided meta-policy's KL regulariser) hooks in per minibatch.
//!
//! The update's gradients are data-parallel: each minibatch's sequences are
//! split between [`PpoConfig::update_threads`] threads, and since every part
//! divides by the whole minibatch's valid count, the parts' gradients sum to
//! the whole minibatch's (candle's own threading was slower on 2 cores).

use crate::train::adam::Adam;
use anyhow::{Context, Result, bail};
use candle_core::backprop::GradStore;
use candle_core::{D, DType, Device, Tensor, Var};
use tjunction_core::nets::policy_net::{NetInputs, PolicyNet};
use tjunction_core::rng::Rng;

use crate::train::rollout::Rollout;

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
    /// Value clipping: how far one update may move a sample's value from
    /// the rollout's (in return units; 0: unclipped). \[L\] clips with the
    /// surrogate's 0.2, which suits returns of a few units (the ego's ±3);
    /// a social car's R^i + β·r⁰ spans ±12, and a 0.2 step per update kept
    /// its value far behind its returns.
    #[serde(default = "default_value_clip")]
    pub value_clip: f32,
    /// Value loss weight.
    pub value_coef: f32,
    /// Entropy bonus weight.
    pub entropy_coef: f32,
    /// Global gradient-norm limit.
    pub max_grad_norm: f32,
    /// Threads of the update: each minibatch's sequences are split into this
    /// many parts whose gradients are computed in parallel and summed (1: the
    /// whole minibatch on the calling thread). Results agree up to float
    /// rounding across thread counts.
    #[serde(default = "default_update_threads")]
    pub update_threads: usize,
}

/// Default of [`PpoConfig::update_threads`]: one per core of the 2-core machine.
pub const DEFAULT_UPDATE_THREADS: usize = 2;

fn default_value_clip() -> f32 {
    0.2
}

fn default_update_threads() -> usize {
    DEFAULT_UPDATE_THREADS
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            value_clip: default_value_clip(),
            epochs: 5,
            minibatches: 2,
            value_coef: 0.5,
            entropy_coef: 0.01,
            max_grad_norm: 0.5,
            update_threads: DEFAULT_UPDATE_THREADS,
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
/// `Sync`: with several update threads each part of a minibatch calls it on
/// its own thread.
pub type InputFn<'a> = dyn Fn(&Tensor, &Tensor) -> candle_core::Result<NetInputs> + Sync + 'a;

/// An extra loss on (part of) a minibatch: gets the inputs, the extra
/// columns `[R, extra_dim]`, GRU outputs `[R, H]`, the new logits, the
/// validity mask `[R]` and `count`, the valid samples of the WHOLE minibatch;
/// returns a scalar that must be a sum over these rows divided by `count`
/// (like every PPO term), so that the parts of a split minibatch add up to
/// the loss of the whole.
pub type ExtraLossFn<'a> =
    dyn Fn(&NetInputs, &Tensor, &Tensor, &Tensor, &Tensor, f64) -> candle_core::Result<Tensor> + Sync + 'a;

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

/// One part's share of a minibatch: the gradients of its loss and its
/// statistics, each a sum over its rows divided by the whole minibatch's
/// valid count, so the parts' values add up to the whole minibatch's.
struct Part {
    grads: GradStore,
    loss: f32,
    policy_loss: f32,
    value_loss: f32,
    entropy: f32,
    approx_kl: f32,
    clip_frac: f32,
    extra_loss: f32,
}

/// What every part of a minibatch shares.
struct Shared<'s, 'f> {
    net: &'s PolicyNet,
    rt: &'s RolloutTensors,
    cfg: &'s PpoConfig,
    inputs: &'s InputFn<'f>,
    extra_loss: Option<&'s ExtraLossFn<'f>>,
    t_len: usize,
    b: usize,
    /// Valid samples of the whole minibatch (every part divides by it).
    count: f64,
}

/// Forward pass, loss and backward pass of the sequences `cols` (a part of
/// a minibatch, or all of it).
fn part_loss(s: &Shared, cols: &[usize]) -> Result<Part> {
    let dev = Device::Cpu;
    let (rt, cfg, count, t_len, b) = (s.rt, s.cfg, s.count, s.t_len, s.b);
    let bm = cols.len();
    let idx: Vec<u32> = (0..t_len)
        .flat_map(|t| cols.iter().map(move |&c| (t * b + c) as u32))
        .collect();
    let idx = Tensor::from_vec(idx, t_len * bm, &dev)?;
    let cols_t = Tensor::from_vec(cols.iter().map(|&c| c as u32).collect::<Vec<_>>(), bm, &dev)?;
    let sel = |x: &Tensor| x.index_select(&idx, 0);
    let valid = sel(&rt.valid)?;
    let extra = sel(&rt.extra)?;
    let inp = (s.inputs)(&sel(&rt.obs)?, &extra)?;
    let ((gru_out, _), _) = s
        .net
        .unroll_features(&inp, &sel(&rt.keep)?, &rt.h0.index_select(&cols_t, 0)?, t_len)?;
    let (logits, values) = s.net.heads_on(&gru_out, inp.cond.as_ref())?;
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
    let vl = (&values - &ret)?.sqr()?;
    let vl = if cfg.value_clip > 0.0 {
        let vc = cfg.value_clip as f64;
        let v_clip = (&old_v + (&values - &old_v)?.clamp(-vc, vc)?)?;
        vl.maximum(&(v_clip - &ret)?.sqr()?)?
    } else {
        vl
    };
    let value_loss = (masked_mean(&vl, &valid, count)? * 0.5)?;
    let probs = logp_all.exp()?;
    let entropy = masked_mean(&(probs * &logp_all)?.sum(D::Minus1)?.neg()?, &valid, count)?;
    let mut loss = ((&policy_loss + (&value_loss * cfg.value_coef as f64)?)? - (&entropy * cfg.entropy_coef as f64)?)?;
    let mut extra_loss = 0.0;
    if let Some(f) = s.extra_loss {
        let e = f(&inp, &extra, &gru_out, &logits, &valid, count)?;
        extra_loss = e.to_scalar::<f32>()?;
        loss = (loss + e)?;
    }
    let loss_val = loss.to_scalar::<f32>()?;
    // A non-finite loss is reported (and training stopped) by the caller,
    // over the whole minibatch; its backward pass would only waste time.
    let grads = if loss_val.is_finite() {
        loss.backward().context("backward pass")?
    } else {
        GradStore::default()
    };
    // Statistics (cheap scalars).
    let kl = masked_mean(&((log_ratio.exp()? - 1.0)? - &log_ratio)?, &valid, count)?;
    let clipped = (((&ratio - 1.0)?.abs()?.gt(clip)?.to_dtype(DType::F32)? * &valid)?.sum_all()? / count)?;
    Ok(Part {
        grads,
        loss: loss_val,
        policy_loss: policy_loss.to_scalar::<f32>()?,
        value_loss: value_loss.to_scalar::<f32>()?,
        entropy: entropy.to_scalar::<f32>()?,
        approx_kl: kl.to_scalar::<f32>()?,
        clip_frac: clipped.to_scalar::<f32>()?,
        extra_loss,
    })
}

/// The parts of a minibatch's sequences `cols`, each on its own thread
/// (the first on the calling one), returned in part order.
fn parts(s: &Shared, cols: &[usize], threads: usize) -> Result<Vec<Part>> {
    let n = threads.clamp(1, cols.len().max(1));
    if n == 1 {
        return Ok(vec![part_loss(s, cols)?]);
    }
    // Contiguous parts whose sizes differ by at most one sequence.
    let bounds: Vec<usize> = (0..=n).map(|k| k * cols.len() / n).collect();
    let chunk = |k: usize| &cols[bounds[k]..bounds[k + 1]];
    std::thread::scope(|scope| {
        let handles: Vec<_> = (1..n).map(|k| scope.spawn(move || part_loss(s, chunk(k)))).collect();
        let mut out = vec![part_loss(s, chunk(0))];
        for h in handles {
            out.push(
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a PPO update thread panicked"))),
            );
        }
        out.into_iter().collect()
    })
}

/// Sums the parts' gradients of `vars` in part order (a fixed order, so a
/// seeded run stays deterministic for a given thread count). Every part's
/// loss is already divided by the whole minibatch's valid count, so the sum
/// is the whole minibatch's gradient however the parts are sized.
fn combine(vars: &[Var], parts: &mut [Part]) -> Result<GradStore> {
    sum_grads(vars, parts.iter_mut().map(|p| std::mem::take(&mut p.grads)).collect())
}

/// Sums the gradient stores of the parts of one batch, variable by variable
/// in part order (one part: its store unchanged). The update threads of PPO
/// and of the Ma et al. 2020 classifier both combine their parts this way.
pub(crate) fn sum_grads(vars: &[Var], mut stores: Vec<GradStore>) -> Result<GradStore> {
    if stores.len() <= 1 {
        return stores.pop().ok_or_else(|| anyhow::anyhow!("a batch without parts"));
    }
    let mut out = GradStore::default();
    for var in vars {
        let mut sum: Option<Tensor> = None;
        for st in stores.iter_mut() {
            if let Some(g) = st.remove(var.as_tensor()) {
                sum = Some(match sum {
                    Some(acc) => (acc + g)?,
                    None => g,
                });
            }
        }
        if let Some(g) = sum {
            out.insert(var.as_tensor(), g);
        }
    }
    Ok(out)
}

/// Runs the PPO epochs on `rollout` (after GAE), updating `vars` with `opt`.
/// Each minibatch's sequences are split into `cfg.update_threads` parts
/// whose gradients are computed on threads of their own and summed.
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
    // Columns without a valid sample (a social slot that held no learned
    // car this rollout) add nothing to the loss: leave them out of the
    // minibatches instead of running the network on them. The ego's columns
    // are always valid.
    let mut order: Vec<usize> = (0..b)
        .filter(|&c| (0..t_len).any(|t| rollout.valid[t * b + c] > 0.0))
        .collect();
    let b_active = order.len();
    if b_active == 0 {
        return Ok(UpdateStats::default());
    }
    let mb = cfg.minibatches.clamp(1, b_active);
    let per = b_active / mb;
    let rt = tensors(rollout, net.hidden(), &dev)?;
    let mut stats = UpdateStats::default();
    let mut n_mb = 0f32;
    for _ in 0..cfg.epochs {
        // A seeded shuffle of the agents into minibatches.
        for i in (1..b_active).rev() {
            order.swap(i, rng.below(i as u64 + 1) as usize);
        }
        for m in 0..mb {
            let cols = &order[m * per..if m + 1 == mb { b_active } else { (m + 1) * per }];
            let count = (0..t_len)
                .flat_map(|t| cols.iter().map(move |&c| rollout.valid[t * b + c]))
                .sum::<f32>()
                .max(1.0) as f64;
            let shared = Shared {
                net,
                rt: &rt,
                cfg,
                inputs,
                extra_loss,
                t_len,
                b,
                count,
            };
            let mut ps = parts(&shared, cols, cfg.update_threads)?;
            let total = |f: fn(&Part) -> f32| ps.iter().map(f).sum::<f32>();
            let loss_val = total(|p| p.loss);
            if !loss_val.is_finite() {
                bail!(
                    "the PPO loss became {loss_val} (policy {}, value {}): stopping; the last checkpoint is kept",
                    total(|p| p.policy_loss),
                    total(|p| p.value_loss)
                );
            }
            stats.policy_loss += total(|p| p.policy_loss);
            stats.value_loss += total(|p| p.value_loss);
            stats.entropy += total(|p| p.entropy);
            stats.approx_kl += total(|p| p.approx_kl);
            stats.clip_frac += total(|p| p.clip_frac);
            stats.extra_loss += total(|p| p.extra_loss);
            let mut grads = combine(vars, &mut ps)?;
            drop(ps);
            let norm = opt.clip_grad_norm(vars, &mut grads, cfg.max_grad_norm)?;
            opt.step(vars, &grads)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::ego::{EgoCollector, EgoTrainer};
    use tjunction_core::nets::inputs::{LATENT_DIM, ego_inputs};
    use tjunction_core::obs::EGO_OBS_DIM;
    use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig};

    const HIDDEN: usize = 16;

    /// A seeded trainer and a rollout of 5 worlds (an odd count, so two
    /// threads split a minibatch unevenly) with some invalid samples, so the
    /// parts also differ in valid count.
    fn problem() -> (EgoTrainer, Rollout) {
        let tr = EgoTrainer::new_seeded(HIDDEN, None, 1e-3, 7).unwrap();
        let mut col = EgoCollector::new(ScenarioConfig::default(), 5, HIDDEN, 11).unwrap();
        let mut r = Rollout::new(6, 5, EGO_OBS_DIM, MAX_SOCIAL * LATENT_DIM, HIDDEN);
        col.collect(&tr.rollout_net().unwrap(), &tr.model, &mut r).unwrap();
        for t in 3..6 {
            r.valid[t * 5 + 1] = 0.0;
        }
        r.valid[4] = 0.0;
        r.compute_gae(0.99, 0.95);
        (tr, r)
    }

    fn max_abs(t: &Tensor) -> f32 {
        t.abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap()
    }

    fn assert_close(a: &Tensor, b: &Tensor, what: &str) {
        let scale = max_abs(a).max(max_abs(b));
        let d = max_abs(&(a - b).unwrap());
        assert!(d <= 1e-4 * scale + 1e-9, "{what}: max difference {d} at scale {scale}");
    }

    /// A stand-in for the meta-policy's regulariser: a sum over valid rows / count.
    fn extra(
        _: &NetInputs,
        _: &Tensor,
        _: &Tensor,
        logits: &Tensor,
        valid: &Tensor,
        count: f64,
    ) -> candle_core::Result<Tensor> {
        (logits.narrow(1, 0, 1)?.squeeze(1)?.sqr()? * valid)?.sum_all()? / count
    }

    #[test]
    fn threads_give_the_gradient_and_the_step_of_one_thread() {
        let (tr, r) = problem();
        let rt = tensors(&r, HIDDEN, &Device::Cpu).unwrap();
        let cfg = PpoConfig::default();
        let cols: Vec<usize> = (0..r.b).collect();
        let count = r.valid.iter().sum::<f32>() as f64;
        let shared = Shared {
            net: &tr.model.policy,
            rt: &rt,
            cfg: &cfg,
            inputs: &|o, e| ego_inputs(o, e),
            extra_loss: Some(&extra),
            t_len: r.t_len,
            b: r.b,
            count,
        };
        let grads = |threads: usize| {
            let mut ps = parts(&shared, &cols, threads).unwrap();
            assert_eq!(ps.len(), threads);
            let loss = ps.iter().map(|p| p.loss).sum::<f32>();
            (combine(&tr.vars, &mut ps).unwrap(), loss)
        };
        let (g1, l1) = grads(1);
        for threads in [2, 3] {
            let (g, l) = grads(threads);
            assert!((l - l1).abs() <= 1e-4 * l1.abs(), "loss {l} vs {l1}");
            for (i, v) in tr.vars.iter().enumerate() {
                let (a, b) = (g1.get(v.as_tensor()).unwrap(), g.get(v.as_tensor()).unwrap());
                assert!(max_abs(a) > 0.0, "variable {i} got no gradient");
                assert_close(a, b, &format!("gradient of variable {i}, {threads} threads"));
            }
        }

        // One whole update (one epoch, one minibatch: one Adam step) from
        // the same start with 1 and with 2 threads.
        let step = |threads: usize| {
            let (mut tr, r) = problem();
            let cfg = PpoConfig {
                epochs: 1,
                minibatches: 1,
                update_threads: threads,
                ..PpoConfig::default()
            };
            let stats = update(
                &tr.model.policy,
                &tr.vars,
                &mut tr.opt,
                &r,
                &cfg,
                &|o, e| ego_inputs(o, e),
                Some(&extra),
                &mut Rng::new(5),
            )
            .unwrap();
            (tr, stats)
        };
        let ((t1, s1), (t2, s2), (t3, _)) = (step(1), step(2), step(2));
        // Two threads sum their parts in a fixed order: a seeded run repeats exactly.
        for (a, b) in t2.vars.iter().zip(&t3.vars) {
            assert_eq!(
                a.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap(),
                b.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap()
            );
        }
        assert!((s1.grad_norm - s2.grad_norm).abs() <= 1e-4 * s1.grad_norm);
        assert!((s1.policy_loss - s2.policy_loss).abs() <= 1e-4 * s1.policy_loss.abs().max(1e-3));
        let (t0, _) = problem();
        for (i, ((a, b), v0)) in t1.vars.iter().zip(&t2.vars).zip(&t0.vars).enumerate() {
            // The steps, not the parameters, whose scale would hide a wrong step.
            let da = (a.as_tensor() - v0.as_tensor()).unwrap();
            let db = (b.as_tensor() - v0.as_tensor()).unwrap();
            assert!(max_abs(&da) > 0.0, "variable {i} did not move");
            assert_close(&da, &db, &format!("step of variable {i}"));
        }
    }
}
