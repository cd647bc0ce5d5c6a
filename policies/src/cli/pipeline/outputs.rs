//! What marks a pipeline stage done ([`Output`]): checkpoints trained to
//! their budget, a shipped seed, collected data, or reports no older than
//! the checkpoints they were made from ([`fresh`]); and the checkpoints each
//! report depends on.

use super::args::{PipelineArgs, strings};
use crate::checkpoint;
use crate::drivers::{A2C_BETAS, a2c_name};
use crate::train::seeds;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

/// What marks a stage as done.
pub(super) enum Output {
    /// Checkpoints in the checkpoint directory.
    Checkpoints(Vec<String>),
    /// Checkpoints in a directory of finished training runs of at least so
    /// many samples each (a killed run leaves an earlier checkpoint to
    /// resume from).
    Trained(PathBuf, Vec<(String, u64)>),
    /// The shipped checkpoint chosen among this many seeds.
    Shipped(String, usize),
    /// A file, or a checkpoint made from it (collected data is not kept
    /// once the VAE trained on it exists).
    FileOr(PathBuf, &'static str),
    /// A report file, made from these input files (it is redone when older
    /// than one of them: [`fresh`]).
    Report(PathBuf, Vec<PathBuf>),
    /// The dial report with rows for this ego, made from these input files.
    DialWith(PathBuf, &'static str, Vec<PathBuf>),
}

/// How much older than one of its inputs a report may be and still count as
/// made from it: a clean checkout writes every file within seconds, in no set
/// order, while a checkpoint newer than its report by more than this was
/// trained or shipped after the report was made.
pub(super) const STALE_SLACK: Duration = Duration::from_secs(60);

/// When a file was last written, if it exists.
pub(super) fn modified(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// The first of `inputs` written more than [`STALE_SLACK`] after `output`
/// (an input that does not exist does not count).
pub(super) fn newer_input<'a>(output: &Path, inputs: &'a [PathBuf]) -> Option<&'a Path> {
    let made = modified(output)?;
    inputs
        .iter()
        .find(|i| modified(i).is_some_and(|t| t > made + STALE_SLACK))
        .map(PathBuf::as_path)
}

/// Whether the report `output` exists and is not older than its inputs: a
/// cross-evaluation made before an ego was retrained or a better seed
/// shipped is stale, and a run that skipped it would leave figures that no
/// longer describe the shipped checkpoints.
pub(super) fn fresh(output: &Path, inputs: &[PathBuf]) -> bool {
    output.is_file() && newer_input(output, inputs).is_none()
}

/// The manifests of checkpoints `names` in `dir`: what a report made from
/// them depends on (each run and each shipped seed rewrites its manifest).
pub(super) fn manifests<S: AsRef<str>>(dir: &Path, names: &[S]) -> Vec<PathBuf> {
    names.iter().map(|n| checkpoint::paths(dir, n.as_ref()).1).collect()
}

/// The social drivers that the social sets are made of.
pub(super) fn social_checkpoints() -> Vec<String> {
    let mut v = strings(&["social_meta", "social_meta_wo_guides"]);
    v.extend(A2C_BETAS.iter().map(|b| a2c_name(*b)));
    v
}

/// The checkpoints of the egos `egos` (short names, as `--egos` takes them).
pub(super) fn ego_checkpoints<S: AsRef<str>>(egos: &[S]) -> Vec<String> {
    egos.iter().map(|e| format!("ego_{}", e.as_ref())).collect()
}

/// The checkpoints an evaluation of the egos `egos` (short names) among the
/// social sets reads: the egos, the trait VAEs and the social drivers.
pub(super) fn evaluation_checkpoints<S: AsRef<str>>(egos: &[S]) -> Vec<String> {
    let mut v = ego_checkpoints(egos);
    v.extend(strings(&["vae", "vae_mixed"]));
    v.extend(social_checkpoints());
    v
}

/// Whether the dial report `csv` has rows for the ego `ego`.
pub(super) fn dial_has(csv: &Path, ego: &str) -> bool {
    std::fs::read_to_string(csv).is_ok_and(|t| t.lines().skip(1).any(|l| l.split(',').nth(1) == Some(ego)))
}

/// Whether `output` marks its stage done (never with `--force`).
pub(super) fn is_done(args: &PipelineArgs, output: &Output) -> bool {
    !args.force
        && match output {
            Output::Checkpoints(v) => v.iter().all(|o| checkpoint::exists(&args.checkpoints, o)),
            Output::Trained(dir, v) => v.iter().all(|(name, target)| checkpoint::finished(dir, name, *target)),
            Output::Shipped(name, n) => seeds::shipped(&args.checkpoints, name, *n),
            Output::FileOr(f, c) => f.is_file() || checkpoint::exists(&args.checkpoints, c),
            Output::Report(f, inputs) => fresh(f, inputs),
            Output::DialWith(f, ego, inputs) => dial_has(f, ego) && fresh(f, inputs),
        }
}

/// What exists when `output` marks its stage done, for the log.
pub(super) fn describe(output: &Output) -> String {
    match output {
        Output::Checkpoints(v) => v.join(", "),
        Output::Trained(dir, v) => v
            .iter()
            .map(|(name, target)| format!("{name} in {} (trained on {target} samples or more)", dir.display()))
            .collect::<Vec<_>>()
            .join(", "),
        Output::Shipped(name, n) => format!("{name}, chosen among {n} seeds,"),
        Output::FileOr(f, c) => format!("{} or checkpoint `{c}`", f.display()),
        Output::Report(f, _) => f.display().to_string(),
        Output::DialWith(f, ego, _) => format!("{} with rows for `{ego}`", f.display()),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Writes `path` and sets its time of last writing `secs` after `base`.
    fn touch(path: &Path, base: SystemTime, secs: u64) {
        std::fs::write(path, b"x").unwrap();
        let f = std::fs::File::options().write(true).open(path).unwrap();
        f.set_modified(base + Duration::from_secs(secs)).unwrap();
    }

    #[test]
    fn a_report_older_than_an_input_is_stale_and_checkout_order_is_not() {
        let dir = tempfile::tempdir().unwrap();
        let base = SystemTime::UNIX_EPOCH + Duration::from_secs(1_800_000_000);
        let (report, ego, social) = (
            dir.path().join("r.csv"),
            dir.path().join("e.json"),
            dir.path().join("s.json"),
        );
        let inputs = vec![ego.clone(), social.clone(), dir.path().join("missing.json")];
        assert!(!fresh(&report, &inputs), "a missing report is not fresh");
        touch(&report, base, 100);
        touch(&social, base, 0);
        // Written a few seconds after the report, as a clean checkout may.
        touch(&ego, base, 130);
        assert!(fresh(&report, &inputs));
        // Retrained or shipped after the report was made.
        touch(&ego, base, 100 + 3600);
        assert!(!fresh(&report, &inputs));
        assert_eq!(newer_input(&report, &inputs), Some(ego.as_path()));
        touch(&report, base, 100 + 3600 + 5);
        assert!(fresh(&report, &inputs));
    }
}
