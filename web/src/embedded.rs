//! The shipped checkpoints (`policies/checkpoints/NAME.{json,safetensors}`),
//! compiled into the wasm module by path, so a retrained checkpoint of the
//! same name is picked up by the next build. They are read through
//! [`Catalogue::from_embedded`], which parses each manifest as a scanned one
//! is; building a policy from one goes through the app's one loader
//! (`tjunction_app::drivers::load_policy`) with all its checks.

use std::path::Path;
use tjunction_app::checkpoints::{Catalogue, EmbeddedCheckpoint};

/// Where the embedded checkpoints came from, as the viewer shows it.
pub const EMBEDDED_DIR: &str = "policies/checkpoints";

macro_rules! shipped {
    ($($name:literal),* $(,)?) => {
        [$(EmbeddedCheckpoint {
            name: $name,
            manifest: include_str!(concat!("../../policies/checkpoints/", $name, ".json")),
            weights: include_bytes!(concat!("../../policies/checkpoints/", $name, ".safetensors")),
        }),*]
    };
}

/// Every shipped checkpoint: the baseline ego, the trait VAE, the social
/// meta-policy, its guides, the ablation without guides and the A2C drivers
/// for β = −3..3.
pub static CHECKPOINTS: [EmbeddedCheckpoint; 12] = shipped![
    "ego_liu2022",
    "vae",
    "social_meta",
    "social_guides",
    "social_meta_wo_guides",
    "social_a2c_b-3",
    "social_a2c_b-2",
    "social_a2c_b-1",
    "social_a2c_b0",
    "social_a2c_b1",
    "social_a2c_b2",
    "social_a2c_b3",
];

/// The catalogue of the embedded checkpoints.
pub fn catalogue() -> Catalogue {
    Catalogue::from_embedded(Path::new(EMBEDDED_DIR), &CHECKPOINTS)
}

/// Total size of the embedded weights and manifests, in bytes.
pub fn embedded_bytes() -> usize {
    CHECKPOINTS.iter().map(|c| c.weights.len() + c.manifest.len()).sum()
}

// Native only; the wasm tests are in tests/parity.rs.
#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use super::*;
    use tjunction_app::drivers::load_checkpoint_policy;

    #[test]
    fn every_shipped_checkpoint_is_embedded() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(EMBEDDED_DIR);
        let on_disk: Vec<String> = Catalogue::scan(&dir).entries.into_iter().map(|e| e.name).collect();
        let embedded: Vec<String> = catalogue().entries.into_iter().map(|e| e.name).collect();
        assert_eq!(embedded, on_disk);
    }

    #[test]
    fn every_embedded_policy_loads_with_the_desktop_checks() {
        let cat = catalogue();
        for entry in &cat.entries {
            let manifest = entry.manifest.as_ref().unwrap();
            match entry.role() {
                Some(role) => {
                    load_checkpoint_policy(&cat, &entry.name, role).unwrap();
                }
                None => assert_eq!(manifest.kind, "vae", "{}", entry.name),
            }
        }
    }
}
