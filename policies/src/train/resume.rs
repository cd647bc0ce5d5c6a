//! Resume state of a training run, kept beside its checkpoint so that a
//! killed run goes on where it stopped, as if it had never stopped.
//!
//! `NAME.resume.safetensors` holds, in one file written atomically, the
//! trained variables, the optimiser's moments, the run's counters (in the
//! header's metadata) and the state of everything else that decides the run
//! from there on (`run`: its worlds, recurrent states and random
//! generators, as bytes). `NAME.resume.json` repeats the counters, for
//! tools that only need to know what run wrote the state; it is written
//! second, so a kill between the two leaves the tensors' own counters,
//! which are the ones a resume reads.

use crate::checkpoint;
use anyhow::{Context, Result};
use candle_core::{DType, Device, Tensor, Var};
use safetensors::tensor::TensorView;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The metadata key of the counters in the tensors' file.
const META_KEY: &str = "resume_meta";
/// The name of the run's state among the tensors (bytes, `U8`).
const RUN_KEY: &str = "run_state";

/// The two files of `name`'s resume state in `dir` (tensors, counters).
pub fn paths(dir: &Path, name: &str) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("{name}.resume.safetensors")),
        dir.join(format!("{name}.resume.json")),
    )
}

/// A resume state read back.
pub struct Loaded<M> {
    /// Every `F32` tensor (the variables as `var.{i}`, the optimiser's state).
    pub tensors: HashMap<String, Tensor>,
    /// The counters.
    pub meta: M,
    /// The run's state, if the writer kept one (states written before it
    /// was kept have none).
    pub run: Option<Vec<u8>>,
}

/// Writes `vars` (as `var.{i}`, in their order) and `extra` tensors (the
/// optimiser's state) with the counters `meta` and the run's state `run`.
pub fn save<M: serde::Serialize>(
    dir: &Path,
    name: &str,
    vars: &[Var],
    mut extra: HashMap<String, Tensor>,
    meta: &M,
    run: Option<&[u8]>,
) -> Result<()> {
    let (w, m) = paths(dir, name);
    for (i, v) in vars.iter().enumerate() {
        extra.insert(format!("var.{i}"), v.as_tensor().clone());
    }
    let mut named: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::with_capacity(extra.len());
    for (n, t) in extra {
        let values = t.to_dtype(DType::F32)?.flatten_all()?.to_vec1::<f32>()?;
        let bytes = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        named.push((n, t.dims().to_vec(), bytes));
    }
    named.sort_by(|a, b| a.0.cmp(&b.0));
    let bad = |e: safetensors::SafeTensorError| anyhow::anyhow!("resume state of `{name}`: {e}");
    let mut views = Vec::with_capacity(named.len() + 1);
    for (n, shape, bytes) in &named {
        views.push((
            n.as_str(),
            TensorView::new(safetensors::Dtype::F32, shape.clone(), bytes).map_err(bad)?,
        ));
    }
    if let Some(run) = run {
        views.push((
            RUN_KEY,
            TensorView::new(safetensors::Dtype::U8, vec![run.len()], run).map_err(bad)?,
        ));
    }
    let meta_json = serde_json::to_string_pretty(meta)?;
    let info = HashMap::from([(META_KEY.to_string(), meta_json.clone())]);
    let bytes = safetensors::serialize(views, Some(info)).map_err(bad)?;
    checkpoint::write_atomic(&w, &bytes)?;
    checkpoint::write_atomic(&m, meta_json.as_bytes())?;
    Ok(())
}

/// The counters of `name`'s resume state alone, if its JSON exists and
/// parses (`None` otherwise): enough to tell what run wrote it without
/// reading its tensors.
pub fn read_meta<M: serde::de::DeserializeOwned>(dir: &Path, name: &str) -> Option<M> {
    let (_, m) = paths(dir, name);
    serde_json::from_str(&std::fs::read_to_string(m).ok()?).ok()
}

/// Reads `name`'s resume state, if both files exist. The counters are the
/// tensors' own (the JSON's only for states written before the tensors
/// carried them). A corrupt or mismatched state is an error naming the
/// file, never a silent fresh start.
pub fn load<M: serde::de::DeserializeOwned>(dir: &Path, name: &str) -> Result<Option<Loaded<M>>> {
    let (w, m) = paths(dir, name);
    if !(w.is_file() && m.is_file()) {
        return Ok(None);
    }
    let hint = |p: &Path| format!("resume state {} (delete it, or pass --fresh)", p.display());
    let bytes = std::fs::read(&w).with_context(|| hint(&w))?;
    let st = safetensors::SafeTensors::deserialize(&bytes)
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| hint(&w))?;
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes)
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| hint(&w))?;
    let meta_json = match header.metadata().as_ref().and_then(|h| h.get(META_KEY)) {
        Some(j) => j.clone(),
        None => std::fs::read_to_string(&m).with_context(|| hint(&m))?,
    };
    let meta: M = serde_json::from_str(&meta_json).with_context(|| hint(&w))?;
    let mut tensors = HashMap::new();
    let mut run = None;
    for (n, view) in st.tensors() {
        match (n.as_str(), view.dtype()) {
            (RUN_KEY, safetensors::Dtype::U8) => run = Some(view.data().to_vec()),
            (_, safetensors::Dtype::F32) => {
                let t = Tensor::from_raw_buffer(view.data(), DType::F32, view.shape(), &Device::Cpu)
                    .with_context(|| hint(&w))?;
                tensors.insert(n, t);
            }
            (_, d) => anyhow::bail!("{}: tensor `{n}` has dtype {d:?}", hint(&w)),
        }
    }
    Ok(Some(Loaded { tensors, meta, run }))
}

/// The run's state as bytes, or `None` (with a warning, once per run, in
/// `warned`) when a driver of the run keeps a state it cannot save (`Err`
/// with its name): the run then resumes with fresh worlds, as before run
/// states were kept.
pub fn encode_or_warn<T: serde::Serialize>(
    state: std::result::Result<T, String>,
    name: &str,
    warned: &mut bool,
) -> Result<Option<Vec<u8>>> {
    match state {
        Ok(s) => encode(&s).map(Some),
        Err(driver) => {
            if !std::mem::replace(warned, true) {
                eprintln!(
                    "warning: `{driver}` keeps no state that can be saved: if `{name}` is killed, it resumes with fresh \
                     worlds and ends with other weights than a run never stopped"
                );
            }
            Ok(None)
        }
    }
}

/// The run's state as bytes (see [`decode`]).
pub fn encode<T: serde::Serialize>(state: &T) -> Result<Vec<u8>> {
    bincode::serialize(state).context("encoding the run's state")
}

/// A run's state from its bytes; an error naming the checkpoint `name` if
/// they do not decode as one.
pub fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8], name: &str) -> Result<T> {
    bincode::deserialize(bytes)
        .with_context(|| format!("the run state in the resume state of `{name}` (delete it, or pass --fresh)"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
    struct Meta {
        updates: u64,
    }

    #[test]
    fn a_saved_state_reads_back_whole_and_the_tensors_counters_win() {
        let dir = tempfile::tempdir().unwrap();
        let v = Var::from_slice(&[1.5f32, -2.0, f32::MIN_POSITIVE], 3, &Device::Cpu).unwrap();
        let extra = HashMap::from([(
            "adam.m.0".to_string(),
            Tensor::from_slice(&[0.25f32; 4], (2, 2), &Device::Cpu).unwrap(),
        )]);
        let run = vec![0u8, 7, 255, 3];
        save(dir.path(), "x", &[v], extra, &Meta { updates: 4 }, Some(&run)).unwrap();
        // A kill between the two writes of a later save leaves old counters in the JSON.
        let (_, m) = paths(dir.path(), "x");
        std::fs::write(&m, serde_json::to_string(&Meta { updates: 2 }).unwrap()).unwrap();
        let got = load::<Meta>(dir.path(), "x").unwrap().unwrap();
        assert_eq!(got.meta, Meta { updates: 4 });
        assert_eq!(got.run.as_deref(), Some(run.as_slice()));
        assert_eq!(
            got.tensors["var.0"].to_vec1::<f32>().unwrap(),
            vec![1.5, -2.0, f32::MIN_POSITIVE]
        );
        assert_eq!(got.tensors["adam.m.0"].dims(), &[2, 2]);
        // Torn tensors are an error naming the file.
        let (w, _) = paths(dir.path(), "x");
        let bytes = std::fs::read(&w).unwrap();
        std::fs::write(&w, &bytes[..bytes.len() / 2]).unwrap();
        let err = format!("{:#}", load::<Meta>(dir.path(), "x").err().unwrap());
        assert!(err.contains("x.resume.safetensors"), "{err}");
    }

    #[test]
    fn a_run_whose_driver_cannot_save_its_state_saves_none_and_warns_once() {
        let mut warned = false;
        let none = encode_or_warn::<u8>(Err("ego_plan".into()), "s", &mut warned).unwrap();
        assert!(none.is_none() && warned);
        let some = encode_or_warn(Ok(7u8), "s", &mut warned).unwrap();
        assert_eq!(decode::<u8>(&some.unwrap(), "s").unwrap(), 7);
    }

    #[test]
    fn bad_run_bytes_are_an_error_naming_the_checkpoint() {
        let err = format!("{:#}", decode::<Vec<f64>>(&[1, 2, 3], "ego_x").unwrap_err());
        assert!(err.contains("ego_x"), "{err}");
        let v = vec![f64::INFINITY, f64::NAN, -0.0];
        let back: Vec<f64> = decode(&encode(&v).unwrap(), "e").unwrap();
        assert_eq!(
            back.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            v.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
    }
}
