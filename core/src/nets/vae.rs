//! The trait-inference VAE of Liu et al. 2022 (`method.md` §5,
//! `scenario.md` §9.1–9.3): an encoder GRU over a social car's last 20
//! steps gives μ and log σ² of a 2-D latent; an autoregressive decoder GRU
//! reconstructs the 20 steps from a latent sample. The ego uses μ (never a
//! sample) as the car's latent trait.
//!
//! Inputs are the history windows of [`crate::obs::history`]: per step
//! `[odometry/20, front distance/20, front relative speed/3, speed/3]`,
//! right-aligned (newest last) with a validity mask. The encoder's GRU
//! updates are masked (`h ← h + m·(h_new − h)`), so padding steps leave the
//! hidden state exactly unchanged, which is what the original's packed
//! variable-length sequences do. The reconstruction loss counts valid steps
//! only.
//!
//! Pure candle (no threads, files or clocks), so the browser build can run
//! the encoder too.

use candle_core::{DType, Device, Module, Result, Tensor};

use super::gru::Gru;
use candle_nn::rnn::{GRU, GRUConfig, GRUState, RNN};
use candle_nn::{Linear, VarBuilder, linear};
use serde::{Deserialize, Serialize};

use crate::obs::layout::{HIST_FEAT_DIM, HIST_MASK_OFFSET, HIST_OBS_DIM, HIST_STEPS};

/// Sizes and loss weights of the VAE.
///
/// The layer structure follows \[L\] (`scenario.md` §9.1–9.2): per-step MLP
/// 32 → 64 with ReLU, a GRU, an MLP head to μ and log σ²; the decoder feeds
/// `[previous output, z]` through the same kind of MLP into its own GRU and
/// an MLP to the next step. The recurrent width is 64 instead of \[L\]'s 256
/// and the heads 64 instead of 256/128: the latent is only 2-D and a window
/// only 20 × 4 numbers, so a 256-wide GRU is far more capacity than the
/// task needs, and on the 2-core CPU trainer (and in the browser, where the
/// ego runs the encoder every 20th step for 12 cars) a 64-wide GRU is about
/// 16× cheaper per step. The decoder output is linear where \[L\] used tanh,
/// because our front distance feature reaches 2 (a car up to 40 m ahead,
/// divided by 20), outside tanh's range.
///
/// Inputs are standardised per feature with the fixed `feat_mean` and
/// `feat_std` (measured on the training windows and stored here, so the
/// checkpoint's manifest rebuilds the same model); the decoder works in
/// those standardised units and its output is mapped back, so the loss is
/// still the MSE of the raw features. Without it the features' spreads
/// differ by a factor of 4 (odometry and relative speed vary by about 0.05,
/// the front distance by 0.2) and a short training run stalls at predicting
/// the mean window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct VaeConfig {
    /// Features per history step (4).
    pub feat_dim: usize,
    /// Steps per window (20).
    pub steps: usize,
    /// Latent dimension (2).
    pub latent_dim: usize,
    /// Width of the first per-step layer (32).
    pub embed1: usize,
    /// Width of the second per-step layer, the GRU input (64).
    pub embed2: usize,
    /// GRU hidden size of encoder and decoder (64; \[L\]: 256).
    pub hidden: usize,
    /// Width of the encoder's head after the GRU (64; \[L\]: 256).
    pub enc_head: usize,
    /// Width of the decoder's output MLP (64; \[L\]: 128).
    pub dec_head: usize,
    /// Value of the decoder's start token in every feature (\[L\]: −2).
    pub start_token: f64,
    /// Weight of the masked reconstruction MSE (10).
    pub recon_weight: f64,
    /// Weight of the KL term (5e−7, constant).
    pub kl_weight: f64,
    /// Per-feature input mean subtracted before the encoder (`feat_dim`
    /// values; default 0).
    pub feat_mean: Vec<f64>,
    /// Per-feature input scale divided out before the encoder (`feat_dim`
    /// positive values; default 1).
    pub feat_std: Vec<f64>,
}

impl Default for VaeConfig {
    fn default() -> Self {
        Self {
            feat_dim: HIST_FEAT_DIM,
            steps: HIST_STEPS,
            latent_dim: 2,
            embed1: 32,
            embed2: 64,
            hidden: 64,
            enc_head: 64,
            dec_head: 64,
            start_token: -2.0,
            recon_weight: 10.0,
            kl_weight: 5e-7,
            feat_mean: vec![0.0; HIST_FEAT_DIM],
            feat_std: vec![1.0; HIST_FEAT_DIM],
        }
    }
}

impl VaeConfig {
    /// Checks that every size is positive and the weights finite.
    pub fn validate(&self) -> Result<()> {
        let sizes = [
            ("feat_dim", self.feat_dim),
            ("steps", self.steps),
            ("latent_dim", self.latent_dim),
            ("embed1", self.embed1),
            ("embed2", self.embed2),
            ("hidden", self.hidden),
            ("enc_head", self.enc_head),
            ("dec_head", self.dec_head),
        ];
        for (name, v) in sizes {
            if v == 0 {
                candle_core::bail!("VAE config: {name} must be at least 1");
            }
        }
        for (name, v) in [
            ("start_token", self.start_token),
            ("recon_weight", self.recon_weight),
            ("kl_weight", self.kl_weight),
        ] {
            if !v.is_finite() {
                candle_core::bail!("VAE config: {name} must be finite, got {v}");
            }
        }
        if self.feat_mean.len() != self.feat_dim || self.feat_std.len() != self.feat_dim {
            candle_core::bail!(
                "VAE config: feat_mean and feat_std need {} values, got {} and {}",
                self.feat_dim,
                self.feat_mean.len(),
                self.feat_std.len()
            );
        }
        if self.feat_mean.iter().any(|v| !v.is_finite()) || self.feat_std.iter().any(|v| !v.is_finite() || *v <= 0.0) {
            candle_core::bail!("VAE config: feat_mean must be finite and feat_std finite and positive");
        }
        Ok(())
    }
}

/// The terms of the VAE loss (scalar tensors).
#[derive(Clone, Debug)]
pub struct VaeLoss {
    /// `recon_weight · recon + kl_weight · kl`, the value to minimise.
    pub total: Tensor,
    /// Masked mean squared error over the valid steps and features.
    pub recon: Tensor,
    /// KL divergence to N(0, I): −mean(1 + log σ² − μ² − σ²).
    pub kl: Tensor,
}

/// The trait-inference VAE.
#[derive(Clone, Debug)]
pub struct Vae {
    cfg: VaeConfig,
    enc_in1: Linear,
    enc_in2: Linear,
    enc_gru: GRU,
    /// The same encoder GRU's weights (shared, not copied) as the fused
    /// whole-sequence GRU, for inference ([`Vae::encode_rows`]).
    enc_fused: Gru,
    enc_head: Linear,
    enc_mu: Linear,
    enc_logvar: Linear,
    dec_in1: Linear,
    dec_in2: Linear,
    dec_gru: GRU,
    dec_head: Linear,
    dec_out: Linear,
    /// `feat_mean` as a `[1, feat]` tensor.
    mean: Tensor,
    /// `feat_std` as a `[1, feat]` tensor.
    std: Tensor,
}

fn mlp2(a: &Linear, b: &Linear, x: &Tensor) -> Result<Tensor> {
    b.forward(&a.forward(x)?.relu()?)?.relu()
}

impl Vae {
    /// Builds the model; its variables are `enc_*` and `dec_*` under `vb`.
    pub fn new(cfg: VaeConfig, vb: VarBuilder) -> Result<Self> {
        cfg.validate()?;
        let stats = |v: &[f64]| Tensor::from_slice(v, (1, cfg.feat_dim), vb.device())?.to_dtype(vb.dtype());
        let (mean, std) = (stats(&cfg.feat_mean)?, stats(&cfg.feat_std)?);
        let gru_cfg = GRUConfig::default();
        let enc = vb.pp("enc");
        let dec = vb.pp("dec");
        let enc_gru = GRU::new(cfg.embed2, cfg.hidden, gru_cfg, enc.pp("gru"))?;
        // The variables GRU::new just made (or found) under candle_nn's names.
        let g = enc.pp("gru");
        let (h3, e2, hd) = (3 * cfg.hidden, cfg.embed2, cfg.hidden);
        let enc_fused = Gru::from_torch_layout(
            &g.get((h3, e2), "weight_ih_l0")?,
            &g.get(h3, "bias_ih_l0")?,
            &g.get((h3, hd), "weight_hh_l0")?,
            &g.get(h3, "bias_hh_l0")?,
        )?;
        Ok(Self {
            enc_in1: linear(cfg.feat_dim, cfg.embed1, enc.pp("in1"))?,
            enc_in2: linear(cfg.embed1, cfg.embed2, enc.pp("in2"))?,
            enc_gru,
            enc_fused,
            enc_head: linear(cfg.hidden, cfg.enc_head, enc.pp("head"))?,
            enc_mu: linear(cfg.enc_head, cfg.latent_dim, enc.pp("mu"))?,
            enc_logvar: linear(cfg.enc_head, cfg.latent_dim, enc.pp("logvar"))?,
            dec_in1: linear(cfg.feat_dim + cfg.latent_dim, cfg.embed1, dec.pp("in1"))?,
            dec_in2: linear(cfg.embed1, cfg.embed2, dec.pp("in2"))?,
            dec_gru: GRU::new(cfg.embed2, cfg.hidden, gru_cfg, dec.pp("gru"))?,
            dec_head: linear(cfg.hidden, cfg.dec_head, dec.pp("head"))?,
            dec_out: linear(cfg.dec_head, cfg.feat_dim, dec.pp("out"))?,
            mean,
            std,
            cfg,
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &VaeConfig {
        &self.cfg
    }

    fn check_inputs(&self, hist: &Tensor, mask: &Tensor) -> Result<usize> {
        let (b, t, f) = hist.dims3()?;
        if t != self.cfg.steps || f != self.cfg.feat_dim {
            candle_core::bail!(
                "VAE history has shape {:?}, expected [batch, {}, {}]",
                hist.dims(),
                self.cfg.steps,
                self.cfg.feat_dim
            );
        }
        if mask.dims() != [b, t] {
            candle_core::bail!("VAE mask has shape {:?}, expected [{b}, {t}]", mask.dims());
        }
        Ok(b)
    }

    /// Encodes windows `hist` `[B, steps, feat]` with validity `mask`
    /// `[B, steps]` (1 = valid) into `(μ, log σ²)`, each `[B, latent]`.
    /// Steps whose mask is 0 do not change the result.
    pub fn encode(&self, hist: &Tensor, mask: &Tensor) -> Result<(Tensor, Tensor)> {
        let b = self.check_inputs(hist, mask)?;
        let (t, f) = (self.cfg.steps, self.cfg.feat_dim);
        let x = hist
            .reshape((b * t, f))?
            .broadcast_sub(&self.mean)?
            .broadcast_div(&self.std)?;
        let emb = mlp2(&self.enc_in1, &self.enc_in2, &x)?.reshape((b, t, self.cfg.embed2))?;
        let mask = mask.to_dtype(hist.dtype())?;
        let mut h = Tensor::zeros((b, self.cfg.hidden), hist.dtype(), hist.device())?;
        for k in 0..t {
            let x = emb.narrow(1, k, 1)?.squeeze(1)?;
            let m = mask.narrow(1, k, 1)?;
            let next = self.enc_gru.step(&x, &GRUState { h: h.clone() })?.h;
            // Masked update: exactly h where m = 0.
            h = (&h + (next - &h)?.broadcast_mul(&m)?)?;
        }
        let head = self.enc_head.forward(&h)?.relu()?;
        Ok((self.enc_mu.forward(&head)?, self.enc_logvar.forward(&head)?))
    }

    /// Reconstructs `[B, steps, feat]` windows from latents `z` `[B, latent]`,
    /// autoregressively (each step sees the previous output, the first a
    /// start token) without teacher forcing, as \[L\] does. The recurrence runs
    /// in standardised units; the result is in the raw feature units.
    pub fn decode(&self, z: &Tensor) -> Result<Tensor> {
        let (b, l) = z.dims2()?;
        if l != self.cfg.latent_dim {
            candle_core::bail!(
                "VAE latent has shape {:?}, expected [batch, {}]",
                z.dims(),
                self.cfg.latent_dim
            );
        }
        let mut prev = (Tensor::ones((b, self.cfg.feat_dim), z.dtype(), z.device())? * self.cfg.start_token)?;
        let mut h = Tensor::zeros((b, self.cfg.hidden), z.dtype(), z.device())?;
        let mut outs = Vec::with_capacity(self.cfg.steps);
        for _ in 0..self.cfg.steps {
            let x = mlp2(&self.dec_in1, &self.dec_in2, &Tensor::cat(&[&prev, z], 1)?)?;
            h = self.dec_gru.step(&x, &GRUState { h })?.h;
            let y = self.dec_out.forward(&self.dec_head.forward(&h)?.relu()?)?;
            outs.push(y.clone());
            prev = y;
        }
        let (mean, std) = (self.mean.unsqueeze(0)?, self.std.unsqueeze(0)?);
        Tensor::stack(&outs, 1)?.broadcast_mul(&std)?.broadcast_add(&mean)
    }

    /// The loss of \[L\] §9.3 on one batch: `recon_weight` · masked MSE of the
    /// reconstruction from z = μ + σ·`eps` plus `kl_weight` · KL. `eps` is
    /// `[B, latent]` standard normal noise for training, zeros for a
    /// deterministic loss (z = μ).
    pub fn loss(&self, hist: &Tensor, mask: &Tensor, eps: &Tensor) -> Result<VaeLoss> {
        let (mu, logvar) = self.encode(hist, mask)?;
        if eps.dims() != mu.dims() {
            candle_core::bail!("VAE noise has shape {:?}, expected {:?}", eps.dims(), mu.dims());
        }
        let z = (&mu + ((&logvar * 0.5)?.exp()? * eps.to_dtype(mu.dtype())?)?)?;
        let recon = masked_mse(&self.decode(&z)?, hist, mask)?;
        let kl = ((1.0 + &logvar)? - mu.sqr()? - logvar.exp()?)?.mean_all()?.neg()?;
        let total = ((&recon * self.cfg.recon_weight)? + (&kl * self.cfg.kl_weight)?)?;
        Ok(VaeLoss { total, recon, kl })
    }

    /// Packs the inference encoder's weights once ([`Gru::freeze`]), for a
    /// model whose weights no longer change (a loaded checkpoint).
    pub fn freeze(&mut self) -> Result<()> {
        self.enc_fused.freeze()
    }

    /// μ of `n` flat history rows (`n × HIST_OBS_DIM`, as written by
    /// [`crate::obs::history::write_history`]), `[n, latent]`.
    ///
    /// The ego's trait tracker calls this every step for the cars due for a
    /// refresh, a few dozen rows; the step-by-step unroll of [`Vae::encode`]
    /// costs ~10 candle ops per step there, so windows whose mask is a
    /// padding prefix followed by valid steps (all that `write_history`
    /// writes) go through the fused whole-sequence GRU instead: the state is
    /// reset to zero at the first valid step, which gives the masked
    /// recurrence's result exactly in exact arithmetic and to float rounding
    /// here (a test compares them). Other masks take the step-by-step path.
    pub fn encode_rows(&self, rows: &[f32], device: &Device) -> Result<Tensor> {
        let (hist, mask) = split_rows(rows, device)?;
        let dtype = self.enc_mu.weight().dtype();
        if dtype == DType::F32
            && let Some((keep, any)) = prefix_padding(&mask.to_vec2::<f32>()?)
        {
            return self.encode_prefix_padded(&hist, &keep, &any);
        }
        Ok(self.encode(&hist.to_dtype(dtype)?, &mask)?.0)
    }

    /// μ through the fused GRU, from `keep` (time-major `[T·B]`, 0 up to and
    /// including each row's first valid step) and `any` (`[B]`, 0 for rows
    /// without a valid step, whose μ is that of the zero state).
    fn encode_prefix_padded(&self, hist: &Tensor, keep: &[f32], any: &[f32]) -> Result<Tensor> {
        let (b, t, f) = hist.dims3()?;
        let dev = hist.device();
        let x = hist
            .reshape((b * t, f))?
            .broadcast_sub(&self.mean)?
            .broadcast_div(&self.std)?;
        let emb = mlp2(&self.enc_in1, &self.enc_in2, &x)?
            .reshape((b, t, self.cfg.embed2))?
            .transpose(0, 1)?
            .contiguous()?
            .reshape((t * b, self.cfg.embed2))?;
        let xi = self.enc_fused.project_input(&emb)?;
        let keep = Tensor::from_slice(keep, (t * b, 1), dev)?;
        let h0 = Tensor::zeros((b, self.cfg.hidden), DType::F32, dev)?;
        let (_, last) = self.enc_fused.unroll(&xi, &keep, &h0, t)?;
        let h = last.broadcast_mul(&Tensor::from_slice(any, (b, 1), dev)?)?;
        self.enc_mu.forward(&self.enc_head.forward(&h)?.relu()?)
    }
}

/// For masks `[B][T]` that are each a run of 0s then a run of 1s: the
/// fused GRU's `keep` column (time-major, 0 through each row's first valid
/// step) and a per-row 1/0 for "has a valid step"; `None` for other masks.
fn prefix_padding(mask: &[Vec<f32>]) -> Option<(Vec<f32>, Vec<f32>)> {
    let b = mask.len();
    let t = mask.first().map_or(0, Vec::len);
    let mut keep = vec![0.0; t * b];
    let mut any = vec![0.0; b];
    for (i, row) in mask.iter().enumerate() {
        let first = row.iter().position(|&m| m != 0.0).unwrap_or(t);
        if row[first..].iter().any(|&m| m != 1.0) || row[..first].iter().any(|&m| m != 0.0) {
            return None;
        }
        if first < t {
            any[i] = 1.0;
        }
        for k in first + 1..t {
            keep[k * b + i] = 1.0;
        }
    }
    Some((keep, any))
}

/// Mean squared error of `recon` against `target` (`[B, T, F]`) over the
/// steps where `mask` (`[B, T]`) is 1, averaged over those steps' features.
pub fn masked_mse(recon: &Tensor, target: &Tensor, mask: &Tensor) -> Result<Tensor> {
    let (_, _, f) = target.dims3()?;
    let m = mask.to_dtype(target.dtype())?;
    let sq = (recon - target)?.sqr()?.broadcast_mul(&m.unsqueeze(2)?)?.sum_all()?;
    let count = (m.sum_all()? * f as f64)?.maximum(1.0)?;
    sq / count
}

/// Splits `n` flat history rows into the windows `[n, 20, 4]` and masks
/// `[n, 20]` that [`Vae::encode`] takes (f32).
pub fn split_rows(rows: &[f32], device: &Device) -> Result<(Tensor, Tensor)> {
    if rows.is_empty() || !rows.len().is_multiple_of(HIST_OBS_DIM) {
        candle_core::bail!(
            "history rows have length {}, expected a positive multiple of {HIST_OBS_DIM}",
            rows.len()
        );
    }
    let n = rows.len() / HIST_OBS_DIM;
    let all = Tensor::from_slice(rows, (n, HIST_OBS_DIM), device)?;
    let hist = all
        .narrow(1, 0, HIST_MASK_OFFSET)?
        .reshape((n, HIST_STEPS, HIST_FEAT_DIM))?;
    let mask = all.narrow(1, HIST_MASK_OFFSET, HIST_STEPS)?.contiguous()?;
    Ok((hist.to_dtype(DType::F32)?, mask))
}

#[cfg(test)]
#[path = "vae_tests.rs"]
mod tests;
