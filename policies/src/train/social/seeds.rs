//! Seeds of the meta-policy and of its ablation (`train-social
//! --meta-seeds N`, which `pipeline` uses): where each seed trains, how a
//! validation dial scores it, and which seed ships.
//!
//! Runs of the same recipe differ by seed far more than by most changes to
//! it (at 3 M agent-samples the baseline ego's success among β = 2 cars
//! spread over 0.02–0.73 across nine seeds), so one run is a draw, not a
//! driver. Seed index `i` trains with the social seed `base + 100·i` (index
//! 0 is the single-seed run) into `CHECKPOINTS/social-seeds/s{i}`, from
//! copies of the same guides and ego, with its curves in
//! `REPORTS/social-seeds/s{i}`. The baseline ego then drives among each
//! seed's cars at β = −1, 2 and 3 on validation episodes of their own
//! ([`VALIDATION_SEED_BASE`]: neither the evaluation episodes nor the egos'
//! validation ones), and the shipped checkpoint is a copy of the seed that
//! [`best`] prefers, a rule fixed before any run used it.

use crate::checkpoint::{self, write_atomic};
use crate::eval::dial::{self, DialArgs, DialCell};
use crate::eval::episodes::EpisodeSet;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The base seed of the validation episodes (the one the selection probes
/// of 2026-12-21 validated on, so their records compare).
pub const VALIDATION_SEED_BASE: u64 = 0x5EED_0E7F_0B06_8000;
/// The cooperative preferences the rule scores (their mean success).
pub const COOPERATIVE_BETAS: [f64; 2] = [2.0, 3.0];
/// The adversarial preference the rule checks.
pub const ADVERSARIAL_BETA: f64 = -1.0;
/// A seed keeps the adversarial end when the baseline ego succeeds at most
/// this often among its cars at [`ADVERSARIAL_BETA`].
pub const MAX_ADVERSARIAL_SUCCESS: f64 = 0.05;
/// The ego of the validation dial (short name): the baseline, whose dial
/// the issue asks for.
pub const VALIDATION_EGO: &str = "liu2022";

/// The directory of social seed index `i` under `base` (a checkpoint or
/// report directory).
pub fn seed_dir(base: &Path, i: usize) -> PathBuf {
    base.join("social-seeds").join(format!("s{i}"))
}

/// The dial driver (`dial --policies`) of a meta-policy checkpoint name.
fn dial_driver(name: &str) -> Result<&'static str> {
    match name {
        "social_meta" => Ok("meta"),
        "social_meta_wo_guides" => Ok("meta_wo_guides"),
        _ => anyhow::bail!("`{name}` is not a meta-policy the dial can turn (social_meta, social_meta_wo_guides)"),
    }
}

/// Copies the checkpoints `names` (the guides, the ego) from `from` into
/// `to`, so that a seed's directory holds what it trained from.
pub fn copy_inputs(from: &Path, to: &Path, names: &[&str]) -> Result<()> {
    for name in names {
        let (manifest, bytes) =
            checkpoint::read(from, name).with_context(|| format!("`{name}`, an input of every meta-policy seed"))?;
        let (w, m) = checkpoint::paths(to, name);
        write_atomic(&w, &bytes)?;
        write_atomic(&m, manifest.to_json().as_bytes())?;
    }
    Ok(())
}

/// One seed's validation dial.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SeedScore {
    /// Seed index.
    pub index: usize,
    /// The run's social seed (`--seed`; the manifest's `seed` is derived from it).
    pub seed: u64,
    /// Mean validation success of the baseline ego at β = 2 and 3.
    pub cooperative: f64,
    /// Its validation success at β = −1.
    pub adversarial: f64,
    /// Whether the seed keeps the adversarial end
    /// (`adversarial` ≤ [`MAX_ADVERSARIAL_SUCCESS`]).
    pub keeps_adversarial_end: bool,
}

impl SeedScore {
    /// The score of seed index `index` (social seed `seed`) from its
    /// validation cells (every other cell is ignored).
    pub fn from_cells(index: usize, seed: u64, cells: &[DialCell]) -> Result<Self> {
        let at = |b: f64| {
            cells
                .iter()
                .find(|c| c.beta == Some(b))
                .map(|c| c.result.success.p)
                .with_context(|| format!("the validation dial of seed index {index} has no cell at β = {b}"))
        };
        let mut cooperative = 0.0;
        for b in COOPERATIVE_BETAS {
            cooperative += at(b)? / COOPERATIVE_BETAS.len() as f64;
        }
        let adversarial = at(ADVERSARIAL_BETA)?;
        Ok(Self {
            index,
            seed,
            cooperative,
            adversarial,
            keeps_adversarial_end: adversarial <= MAX_ADVERSARIAL_SUCCESS,
        })
    }
}

/// The rule, in words, as manifests note it.
pub const RULE: &str = "among the seeds whose baseline ego succeeds at most 0.05 of the time at beta = -1 on the validation episodes, the highest mean validation success at beta = 2 and 3; if none keeps that end, the lowest success at beta = -1; ties to the lowest index; fixed before the runs, never an evaluation episode";

/// The seed the rule prefers (see [`RULE`]).
pub fn best(scores: &[SeedScore]) -> Option<&SeedScore> {
    let keep: Vec<&SeedScore> = scores.iter().filter(|s| s.keeps_adversarial_end).collect();
    if keep.is_empty() {
        return scores.iter().fold(None, |b: Option<&SeedScore>, s| match b {
            Some(b) if s.adversarial >= b.adversarial => Some(b),
            _ => Some(s),
        });
    }
    keep.into_iter().fold(None, |b: Option<&SeedScore>, s| match b {
        Some(b) if s.cooperative <= b.cooperative => Some(b),
        _ => Some(s),
    })
}

/// Runs the validation dial of `name` (`social_meta` or
/// `social_meta_wo_guides`) in `dir`, which also holds the baseline ego:
/// `episodes` per β, `jobs` cells at a time.
pub fn validation_cells(dir: &Path, name: &str, episodes: usize, jobs: usize) -> Result<Vec<DialCell>> {
    let mut betas = vec![ADVERSARIAL_BETA];
    betas.extend(COOPERATIVE_BETAS);
    let args = DialArgs {
        policies: vec![dial_driver(name)?.to_string()],
        egos: vec![VALIDATION_EGO.to_string()],
        betas,
        set: EpisodeSet {
            episodes,
            seed: VALIDATION_SEED_BASE,
            ..EpisodeSet::default()
        },
        greedy: false,
        causal_hold_short: None,
        jobs,
        checkpoints: dir.to_path_buf(),
        // Unused: `run_cells` writes nothing.
        reports: dir.to_path_buf(),
    };
    let cells =
        dial::run_cells(&args).with_context(|| format!("the validation dial of `{name}` in {}", dir.display()))?;
    Ok(cells.into_iter().filter(|c| c.beta.is_some()).collect())
}

/// Copies the seed of `name` that [`best`] prefers among `scores` (seed
/// directories under `checkpoints`) to `checkpoints` as the shipped
/// checkpoint, its manifest noting every seed's score and the rule, and
/// that seed's training curves (`{name}_train.{csv,png}`) from its
/// directory under `reports` to `reports`. Returns the chosen score.
pub fn ship_best(
    checkpoints: &Path,
    reports: &Path,
    name: &str,
    scores: &[SeedScore],
    episodes: usize,
) -> Result<SeedScore> {
    let chosen = best(scores)
        .cloned()
        .with_context(|| format!("no seed of `{name}` to ship"))?;
    let from = seed_dir(checkpoints, chosen.index);
    let choice = serde_json::json!({
        "rule": RULE,
        "validation": {
            "ego": VALIDATION_EGO,
            "episodes_per_beta": episodes,
            "seed_base": VALIDATION_SEED_BASE,
        },
        "chosen_index": chosen.index,
        "from": from.display().to_string(),
        "seeds": scores,
    });
    crate::train::seeds::ship_seed(
        &from,
        &seed_dir(reports, chosen.index),
        checkpoints,
        reports,
        name,
        choice,
    )?;
    Ok(chosen)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn score(index: usize, cooperative: f64, adversarial: f64) -> SeedScore {
        SeedScore {
            index,
            seed: 60 + 100 * index as u64,
            cooperative,
            adversarial,
            keeps_adversarial_end: adversarial <= MAX_ADVERSARIAL_SUCCESS,
        }
    }

    #[test]
    fn the_most_cooperative_seed_that_keeps_the_adversarial_end_wins() {
        // Seed 2 is the most cooperative but lets the ego through at β = −1.
        let all = [score(0, 0.70, 0.0), score(1, 0.78, 0.04), score(2, 0.90, 0.20)];
        assert_eq!(best(&all).unwrap().index, 1);
        // Ties keep the lowest index.
        let tie = [score(0, 0.70, 0.0), score(1, 0.70, 0.0)];
        assert_eq!(best(&tie).unwrap().index, 0);
        assert!(best(&[]).is_none());
    }

    #[test]
    fn without_an_adversarial_end_the_most_adversarial_seed_wins() {
        let all = [score(0, 0.90, 0.30), score(1, 0.10, 0.10), score(2, 0.50, 0.10)];
        assert_eq!(best(&all).unwrap().index, 1);
    }

    #[test]
    fn seeds_have_directories_of_their_own() {
        assert_eq!(seed_dir(Path::new("ck"), 2), Path::new("ck/social-seeds/s2"));
        assert!(dial_driver("social_a2c_b3").is_err());
        assert_eq!(dial_driver("social_meta_wo_guides").unwrap(), "meta_wo_guides");
    }
}
