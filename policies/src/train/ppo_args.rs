//! The PPO options of `train-ego` ([`PpoArgs`]) and of `train-social-guides`
//! and `train-social-meta` ([`SocialPpoArgs`], the same options with the
//! social defaults), flattened into each command's arguments.

use crate::train::ppo::PpoConfig;

/// Default initial learning rate.
pub const DEFAULT_LR: f64 = 1e-3;
/// Default PPO epochs per update.
pub const DEFAULT_EPOCHS: usize = 5;
/// Default PPO minibatches per epoch.
pub const DEFAULT_MINIBATCHES: usize = 2;
/// Default entropy bonus.
pub const DEFAULT_ENTROPY: f32 = 0.01;
/// Default value clipping (\[L\]'s: the surrogate's clip range).
pub const DEFAULT_VALUE_CLIP: f32 = 0.2;

/// Learning rate and PPO update options.
#[derive(clap::Args, Debug, Clone)]
pub struct PpoArgs {
    /// Initial learning rate (decays linearly to 0). `[L]` used 1e-4 with
    /// 360-sample updates; our updates are 2048 samples, and 3e-4 moved the
    /// ego's policy too little (approximate KL ~0.001 per update, no progress
    /// in 300k samples), so the default is 1e-3.
    #[arg(long, default_value_t = DEFAULT_LR)]
    pub lr: f64,
    /// PPO epochs per update.
    #[arg(long, default_value_t = DEFAULT_EPOCHS)]
    pub epochs: usize,
    /// PPO minibatches per epoch.
    #[arg(long, default_value_t = DEFAULT_MINIBATCHES)]
    pub minibatches: usize,
    /// Entropy bonus.
    #[arg(long, default_value_t = DEFAULT_ENTROPY)]
    pub entropy: f32,
    /// Value clipping per update, in return units (0: unclipped; default:
    /// 0.2 for the ego, 0 for the social stages).
    #[arg(long)]
    pub value_clip: Option<f32>,
}

impl Default for PpoArgs {
    /// The command-line defaults.
    fn default() -> Self {
        Self {
            lr: DEFAULT_LR,
            epochs: DEFAULT_EPOCHS,
            minibatches: DEFAULT_MINIBATCHES,
            entropy: DEFAULT_ENTROPY,
            value_clip: None,
        }
    }
}

impl PpoArgs {
    /// The update's configuration, the rest at [`PpoConfig::default`];
    /// `value_clip` applies where the flag is not given.
    pub fn config(&self, update_threads: usize, value_clip: f32) -> PpoConfig {
        PpoConfig {
            epochs: self.epochs,
            minibatches: self.minibatches,
            entropy_coef: self.entropy,
            value_clip: self.value_clip.unwrap_or(value_clip),
            update_threads,
            ..PpoConfig::default()
        }
    }
}

/// Default value clipping of the social PPO stages: none, since a car's
/// return R^i + β·r⁰ spans ±12 and \[L\]'s 0.2 per update kept its value far
/// behind it.
pub const SOCIAL_VALUE_CLIP: f32 = 0.0;

/// The PPO options of the social stages (`train-social-guides`,
/// `train-social-meta`): those of [`PpoArgs`], unclipped values by default,
/// and an entropy schedule.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SocialPpoArgs {
    /// The options shared with `train-ego`.
    #[command(flatten)]
    pub base: PpoArgs,
    /// Entropy bonus at the end of the run, reached linearly from
    /// `--entropy` (default: the same as `--entropy`).
    #[arg(long)]
    pub entropy_final: Option<f32>,
}

impl SocialPpoArgs {
    /// The update's configuration, the rest at [`PpoConfig::default`].
    pub fn config(&self, update_threads: usize) -> PpoConfig {
        self.base.config(update_threads, SOCIAL_VALUE_CLIP)
    }

    /// The entropy bonus at the end of the run.
    pub fn entropy_final(&self) -> f32 {
        self.entropy_final.unwrap_or(self.base.entropy)
    }
}
