//! The `Policy` interface through which the trainer's evaluator, the app
//! and the browser drive agents, and its built-in implementations.
//!
//! A policy acts for one role (the ego, or the social cars with an external
//! driver) in a batch of worlds at once, so learned policies can run one
//! batched forward pass. Recurrent state is kept per environment (and per
//! slot), and reset when a world starts a new episode or a slot gets a new
//! car.

pub mod beliefs;
pub mod beta_filter;
pub mod builtin;
pub mod ego_plan;
pub mod label_tracker;
pub mod learned_ego;
pub mod learned_social;
pub mod loader;
pub mod plan;
pub(crate) mod plan_score;
pub mod planner;
pub mod policy_state;
pub mod shield;
pub mod trait_tracker;

use crate::sim::{N_ACTIONS, World};
use thiserror::Error;

pub use beta_filter::{BetaFilter, BetaFilterConfig};
pub use builtin::{ConstantPolicy, RandomPolicy};
pub use ego_plan::ego_plan;
pub use label_tracker::LabelTracker;
pub use learned_ego::{EgoModel, EgoModelConfig, LearnedEgo, Sampling};
pub use learned_social::{LearnedSocial, SocialModelConfig, SocialNet};
pub use loader::{load_policy, load_social_set};
pub use planner::{CausalPlanner, PlanLibrary, PlannerConfig};
pub use policy_state::{EgoState, PolicyState, SocialState};
pub use shield::{Shield, Shielded};
pub use trait_tracker::TraitTracker;

/// Which agents a policy drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Role {
    /// The ego (one action per world).
    Ego,
    /// Every social car with an external driver (12 actions per world,
    /// slot k + 1 at index k; entries of other slots are left at 0).
    Social,
}

impl Role {
    /// Actions per world for this role.
    pub fn actions_per_world(self) -> usize {
        match self {
            Role::Ego => 1,
            Role::Social => crate::sim::MAX_SOCIAL,
        }
    }
}

/// Why a policy could not act or be built.
#[derive(Debug, Error)]
pub enum AgentError {
    /// The output buffer has the wrong length.
    #[error("action buffer has length {got}, expected {expected}")]
    BadLength {
        /// Its length.
        got: usize,
        /// The length needed.
        expected: usize,
    },
    /// A checkpoint could not be loaded.
    #[error("cannot load checkpoint `{name}`: {reason}")]
    Load {
        /// Checkpoint name.
        name: String,
        /// What went wrong.
        reason: String,
    },
    /// An error in the network.
    #[error("network error: {0}")]
    Net(String),
    /// An error from the simulator.
    #[error(transparent)]
    Sim(#[from] crate::error::SimError),
    /// A saved state that does not fit the policy it is restored into.
    #[error("cannot restore the state of `{name}`: {reason}")]
    State {
        /// The policy's name.
        name: String,
        /// Why the state does not fit.
        reason: String,
    },
}

/// Something that chooses actions.
pub trait Policy: Send {
    /// A short human-readable name.
    fn name(&self) -> &str;

    /// The role this policy plays.
    fn role(&self) -> Role;

    /// Chooses actions for every agent of its role in each of `worlds`;
    /// `out` has `worlds.len() × role.actions_per_world()` entries.
    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError>;

    /// The action probabilities behind the last action of `slot` in world
    /// `env` (slot 0 for the ego), if the policy has them.
    fn probs(&self, _env: usize, _slot: usize) -> Option<[f32; N_ACTIONS]> {
        None
    }

    /// The value its critic gave the state it last acted in, in world `env`
    /// (the ego's expected return from there), if the policy has a critic.
    fn value(&self, _env: usize) -> Option<f32> {
        None
    }

    /// The latent traits this policy inferred for the social cars of world
    /// `env` (`[12 × 2]`, slot k + 1 at k), if it infers traits.
    fn latents(&self, _env: usize) -> Option<&[f32]> {
        None
    }

    /// What this policy believes of the car in `slot` of world `env`, if
    /// it infers the drivers and has watched that car.
    fn beliefs(&self, _env: usize, _slot: usize) -> Option<Belief> {
        None
    }

    /// A copy in the current state (recurrent states, action sampler) that
    /// acts exactly as this policy would from here on, if the policy can be
    /// copied: a planner that simulates the future on copies of the world
    /// needs copies of the drivers too.
    fn try_clone(&self) -> Option<Box<dyn Policy>> {
        None
    }

    /// Its state now ([`PolicyState`]), if it can be saved.
    fn state(&self) -> Option<PolicyState> {
        None
    }

    /// Puts back a state that [`Policy::state`] returned (of a policy of the
    /// same kind and sizes); an error, and the policy unchanged, otherwise.
    fn set_state(&mut self, _state: PolicyState) -> Result<(), AgentError> {
        Err(AgentError::State {
            name: self.name().to_string(),
            reason: "this policy keeps no state that can be saved".into(),
        })
    }
}

/// What an ego that infers the drivers believes of one car.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Belief {
    /// The posterior mean of its β, given that it is a meta-policy driver.
    pub mean: f64,
    /// The posterior standard deviation of that β.
    pub sd: f64,
    /// The posterior probability that it is an IDM driver instead.
    pub idm: f64,
    /// The posterior probability that it is a meta-policy driver that
    /// does not see the ego (0 where the ego has no such hypothesis).
    pub blind: f64,
}

/// Checks an action buffer's length for a role.
pub fn check_out(role: Role, worlds: usize, out: &[u8]) -> Result<(), AgentError> {
    let expected = worlds * role.actions_per_world();
    if out.len() == expected {
        Ok(())
    } else {
        Err(AgentError::BadLength {
            got: out.len(),
            expected,
        })
    }
}
