//! `train-ego`: PPO for the ego driver (`method.md` §6 step 1 and, with a
//! social mix, steps 6–7), with the frozen trait VAE feeding latent traits
//! per social car, or (`--traits labels`, step 7, the Ma et al. 2020
//! baseline) binary trait labels with a supervised classifier trained
//! beside it ([`ma2020`]). Checkpoints are written atomically every few
//! updates with the optimiser state, so a killed run resumes where it
//! stopped.
//!
//! One file a part: the options ([`args`]), the model and optimisers
//! ([`trainer`]), the rollout collector ([`collect`]), the loop
//! ([`run`]), the curriculum over the dial ([`curriculum`]), its resume state ([`resume`]), validation and evaluation
//! ([`validation`]) and the checkpoint's manifest ([`manifest`]).

pub mod args;
pub mod collect;
pub mod curriculum;
pub mod ma2020;
pub mod manifest;
pub mod resume;
pub mod run;
pub mod trainer;
pub mod validation;

pub use args::{EgoReward, TrainEgoArgs, TraitSource};
pub use collect::EgoCollector;
pub use resume::cut_off;
pub use run::train_ego;
pub use trainer::{EgoTrainer, load_vae};
pub use validation::validation_set;
