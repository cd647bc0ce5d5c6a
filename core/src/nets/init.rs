//! Seeded weight initialisation. candle's CPU initialisers draw from an
//! unseeded generator, so a training run would not be reproducible from its
//! seed; trainers re-initialise every variable of a policy network from our
//! seeded [`Rng`] with the scales of the layers' own initialisers:
//! linear weights Kaiming-uniform (variance 2 / fan-in, as candle's Kaiming
//! normal), biases U(±1/√fan-in), GRU tensors U(±1/√H), and the last
//! policy layer near zero (std 0.01, bias 0) so PPO starts near uniform.

use crate::rng::{Rng, derive_seed};
use candle_core::{Result, Tensor};
use candle_nn::VarMap;

/// Re-initialises every variable whose name starts with `prefix` from `seed`.
pub fn seeded_init(varmap: &VarMap, prefix: &str, seed: u64) -> Result<()> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| candle_core::Error::Msg("variable map lock poisoned".into()))?;
    let mut names: Vec<&String> = data.keys().filter(|k| k.starts_with(prefix)).collect();
    names.sort();
    for (i, name) in names.iter().enumerate() {
        let var = &data[*name];
        let dims = var.dims().to_vec();
        let fan_in = |w: &str| -> Result<usize> {
            match data.get(w).map(|v| v.dims().to_vec()).as_deref() {
                Some([_, fan_in]) => Ok(*fan_in),
                _ => Err(candle_core::Error::Msg(format!(
                    "seeded init: no weight `{w}` beside `{name}`"
                ))),
            }
        };
        // (bound of a uniform draw; 0 means constant zero)
        let bound = if name.contains(".gru.") {
            let h = dims.last().copied().unwrap_or(3) / 3;
            1.0 / (h.max(1) as f64).sqrt()
        } else if name.ends_with("pi2.weight") {
            0.01 * 3f64.sqrt()
        } else if name.ends_with("pi2.bias") {
            0.0
        } else if name.ends_with(".weight") && dims.len() == 2 {
            (6.0 / dims[1].max(1) as f64).sqrt()
        } else if let Some(stem) = name.strip_suffix(".bias") {
            1.0 / (fan_in(&format!("{stem}.weight"))?.max(1) as f64).sqrt()
        } else {
            return Err(candle_core::Error::Msg(format!(
                "seeded init: no rule for variable `{name}` {dims:?}"
            )));
        };
        let mut rng = Rng::new(derive_seed(seed, i as u64));
        let values: Vec<f32> = (0..var.elem_count())
            .map(|_| rng.uniform_range(-bound, bound) as f32)
            .collect();
        var.set(&Tensor::from_vec(values, dims.as_slice(), var.device())?.to_dtype(var.dtype())?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::inputs::ego_config;
    use crate::nets::policy_net::PolicyNet;
    use candle_core::{DType, Device};
    use candle_nn::VarBuilder;

    fn init(seed: u64) -> Vec<(String, Vec<f32>)> {
        let vm = VarMap::new();
        let _ = PolicyNet::new(
            &ego_config(8),
            VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu).pp("policy"),
        );
        seeded_init(&vm, "policy.", seed).unwrap();
        let data = vm.data().lock().unwrap();
        let mut out: Vec<(String, Vec<f32>)> = data
            .iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().flatten_all().unwrap().to_vec1().unwrap()))
            .collect();
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    #[test]
    fn same_seed_same_weights_and_scales_follow_the_layers() {
        let (a, b, c) = (init(3), init(3), init(4));
        assert_eq!(a, b);
        assert_ne!(a, c);
        for (name, v) in &a {
            let max = v.iter().fold(0f32, |m, x| m.max(x.abs()));
            if name.ends_with("pi2.bias") {
                assert_eq!(max, 0.0, "{name}");
            } else if name.ends_with("pi2.weight") {
                assert!(max < 0.02, "{name}: {max}");
            } else {
                assert!(max > 0.0 && max < 2.0, "{name}: {max}");
            }
        }
    }
}
