//! A social stage's resume state (`SocialResume`) and whether a state on
//! disk is a cut-off run of a given budget ([`discard_unless_cut_off`]).

use anyhow::{Context, Result};
use std::path::Path;
use tjunction_core::sim::Outcome;

/// How far a stage has come: the run's counters and training window, kept
/// as they go and written as its resume state (`NAME.resume.json`, beside
/// the variables and Adam's moments in `NAME.resume.safetensors`).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Default)]
pub(crate) struct SocialResume {
    pub(crate) updates: u64,
    pub(crate) samples: u64,
    pub(crate) wall_time_s: f64,
    pub(crate) rollout_s: f64,
    pub(crate) update_s: f64,
    pub(crate) adam_t: u64,
    /// Every invocation that trained this stage: (update it started at, command line).
    pub(crate) history: Vec<(u64, String)>,
    /// The training window so far (β, return) per car life, for the final evaluation.
    pub(crate) lives: Vec<(f64, f64)>,
    /// The ego's outcomes in the window (as [`outcome_code`]s).
    #[serde(with = "outcome_codes")]
    pub(crate) outcomes: Vec<Outcome>,
    /// The budget (`--samples`) of the run that wrote this state: what tells
    /// a run cut off from a finished run of another budget
    /// ([`discard_unless_cut_off`]). States written before it was kept lack it.
    #[serde(default)]
    pub(crate) target_samples: Option<u64>,
}

/// Removes the resume state of stage `name` in `dir` unless it is that of a
/// run of `target` agent-samples cut off before it finished; returns whether
/// it removed one. `pipeline` calls it before a stage it trains, so that a
/// killed run resumes but a finished run of another budget is retrained from
/// the start rather than continued (its checkpoint stays until the new run
/// writes its first).
pub fn discard_unless_cut_off(dir: &Path, name: &str, target: u64) -> Result<bool> {
    let (w, m) = crate::train::resume::paths(dir, name);
    if !m.is_file() {
        return Ok(false);
    }
    let cut_off = crate::train::resume::read_meta::<SocialResume>(dir, name)
        .is_some_and(|r| r.target_samples == Some(target) && r.samples < target);
    if cut_off {
        return Ok(false);
    }
    for f in [&m, &w] {
        if f.is_file() {
            std::fs::remove_file(f).with_context(|| format!("removing {}", f.display()))?;
        }
    }
    Ok(true)
}

/// An outcome as a small integer (resume state).
fn outcome_code(o: Outcome) -> u8 {
    match o {
        Outcome::Success => 0,
        Outcome::Collision => 1,
        Outcome::OffRoad => 2,
        Outcome::Timeout => 3,
        Outcome::Deadlock => 4,
    }
}

/// The outcomes of the resume state as their [`outcome_code`]s.
mod outcome_codes {
    use super::{Outcome, outcome_code};
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[Outcome], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|&o| outcome_code(o)))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Outcome>, D::Error> {
        const ALL: [Outcome; 5] = [
            Outcome::Success,
            Outcome::Collision,
            Outcome::OffRoad,
            Outcome::Timeout,
            Outcome::Deadlock,
        ];
        Vec::<u8>::deserialize(d)?
            .into_iter()
            .map(|code| {
                ALL.into_iter()
                    .find(|&o| outcome_code(o) == code)
                    .ok_or_else(|| serde::de::Error::custom(format!("unknown outcome code {code}")))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_run_of_the_same_budget_cut_off_keeps_its_resume_state() {
        let dir = tempfile::tempdir().unwrap();
        let (w, m) = crate::train::resume::paths(dir.path(), "s");
        let write = |samples: u64, target: Option<u64>| {
            let st = SocialResume {
                samples,
                target_samples: target,
                ..SocialResume::default()
            };
            std::fs::write(&m, serde_json::to_string(&st).unwrap()).unwrap();
            std::fs::write(&w, b"tensors").unwrap();
        };
        assert!(!discard_unless_cut_off(dir.path(), "s", 1000).unwrap(), "no state");
        write(600, Some(1000));
        assert!(!discard_unless_cut_off(dir.path(), "s", 1000).unwrap());
        assert!(m.is_file() && w.is_file(), "a cut-off run keeps its state");
        for (samples, target, what) in [
            (600, Some(2000), "another budget"),
            (1000, Some(1000), "finished"),
            (600, None, "a state that does not say its budget"),
        ] {
            write(samples, target);
            assert!(discard_unless_cut_off(dir.path(), "s", 1000).unwrap(), "{what}");
            assert!(!m.exists() && !w.exists(), "{what}");
        }
        std::fs::write(&m, "{").unwrap();
        assert!(discard_unless_cut_off(dir.path(), "s", 1000).unwrap(), "unreadable");
    }
}
