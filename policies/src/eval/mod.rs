//! Evaluation: seeded episodes of an ego against a social set
//! ([`episodes`], the egos by name in [`ego`]), and what is built on them:
//! the paper's cross-evaluation and its spread over seeds, the β dial, the
//! ceilings (clairvoyant and causal planners), the qualitative strip, and the
//! reports on the social drivers and the trait VAE. Each writes its own
//! reports.

pub mod benchmark;
pub mod ceiling;
pub mod cross_eval;
pub mod cross_eval_seeds;
pub mod dial;
pub mod ego;
pub mod ego_plan;
pub mod episode_run;
pub mod episodes;
pub mod qualitative;
pub mod social_report;
pub mod vae_report;
