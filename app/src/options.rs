//! How the app starts: seed, drivers (one ego, or two or more side by side
//! in compare mode), β distribution, playback and view settings, whether
//! the help panel is open, and where the checkpoints are; and the first
//! screen that the desktop viewer and the browser page open on. The command
//! line and the web page's URL query fill these in.

use crate::drivers::{EgoChoice, SocialChoice};
use crate::social_sets::SOCIAL_SETS;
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
    /// The (first) ego's driver.
    pub ego: EgoChoice,
    /// The egos beside the first, each in a world of its own with the same
    /// seed and social drivers (compare mode); empty: one world.
    pub compare: Vec<EgoChoice>,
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
    /// Whether the help panel is open.
    pub help: bool,
}

impl AppOptions {
    /// Every ego: the first, then those beside it.
    pub fn egos(&self) -> Vec<EgoChoice> {
        std::iter::once(self.ego.clone())
            .chain(self.compare.iter().cloned())
            .collect()
    }

    /// The first screen of the desktop viewer and the browser page: compare
    /// mode, the baseline ego beside ours, among the cross-evaluation's
    /// learned set `meta` (see [`crate::social_sets`]), playing.
    pub fn first_screen() -> Self {
        let set = &SOCIAL_SETS[0];
        Self {
            ego: EgoChoice::Checkpoint(FIRST_SCREEN_EGOS[0].into()),
            compare: vec![EgoChoice::Checkpoint(FIRST_SCREEN_EGOS[1].into())],
            social: set.social(),
            beta: set.beta_dist(),
            playing: true,
            ..Self::default()
        }
    }
}

/// The egos of the first screen: the baseline (trained among IDM cars)
/// and ours (trained among learned social drivers).
pub const FIRST_SCREEN_EGOS: [&str; 2] = ["ego_liu2022", "ego_ours"];

/// The ego put beside the first when compare mode is switched on.
pub const DEFAULT_COMPARE_EGO: &str = FIRST_SCREEN_EGOS[1];

impl Default for AppOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            checkpoint_dir: default_checkpoint_dir(),
            ego: EgoChoice::Manual,
            compare: Vec::new(),
            social: SocialChoice::idm(),
            beta: BetaDist::guide_set(),
            speed: 1.0,
            playing: false,
            auto_restart: true,
            mirror: true,
            scene_only: false,
            inspect: None,
            help: false,
        }
    }
}
