//! The guided meta-policy's regulariser (paper eq. 6, `method.md` §6 step 3):
//! L_reg = Σ_β̄ 1(|β̄ − β| ≤ d) · KL(π*_β̄(·|o) ‖ π(·|o, β)), added to the
//! PPO loss with weight w_reg. The guide probabilities come from the frozen
//! guide network run alongside the rollout (see
//! [`Teacher`](super::collect::Teacher)), so the indicator and π*_β̄ are
//! recorded per sample as a weight column and three probability columns.
//!
//! The per-sample terms are averaged over the valid samples of a minibatch,
//! like every term of the PPO loss, so with β ~ U[−1, 3] and d = 0.1 about
//! 20% of the samples carry a non-zero term (the paper's "20% probability
//! that a sample from the social policy was guided").

use candle_core::{D, Result, Tensor};

/// Guide distance d of the paper.
pub const GUIDE_DISTANCE: f64 = 0.1;
/// Regulariser weight w_reg of the paper.
pub const W_REG: f64 = 0.01;

/// The regulariser's indicator: the guide β̄ with |β̄ − β| ≤ d, if any
/// (guides closer together than 2d would match more than one; the nearest wins).
pub fn guide_for(guides: &[f64], beta: f64, d: f64) -> Option<usize> {
    let m = tjunction_core::agents::learned_social::nearest(guides, beta);
    guides.get(m).filter(|g| (**g - beta).abs() <= d).map(|_| m)
}

/// KL(p ‖ softmax(logits)) per row: `guide [R, A]` probabilities, `logits [R, A]`.
pub fn kl_rows(guide: &Tensor, logits: &Tensor) -> Result<Tensor> {
    let logq = candle_nn::ops::log_softmax(logits, D::Minus1)?;
    let logp = guide.clamp(1e-8, 1.0)?.log()?;
    (guide * (logp - logq)?)?.sum(D::Minus1)
}

/// w_reg · Σ over valid rows of weight · KL(guide ‖ π) / count: `weight [R]` is
/// the indicator, `guide [R, A]` the guide's probabilities, `valid [R]`.
/// `count` is the valid samples of the whole minibatch, which may be more
/// than `valid`'s when PPO splits the minibatch between threads.
pub fn regulariser(
    logits: &Tensor,
    weight: &Tensor,
    guide: &Tensor,
    valid: &Tensor,
    count: f64,
    w_reg: f64,
) -> Result<Tensor> {
    let kl = kl_rows(guide, logits)?;
    ((kl * weight)? * valid)?.sum_all()? * (w_reg / count)
}
