//! Resume state of a training run, kept beside its checkpoint so that a
//! killed run goes on where it stopped: the trained variables and the
//! optimiser's moments in `NAME.resume.safetensors`, the run's counters in
//! `NAME.resume.json`, each written atomically (the JSON last, so a state
//! whose JSON exists is whole).

use crate::checkpoint;
use anyhow::{Context, Result};
use candle_core::{Device, Tensor, Var};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tjunction_core::nets::checkpoint as ckpt;

/// The two files of `name`'s resume state in `dir` (tensors, counters).
pub fn paths(dir: &Path, name: &str) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("{name}.resume.safetensors")),
        dir.join(format!("{name}.resume.json")),
    )
}

/// Writes `vars` (as `var.{i}`, in their order) and `extra` tensors (the
/// optimiser's state) with the counters `meta`.
pub fn save<M: serde::Serialize>(
    dir: &Path,
    name: &str,
    vars: &[Var],
    mut extra: HashMap<String, Tensor>,
    meta: &M,
) -> Result<()> {
    let (w, m) = paths(dir, name);
    for (i, v) in vars.iter().enumerate() {
        extra.insert(format!("var.{i}"), v.as_tensor().clone());
    }
    let mut named: Vec<(String, Tensor)> = extra.into_iter().collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    let views: Vec<(&str, &Tensor)> = named.iter().map(|(n, t)| (n.as_str(), t)).collect();
    let bytes = safetensors::serialize(views, None).map_err(|e| anyhow::anyhow!("{e}"))?;
    checkpoint::write_atomic(&w, &bytes)?;
    checkpoint::write_atomic(&m, serde_json::to_string_pretty(meta)?.as_bytes())?;
    Ok(())
}

/// The counters of `name`'s resume state alone, if its JSON exists and
/// parses (`None` otherwise): enough to tell what run wrote it without
/// reading its tensors.
pub fn read_meta<M: serde::de::DeserializeOwned>(dir: &Path, name: &str) -> Option<M> {
    let (_, m) = paths(dir, name);
    serde_json::from_str(&std::fs::read_to_string(m).ok()?).ok()
}

/// Reads `name`'s resume state, if both files exist: every tensor (the
/// caller restores the variables with [`crate::train::selection::set_vars`]) and
/// the counters. A corrupt or mismatched state is an error naming the file,
/// never a silent fresh start.
pub fn load<M: serde::de::DeserializeOwned>(dir: &Path, name: &str) -> Result<Option<(HashMap<String, Tensor>, M)>> {
    let (w, m) = paths(dir, name);
    if !(w.is_file() && m.is_file()) {
        return Ok(None);
    }
    let meta: M = serde_json::from_str(&std::fs::read_to_string(&m)?)
        .with_context(|| format!("resume metadata {} (delete it, or pass --fresh)", m.display()))?;
    let tensors = ckpt::read_tensors(&std::fs::read(&w)?, &Device::Cpu)
        .with_context(|| format!("resume state {} (delete it, or pass --fresh)", w.display()))?;
    Ok(Some((tensors, meta)))
}
