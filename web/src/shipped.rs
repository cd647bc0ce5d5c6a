//! The shipped checkpoints as the page gets them: `web/build.sh` copies
//! `policies/checkpoints/NAME.{json,safetensors}` into `dist/checkpoints/`
//! with an index of the names (`index.json`), and the page fetches them at
//! start (`entry`, wasm32). Keeping the weights out of the wasm module keeps
//! the module small (the f32 weights of all the checkpoints are about a third
//! of it otherwise) and lets a retrained checkpoint ship without a rebuild.
//!
//! The fetched bytes go through the app's catalogue
//! ([`Catalogue::from_embedded`]) and its one loader
//! (`tjunction_app::drivers::load_policy`), so they get the desktop's
//! manifest, role, name and shape checks.

use std::path::Path;
use tjunction_app::checkpoints::{Catalogue, EmbeddedCheckpoint};

/// Where the checkpoints are, relative to the page (and as the viewer shows it).
pub const CHECKPOINT_DIR: &str = "checkpoints";

/// The index of the shipped checkpoints' names, in [`CHECKPOINT_DIR`].
pub const INDEX_FILE: &str = "index.json";

/// One checkpoint as fetched: its name, manifest text and weight bytes.
#[derive(Clone, Debug)]
pub struct Fetched {
    /// The checkpoint's name (the files' stem).
    pub name: String,
    /// The manifest's JSON text.
    pub manifest: String,
    /// The safetensors weight bytes.
    pub weights: Vec<u8>,
}

/// The checkpoint names of an index file: a JSON array of strings, each a
/// plain file stem (letters, digits, `_`, `-`, `.`; no path), so a bad index
/// cannot make the page fetch from elsewhere.
pub fn parse_index(text: &str) -> Result<Vec<String>, String> {
    let names: Vec<String> =
        serde_json::from_str(text).map_err(|e| format!("{INDEX_FILE} is not a JSON array of names: {e}"))?;
    for name in &names {
        let plain = !name.is_empty()
            && !name.starts_with('.')
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
        if !plain {
            return Err(format!("{INDEX_FILE} names {name:?}, which is not a checkpoint name"));
        }
    }
    Ok(names)
}

/// The catalogue of fetched checkpoints, shown as coming from
/// [`CHECKPOINT_DIR`]; a corrupt manifest is listed with its error, as on the
/// desktop.
pub fn catalogue(fetched: Vec<Fetched>) -> Catalogue {
    // The catalogue holds checkpoint bytes for the life of the program (the
    // page); they are fetched once, so leaking them is what owning them
    // would be.
    let checkpoints: Vec<EmbeddedCheckpoint> = fetched
        .into_iter()
        .map(|f| EmbeddedCheckpoint {
            name: Box::leak(f.name.into_boxed_str()),
            manifest: Box::leak(f.manifest.into_boxed_str()),
            weights: Box::leak(f.weights.into_boxed_slice()),
        })
        .collect();
    Catalogue::from_embedded(Path::new(CHECKPOINT_DIR), Box::leak(checkpoints.into_boxed_slice()))
}

/// The URL of a checkpoint file relative to the page.
pub fn url(file: &str) -> String {
    format!("{CHECKPOINT_DIR}/{file}")
}

// Native only; the wasm side is tests/parity.rs.
#[cfg(all(test, not(target_arch = "wasm32")))]
pub(crate) mod tests {
    use super::*;
    use std::path::PathBuf;
    use tjunction_app::drivers::load_checkpoint_policy;
    use tjunction_app::options::CHECKPOINT_SUBDIR;

    fn shipped_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(CHECKPOINT_SUBDIR)
    }

    /// The index `web/build.sh` writes for `dir` (`web/checkpoint_index.py`).
    #[allow(clippy::unwrap_used)] // a test fixture: fails loudly
    fn index_of_dir(dir: &Path) -> Result<String, String> {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("checkpoint_index.py");
        let out = std::process::Command::new("python3")
            .arg(&script)
            .arg(dir)
            .output()
            .map_err(|e| format!("cannot run python3 {}: {e}", script.display()))?;
        if !out.status.success() {
            return Err(String::from_utf8_lossy(&out.stderr).into_owned());
        }
        Ok(String::from_utf8(out.stdout).unwrap())
    }

    /// The desktop's scan of `dir`: the manifests with weights beside them.
    fn scanned_with_weights(dir: &Path) -> Vec<String> {
        Catalogue::scan(dir)
            .entries
            .into_iter()
            .filter(|e| e.weights_path.is_file())
            .map(|e| e.name)
            .collect()
    }

    /// What the page fetches, read from the repository's checkpoints.
    #[allow(clippy::unwrap_used)] // a test fixture: fails loudly
    pub(crate) fn shipped() -> Vec<Fetched> {
        let dir = shipped_dir();
        let names = parse_index(&index_of_dir(&dir).unwrap()).unwrap();
        names
            .into_iter()
            .map(|name| Fetched {
                manifest: std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap(),
                weights: std::fs::read(dir.join(format!("{name}.safetensors"))).unwrap(),
                name,
            })
            .collect()
    }

    #[test]
    fn the_index_lists_every_shipped_checkpoint_and_no_resume_state() {
        let names = parse_index(&index_of_dir(&shipped_dir()).unwrap()).unwrap();
        assert_eq!(names, scanned_with_weights(&shipped_dir()));
        assert!(names.iter().any(|n| n == "ego_liu2022"));
        assert!(names.iter().any(|n| n == "social_meta"));
    }

    #[test]
    fn the_python_index_is_the_desktop_scan() {
        // A directory with every case the rule tells apart: a checkpoint, a
        // resume state, a manifest without weights, weights without a
        // manifest, another file, and names that sort differently by case.
        let dir = tempfile::tempdir().unwrap();
        for f in [
            "b_ego.json",
            "b_ego.safetensors",
            "b_ego.resume.json",
            "b_ego.resume.safetensors",
            "A_social.json",
            "A_social.safetensors",
            "no_weights.json",
            "no_manifest.safetensors",
            "notes.txt",
            "a-2.json",
            "a-2.safetensors",
        ] {
            std::fs::write(dir.path().join(f), "{}").unwrap();
        }
        let names = parse_index(&index_of_dir(dir.path()).unwrap()).unwrap();
        assert_eq!(names, ["A_social", "a-2", "b_ego"]);
        assert_eq!(names, scanned_with_weights(dir.path()));
        let missing = index_of_dir(&dir.path().join("absent")).unwrap_err();
        assert!(missing.contains("cannot list checkpoint directory"), "{missing}");
    }

    #[test]
    fn a_bad_index_is_refused_with_the_reason() {
        assert!(parse_index("{\"a\": 1}").unwrap_err().contains("not a JSON array"));
        assert!(
            parse_index("[\"../secret\"]")
                .unwrap_err()
                .contains("not a checkpoint name")
        );
        assert!(parse_index("[\"a/b\"]").unwrap_err().contains("not a checkpoint name"));
        assert!(parse_index("[\"\"]").unwrap_err().contains("not a checkpoint name"));
        assert_eq!(
            parse_index("[\"social_a2c_b-3\", \"vae\"]").unwrap(),
            ["social_a2c_b-3", "vae"]
        );
    }

    #[test]
    fn every_fetched_policy_loads_with_the_desktop_checks() {
        let cat = catalogue(shipped());
        assert!(!cat.entries.is_empty());
        for entry in &cat.entries {
            let manifest = entry.manifest.as_ref().unwrap();
            match entry.role() {
                Some(role) => {
                    load_checkpoint_policy(&cat, &entry.name, role).unwrap();
                }
                None => assert!(manifest.kind.starts_with("vae"), "{}", entry.name),
            }
        }
    }

    #[test]
    fn corrupt_fetched_bytes_are_an_error_not_a_panic() {
        let mut fetched = shipped();
        let ego = fetched.iter_mut().find(|f| f.name == "ego_liu2022").unwrap();
        ego.weights.truncate(100);
        let social = fetched.iter_mut().find(|f| f.name == "social_meta").unwrap();
        social.manifest = "{ not json".into();
        let cat = catalogue(fetched);
        assert!(load_checkpoint_policy(&cat, "ego_liu2022", tjunction_core::agents::Role::Ego).is_err());
        assert!(cat.find("social_meta").unwrap().manifest.is_err());
    }
}
