//! `tjunction-policies`: the native offline trainer and evaluator of
//! tjunction's drivers, and the library behind its binary.

pub mod adam;
pub mod bench;
pub mod causal;
pub mod checkpoint;
pub mod cli;
pub mod cli_eval;
pub mod cross_eval;
pub mod cross_eval_seeds;
pub mod dial;
pub mod eval;
pub mod gemm_ceiling;
pub mod ma2020;
pub mod oracle;
pub mod pipeline;
pub mod plot;
pub mod ppo;
pub mod ppo_args;
pub mod progress;
pub mod qualitative;
pub mod resume;
pub mod rollout;
pub mod seeds;
pub mod selection;
pub mod social;
pub mod threads;
pub mod train_ego;
pub mod vae;
