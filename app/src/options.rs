//! How the app starts: seed, drivers, β distribution, playback and view
//! settings, and where the checkpoints are. The command line (and later the
//! web page) fills these in.

use crate::drivers::{EgoChoice, SocialChoice};
use std::path::{Path, PathBuf};
use tjunction_core::sim::BetaDist;

/// The checkpoint directory relative to the workspace root.
pub const CHECKPOINT_SUBDIR: &str = "policies/checkpoints";

/// The default checkpoint directory: `policies/checkpoints` of the
/// workspace this binary was built in, if that workspace is still there,
/// else relative to the current directory.
pub fn default_checkpoint_dir() -> PathBuf {
    match Path::new(env!("CARGO_MANIFEST_DIR")).parent() {
        Some(root) if root.join("Cargo.toml").is_file() => root.join(CHECKPOINT_SUBDIR),
        _ => PathBuf::from(CHECKPOINT_SUBDIR),
    }
}

/// Everything the app starts from.
#[derive(Clone, Debug, PartialEq)]
pub struct AppOptions {
    /// Seed of the first episode.
    pub seed: u64,
    /// Where the checkpoint manifests are.
    pub checkpoint_dir: PathBuf,
    /// The ego's driver.
    pub ego: EgoChoice,
    /// The social cars' drivers.
    pub social: SocialChoice,
    /// β distribution for newly spawned externally driven cars.
    pub beta: BetaDist,
    /// Playback speed (multiple of real time).
    pub speed: f64,
    /// Whether the simulation runs from the start.
    pub playing: bool,
    /// Whether an ended episode is followed by the next seed's.
    pub auto_restart: bool,
    /// Whether the view is mirrored in x (right-hand traffic, left turn).
    pub mirror: bool,
    /// Only the intersection view, no panels.
    pub scene_only: bool,
    /// The vehicle slot to open the inspector on (0 the ego), if present.
    pub inspect: Option<usize>,
}

impl Default for AppOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            checkpoint_dir: default_checkpoint_dir(),
            ego: EgoChoice::Manual,
            social: SocialChoice::idm(),
            beta: BetaDist::guide_set(),
            speed: 1.0,
            playing: false,
            auto_restart: true,
            mirror: true,
            scene_only: false,
            inspect: None,
        }
    }
}
