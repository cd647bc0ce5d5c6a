//! What decides how a policy acts from here on besides its weights
//! ([`PolicyState`]): its recurrent states, trait trackers and action
//! samplers. A training run keeps it in its resume state, so that a run
//! killed and resumed acts exactly as one that was never stopped.

use super::label_tracker::LabelTracker;
use super::trait_tracker::TraitTracker;
use crate::rng::Rng;
use crate::sim::N_ACTIONS;

/// A policy's state besides its weights ([`super::Policy::state`]).
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
#[non_exhaustive]
pub enum PolicyState {
    /// A policy whose actions depend on the worlds alone.
    Stateless,
    /// A [`super::RandomPolicy`]'s generator.
    Random(Rng),
    /// A [`super::LearnedEgo`]'s state.
    LearnedEgo(EgoState),
    /// A [`super::LearnedSocial`]'s state.
    LearnedSocial(SocialState),
}

impl PolicyState {
    /// Which kind of policy it is the state of.
    pub fn kind(&self) -> &'static str {
        match self {
            PolicyState::Stateless => "a stateless policy",
            PolicyState::Random(_) => "a random policy",
            PolicyState::LearnedEgo(_) => "a learned ego",
            PolicyState::LearnedSocial(_) => "learned social drivers",
        }
    }

    /// Why it cannot be restored into a policy of another kind.
    pub(crate) fn wrong_kind(&self) -> String {
        format!("it is the state of {}", self.kind())
    }
}

/// A [`super::LearnedEgo`]'s state: its sampler's generator (none when it
/// acts greedily), trackers, recurrent states and last outputs.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct EgoState {
    pub(crate) sampler: Option<Rng>,
    pub(crate) tracker: TraitTracker,
    pub(crate) labels: LabelTracker,
    pub(crate) hidden: Vec<f32>,
    pub(crate) probs: Vec<[f32; N_ACTIONS]>,
    pub(crate) values: Vec<f32>,
    pub(crate) obs: Vec<f32>,
}

/// A [`super::LearnedSocial`]'s state: its samplers' generators, every
/// car's recurrent state and the buffers reused between calls.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct SocialState {
    pub(crate) sampler: Option<Rng>,
    pub(crate) per_world: Vec<Rng>,
    pub(crate) hidden: Vec<f32>,
    pub(crate) live: Vec<bool>,
    pub(crate) probs: Vec<[f32; N_ACTIONS]>,
    pub(crate) obs: Vec<f32>,
    pub(crate) betas: Vec<f32>,
    pub(crate) n: usize,
}
