//! The options of `train-ego` ([`TrainEgoArgs`]) and the choices they
//! name: the reward ([`EgoReward`]) and where the per-car trait features
//! come from ([`TraitSource`]).

use crate::checkpoint;
use crate::train::ppo_args::PpoArgs;
use crate::train::selection::SelectArgs;
use crate::train::shards::DEFAULT_ROLLOUT_SHARDS;
use std::path::{Path, PathBuf};

/// Worlds of a `train-ego` rollout by default (`bench-train` measures the same).
pub const DEFAULT_ENVS: usize = 64;
/// Steps of a `train-ego` rollout by default.
pub const DEFAULT_STEPS: usize = 32;
/// Hidden units of the ego network by default.
pub const DEFAULT_HIDDEN: usize = 64;

/// The ego's training reward (`train-ego --reward`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EgoReward {
    /// `method.md` §2 (the values of `[K]`).
    Paper,
    /// Liu et al. 2022 (`scenario.md` §7.1), with its time cost.
    Liu2022,
}

/// Where the ego's per-car trait features come from (`train-ego --traits`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TraitSource {
    /// Latents of a frozen trait VAE (Liu et al. 2022), or zeros with `--vae none`.
    Vae,
    /// Binary labels (Ma et al. 2020): true in training, inferred at evaluation.
    Labels,
}

/// Options of `train-ego`.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainEgoArgs {
    /// Checkpoint name to write.
    #[arg(long, default_value = "ego_liu2022")]
    pub name: String,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory (training curves).
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
    /// Trait VAE checkpoint to use, frozen; `none` trains an ego without trait inference.
    /// Ignored with `--traits labels`.
    #[arg(long, default_value = "vae")]
    pub vae: String,
    /// Where the per-car trait features come from: `vae` (Liu et al. 2022:
    /// latents of the frozen `--vae`) or `labels` (Ma et al. 2020: true
    /// labels in training, a supervised classifier's argmax at evaluation).
    #[arg(long, value_enum, default_value_t = TraitSource::Vae)]
    pub traits: TraitSource,
    /// With `--traits labels`: supervised classifier steps per PPO update.
    #[arg(long, default_value_t = 2)]
    pub sup_steps: usize,
    /// With `--traits labels`: the classifier's Adam learning rate (`[M]`: 1e-3).
    #[arg(long, default_value_t = 1e-3)]
    pub sup_lr: f64,
    /// With `--traits labels`: the classifier's hidden units (`[M]`: 18).
    #[arg(long, default_value_t = 18)]
    pub stg_hidden: usize,
    /// With `--traits labels`: the classifier's graph layers (`[M]`: 3).
    #[arg(long, default_value_t = 3)]
    pub stg_layers: usize,
    /// Environment samples (ego steps) to train for.
    #[arg(long, default_value_t = 4_000_000)]
    pub samples: u64,
    /// Parallel environments.
    #[arg(long, default_value_t = DEFAULT_ENVS)]
    pub envs: usize,
    /// Rollout length (steps per environment per update).
    #[arg(long, default_value_t = DEFAULT_STEPS)]
    pub steps: usize,
    /// Hidden units.
    #[arg(long, default_value_t = DEFAULT_HIDDEN)]
    pub hidden: usize,
    /// Learning rate and PPO update options.
    #[command(flatten)]
    pub ppo: PpoArgs,
    /// P(conservative) of spawned IDM cars.
    #[arg(long, default_value_t = 0.75)]
    pub con_prob: f64,
    /// End a training episode as an ego failure once the ego has been held
    /// at rest by its emergency brake beside a car at rest for this many
    /// steps (a trap that never resolves; `[K]` counts it as a collision).
    /// 0 keeps `[L]`'s rule: such episodes run to the time limit. Evaluations
    /// never use it.
    #[arg(long, default_value_t = 0)]
    pub deadlock_steps: u32,
    /// The ego's training reward: `paper` (`method.md` §2: goal +3, failure
    /// −3, 0.05·|v|/3 per step) or `liu2022` (`[L]`: goal +2.5, failure −2,
    /// 0.05·|v|/3 − 0.013 per step, a time cost). Evaluations only count
    /// outcomes, so they do not depend on it.
    #[arg(long, value_enum, default_value_t = EgoReward::Paper)]
    pub reward: EgoReward,
    /// The ego's training reward for a failure (a collision or leaving the
    /// road), in place of `--reward`'s own (−3 for `paper`, −2 for
    /// `liu2022`). Beyond the paper: with −3 against a goal's +3 and nothing
    /// for a timeout, going pays whenever success is likelier than a
    /// collision; a larger penalty makes waiting pay unless a collision is
    /// rare. Must be finite and at most 0.
    #[arg(long)]
    pub fail_reward: Option<f64>,
    /// Social cars of the training episodes: `idm`, or a learned set
    /// (`meta`, `meta_wo_guides`, ...; see `social::social_set`) used in a
    /// share `--social-episode-prob` of the episodes, the rest IDM
    /// (`method.md` §6 step 6).
    #[arg(long, default_value = "idm")]
    pub social: String,
    /// With a learned `--social` set: the probability that an episode's cars
    /// are learned (otherwise all IDM).
    #[arg(long, default_value_t = 0.5)]
    pub social_episode_prob: f64,
    /// With a learned `--social` set: the probability that a car of a learned
    /// episode is learned; the others are IDM trait drivers (default 1: every
    /// car, `method.md` §6 step 6). Beyond the paper: below 1 the ego cannot
    /// tell from one car that acts as a learned driver that every car of the
    /// episode will.
    #[arg(long)]
    pub learned_car_prob: Option<f64>,
    /// With a learned `--social` set: the probability that a learned car
    /// ignores the ego (the ego is left out of its observation, so it stops
    /// for the ego only by chance). Beyond the paper: the meta-policy's cars
    /// stop for an ego standing in their lane, an ego learns to count on it,
    /// and drivers held out of training (the A2C sets) run into it. Default
    /// 0: every learned car sees the ego.
    #[arg(long)]
    pub blind_car_prob: Option<f64>,
    /// With a meta-policy `--social` set (`meta`, `meta_wo_guides`,
    /// `meta_u-3_3`): draw each learned car's β uniformly from [LO, HI]
    /// (within the dial's [−3, 3]) in place of the set's own range, given
    /// as `LO,HI` (for example `--social-beta -3,0`). Beyond the paper: how β
    /// is drawn per car is the training mix's choice.
    #[arg(long, value_name = "LO,HI", allow_hyphen_values = true)]
    pub social_beta: Option<String>,
    /// With a meta-policy `--social` set: a curriculum over the dial. Each
    /// learned car's β is drawn from a range that moves linearly from
    /// `LO,HI` at the run's start to the training range (`--social-beta`,
    /// else the set's own) at fraction `--social-beta-ramp` of the run, and
    /// stays there; validation episodes use the training range. Beyond the
    /// paper (for example `--social-beta-from -3,3 --social-beta -3,0`: from
    /// the whole dial towards its adversarial end).
    #[arg(long, value_name = "LO,HI", allow_hyphen_values = true)]
    pub social_beta_from: Option<String>,
    /// With `--social-beta-from`: the fraction of the run, in (0, 1], over
    /// which its range moves to the training range.
    #[arg(long, default_value_t = 0.5)]
    pub social_beta_ramp: f64,
    /// Training seed.
    #[arg(long, default_value_t = 50)]
    pub seed: u64,
    /// Where the `--vae` and the `--social` set's checkpoints are read
    /// (default: `--checkpoints`). Lets the runs of several seeds keep their
    /// egos in directories of their own beside one set of shared inputs.
    #[arg(long)]
    pub inputs: Option<PathBuf>,
    /// Train on the empty road (a sanity check: the optimum is to drive at 3 m/s).
    #[arg(long)]
    pub clear_road: bool,
    /// Threads of the PPO update (each minibatch's sequences are split
    /// between them and their gradients summed; 1: single-threaded).
    /// candle's own intra-op threads are off (the binary sets
    /// `RAYON_NUM_THREADS=1` unless it is set).
    #[arg(long, default_value_t = crate::threads::default_threads())]
    pub update_threads: usize,
    /// Threads of the rollout (each collects its shards of the worlds).
    /// Results do not depend on it, only on `--rollout-shards`.
    #[arg(long, default_value_t = crate::threads::default_threads())]
    pub rollout_threads: usize,
    /// Shards the worlds are split into for the rollout, each with its own
    /// seeds and action sampler (1: the single-shard collector of earlier
    /// revisions, reproduced exactly; at most one per world).
    #[arg(long, default_value_t = DEFAULT_ROLLOUT_SHARDS)]
    pub rollout_shards: usize,
    /// Updates between checkpoints.
    #[arg(long, default_value_t = 25)]
    pub checkpoint_every: usize,
    /// Episodes of the final evaluation (0: skip).
    #[arg(long, default_value_t = 500)]
    pub eval_episodes: usize,
    /// Checkpoint selection on validation episodes.
    #[command(flatten)]
    pub select: SelectArgs,
    /// Start from scratch even if a resume state exists.
    #[arg(long)]
    pub fresh: bool,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl TrainEgoArgs {
    /// Where the VAE and the social drivers are read: `--inputs`, else `--checkpoints`.
    pub fn inputs_dir(&self) -> &Path {
        self.inputs.as_deref().unwrap_or(&self.checkpoints)
    }
}

/// What the validation episodes of `args` are, for the manifest.
pub(crate) fn validation_note(args: &TrainEgoArgs) -> String {
    if args.social == "idm" {
        format!("IDM traffic (con_prob {}), the training distribution", args.con_prob)
    } else {
        let per_car = match args.learned_car_prob {
            Some(p) if p < 1.0 => format!(" (each car of those learned with probability {p}, else IDM)"),
            _ => String::new(),
        };
        let blind = match args.blind_car_prob {
            Some(p) if p > 0.0 => format!(", each learned car ignoring the ego with probability {p}"),
            _ => String::new(),
        };
        let mut beta = match args.social_beta.as_deref().map(parse_beta_range) {
            Some(Ok((lo, hi))) => format!(" (β ~ U[{lo}, {hi}])"),
            _ => String::new(),
        };
        if let Some(Ok((lo, hi))) = args
            .social_beta_from
            .as_deref()
            .map(|r| parse_range("--social-beta-from", r))
        {
            beta.push_str(&format!(
                " (in training the range moved from U[{lo}, {hi}] to it over the first {} of the run)",
                args.social_beta_ramp
            ));
        }
        format!(
            "the training distribution: learned `{}` cars{beta} in a share {} of the episodes{per_car}{blind}, IDM cars (con_prob {}) in the rest",
            args.social, args.social_episode_prob, args.con_prob
        )
    }
}

/// `--social-beta`'s `LO,HI`, checked to lie within the dial's [−3, 3] with LO ≤ HI.
pub(crate) fn parse_beta_range(range: &str) -> anyhow::Result<(f64, f64)> {
    parse_range("--social-beta", range)
}

/// The `LO,HI` of option `flag`, checked to lie within the dial's [−3, 3] with LO ≤ HI.
pub(crate) fn parse_range(flag: &str, range: &str) -> anyhow::Result<(f64, f64)> {
    let parse = |v: &str| v.trim().parse::<f64>().ok();
    let Some((Some(lo), Some(hi))) = range.split_once(',').map(|(a, b)| (parse(a), parse(b))) else {
        anyhow::bail!("{flag} takes LO,HI (for example -3,0), got `{range}`");
    };
    let dial = -3.0..=3.0;
    anyhow::ensure!(
        dial.contains(&lo) && dial.contains(&hi) && lo <= hi,
        "{flag} must be LO ≤ HI within the dial's [-3, 3], got {lo},{hi}"
    );
    Ok((lo, hi))
}
