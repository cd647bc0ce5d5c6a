//! The simulator: geometry, the ego's path and controller, IDM drivers with
//! their traits, spawning, collisions and rewards, stepped in [`World`].

pub mod config;
pub mod ego_controller;
pub mod ego_path;
pub mod geometry;
pub mod history;
pub mod idm;
pub mod traits;
pub mod world;

pub use config::{BetaDist, RewardConfig, ScenarioConfig, SocialMix};
pub use geometry::Lane;
pub use traits::Trait;
pub use world::{
    ACTION_SPEEDS, AgentEvent, Contact, Driver, EGO, EgoPathState, MAX_SOCIAL, N_ACTIONS, N_SLOTS, Outcome, StepOutput,
    World,
};
