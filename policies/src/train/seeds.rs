//! Training seeds of the egos (`pipeline --seeds N`): where the checkpoints
//! and reports of each seed go, which training seed an index stands for,
//! and which seed ships.
//!
//! Seed index `i` of an ego whose shipped seed is `base` trains with seed
//! `base + 100·i` into `CHECKPOINTS/seeds/s{i}` (reports into
//! `REPORTS/seeds/s{i}`). The shipped checkpoint of the ego, in
//! `CHECKPOINTS`, is a copy of the seed whose chosen candidate scored best
//! on validation (highest success, then fewest collisions, then the lowest
//! index): a rule fixed before any run, and one that never looks at an
//! evaluation episode.

use crate::checkpoint::{self, write_atomic};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The directory of seed index `i` under `base` (a checkpoint or report directory).
pub fn seed_dir(base: &Path, i: usize) -> PathBuf {
    base.join("seeds").join(format!("s{i}"))
}

/// The training seed of index `i` for an ego whose shipped seed is `base`.
pub fn seed_of(base: u64, i: usize) -> u64 {
    base + 100 * i as u64
}

/// One seed's validation score, read from its manifest.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SeedScore {
    /// Seed index.
    pub index: usize,
    /// Training seed.
    pub seed: u64,
    /// Validation success of the seed's chosen candidate.
    pub success: f64,
    /// Its validation collision rate.
    pub collision: f64,
}

/// The validation score of checkpoint `name` in `dir` (seed index `index`).
pub fn score(dir: &Path, name: &str, index: usize) -> Result<SeedScore> {
    let m = checkpoint::read_manifest(dir, name)?;
    let chosen = &m.notes["selection"]["chosen"];
    let rate = |k: &str| chosen[k].as_f64();
    match (rate("success"), rate("collision")) {
        (Some(success), Some(collision)) => Ok(SeedScore {
            index,
            seed: m.seed,
            success,
            collision,
        }),
        _ => anyhow::bail!(
            "`{name}` in {} has no validation score (train it with --select-from below 1)",
            dir.display()
        ),
    }
}

/// The best of `scores` by the shipping rule (highest success, then fewest
/// collisions, then the lowest index).
pub fn best(scores: &[SeedScore]) -> Option<&SeedScore> {
    scores.iter().fold(None, |b, s| match b {
        Some(b) if !(s.success > b.success || (s.success == b.success && s.collision < b.collision)) => Some(b),
        _ => Some(s),
    })
}

/// The scores of the seeds `0..n` of `name` under `checkpoints`.
pub fn scores(checkpoints: &Path, name: &str, n: usize) -> Result<Vec<SeedScore>> {
    (0..n).map(|i| score(&seed_dir(checkpoints, i), name, i)).collect()
}

/// Copies the best of the seeds `0..n` of `name` to `checkpoints` as the
/// shipped checkpoint, its manifest noting every seed's score and the rule,
/// and that seed's training curves (`{name}_train.{csv,png}`, where its
/// run wrote them) from its directory under `reports` to `reports`.
/// Returns the chosen score.
pub fn ship_best(checkpoints: &Path, reports: &Path, name: &str, n: usize) -> Result<SeedScore> {
    let all = scores(checkpoints, name, n)?;
    let chosen = best(&all)
        .cloned()
        .with_context(|| format!("no seed of `{name}` to ship"))?;
    let from = seed_dir(checkpoints, chosen.index);
    let choice = serde_json::json!({
        "rule": "the seed whose chosen candidate scored the highest validation success, then the fewest validation collisions, then the lowest index; fixed before the runs, never an evaluation episode",
        "chosen_index": chosen.index,
        "from": from.display().to_string(),
        "seeds": all,
    });
    ship_seed(
        &from,
        &seed_dir(reports, chosen.index),
        checkpoints,
        reports,
        name,
        choice,
    )?;
    Ok(chosen)
}

/// Copies checkpoint `name` from a seed's directory `from` to
/// `checkpoints`, its manifest's `notes.seed_choice` set to `choice` (what
/// [`shipped`] reads), and that seed's training curves
/// (`{name}_train.{csv,png}`, where its run wrote them) from `from_reports`
/// to `reports`.
pub fn ship_seed(
    from: &Path,
    from_reports: &Path,
    checkpoints: &Path,
    reports: &Path,
    name: &str,
    choice: serde_json::Value,
) -> Result<()> {
    let (mut manifest, bytes) = checkpoint::read(from, name)?;
    manifest.notes["seed_choice"] = choice;
    for ext in ["csv", "png"] {
        let file = format!("{name}_train.{ext}");
        if let Ok(b) = std::fs::read(from_reports.join(&file)) {
            write_atomic(&reports.join(&file), &b)?;
        }
    }
    let (w, m) = checkpoint::paths(checkpoints, name);
    write_atomic(&w, &bytes)?;
    write_atomic(&m, manifest.to_json().as_bytes())
}

/// Whether the shipped `name` in `checkpoints` is the choice among exactly
/// the seeds `0..n`.
pub fn shipped(checkpoints: &Path, name: &str, n: usize) -> bool {
    checkpoint::exists(checkpoints, name)
        && checkpoint::read_manifest(checkpoints, name)
            .is_ok_and(|m| m.notes["seed_choice"]["seeds"].as_array().is_some_and(|s| s.len() == n))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use tjunction_core::nets::manifest::Manifest;

    fn write(dir: &Path, name: &str, seed: u64, chosen: Option<(f64, f64)>) {
        let m = Manifest {
            name: name.into(),
            kind: "ego".into(),
            model: serde_json::Value::Null,
            command: "train-ego".into(),
            git_rev: String::new(),
            seed,
            samples: 10,
            wall_time_s: 1.0,
            evaluation: serde_json::Value::Null,
            notes: match chosen {
                Some((s, c)) => serde_json::json!({"selection": {"chosen": {"success": s, "collision": c}}}),
                None => serde_json::json!({}),
            },
        };
        let (w, p) = checkpoint::paths(dir, name);
        write_atomic(&w, format!("weights of seed {seed}").as_bytes()).unwrap();
        write_atomic(&p, m.to_json().as_bytes()).unwrap();
    }

    #[test]
    fn seeds_have_their_own_directories_and_seeds() {
        let d = Path::new("ck");
        assert_eq!(seed_dir(d, 2), Path::new("ck/seeds/s2"));
        assert_eq!(seed_of(51, 0), 51);
        assert_eq!(seed_of(51, 2), 251);
    }

    #[test]
    fn the_best_validated_seed_ships_with_every_score_noted() {
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path();
        write(&seed_dir(ck, 0), "e", 51, Some((0.80, 0.10)));
        write(&seed_dir(ck, 1), "e", 151, Some((0.85, 0.10)));
        write(&seed_dir(ck, 2), "e", 251, Some((0.85, 0.05)));
        assert!(!shipped(ck, "e", 3));
        let rp = dir.path().join("reports");
        write_atomic(&seed_dir(&rp, 2).join("e_train.csv"), b"curve of seed 251").unwrap();
        let c = ship_best(ck, &rp, "e", 3).unwrap();
        assert_eq!(std::fs::read(rp.join("e_train.csv")).unwrap(), b"curve of seed 251");
        assert_eq!((c.index, c.seed), (2, 251));
        assert_eq!(std::fs::read(ck.join("e.safetensors")).unwrap(), b"weights of seed 251");
        let m = checkpoint::read_manifest(ck, "e").unwrap();
        assert_eq!(m.seed, 251);
        assert_eq!(m.notes["seed_choice"]["chosen_index"], 2);
        assert_eq!(m.notes["seed_choice"]["seeds"].as_array().unwrap().len(), 3);
        assert!(shipped(ck, "e", 3));
        assert!(!shipped(ck, "e", 2), "a choice among other seeds is not this one");
    }

    #[test]
    fn ties_keep_the_lowest_index() {
        let s = |index, success, collision| SeedScore {
            index,
            seed: index as u64,
            success,
            collision,
        };
        let all = [s(0, 0.9, 0.05), s(1, 0.9, 0.05), s(2, 0.7, 0.0)];
        assert_eq!(best(&all).unwrap().index, 0);
        assert!(best(&[]).is_none());
    }

    #[test]
    fn a_seed_without_validation_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path();
        write(&seed_dir(ck, 0), "e", 51, Some((0.8, 0.1)));
        write(&seed_dir(ck, 1), "e", 151, None);
        let err = ship_best(ck, ck, "e", 2).unwrap_err();
        assert!(format!("{err:#}").contains("no validation score"), "{err:#}");
        write(&seed_dir(ck, 1), "e", 151, Some((0.7, 0.1)));
        let err = ship_best(ck, ck, "e", 3).unwrap_err();
        assert!(format!("{err:#}").contains("s2"), "{err:#}");
        assert!(!checkpoint::exists(ck, "e"), "nothing shipped on an error");
    }
}
