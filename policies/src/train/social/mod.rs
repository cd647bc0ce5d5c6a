//! Training of the learned social drivers: `train-social-guides` (PPO, one
//! head per β̄ ∈ B̄ on a shared GNN+GRU trunk), `train-social-meta` (PPO for
//! π(a | o, β), β ~ U[−1, 3], with the KL regulariser towards the frozen
//! guides; `--w-reg 0` is the ablation), `train-social-a2c` (synchronous
//! advantage actor-critic, one network per integer β) and `train-social`,
//! which runs every stage and the reports end to end.
//!
//! Samples are counted in agent-samples: one valid (car, step) pair. Each
//! stage writes its checkpoint atomically every few updates and at the end,
//! with a manifest recording the command, seed, samples, wall time and an
//! evaluation over the last training window, a CSV log and a PNG curve.
//!
//! Every stage trains on finished episodes ([`episodes`]): returns
//! and GAE run over the whole episode (no bootstrap where a rollout cuts
//! it), and with `--ego-reward shared` the ego's reward reaches every car
//! that shared it.
//!
//! A2C here is the one-update-per-batch special case of the PPO code: one
//! epoch over one minibatch makes the probability ratio exactly 1 for
//! samples of the current policy, so the clipped surrogate is the plain
//! policy gradient −A·∇log π and the clipped value loss the plain squared
//! error; its batches are `--n-steps`-step pieces of finished episodes, and
//! its advantages GAE(`--lambda`) over the whole episode, normalised per
//! batch.
//!
//! One file a part: the options ([`args`]), the stages ([`stages`]), one
//! stage's training loop ([`job`]), its resume state ([`resume`]), the
//! collector ([`collect`]), whole-episode returns ([`episodes`]), the
//! meta-policy's regulariser ([`meta`]) and its seeds ([`seeds`]).

pub mod args;
pub mod collect;
pub mod episodes;
pub mod job;
pub mod meta;
pub mod resume;
pub mod seeds;
pub mod stages;

pub use args::{
    A2C_ENTROPY, A2C_LAMBDA, A2C_LR, A2C_N_STEPS, SocialCommon, TrainA2cArgs, TrainGuidesArgs, TrainMetaArgs,
    TrainSocialArgs,
};
pub use job::StageSummary;
pub use resume::discard_unless_cut_off;
pub use stages::{train_a2c, train_guides, train_meta, train_social};
