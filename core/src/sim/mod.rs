//! The simulator: geometry, the ego's path and controller, IDM drivers with
//! their traits, spawning, collisions and rewards, stepped in [`World`].

pub mod config;
pub mod ego_controller;
pub mod ego_path;
pub mod geometry;
pub mod history;
pub mod idm;
pub mod slots;
pub mod traits;
pub mod world;

pub use config::{BetaDist, RewardConfig, ScenarioConfig, SocialMix};
pub use geometry::Lane;
pub use slots::{EGO, MAX_SOCIAL, N_SLOTS};
pub use traits::Trait;
pub use world::{
    ACTION_SPEEDS, AgentEvent, Believed, Contact, Driver, EgoPathState, N_ACTIONS, Outcome, StepOutput, World,
};
