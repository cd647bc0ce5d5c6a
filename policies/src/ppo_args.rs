//! The PPO options of `train-ego` ([`PpoArgs`]) and of `train-social-guides`
//! and `train-social-meta` ([`SocialPpoArgs`], the same options with the
//! social defaults), flattened into each command's arguments.

use crate::ppo::PpoConfig;

/// Default initial learning rate.
pub const DEFAULT_LR: f64 = 1e-3;
/// Default PPO epochs per update.
pub const DEFAULT_EPOCHS: usize = 5;
/// Default PPO minibatches per epoch.
pub const DEFAULT_MINIBATCHES: usize = 2;
/// Default entropy bonus.
pub const DEFAULT_ENTROPY: f32 = 0.01;
/// Default value clipping ([L]'s: the surrogate's clip range).
pub const DEFAULT_VALUE_CLIP: f32 = 0.2;

/// Learning rate and PPO update options.
#[derive(clap::Args, Debug, Clone)]
pub struct PpoArgs {
    /// Initial learning rate (decays linearly to 0). [L] used 1e-4 with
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
    /// Value clipping per update, in return units (0: unclipped).
    #[arg(long, default_value_t = DEFAULT_VALUE_CLIP)]
    pub value_clip: f32,
}

impl Default for PpoArgs {
    /// The command-line defaults.
    fn default() -> Self {
        Self {
            lr: DEFAULT_LR,
            epochs: DEFAULT_EPOCHS,
            minibatches: DEFAULT_MINIBATCHES,
            entropy: DEFAULT_ENTROPY,
            value_clip: DEFAULT_VALUE_CLIP,
        }
    }
}

impl PpoArgs {
    /// The update's configuration, the rest at [`PpoConfig::default`].
    pub fn config(&self, update_threads: usize) -> PpoConfig {
        PpoConfig {
            epochs: self.epochs,
            minibatches: self.minibatches,
            entropy_coef: self.entropy,
            value_clip: self.value_clip,
            update_threads,
            ..PpoConfig::default()
        }
    }
}

/// Default entropy bonus of the social PPO stages.
pub const SOCIAL_ENTROPY: f32 = 0.01;
/// Default value clipping of the social PPO stages: none, since a car's
/// return R^i + β·r⁰ spans ±12 and [L]'s 0.2 per update kept its value far
/// behind it.
pub const SOCIAL_VALUE_CLIP: f32 = 0.0;

/// The PPO options of the social stages (`train-social-guides`,
/// `train-social-meta`): those of [`PpoArgs`] with the social defaults.
#[derive(clap::Args, Debug, Clone)]
pub struct SocialPpoArgs {
    /// Initial learning rate (decays linearly to 0).
    #[arg(long, default_value_t = DEFAULT_LR)]
    pub lr: f64,
    /// PPO epochs per update.
    #[arg(long, default_value_t = DEFAULT_EPOCHS)]
    pub epochs: usize,
    /// PPO minibatches per epoch.
    #[arg(long, default_value_t = DEFAULT_MINIBATCHES)]
    pub minibatches: usize,
    /// Entropy bonus (at the start of the run).
    #[arg(long, default_value_t = SOCIAL_ENTROPY)]
    pub entropy: f32,
    /// Entropy bonus at the end of the run, reached linearly (default: the
    /// same as `--entropy`).
    #[arg(long)]
    pub entropy_final: Option<f32>,
    /// Value clipping per update, in return units (0: unclipped).
    #[arg(long, default_value_t = SOCIAL_VALUE_CLIP)]
    pub value_clip: f32,
}

impl Default for SocialPpoArgs {
    /// The command-line defaults.
    fn default() -> Self {
        Self {
            lr: DEFAULT_LR,
            epochs: DEFAULT_EPOCHS,
            minibatches: DEFAULT_MINIBATCHES,
            entropy: SOCIAL_ENTROPY,
            entropy_final: None,
            value_clip: SOCIAL_VALUE_CLIP,
        }
    }
}

impl SocialPpoArgs {
    /// The update's configuration, the rest at [`PpoConfig::default`].
    pub fn config(&self, update_threads: usize) -> PpoConfig {
        PpoArgs {
            lr: self.lr,
            epochs: self.epochs,
            minibatches: self.minibatches,
            entropy: self.entropy,
            value_clip: self.value_clip,
        }
        .config(update_threads)
    }
}
