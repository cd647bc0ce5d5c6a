//! Writing and reading checkpoint files: safetensors weights plus a JSON
//! manifest beside them, each written atomically (temporary file, then
//! rename) so a killed run never leaves a half-written checkpoint.

use anyhow::{Context, Result};
use candle_nn::VarMap;
use std::path::{Path, PathBuf};
use tjunction_core::nets::checkpoint;
use tjunction_core::nets::manifest::Manifest;

/// Where the shipped checkpoints live, relative to the workspace root.
pub const DEFAULT_DIR: &str = "policies/checkpoints";

/// Where the reports go by default (every command's `--reports`).
pub const DEFAULT_REPORTS: &str = "policies/reports";

/// Paths of checkpoint `name` in `dir`: (weights, manifest).
pub fn paths(dir: &Path, name: &str) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("{name}.safetensors")),
        dir.join(format!("{name}.json")),
    )
}

/// The entries under `key` of the JSON report at `path` whose `social` set
/// is none of `rerun` (none where the file is missing or unreadable): what
/// a report that writes some sets again keeps of its other sets.
pub fn kept_cells(path: &Path, key: &str, rerun: &[&str]) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get(key).and_then(|c| c.as_array().cloned()))
        .unwrap_or_default()
        .into_iter()
        .filter(|c| !rerun.contains(&c.get("social").and_then(|s| s.as_str()).unwrap_or_default()))
        .collect()
}

/// The environment variable of the kill tests' hook: set to `n`, the `n`-th
/// atomic write of the process (counting from 1) is cut halfway by a
/// SIGKILL, so a test can kill a trainer in the middle of writing a file.
pub const KILL_IN_WRITE_VAR: &str = "TJUNCTION_TEST_KILL_IN_WRITE";

/// Atomic writes so far in this process (for [`KILL_IN_WRITE_VAR`]).
static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Writes half of `bytes` to `tmp` and has the process SIGKILLed, if this
/// write is the one [`KILL_IN_WRITE_VAR`] names.
fn kill_in_write_hook(tmp: &Path, bytes: &[u8]) {
    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
    let Some(at) = std::env::var(KILL_IN_WRITE_VAR)
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    else {
        return;
    };
    if n != at {
        return;
    }
    let _ = std::fs::write(tmp, &bytes[..bytes.len() / 2]);
    let _ = std::process::Command::new("kill")
        .args(["-KILL", &std::process::id().to_string()])
        .status();
    // The signal may take a moment to land; nothing more gets written.
    loop {
        std::thread::sleep(std::time::Duration::from_secs(1));
    }
}

/// Writes `bytes` to `path` atomically: to a temporary file beside it, then
/// renamed over it, so a kill leaves the old file or the new one whole.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("out")
    ));
    kill_in_write_hook(&tmp, bytes);
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Saves the variables of `varmap` and their manifest as checkpoint `name`.
pub fn save(dir: &Path, varmap: &VarMap, manifest: &Manifest) -> Result<()> {
    let (w, m) = paths(dir, &manifest.name);
    let bytes = checkpoint::to_bytes(varmap).context("serialising the weights")?;
    write_atomic(&w, &bytes)?;
    write_atomic(&m, manifest.to_json().as_bytes())?;
    Ok(())
}

/// Reads checkpoint `name`: its manifest and weight bytes.
pub fn read(dir: &Path, name: &str) -> Result<(Manifest, Vec<u8>)> {
    let (w, _) = paths(dir, name);
    let manifest = read_manifest(dir, name)?;
    let bytes = std::fs::read(&w).with_context(|| format!("reading weights {}", w.display()))?;
    Ok((manifest, bytes))
}

/// Whether checkpoint `name` exists in `dir` (both files).
pub fn exists(dir: &Path, name: &str) -> bool {
    let (w, m) = paths(dir, name);
    w.is_file() && m.is_file()
}

/// Whether checkpoint `name` in `dir` is a finished run of at least
/// `target` samples. Trainers also write checkpoints along the way (to
/// resume from), so existing is not enough: a run killed halfway leaves a
/// checkpoint whose manifest counts fewer samples.
pub fn finished(dir: &Path, name: &str, target: u64) -> bool {
    exists(dir, name) && read_manifest(dir, name).is_ok_and(|m| m.samples >= target)
}

/// Reads the manifest of checkpoint `name` only.
pub fn read_manifest(dir: &Path, name: &str) -> Result<Manifest> {
    let (_, m) = paths(dir, name);
    let text = std::fs::read_to_string(&m).with_context(|| format!("reading manifest {}", m.display()))?;
    Manifest::from_json(&text).with_context(|| format!("parsing manifest {}", m.display()))
}

/// The git revision the trainer was built from (`-dirty` with uncommitted
/// tracked changes), or "unknown" without git; set by `build.rs`.
pub fn git_rev() -> String {
    env!("TJ_GIT_REV").to_string()
}

thread_local! {
    // The command line of a run started in-process (the Python package's
    // `tjunction.run`), which the process's own arguments do not describe.
    static COMMAND: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

/// Runs `f` with `command` as the command line its manifests record.
pub fn with_command_line<R>(command: String, f: impl FnOnce() -> R) -> R {
    let old = COMMAND.with(|c| c.replace(Some(command)));
    let r = f();
    COMMAND.with(|c| *c.borrow_mut() = old);
    r
}

/// The command line of this run, for manifests: the process's arguments
/// with the program named `tjunction-policies`, or what
/// [`with_command_line`] set.
pub fn command_line() -> String {
    if let Some(c) = COMMAND.with(|c| c.borrow().clone()) {
        return c;
    }
    let mut args: Vec<String> = std::env::args().collect();
    if let Some(first) = args.first_mut() {
        *first = "tjunction-policies".into();
    }
    args.join(" ")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn manifest(samples: u64) -> Manifest {
        Manifest {
            name: "ego_x".into(),
            kind: "ego".into(),
            model: serde_json::Value::Null,
            command: "test".into(),
            git_rev: String::new(),
            seed: 1,
            samples,
            wall_time_s: 0.0,
            evaluation: serde_json::Value::Null,
            notes: serde_json::Value::Null,
        }
    }

    #[test]
    fn only_a_run_that_reached_its_budget_is_finished() {
        let dir = tempfile::tempdir().unwrap();
        assert!(!finished(dir.path(), "ego_x", 100), "no checkpoint");
        // A checkpoint written halfway through a run of 100 samples.
        save(dir.path(), &VarMap::new(), &manifest(60)).unwrap();
        assert!(exists(dir.path(), "ego_x"));
        assert!(!finished(dir.path(), "ego_x", 100));
        save(dir.path(), &VarMap::new(), &manifest(102)).unwrap();
        assert!(finished(dir.path(), "ego_x", 100));
        // An unreadable manifest is not a finished run.
        std::fs::write(paths(dir.path(), "ego_x").1, b"{ not json").unwrap();
        assert!(!finished(dir.path(), "ego_x", 100));
    }
}
