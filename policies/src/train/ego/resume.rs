//! The ego trainer's resume state: its counters and selection bookkeeping
//! (`ResumeMeta`) beside the weights and the optimisers' moments, and
//! whether a state on disk is a cut-off run of a given recipe ([`cut_off`]).

use super::trainer::EgoTrainer;
use crate::train::selection::{self, Selection};
use anyhow::Result;
use std::path::Path;

/// State saved beside a checkpoint to resume training.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone)]
pub(crate) struct ResumeMeta {
    pub(crate) updates: u64,
    pub(crate) samples: u64,
    pub(crate) wall_time_s: f64,
    pub(crate) adam_t: u64,
    /// Steps of the trait classifier's Adam (`--traits labels`).
    #[serde(default)]
    pub(crate) label_adam_t: u64,
    /// Every invocation that trained this checkpoint: (update it started at, command line).
    #[serde(default)]
    pub(crate) history: Vec<(u64, String)>,
    /// Validation scores so far (`--select-from`).
    #[serde(default)]
    pub(crate) selection: Selection,
    /// The budget (`--samples`) of the run that wrote this state, and its
    /// seed: what tells a run cut off from a finished run of another budget
    /// ([`cut_off`]). States written before these were kept have neither.
    #[serde(default)]
    pub(crate) target_samples: Option<u64>,
    #[serde(default)]
    pub(crate) seed: Option<u64>,
}

/// Whether checkpoint `name` in `dir` has the resume state of a run of
/// `target` samples and this `seed` that was cut off before it finished.
/// The pipeline resumes such a run; any other state (a finished run, one of
/// another budget or seed, one that cannot be read) is no run of its recipe,
/// and the pipeline starts over with `--fresh` rather than continue it.
pub fn cut_off(dir: &Path, name: &str, target: u64, seed: u64) -> bool {
    crate::train::resume::read_meta::<ResumeMeta>(dir, name)
        .is_some_and(|r| r.target_samples == Some(target) && r.seed == Some(seed) && r.samples < target)
}

/// Writes the resume state: the weights, the optimisers' moments, `meta`
/// and the run's state `run` (its collector and samplers, encoded).
pub(crate) fn save_resume(
    dir: &Path,
    name: &str,
    tr: &EgoTrainer,
    meta: &ResumeMeta,
    run: Option<&[u8]>,
) -> Result<()> {
    let mut tensors = tr.opt.state();
    if let Some(l) = &tr.labels {
        l.save_state(&mut tensors);
    }
    crate::train::resume::save(dir, name, &tr.vars, tensors, meta, run)
}

/// Restores the weights and the optimisers' moments from the resume state,
/// if there is one: its counters, and the run's state if it kept one.
pub(crate) fn load_resume(
    dir: &Path,
    name: &str,
    tr: &mut EgoTrainer,
) -> Result<Option<(ResumeMeta, Option<Vec<u8>>)>> {
    let Some(loaded) = crate::train::resume::load::<ResumeMeta>(dir, name)? else {
        return Ok(None);
    };
    let (tensors, meta) = (loaded.tensors, loaded.meta);
    selection::set_vars(&tensors, &tr.vars, "resume state")?;
    tr.opt.restore(&tensors, meta.adam_t)?;
    if let Some(l) = tr.labels.as_mut() {
        l.restore_state(&tensors, meta.label_adam_t)?;
    }
    Ok(Some((meta, loaded.run)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_run_of_the_same_budget_and_seed_cut_off_is_resumable() {
        let dir = tempfile::tempdir().unwrap();
        let write = |samples: u64, target: Option<u64>, seed: Option<u64>| {
            let meta = ResumeMeta {
                updates: samples / 64,
                samples,
                wall_time_s: 1.0,
                adam_t: 0,
                label_adam_t: 0,
                history: Vec::new(),
                selection: Selection::default(),
                target_samples: target,
                seed,
            };
            let (_, m) = crate::train::resume::paths(dir.path(), "e");
            std::fs::write(m, serde_json::to_string(&meta).unwrap()).unwrap();
        };
        assert!(!cut_off(dir.path(), "e", 1000, 51), "no state");
        write(640, Some(1000), Some(51));
        assert!(cut_off(dir.path(), "e", 1000, 51));
        assert!(!cut_off(dir.path(), "e", 2000, 51), "another budget");
        assert!(!cut_off(dir.path(), "e", 1000, 151), "another seed");
        write(1024, Some(1000), Some(51));
        assert!(!cut_off(dir.path(), "e", 1000, 51), "finished");
        write(640, None, None);
        assert!(
            !cut_off(dir.path(), "e", 1000, 51),
            "a state that does not say its recipe"
        );
        let (_, m) = crate::train::resume::paths(dir.path(), "e");
        std::fs::write(m, "{").unwrap();
        assert!(!cut_off(dir.path(), "e", 1000, 51), "unreadable");
    }
}
