//! The JSON manifest beside every checkpoint: what the model is (its kind
//! and sizes, enough to rebuild it before loading the weights) and how it
//! was made (command, git revision, seed, samples, wall time, evaluation).
//! Parsing only; reading and writing files is the caller's business.

use serde::{Deserialize, Serialize};

/// Manifest of one checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Checkpoint name (the file stem), for example `ego_liu2022`.
    pub name: String,
    /// Model kind, which decides how to rebuild it (for example `ego`,
    /// `vae`, `social_meta`, `social_guides`, `social_a2c`).
    pub kind: String,
    /// Model hyper-parameters needed to rebuild it (kind-specific).
    #[serde(default)]
    pub model: serde_json::Value,
    /// Command line that produced it.
    pub command: String,
    /// Git revision of the code that produced it.
    #[serde(default)]
    pub git_rev: String,
    /// Training seed.
    pub seed: u64,
    /// Environment samples (agent steps) used in training.
    pub samples: u64,
    /// Wall-clock training time (s).
    pub wall_time_s: f64,
    /// Evaluation results (kind-specific).
    #[serde(default)]
    pub evaluation: serde_json::Value,
    /// Free-form notes (other checkpoints it depends on, for example).
    #[serde(default)]
    pub notes: serde_json::Value,
}

impl Manifest {
    /// Parses a manifest, with a clear message on failure.
    pub fn from_json(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(text)
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|_| "{}".into())
    }
}
