//! The viewer's command line (`tjunction-app --help`): its options and the
//! [`AppOptions`] they give, apart from `main` so that tests can feed it
//! any arguments.

use crate::drivers::{EgoChoice, SocialChoice, parse_beta_dist};
use crate::options::default_checkpoint_dir;
use crate::runner::{MAX_SPEED, SPEEDS};
use crate::{AppOptions, screenshot};
use anyhow::{Result, anyhow};
use std::path::PathBuf;
use tjunction_core::sim::BetaDist;

/// Interactive sandbox of the uncontrolled T-intersection.
#[derive(clap::Parser, Debug)]
#[command(version, about)]
pub struct Cli {
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Directory of checkpoint manifests (*.json) and weights (*.safetensors)
    /// [default: policies/checkpoints of the workspace].
    #[arg(long, value_name = "DIR")]
    pub checkpoints: Option<PathBuf>,
    /// One ego, in one world: manual, constant:0|1|2 (0, 0.5, 3 m/s), random
    /// or checkpoint:NAME (checkpoint:NAME+shield wears the safety layer),
    /// or ego_plan (reads each car's β and plans)
    /// [default: compare mode, see --compare].
    #[arg(long, value_parser = parse_ego, conflicts_with = "compare")]
    pub ego: Option<EgoChoice>,
    /// Compare mode: two or more egos (as --ego), comma-separated, each in a
    /// world of its own with the same seed and social drivers, stepped
    /// together [default: checkpoint:ego_liu2022,checkpoint:ego_ours].
    #[arg(long, value_delimiter = ',', num_args = 1.., value_parser = parse_ego, value_name = "EGO,EGO")]
    pub compare: Option<Vec<EgoChoice>>,
    /// The social cars' external driver: idm, random, constant:0|1|2 or
    /// checkpoint:NAME, with @SHARE for a mix with IDM (e.g. random@0.5)
    /// [default: checkpoint:social_meta, the learned set `meta`].
    #[arg(long, value_parser = parse_social)]
    pub social: Option<SocialChoice>,
    /// β of newly spawned externally driven cars: fixed:B, set:B1,B2,...,
    /// uniform:LO,HI or guide [default: uniform:-1,3].
    #[arg(long, value_parser = parse_beta_dist)]
    pub beta: Option<BetaDist>,
    /// Playback speed, a multiple of real time (0.25 to 256).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Start paused.
    #[arg(long)]
    pub paused: bool,
    /// Do not restart with the next seed when an episode ends.
    #[arg(long)]
    pub no_auto_restart: bool,
    /// Draw the simulator's own left-hand traffic instead of the mirrored
    /// right-hand view.
    #[arg(long)]
    pub no_mirror: bool,
    /// Render headless after --steps steps to this PNG and exit.
    #[arg(long, value_name = "OUT.png")]
    pub screenshot: Option<PathBuf>,
    /// Steps to simulate before the screenshot.
    #[arg(long, default_value_t = 0, requires = "screenshot")]
    pub steps: u32,
    /// Screenshot size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1000x600", value_parser = screenshot::parse_size, requires = "screenshot")]
    pub size: (u32, u32),
    /// Open the inspector on this vehicle slot (0 is the ego, 1..=12 the
    /// social cars) if a vehicle is there at the start (with --screenshot:
    /// after the steps).
    #[arg(long, value_name = "SLOT")]
    pub inspect: Option<usize>,
    /// Only the intersection view in the screenshot, no panels.
    #[arg(long, requires = "screenshot")]
    pub scene_only: bool,
    /// Open the help panel.
    #[arg(long)]
    pub help_panel: bool,
}

fn parse_ego(s: &str) -> Result<EgoChoice, String> {
    s.parse()
}

fn parse_social(s: &str) -> Result<SocialChoice, String> {
    s.parse()
}

impl Cli {
    /// The options the app starts from; an error for a value no option
    /// takes (clap has checked each value's form).
    pub fn options(&self) -> Result<AppOptions> {
        let cli = self;
        if !(SPEEDS[0]..=MAX_SPEED).contains(&cli.speed) {
            return Err(anyhow!(
                "--speed {} must be between {} and {MAX_SPEED}",
                cli.speed,
                SPEEDS[0]
            ));
        }
        let first = AppOptions::first_screen();
        let (ego, compare) = match (&cli.ego, &cli.compare) {
            (Some(ego), _) => (ego.clone(), Vec::new()),
            (None, Some(egos)) => match egos.split_first() {
                Some((ego, rest)) if !rest.is_empty() => (ego.clone(), rest.to_vec()),
                _ => return Err(anyhow!("--compare needs two or more egos, comma-separated")),
            },
            (None, None) => (first.ego.clone(), first.compare.clone()),
        };
        let options = AppOptions {
            seed: cli.seed,
            checkpoint_dir: cli.checkpoints.clone().unwrap_or_else(default_checkpoint_dir),
            ego,
            compare,
            social: cli.social.clone().unwrap_or(first.social),
            beta: cli.beta.clone().unwrap_or(first.beta),
            speed: cli.speed,
            playing: !cli.paused && cli.screenshot.is_none(),
            auto_restart: !cli.no_auto_restart,
            mirror: !cli.no_mirror,
            scene_only: cli.scene_only,
            inspect: None,
            help: cli.help_panel,
        };
        Ok(options)
    }
}
