//! Where checkpoints come from: the copies embedded in the extension (the
//! shipped `policies/checkpoints/`, so a wheel needs no files beside it) or
//! a directory the caller names (their own training runs).

use anyhow::{Context, Result};
use std::path::PathBuf;
use tjunction_core::nets::manifest::Manifest;

mod shipped {
    include!(concat!(env!("OUT_DIR"), "/shipped.rs"));
}

/// A source of checkpoints.
#[derive(Clone, Debug)]
pub enum Store {
    /// The shipped checkpoints, embedded at build time.
    Shipped,
    /// A checkpoint directory (`NAME.json` + `NAME.safetensors`).
    Dir(PathBuf),
}

impl Store {
    /// The shipped checkpoints, or `dir` when one is given.
    pub fn new(dir: Option<PathBuf>) -> Self {
        dir.map_or(Store::Shipped, Store::Dir)
    }

    /// Reads checkpoint `name`: its manifest and weight bytes.
    pub fn read(&self, name: &str) -> Result<(Manifest, Vec<u8>)> {
        match self {
            Store::Dir(dir) => tjunction_policies::checkpoint::read(dir, name),
            Store::Shipped => {
                let (_, json, weights) = shipped::SHIPPED.iter().find(|(n, _, _)| *n == name).with_context(|| {
                    format!(
                        "no shipped checkpoint `{name}` (shipped: {})",
                        shipped_names().join(", ")
                    )
                })?;
                let text = std::str::from_utf8(json).with_context(|| format!("manifest of `{name}` is not UTF-8"))?;
                let manifest =
                    Manifest::from_json(text).with_context(|| format!("parsing the manifest of `{name}`"))?;
                Ok((manifest, weights.to_vec()))
            }
        }
    }
}

/// Names of the shipped checkpoints, sorted.
pub fn shipped_names() -> Vec<&'static str> {
    shipped::SHIPPED.iter().map(|(n, _, _)| *n).collect()
}

/// The manifest JSON of shipped checkpoint `name`, if shipped.
pub fn shipped_manifest(name: &str) -> Option<&'static str> {
    shipped::SHIPPED
        .iter()
        .find(|(n, _, _)| *n == name)
        .and_then(|(_, j, _)| std::str::from_utf8(j).ok())
}
