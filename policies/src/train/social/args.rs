//! The options of the social trainers: what every stage shares
//! ([`SocialCommon`]), each stage's own (`train-social-guides`,
//! `train-social-meta`, `train-social-a2c`) and `train-social`'s, which runs
//! them all.

use super::episodes::Credit;
use super::meta::{GUIDE_DISTANCE, W_REG};
use crate::checkpoint;
use crate::drivers::A2C_BETAS;
use crate::train::ppo_args::SocialPpoArgs;
use std::path::PathBuf;

/// Options shared by every social training stage.
#[derive(clap::Args, Debug, Clone)]
pub struct SocialCommon {
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory (training curves and evaluations).
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
    /// The ego checkpoint driving during training (greedy).
    #[arg(long, default_value = "ego_liu2022")]
    pub ego: String,
    /// Parallel environments (each gives up to 12 agent-samples per step).
    #[arg(long, default_value_t = 16)]
    pub envs: usize,
    /// Rollout length of the PPO stages (steps per environment per update;
    /// the A2C drivers take `--n-steps`).
    #[arg(long, default_value_t = 32)]
    pub steps: usize,
    /// Hidden units.
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// Training seed.
    #[arg(long, default_value_t = 60)]
    pub seed: u64,
    /// Updates between checkpoints.
    #[arg(long, default_value_t = 25)]
    pub checkpoint_every: usize,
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
    /// seeds, samplers and ego (1: the single-shard collector of earlier
    /// revisions; at most one per world).
    #[arg(long, default_value_t = crate::train::shards::DEFAULT_ROLLOUT_SHARDS)]
    pub rollout_shards: usize,
    /// Which cars the ego's reward reaches: `present`, the cars present at
    /// each step (`method.md` §2 read per step); `shared`, every car that
    /// shared the episode, until its end (a car that left first gets the
    /// rest of the episode's β·r⁰, discounted, on its last step). `shared`
    /// removes a cooperative car's reason to drive away from an ego about
    /// to fail, but every car then carries the noise of an outcome it
    /// rarely decides: guides trained with it for 5 M agent-samples let
    /// the baseline ego succeed at most 0.19 at any β, against 0.67 with
    /// `present` (the book, *Drivers → Learned social drivers*).
    /// `expected`: present, and a car that left first gets β·γ times the
    /// driving ego's own value of the next step (its critic's estimate of
    /// the rest), sharing's incentive without the noise of the outcome.
    #[arg(long, value_enum, default_value_t = Credit::Present)]
    pub ego_reward: Credit,
    /// Share of training episodes whose learned cars all get one β (drawn
    /// from the stage's β distribution, so each car's β keeps that
    /// distribution); in the others every car draws its own. The dial check
    /// drives every car at one β; among cars of mixed β an aggressive one
    /// usually decides the ego's outcome, whatever a cooperative one does.
    #[arg(long, default_value_t = 0.0)]
    pub shared_beta_prob: f64,
    /// `[K]`'s anti-stall term in the cars' own reward: −0.1 on every step a
    /// car is slower than 1 m/s with a gap of at least 18 m ahead (also
    /// when it waits for the ego, which is not its front car). `[K]`'s code
    /// has it; `method.md` keeps it off by default.
    #[arg(long)]
    pub anti_stall: bool,
    /// Start every stage from scratch even if a resume state exists (by
    /// default a stage goes on from its last checkpoint: a killed one where
    /// it stopped, a finished one to a larger `--samples`).
    #[arg(long)]
    pub fresh: bool,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Options of `train-social-guides`.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainGuidesArgs {
    /// Shared options.
    #[command(flatten)]
    pub common: SocialCommon,
    /// Checkpoint name to write.
    #[arg(long, default_value = "social_guides")]
    pub name: String,
    /// Agent-samples to train for.
    #[arg(long, default_value_t = 3_000_000)]
    pub samples: u64,
    /// Learning rate and PPO update options.
    #[command(flatten)]
    pub ppo: SocialPpoArgs,
}

/// Options of `train-social-meta`.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainMetaArgs {
    /// Shared options.
    #[command(flatten)]
    pub common: SocialCommon,
    /// Checkpoint name to write (`social_meta`; the ablation: `social_meta_wo_guides`).
    #[arg(long, default_value = "social_meta")]
    pub name: String,
    /// Agent-samples to train for.
    #[arg(long, default_value_t = 3_000_000)]
    pub samples: u64,
    /// Learning rate and PPO update options.
    #[command(flatten)]
    pub ppo: SocialPpoArgs,
    /// The guide checkpoint (needed when --w-reg > 0).
    #[arg(long, default_value = "social_guides")]
    pub guides: String,
    /// Weight of the KL regulariser (0: the ablation without guides).
    #[arg(long, default_value_t = W_REG)]
    pub w_reg: f64,
    /// Guide distance d.
    #[arg(long, default_value_t = GUIDE_DISTANCE)]
    pub guide_distance: f64,
    /// Lower end of the training β range.
    #[arg(long, default_value_t = -1.0, allow_hyphen_values = true)]
    pub beta_lo: f64,
    /// Upper end of the training β range.
    #[arg(long, default_value_t = 3.0)]
    pub beta_hi: f64,
}

/// Options of `train-social-a2c`.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainA2cArgs {
    /// Shared options.
    #[command(flatten)]
    pub common: SocialCommon,
    /// The integer preferences to train (one checkpoint `social_a2c_b{β}` each).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_values_t = A2C_BETAS.to_vec())]
    pub betas: Vec<i32>,
    /// Agent-samples per driver.
    #[arg(long, default_value_t = 2_000_000)]
    pub samples: u64,
    /// Learning rate (decays linearly to 0).
    #[arg(long, default_value_t = A2C_LR)]
    pub lr: f64,
    /// Entropy bonus.
    #[arg(long, default_value_t = A2C_ENTROPY)]
    pub entropy: f32,
    /// Steps per piece of the A2C batches (A2C's n), one gradient step per
    /// batch of `--envs`·12 pieces. A2C's usual 5 gives the driver a
    /// gradient step per ~1000 agent-samples; at PPO's 32 steps A2C took
    /// one per ~3600 and its drivers of 300 k agent-samples stayed the
    /// uniform policy they started as (entropy 1.089 of ln 3 = 1.099).
    #[arg(long, default_value_t = A2C_N_STEPS)]
    pub n_steps: usize,
    /// GAE λ of the advantages (over whole episodes; 1: Monte-Carlo returns
    /// minus the value, whose variance kept a 2 M-sample driver uniform).
    #[arg(long, default_value_t = A2C_LAMBDA)]
    pub lambda: f32,
}

impl TrainA2cArgs {
    /// The drivers of `betas`, `samples` agent-samples each, with the
    /// command-line defaults for the rest.
    pub fn new(common: SocialCommon, betas: Vec<i32>, samples: u64) -> Self {
        Self {
            common,
            betas,
            samples,
            lr: A2C_LR,
            entropy: A2C_ENTROPY,
            n_steps: A2C_N_STEPS,
            lambda: A2C_LAMBDA,
        }
    }
}

/// Default learning rate of the A2C drivers. At 7e-4 the drivers of β = 2
/// and 3 stayed near the uniform policy after 2 M agent-samples (entropy
/// 0.92, 0.99); at 3e-3 they reached 0.33 and 0.58, with the ego's
/// training success 0.24 and 0.33 instead of 0.20 and 0.23.
pub const A2C_LR: f64 = 3e-3;

/// Default steps per piece of the A2C batches.
pub const A2C_N_STEPS: usize = 5;
/// Default entropy bonus of the A2C drivers.
pub const A2C_ENTROPY: f32 = 0.01;
/// Default GAE λ of the A2C drivers.
pub const A2C_LAMBDA: f32 = 0.95;

/// Options of `train-social`: every stage, then the reports.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainSocialArgs {
    /// Shared options.
    #[command(flatten)]
    pub common: SocialCommon,
    /// Agent-samples of the guides.
    #[arg(long, default_value_t = 3_000_000)]
    pub guide_samples: u64,
    /// Agent-samples of the meta-policy and of its ablation (each).
    #[arg(long, default_value_t = 3_000_000)]
    pub meta_samples: u64,
    /// Agent-samples of each A2C driver.
    #[arg(long, default_value_t = 2_000_000)]
    pub a2c_samples: u64,
    /// Agent-samples per β of the KL and reward evaluations.
    #[arg(long, default_value_t = 100_000)]
    pub eval_samples: u64,
    /// Seeds of the meta-policy and of its ablation (each). With more than
    /// one, seed index i trains with `--seed` + 100·i into
    /// `CHECKPOINTS/social-seeds/s{i}` and the seed a validation dial
    /// prefers ships (see the `social::seeds` module).
    #[arg(long, default_value_t = 1)]
    pub meta_seeds: usize,
    /// Episodes per β of that validation dial.
    #[arg(long, default_value_t = 300)]
    pub select_episodes: usize,
    /// Skip stages whose checkpoint exists.
    #[arg(long)]
    pub skip_existing: bool,
}
