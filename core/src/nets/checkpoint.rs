//! Checkpoints as safetensors bytes: saving a model's variables and loading
//! them back into a freshly built model with every name, shape and dtype
//! checked, so a corrupt or mismatched file gives a clear error instead of
//! a wrong policy. Works on bytes (no files), so the browser build can load
//! checkpoints embedded with `include_bytes!`.

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use std::collections::HashMap;
use thiserror::Error;

/// Why a checkpoint could not be loaded or saved.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// The bytes are not a valid safetensors file.
    #[error("checkpoint is not a valid safetensors file: {0}")]
    Corrupt(String),
    /// The model expects a tensor the file does not have.
    #[error("checkpoint lacks tensor `{0}` that the model needs (wrong model kind or size?)")]
    Missing(String),
    /// The file has a tensor the model does not know.
    #[error("checkpoint has tensor `{0}` that the model does not have (wrong model kind or size?)")]
    Unexpected(String),
    /// A tensor has the wrong shape.
    #[error("tensor `{name}` has shape {got:?} in the checkpoint but the model expects {expected:?}")]
    Shape {
        /// Tensor name.
        name: String,
        /// Shape in the model.
        expected: Vec<usize>,
        /// Shape in the file.
        got: Vec<usize>,
    },
    /// A tensor holds NaN or infinite values.
    #[error("tensor `{0}` holds non-finite values")]
    NonFinite(String),
    /// An error inside candle.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

/// Serialises every variable of `varmap` as safetensors bytes (f32).
pub fn to_bytes(varmap: &VarMap) -> Result<Vec<u8>, CheckpointError> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| CheckpointError::Corrupt("variable map lock poisoned".into()))?;
    let mut tensors: Vec<(String, Tensor)> = Vec::with_capacity(data.len());
    for (name, var) in data.iter() {
        tensors.push((name.clone(), var.as_tensor().to_dtype(DType::F32)?));
    }
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    let views: Vec<(&str, &Tensor)> = tensors.iter().map(|(n, t)| (n.as_str(), t)).collect();
    safetensors::serialize(views, None).map_err(|e| CheckpointError::Corrupt(e.to_string()))
}

/// Reads all tensors of safetensors `bytes` onto `device`.
pub fn read_tensors(bytes: &[u8], device: &Device) -> Result<HashMap<String, Tensor>, CheckpointError> {
    let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| CheckpointError::Corrupt(e.to_string()))?;
    let mut out = HashMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != safetensors::Dtype::F32 {
            return Err(CheckpointError::Corrupt(format!(
                "tensor `{name}` has dtype {:?}, expected F32",
                view.dtype()
            )));
        }
        let t = Tensor::from_raw_buffer(view.data(), DType::F32, view.shape(), device)?;
        out.insert(name, t);
    }
    Ok(out)
}

/// Loads `bytes` into the variables of `varmap` (a model built from it),
/// requiring exactly the same set of names and shapes and finite values.
/// Nothing is changed unless every check passes.
pub fn load_into(varmap: &VarMap, bytes: &[u8]) -> Result<(), CheckpointError> {
    load_prefixed(varmap, "", bytes)
}

/// A builder over the present values of `varmap`'s variables, detached
/// from them. A model built from it after [`load_into`] computes what the
/// model of `varmap` does, bit for bit, but records no graph for a backward
/// pass: a loaded checkpoint only runs forward, and recording the graph
/// (and keeping, in the fused ops, what a backward pass would need) cost
/// its forward passes time for nothing (with the value head skipped in
/// acting, 8–13% of the causal planner's).
pub fn frozen_builder(varmap: &VarMap) -> Result<VarBuilder<'static>, CheckpointError> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| CheckpointError::Corrupt("variable map lock poisoned".into()))?;
    let device = data.values().next().map(|v| v.device().clone()).unwrap_or(Device::Cpu);
    let tensors: HashMap<String, Tensor> = data
        .iter()
        .map(|(name, var)| (name.clone(), var.as_detached_tensor()))
        .collect();
    Ok(VarBuilder::from_tensors(tensors, DType::F32, &device))
}

/// Loads `bytes` into the variables of `varmap` whose names start with
/// `prefix` (the file's names lack the prefix), for example a separately
/// trained VAE into the `vae.` part of an ego model. The file and that part
/// of the model must hold exactly the same names and shapes.
pub fn load_prefixed(varmap: &VarMap, prefix: &str, bytes: &[u8]) -> Result<(), CheckpointError> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| CheckpointError::Corrupt("variable map lock poisoned".into()))?;
    let device = data.values().next().map(|v| v.device().clone()).unwrap_or(Device::Cpu);
    let tensors = read_tensors(bytes, &device)?;
    let mut names: Vec<&String> = tensors.keys().collect();
    names.sort();
    for name in names {
        if !data.contains_key(&format!("{prefix}{name}")) {
            return Err(CheckpointError::Unexpected(name.clone()));
        }
    }
    let mut checked = Vec::new();
    let mut model_names: Vec<&String> = data.keys().filter(|k| k.starts_with(prefix)).collect();
    model_names.sort();
    for full in model_names {
        let name = &full[prefix.len()..];
        let var = &data[full];
        let t = tensors
            .get(name)
            .ok_or_else(|| CheckpointError::Missing(name.to_string()))?;
        if t.dims() != var.dims() {
            return Err(CheckpointError::Shape {
                name: name.into(),
                expected: var.dims().to_vec(),
                got: t.dims().to_vec(),
            });
        }
        if !t.flatten_all()?.to_vec1::<f32>()?.iter().all(|v| v.is_finite()) {
            return Err(CheckpointError::NonFinite(name.into()));
        }
        checked.push((var, t.to_dtype(var.dtype())?));
    }
    for (var, t) in checked {
        var.set(&t)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_nn::{Init, VarBuilder};

    fn model(varmap: &VarMap, hidden: usize) -> candle_nn::Linear {
        let vb = VarBuilder::from_varmap(varmap, DType::F32, &Device::Cpu);
        candle_nn::linear(3, hidden, vb.pp("layer")).unwrap()
    }

    #[test]
    fn round_trip_is_bit_identical() {
        let a = VarMap::new();
        let _ = model(&a, 4);
        let bytes = to_bytes(&a).unwrap();
        let b = VarMap::new();
        let _ = model(&b, 4);
        // Different random init before loading.
        let before = b.data().lock().unwrap()["layer.weight"]
            .as_tensor()
            .to_vec2::<f32>()
            .unwrap();
        load_into(&b, &bytes).unwrap();
        let wa = a.data().lock().unwrap()["layer.weight"]
            .as_tensor()
            .to_vec2::<f32>()
            .unwrap();
        let wb = b.data().lock().unwrap()["layer.weight"]
            .as_tensor()
            .to_vec2::<f32>()
            .unwrap();
        assert_ne!(before, wa);
        assert_eq!(wa, wb);
    }

    #[test]
    fn mismatches_are_reported() {
        let a = VarMap::new();
        let _ = model(&a, 4);
        let bytes = to_bytes(&a).unwrap();
        let b = VarMap::new();
        let _ = model(&b, 5);
        let err = load_into(&b, &bytes).unwrap_err();
        assert!(matches!(err, CheckpointError::Shape { .. }), "{err}");
        assert!(err.to_string().contains("layer"));

        let c = VarMap::new();
        let vb = VarBuilder::from_varmap(&c, DType::F32, &Device::Cpu);
        let _ = vb.get_with_hints((2,), "other", Init::Const(0.0)).unwrap();
        assert!(matches!(
            load_into(&c, &bytes).unwrap_err(),
            CheckpointError::Unexpected(_)
        ));

        let err = load_into(&b, b"definitely not safetensors").unwrap_err();
        assert!(matches!(err, CheckpointError::Corrupt(_)), "{err}");
        let mut truncated = bytes.clone();
        truncated.truncate(bytes.len() / 2);
        assert!(matches!(
            load_into(&a, &truncated).unwrap_err(),
            CheckpointError::Corrupt(_)
        ));
    }
}
