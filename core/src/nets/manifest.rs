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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn reading_and_writing_a_manifest_keeps_every_float_exactly() {
        // serde_json's default parser can be one ulp off on such numbers
        // (this one, from a shipped manifest, came back ...748); a copy made
        // by reading and writing a manifest must not change its figures.
        let m = Manifest {
            name: "x".into(),
            kind: "ego".into(),
            model: serde_json::Value::Null,
            command: String::new(),
            git_rev: String::new(),
            seed: 0,
            samples: 1,
            wall_time_s: 2481.829713125,
            evaluation: serde_json::json!({"hi": 0.10259696578009747, "lo": 0.05586871073410857}),
            notes: serde_json::Value::Null,
        };
        let text = m.to_json();
        assert!(text.contains("0.10259696578009747"), "{text}");
        let back = Manifest::from_json(&text).unwrap();
        assert_eq!(back.to_json(), text);
        assert_eq!(back.evaluation["hi"].as_f64(), Some(0.10259696578009747));
    }
}
