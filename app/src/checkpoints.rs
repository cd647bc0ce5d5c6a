//! The checkpoint catalogue: the manifests (`*.json`) in the checkpoint
//! directory (not the trainer's `*.resume.json` resume states), or the
//! checkpoints compiled into the binary (the web build), which of them drive
//! the ego or the social cars, and reading a checkpoint's manifest and
//! weights. A missing directory, an unreadable or corrupt manifest or a
//! missing weights file is a message, not a panic; embedded checkpoints go
//! through the same manifest and role checks as files.

use std::path::{Path, PathBuf};
use tjunction_core::agents::Role;
use tjunction_core::nets::manifest::Manifest;

/// One `*.json` file of the checkpoint directory.
#[derive(Clone, Debug)]
pub struct CheckpointEntry {
    /// The file stem, which names the checkpoint.
    pub name: String,
    /// The parsed manifest, or why it could not be read.
    pub manifest: Result<Manifest, String>,
    /// The manifest file.
    pub manifest_path: PathBuf,
    /// The weights file beside it (`NAME.safetensors`); for an embedded
    /// checkpoint, the file its bytes were compiled from.
    pub weights_path: PathBuf,
    /// The weights compiled into the binary, for an embedded checkpoint
    /// (then nothing is read from disk).
    pub embedded_weights: Option<&'static [u8]>,
}

/// One checkpoint held in memory rather than read from a directory: its
/// manifest text and weight bytes, compiled in (`include_str!`,
/// `include_bytes!`) or fetched once by the web build.
#[derive(Clone, Copy, Debug)]
pub struct EmbeddedCheckpoint {
    /// The checkpoint's name (the files' stem).
    pub name: &'static str,
    /// The manifest's JSON text.
    pub manifest: &'static str,
    /// The safetensors weight bytes.
    pub weights: &'static [u8],
}

impl CheckpointEntry {
    /// The role a checkpoint of this entry's kind drives, if it is a policy.
    pub fn role(&self) -> Option<Role> {
        self.manifest.as_ref().ok().and_then(|m| kind_role(&m.kind))
    }

    /// Whether it belongs in the driver list of `role`: policies of that role,
    /// and entries whose manifest is broken (so choosing one shows why).
    pub fn offered_for(&self, role: Role) -> bool {
        self.manifest.is_err() || self.role() == Some(role)
    }
}

/// Suffix of the trainer's resume-state files, which sit beside the
/// checkpoints but are not manifests.
pub const RESUME_SUFFIX: &str = ".resume.json";

/// The role a model kind drives: `ego*` the ego, `social*` the social cars;
/// other kinds (the VAE) are not policies.
pub fn kind_role(kind: &str) -> Option<Role> {
    if kind.starts_with("ego") {
        Some(Role::Ego)
    } else if kind.starts_with("social") {
        Some(Role::Social)
    } else {
        None
    }
}

/// The checkpoints found in one directory, or compiled into the binary.
#[derive(Clone, Debug, Default)]
pub struct Catalogue {
    /// The directory scanned (for embedded checkpoints, the one they were
    /// compiled from, as shown to the user).
    pub dir: PathBuf,
    /// The embedded checkpoints this catalogue was made from, if it was.
    pub embedded: Option<&'static [EmbeddedCheckpoint]>,
    /// Its manifests, sorted by name.
    pub entries: Vec<CheckpointEntry>,
    /// Why the directory could not be listed, if it could not.
    pub scan_error: Option<String>,
}

impl Catalogue {
    /// Lists the manifests in `dir`.
    pub fn scan(dir: &Path) -> Self {
        let mut cat = Catalogue {
            dir: dir.to_path_buf(),
            ..Default::default()
        };
        let listing = match std::fs::read_dir(dir) {
            Ok(l) => l,
            Err(e) => {
                cat.scan_error = Some(format!("cannot list checkpoint directory {}: {e}", dir.display()));
                return cat;
            }
        };
        for item in listing.flatten() {
            let path = item.path();
            let file_name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            if !file_name.ends_with(".json") || file_name.ends_with(RESUME_SUFFIX) {
                continue;
            }
            let Some(name) = path.file_stem().and_then(|s| s.to_str()).map(str::to_string) else {
                continue;
            };
            let manifest = std::fs::read_to_string(&path)
                .map_err(|e| format!("cannot read manifest {}: {e}", path.display()))
                .and_then(|text| parse_manifest(&text, &path));
            cat.entries.push(CheckpointEntry {
                weights_path: dir.join(format!("{name}.safetensors")),
                manifest_path: path,
                name,
                manifest,
                embedded_weights: None,
            });
        }
        cat.entries.sort_by(|a, b| a.name.cmp(&b.name));
        cat
    }

    /// The catalogue of checkpoints compiled into the binary, shown as
    /// coming from `dir`. Each manifest is parsed as a scanned one is, so a
    /// corrupt one is listed with its error.
    pub fn from_embedded(dir: &Path, checkpoints: &'static [EmbeddedCheckpoint]) -> Self {
        let mut entries: Vec<CheckpointEntry> = checkpoints
            .iter()
            .map(|c| {
                let manifest_path = dir.join(format!("{}.json", c.name));
                CheckpointEntry {
                    name: c.name.to_string(),
                    manifest: parse_manifest(c.manifest, &manifest_path),
                    weights_path: dir.join(format!("{}.safetensors", c.name)),
                    manifest_path,
                    embedded_weights: Some(c.weights),
                }
            })
            .collect();
        entries.sort_by(|a, b| a.name.cmp(&b.name));
        Catalogue {
            dir: dir.to_path_buf(),
            embedded: Some(checkpoints),
            entries,
            scan_error: None,
        }
    }

    /// The catalogue read again from where this one came from: the
    /// directory, or the embedded checkpoints.
    pub fn rescan(&self) -> Self {
        match self.embedded {
            Some(checkpoints) => Self::from_embedded(&self.dir, checkpoints),
            None => Self::scan(&self.dir),
        }
    }

    /// The entry named `name`.
    pub fn find(&self, name: &str) -> Option<&CheckpointEntry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// The entries to offer as drivers of `role`.
    pub fn offered_for(&self, role: Role) -> impl Iterator<Item = &CheckpointEntry> {
        self.entries.iter().filter(move |e| e.offered_for(role))
    }

    /// Reads checkpoint `name` for `role`: its manifest and weight bytes.
    pub fn read(&self, name: &str, role: Role) -> Result<(Manifest, Vec<u8>), String> {
        let entry = self.find(name).ok_or_else(|| {
            format!(
                "checkpoint `{name}` not found in {} (no {name}.json there)",
                self.dir.display()
            )
        })?;
        let manifest = entry.manifest.clone()?;
        match kind_role(&manifest.kind) {
            Some(r) if r == role => {}
            _ => {
                let wanted = match role {
                    Role::Ego => "an ego policy",
                    Role::Social => "a social policy",
                };
                return Err(format!(
                    "checkpoint `{name}` is of kind `{}`, not {wanted}",
                    manifest.kind
                ));
            }
        }
        let bytes = match entry.embedded_weights {
            Some(bytes) => bytes.to_vec(),
            None => std::fs::read(&entry.weights_path)
                .map_err(|e| format!("cannot read weights {}: {e}", entry.weights_path.display()))?,
        };
        Ok((manifest, bytes))
    }
}

/// Parses the manifest text read from `path`, with a corrupt one as a message.
fn parse_manifest(text: &str, path: &Path) -> Result<Manifest, String> {
    Manifest::from_json(text).map_err(|e| format!("corrupt manifest {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_lists_manifests_only_and_reads_by_role() {
        let dir = std::env::temp_dir().join(format!("tjunction-app-{}-catalogue", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let manifest = |name: &str, kind: &str| {
            format!(
                r#"{{"name": "{name}", "kind": "{kind}", "command": "", "seed": 0, "samples": 0, "wall_time_s": 0}}"#
            )
        };
        std::fs::write(dir.join("ego_a.json"), manifest("ego_a", "ego")).unwrap();
        std::fs::write(dir.join("ego_a.safetensors"), b"w").unwrap();
        std::fs::write(dir.join("ego_a.resume.json"), r#"{"updates": 3}"#).unwrap();
        std::fs::write(dir.join("social_b.json"), manifest("social_b", "social_meta")).unwrap();
        std::fs::write(dir.join("vae.json"), manifest("vae", "vae")).unwrap();
        std::fs::write(dir.join("bad.json"), "{").unwrap();
        std::fs::write(dir.join("notes.txt"), "x").unwrap();
        let cat = Catalogue::scan(&dir);
        let names: Vec<&str> = cat.entries.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, ["bad", "ego_a", "social_b", "vae"]);
        let ego: Vec<&str> = cat.offered_for(Role::Ego).map(|e| e.name.as_str()).collect();
        assert_eq!(ego, ["bad", "ego_a"]);
        let social: Vec<&str> = cat.offered_for(Role::Social).map(|e| e.name.as_str()).collect();
        assert_eq!(social, ["bad", "social_b"]);
        assert!(cat.read("ego_a", Role::Ego).is_ok());
        assert!(
            cat.read("ego_a", Role::Social)
                .unwrap_err()
                .contains("not a social policy")
        );
        assert!(
            cat.read("social_b", Role::Social)
                .unwrap_err()
                .contains("cannot read weights")
        );
        assert!(cat.read("bad", Role::Ego).unwrap_err().contains("corrupt manifest"));
        assert!(cat.read("nope", Role::Ego).unwrap_err().contains("not found"));
        let missing = Catalogue::scan(&dir.join("missing"));
        assert!(missing.scan_error.is_some() && missing.entries.is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn embedded_checkpoints_get_the_same_checks() {
        static EMBEDDED: [EmbeddedCheckpoint; 3] = [
            EmbeddedCheckpoint {
                name: "social_b",
                manifest: r#"{"name": "social_b", "kind": "social_meta", "command": "", "seed": 0, "samples": 0, "wall_time_s": 0}"#,
                weights: b"w",
            },
            EmbeddedCheckpoint {
                name: "bad",
                manifest: "{",
                weights: b"",
            },
            EmbeddedCheckpoint {
                name: "ego_a",
                manifest: r#"{"name": "ego_a", "kind": "ego", "command": "", "seed": 0, "samples": 0, "wall_time_s": 0}"#,
                weights: b"ego weights",
            },
        ];
        let cat = Catalogue::from_embedded(Path::new("embedded"), &EMBEDDED);
        let names: Vec<&str> = cat.entries.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, ["bad", "ego_a", "social_b"]);
        assert_eq!(cat.read("ego_a", Role::Ego).unwrap().1, b"ego weights");
        assert!(
            cat.read("ego_a", Role::Social)
                .unwrap_err()
                .contains("not a social policy")
        );
        assert!(cat.read("bad", Role::Ego).unwrap_err().contains("corrupt manifest"));
        assert!(cat.read("nope", Role::Ego).unwrap_err().contains("not found"));
        let again = cat.rescan();
        assert_eq!(again.entries.len(), 3);
        assert!(again.embedded.is_some() && again.scan_error.is_none());
    }
}
