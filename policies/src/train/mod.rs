//! Training: the loop every trainer shares (rollout storage, recurrent PPO,
//! Adam, resume state, seeds, checkpoint selection), then one folder per
//! trainer: the ego ([`ego`]), the social drivers ([`social`]) and the trait
//! VAE ([`vae`]).

pub mod adam;
pub mod adamw;
pub mod ppo;
pub mod ppo_args;
pub mod resume;
pub mod rollout;
pub mod seeds;
pub mod selection;
pub mod shards;
pub mod vars;

pub mod ego;
pub mod social;
pub mod vae;
