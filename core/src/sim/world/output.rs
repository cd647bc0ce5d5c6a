//! What a step reports: per slot the rewards, events and done flags
//! ([`StepOutput`]), and how the episode ended ([`Outcome`]).

use crate::sim::slots::N_SLOTS;

/// How an episode ended (the original's precedence: timeout, then
/// collision, off-road, goal).
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// The ego reached its goal.
    Success,
    /// The ego hit another vehicle.
    Collision,
    /// The ego's centre left the road (evaluations count it as a collision).
    OffRoad,
    /// The time limit was reached.
    Timeout,
    /// The ego was locked at rest by its emergency brake beside a car at
    /// rest (only with [`ScenarioConfig::deadlock_steps`](crate::sim::ScenarioConfig::deadlock_steps) set).
    Deadlock,
}

impl Outcome {
    /// Collision or off-road, the "collision" column of every evaluation
    /// (and a deadlock, which only training switches on).
    pub fn is_failure(self) -> bool {
        matches!(self, Outcome::Collision | Outcome::OffRoad | Outcome::Deadlock)
    }
}

/// What happened to one agent in a step.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum AgentEvent {
    /// Nothing terminal.
    #[default]
    None,
    /// Reached its goal (the ego's region, or the end of a social car's window).
    Goal,
    /// Collided (for the ego, also leaving the road).
    Failed,
}

/// Everything a step produced, per slot. Rewards, events and done flags
/// refer to the agent that occupied the slot when the step began
/// (`active`); observations taken after the step see the new occupant when
/// `spawned` is set.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub struct StepOutput {
    /// Whether a vehicle occupied the slot when the step began.
    pub active: [bool; N_SLOTS],
    /// Base reward r^i (slot 0: the ego's r⁰).
    pub base_reward: [f64; N_SLOTS],
    /// Final reward: r⁰ for the ego, r^i + β_i·r⁰ for social agents.
    pub reward: [f64; N_SLOTS],
    /// Whether that agent's episode ended this step.
    pub done: [bool; N_SLOTS],
    /// What ended it.
    pub event: [AgentEvent; N_SLOTS],
    /// Whether a new vehicle entered the slot this step.
    pub spawned: [bool; N_SLOTS],
    /// Whether the episode ended (for every agent).
    pub episode_done: bool,
    /// How it ended, if it did.
    pub outcome: Option<Outcome>,
    /// Whether the ego's emergency brake fired.
    pub ego_braked: bool,
}

impl Default for StepOutput {
    fn default() -> Self {
        Self {
            active: [false; N_SLOTS],
            base_reward: [0.0; N_SLOTS],
            reward: [0.0; N_SLOTS],
            done: [false; N_SLOTS],
            event: [AgentEvent::None; N_SLOTS],
            spawned: [false; N_SLOTS],
            episode_done: false,
            outcome: None,
            ego_braked: false,
        }
    }
}
