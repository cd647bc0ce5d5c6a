//! Tests of the trait-inference VAE: shapes and their errors, the fused
//! encoder against the masked step-by-step recurrence, padding, the
//! config's JSON, and the loss gradient against finite differences.

use super::*;
use candle_nn::VarMap;

fn model(dtype: DType) -> (VarMap, Vae) {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, dtype, &Device::Cpu);
    let cfg = VaeConfig {
        hidden: 16,
        enc_head: 16,
        dec_head: 16,
        embed1: 8,
        embed2: 16,
        ..VaeConfig::default()
    };
    let vae = Vae::new(cfg, vb).unwrap();
    // Seeded: candle's own initialisation is not, and about one draw in
    // twenty put a ReLU kink within the finite-difference step of the
    // gradient check, which then failed at random.
    crate::nets::init::seeded_init(&varmap, "", 17).unwrap();
    (varmap, vae)
}

/// Deterministic pseudo-random windows with `valid[i]` valid steps each.
fn rows(valid: &[usize], pad_value: f32) -> Vec<f32> {
    let mut out = vec![0.0f32; valid.len() * HIST_OBS_DIM];
    let mut s = 12345u64;
    for (i, &n) in valid.iter().enumerate() {
        let row = &mut out[i * HIST_OBS_DIM..(i + 1) * HIST_OBS_DIM];
        for k in 0..HIST_STEPS {
            let is_valid = k >= HIST_STEPS - n;
            for f in 0..HIST_FEAT_DIM {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let r = ((s >> 33) as f32 / (1u64 << 31) as f32) - 0.5;
                row[k * HIST_FEAT_DIM + f] = if is_valid { r } else { pad_value };
            }
            row[HIST_MASK_OFFSET + k] = if is_valid { 1.0 } else { 0.0 };
        }
    }
    out
}

#[test]
fn shapes() {
    let (_, vae) = model(DType::F32);
    let r = rows(&[20, 5, 12], 0.0);
    let (hist, mask) = split_rows(&r, &Device::Cpu).unwrap();
    assert_eq!(hist.dims(), [3, 20, 4]);
    assert_eq!(mask.dims(), [3, 20]);
    let (mu, logvar) = vae.encode(&hist, &mask).unwrap();
    assert_eq!(mu.dims(), [3, 2]);
    assert_eq!(logvar.dims(), [3, 2]);
    assert_eq!(vae.decode(&mu).unwrap().dims(), [3, 20, 4]);
    assert_eq!(vae.encode_rows(&r, &Device::Cpu).unwrap().dims(), [3, 2]);
    let eps = Tensor::zeros((3, 2), DType::F32, &Device::Cpu).unwrap();
    let l = vae.loss(&hist, &mask, &eps).unwrap();
    assert!(l.total.to_scalar::<f32>().unwrap().is_finite());
    assert!(l.kl.to_scalar::<f32>().unwrap().is_finite());
}

#[test]
fn bad_shapes_are_errors() {
    let (_, vae) = model(DType::F32);
    assert!(split_rows(&[0.0; 7], &Device::Cpu).is_err());
    assert!(split_rows(&[], &Device::Cpu).is_err());
    let hist = Tensor::zeros((2, 19, 4), DType::F32, &Device::Cpu).unwrap();
    let mask = Tensor::zeros((2, 19), DType::F32, &Device::Cpu).unwrap();
    assert!(vae.encode(&hist, &mask).is_err());
    let z = Tensor::zeros((2, 3), DType::F32, &Device::Cpu).unwrap();
    assert!(vae.decode(&z).is_err());
    let bad = VaeConfig {
        hidden: 0,
        ..VaeConfig::default()
    };
    let vm = VarMap::new();
    assert!(Vae::new(bad, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu)).is_err());
}

/// μ of `rows` through the step-by-step masked recurrence.
fn stepwise_mu(vae: &Vae, rows: &[f32]) -> Vec<Vec<f32>> {
    let (hist, mask) = split_rows(rows, &Device::Cpu).unwrap();
    vae.encode(&hist, &mask).unwrap().0.to_vec2::<f32>().unwrap()
}

fn max_diff(a: &[Vec<f32>], b: &[Vec<f32>]) -> f32 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn fused_encoder_matches_the_masked_recurrence() {
    let (varmap, vae) = model(DType::F32);
    // Biases start at 0; give them values so they are exercised too.
    for (name, var) in varmap.data().lock().unwrap().iter() {
        if name.contains("bias") {
            let n = var.elem_count();
            let v: Vec<f32> = (0..n).map(|i| ((i * 7919) % 13) as f32 * 0.05 - 0.3).collect();
            var.set(&Tensor::from_vec(v, var.shape(), &Device::Cpu).unwrap())
                .unwrap();
        }
    }
    let r = rows(&[0, 1, 5, 13, 19, 20], 0.0);
    let fused = vae.encode_rows(&r, &Device::Cpu).unwrap().to_vec2::<f32>().unwrap();
    let step = stepwise_mu(&vae, &r);
    assert!(max_diff(&fused, &step) < 1e-5, "{fused:?} vs {step:?}");
    // A row without a valid step gets the zero state's μ.
    let zero = rows(&[0], 3.0);
    assert!(
        max_diff(
            &vae.encode_rows(&zero, &Device::Cpu).unwrap().to_vec2().unwrap(),
            &step[..1]
        ) < 1e-6
    );
    // The fused weights are the model's variables, not a copy: after an
    // in-place update both paths still agree (and the result moved).
    for (name, var) in varmap.data().lock().unwrap().iter() {
        if name == "enc.gru.weight_hh_l0" {
            var.set(&(var.as_tensor() * 1.5).unwrap()).unwrap();
        }
    }
    let fused2 = vae.encode_rows(&r, &Device::Cpu).unwrap().to_vec2::<f32>().unwrap();
    assert!(max_diff(&fused2, &stepwise_mu(&vae, &r)) < 1e-5);
    assert!(max_diff(&fused2, &fused) > 1e-4, "the update had no effect");
}

#[test]
fn masks_with_gaps_take_the_stepwise_path() {
    let (_, vae) = model(DType::F32);
    let mut r = rows(&[12, 20], 0.0);
    // Row 1: an invalid step in the middle of valid ones.
    r[HIST_OBS_DIM + HIST_MASK_OFFSET + 10] = 0.0;
    assert!(prefix_padding(&split_rows(&r, &Device::Cpu).unwrap().1.to_vec2().unwrap()).is_none());
    let got = vae.encode_rows(&r, &Device::Cpu).unwrap().to_vec2::<f32>().unwrap();
    assert_eq!(got, stepwise_mu(&vae, &r));
}

#[test]
fn padding_does_not_change_mu() {
    let (_, vae) = model(DType::F32);
    let valid = [5, 13, 19, 20, 2];
    let a = vae
        .encode_rows(&rows(&valid, 0.0), &Device::Cpu)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap();
    let b = vae
        .encode_rows(&rows(&valid, 7.5), &Device::Cpu)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap();
    assert_eq!(a, b, "padding steps must be skipped exactly");
    // A valid step does matter.
    let mut r = rows(&valid, 0.0);
    r[(HIST_STEPS - 1) * HIST_FEAT_DIM] += 1.0;
    let c = vae.encode_rows(&r, &Device::Cpu).unwrap().to_vec2::<f32>().unwrap();
    assert_ne!(a[0], c[0]);
    assert_eq!(a[1], c[1]);
}

#[test]
fn config_round_trips_through_json() {
    let cfg = VaeConfig::default();
    let text = serde_json::to_string(&cfg).unwrap();
    assert_eq!(serde_json::from_str::<VaeConfig>(&text).unwrap(), cfg);
    // Missing fields take their defaults.
    let partial: VaeConfig = serde_json::from_str(r#"{"hidden": 32}"#).unwrap();
    assert_eq!(partial.hidden, 32);
    assert_eq!(partial.latent_dim, 2);
}

#[test]
fn loss_gradient_matches_finite_differences() {
    let (varmap, vae) = model(DType::F64);
    let r = rows(&[20, 8, 14, 6], 0.3);
    let (hist, mask) = split_rows(&r, &Device::Cpu).unwrap();
    let hist = hist.to_dtype(DType::F64).unwrap();
    let mask = mask.to_dtype(DType::F64).unwrap();
    // Non-zero noise so the σ path is exercised too; fixed for the check.
    let eps = Tensor::new(&[[0.3f64, -0.7], [1.1, 0.2], [-0.4, 0.9], [0.0, -1.3]], &Device::Cpu).unwrap();
    let loss = |v: &Vae| v.loss(&hist, &mask, &eps).unwrap().total;
    let grads = loss(&vae).backward().unwrap();
    let data = varmap.data().lock().unwrap();
    for name in [
        "enc.gru.weight_hh_l0",
        "enc.in1.weight",
        "enc.logvar.weight",
        "dec.gru.weight_ih_l0",
        "dec.out.weight",
    ] {
        let var = &data[name];
        let grad = grads.get(var.as_tensor()).unwrap().to_vec2::<f64>().unwrap();
        // The weight with the largest gradient, so the check is never vacuous.
        let mut idx = [0usize, 0usize];
        for (i, row) in grad.iter().enumerate() {
            for (j, g) in row.iter().enumerate() {
                if g.abs() > grad[idx[0]][idx[1]].abs() {
                    idx = [i, j];
                }
            }
        }
        let g = grad[idx[0]][idx[1]];
        let orig = var.as_tensor().to_vec2::<f64>().unwrap();
        let h = 1e-5;
        let at = |delta: f64| {
            let mut w = orig.clone();
            w[idx[0]][idx[1]] += delta;
            var.set(&Tensor::new(w, &Device::Cpu).unwrap()).unwrap();
            loss(&vae).to_scalar::<f64>().unwrap()
        };
        let numeric = (at(h) - at(-h)) / (2.0 * h);
        var.set(&Tensor::new(orig, &Device::Cpu).unwrap()).unwrap();
        let err = (g - numeric).abs() / (g.abs().max(numeric.abs()).max(1e-8));
        assert!(err < 1e-4, "{name}{idx:?}: autograd {g} vs numeric {numeric}");
        assert!(g.abs() > 1e-9, "{name}{idx:?}: gradient is zero, the check is vacuous");
    }
}
