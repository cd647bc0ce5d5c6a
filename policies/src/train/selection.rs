//! Checkpoint selection for `train-ego`: over the last part of a run the
//! greedy policy is scored every few updates on validation episodes, whose
//! seeds come from a base that neither training nor the held-out evaluation
//! uses, and the run ships the best-scoring weights instead of the last.
//! \[L\] shipped a chosen checkpoint too (update 26800 of 27777, `scenario.md`
//! §11.1). The held-out evaluation in the manifest is run once, on the
//! chosen weights, so it stays an unbiased estimate.

use anyhow::{Context, Result};
use candle_core::{Device, Tensor, Var};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tjunction_core::nets::checkpoint as ckpt;

use crate::checkpoint;
use crate::eval::episodes::EvalResult;

/// The base of every validation seed: distinct from the evaluation base
/// ([`crate::eval::episodes::EVAL_SEED_BASE`]) and from the training streams.
pub const VALIDATION_SEED_BASE: u64 = 0x5EED_7A11_D000_0000;

/// Options of checkpoint selection (flattened into `train-ego`).
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct SelectArgs {
    /// Score the greedy policy on validation episodes from this fraction of
    /// the run on and ship the best-scoring weights (highest success, then
    /// fewest collisions); 1 ships the last weights, unscored.
    #[arg(long, default_value_t = 1.0)]
    pub select_from: f64,
    /// With `--select-from` below 1: updates between validations (the last
    /// update is always scored).
    #[arg(long, default_value_t = 100)]
    pub select_every: u64,
    /// With `--select-from` below 1: validation episodes per candidate.
    #[arg(long, default_value_t = 1000)]
    pub select_episodes: usize,
    /// With `--select-from` below 1: a candidate's score is its validation
    /// success minus this weight times its collision rate (0: success alone,
    /// the paper's protocol; 10 prices a collision as the causal planner does).
    #[arg(long, default_value_t = 0.0)]
    pub select_collision_weight: f64,
}

impl Default for SelectArgs {
    /// The command-line defaults: no selection.
    fn default() -> Self {
        Self {
            select_from: 1.0,
            select_every: 100,
            select_episodes: 1000,
            select_collision_weight: 0.0,
        }
    }
}

impl SelectArgs {
    /// Checks the options.
    pub fn validate(&self) -> Result<()> {
        anyhow::ensure!(
            self.select_from > 0.0 && self.select_from <= 1.0,
            "--select-from must be in (0, 1], got {}",
            self.select_from
        );
        anyhow::ensure!(
            self.select_collision_weight.is_finite() && self.select_collision_weight >= 0.0,
            "--select-collision-weight must be finite and at least 0, got {}",
            self.select_collision_weight
        );
        if self.active() {
            anyhow::ensure!(self.select_every > 0, "--select-every must be at least 1");
            anyhow::ensure!(self.select_episodes > 0, "--select-episodes must be at least 1");
        }
        Ok(())
    }

    /// Whether selection is on.
    pub fn active(&self) -> bool {
        self.select_from < 1.0
    }

    /// Whether the weights after `updates` of `total` are a candidate.
    pub fn due(&self, updates: u64, total: u64) -> bool {
        self.active()
            && updates as f64 >= self.select_from * total as f64
            && (updates.is_multiple_of(self.select_every) || updates == total)
    }
}

/// One scored set of weights.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Updates trained when scored.
    pub updates: u64,
    /// Samples trained when scored.
    pub samples: u64,
    /// Validation success rate.
    pub success: f64,
    /// Validation collision rate (off-road included).
    pub collision: f64,
    /// Validation timeout rate.
    pub timeout: f64,
}

impl Candidate {
    /// The candidate of `r`, scored after `updates` updates and `samples` samples.
    pub fn from_result(updates: u64, samples: u64, r: &EvalResult) -> Self {
        Self {
            updates,
            samples,
            success: r.success.p,
            collision: r.collision.p,
            timeout: r.timeout.p,
        }
    }

    /// The candidate's score: success less `collision_weight` times its
    /// collision rate.
    pub fn score(&self, collision_weight: f64) -> f64 {
        self.success - collision_weight * self.collision
    }

    /// A higher score wins, then fewer collisions; a tie keeps the earlier.
    fn beats(&self, other: &Candidate, collision_weight: f64) -> bool {
        let (a, b) = (self.score(collision_weight), other.score(collision_weight));
        a > b || (a == b && self.collision < other.collision)
    }
}

/// The candidates of a run so far, kept in its resume state.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Selection {
    /// Every candidate, in training order.
    pub candidates: Vec<Candidate>,
}

impl Selection {
    /// Records `c`; returns whether it is the new best under `collision_weight`.
    pub fn record(&mut self, c: Candidate, collision_weight: f64) -> bool {
        let better = self.best(collision_weight).is_none_or(|b| c.beats(b, collision_weight));
        self.candidates.push(c);
        better
    }

    /// The best candidate so far under `collision_weight` (the earliest of equals).
    pub fn best(&self, collision_weight: f64) -> Option<&Candidate> {
        self.candidates.iter().fold(None, |best, c| match best {
            Some(b) if !c.beats(b, collision_weight) => Some(b),
            _ => Some(c),
        })
    }
}

/// Where the weights of the candidate after `updates` are kept while a run
/// trains (`*.resume.*`, so never committed). One file per candidate, so the
/// resume state always names a file that exists: a new best is written
/// before the state that points at it, and the old one removed after.
pub fn weights_path(dir: &Path, name: &str, updates: u64) -> PathBuf {
    dir.join(format!("{name}.resume.best-{updates}.safetensors"))
}

/// Writes `vars` (in order) to `path`, atomically.
pub fn save_weights(path: &Path, vars: &[Var]) -> Result<()> {
    let named: Vec<(String, &Tensor)> = vars
        .iter()
        .enumerate()
        .map(|(i, v)| (format!("var.{i}"), v.as_tensor()))
        .collect();
    let views: Vec<(&str, &Tensor)> = named.iter().map(|(n, t)| (n.as_str(), *t)).collect();
    let bytes = safetensors::serialize(views, None).map_err(|e| anyhow::anyhow!("{e}"))?;
    checkpoint::write_atomic(path, &bytes)
}

/// Sets `vars` (in order) from `path`, checking every shape.
pub fn load_weights(path: &Path, vars: &[Var]) -> Result<()> {
    let bytes = std::fs::read(path).with_context(|| format!("reading the selected weights {}", path.display()))?;
    let tensors = ckpt::read_tensors(&bytes, &Device::Cpu)
        .with_context(|| format!("parsing the selected weights {}", path.display()))?;
    set_vars(&tensors, vars, &path.display().to_string())
}

/// Sets `vars` from the tensors `var.0`, `var.1`, ... of `tensors`, read
/// from `source` (named in the errors), checking every shape.
pub fn set_vars(tensors: &HashMap<String, Tensor>, vars: &[Var], source: &str) -> Result<()> {
    for (i, v) in vars.iter().enumerate() {
        let t = tensors
            .get(&format!("var.{i}"))
            .ok_or_else(|| anyhow::anyhow!("{source} lacks var.{i}"))?;
        anyhow::ensure!(t.dims() == v.dims(), "{source} does not match this model (var.{i})");
        v.set(t)?;
    }
    Ok(())
}

/// Removes the kept weights of every candidate of `name` but `keep`.
pub fn remove_others(dir: &Path, name: &str, keep: Option<u64>) -> Result<()> {
    let prefix = format!("{name}.resume.best-");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(f) = file.to_str() else { continue };
        let Some(updates) = f
            .strip_prefix(&prefix)
            .and_then(|r| r.strip_suffix(".safetensors"))
            .and_then(|u| u.parse::<u64>().ok())
        else {
            continue;
        };
        if Some(updates) != keep {
            std::fs::remove_file(e.path()).with_context(|| format!("removing {}", e.path().display()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::DType;

    fn cand(updates: u64, success: f64, collision: f64) -> Candidate {
        Candidate {
            updates,
            samples: updates * 10,
            success,
            collision,
            timeout: 1.0 - success - collision,
        }
    }

    #[test]
    fn due_only_in_the_window_and_at_the_end() {
        let s = SelectArgs {
            select_from: 0.5,
            select_every: 10,
            select_episodes: 5,
            select_collision_weight: 0.0,
        };
        let due: Vec<u64> = (1..=45).filter(|&u| s.due(u, 45)).collect();
        assert_eq!(due, vec![30, 40, 45]);
        assert!(!SelectArgs::default().due(45, 45));
        assert!(!SelectArgs::default().active());
    }

    #[test]
    fn bad_options_are_refused() {
        for from in [0.0, -0.1, 1.5, f64::NAN] {
            let s = SelectArgs {
                select_from: from,
                ..SelectArgs::default()
            };
            assert!(s.validate().is_err(), "{from}");
        }
        let s = SelectArgs {
            select_from: 0.5,
            select_every: 0,
            select_episodes: 5,
            select_collision_weight: 0.0,
        };
        assert!(s.validate().is_err());
        assert!(SelectArgs::default().validate().is_ok());
    }

    #[test]
    fn best_is_highest_success_then_fewest_collisions_earliest_on_ties() {
        let mut s = Selection::default();
        assert!(s.record(cand(1, 0.80, 0.10), 0.0));
        assert!(s.record(cand(2, 0.85, 0.10), 0.0));
        assert!(!s.record(cand(3, 0.84, 0.00), 0.0));
        assert!(s.record(cand(4, 0.85, 0.05), 0.0));
        assert!(!s.record(cand(5, 0.85, 0.05), 0.0));
        assert_eq!(s.best(0.0).map(|c| c.updates), Some(4));
        assert_eq!(s.candidates.len(), 5);
    }

    #[test]
    fn a_collision_weight_prices_collisions_against_success() {
        let mut s = Selection::default();
        s.record(cand(1, 0.85, 0.10), 10.0);
        // 0.70 − 10 · 0.02 = 0.50 beats 0.85 − 10 · 0.10 = −0.15.
        assert!(s.record(cand(2, 0.70, 0.02), 10.0));
        assert!(!s.record(cand(3, 0.90, 0.08), 10.0));
        assert_eq!(s.best(10.0).map(|c| c.updates), Some(2));
        // The same candidates under the paper's protocol.
        assert_eq!(s.best(0.0).map(|c| c.updates), Some(3));
        let bad = SelectArgs {
            select_collision_weight: -1.0,
            ..SelectArgs::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn weights_round_trip_and_others_are_removed() -> Result<()> {
        let dir = std::env::temp_dir().join(format!("tj_select_{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let a = Var::from_tensor(&Tensor::arange(0f32, 6.0, &Device::Cpu)?.reshape((2, 3))?)?;
        let b = Var::from_tensor(&Tensor::ones(4, DType::F32, &Device::Cpu)?)?;
        let vars = vec![a.clone(), b.clone()];
        save_weights(&weights_path(&dir, "e", 7), &vars)?;
        save_weights(&weights_path(&dir, "e", 9), &vars)?;
        a.set(&Tensor::zeros((2, 3), DType::F32, &Device::Cpu)?)?;
        load_weights(&weights_path(&dir, "e", 7), &vars)?;
        assert_eq!(
            a.as_tensor().flatten_all()?.to_vec1::<f32>()?,
            vec![0., 1., 2., 3., 4., 5.]
        );
        // A mismatched model is refused with a clear error.
        let wrong = vec![Var::from_tensor(&Tensor::ones(5, DType::F32, &Device::Cpu)?)?];
        let err = load_weights(&weights_path(&dir, "e", 7), &wrong).unwrap_err();
        assert!(format!("{err:#}").contains("does not match"), "{err:#}");
        remove_others(&dir, "e", Some(9))?;
        assert!(!weights_path(&dir, "e", 7).exists());
        assert!(weights_path(&dir, "e", 9).exists());
        std::fs::remove_dir_all(&dir)?;
        Ok(())
    }
}
