//! Errors of the simulator: bad configuration and bad input to a step.

use thiserror::Error;

/// Everything that can go wrong when building or driving a world.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// A configuration value is out of its valid range.
    #[error("invalid scenario config: {field} = {value}: {reason}")]
    InvalidConfig {
        /// The config field, as a dotted path.
        field: &'static str,
        /// The offending value, formatted.
        value: String,
        /// What the valid range is.
        reason: &'static str,
    },
    /// An action index outside the discrete action space.
    #[error("invalid action {action} for {agent}: the action space has {n} actions (0..{n})")]
    InvalidAction {
        /// Which agent the action was for.
        agent: String,
        /// The index given.
        action: u8,
        /// Number of actions.
        n: usize,
    },
    /// A preference β that is not a finite number, or out of the allowed range.
    #[error("invalid preference beta = {0}: it must be finite and within [-10, 10]")]
    InvalidBeta(f64),
    /// A slot index that is not a social vehicle slot, or holds no vehicle.
    #[error("slot {slot} {reason}")]
    InvalidSlot {
        /// The slot index given.
        slot: usize,
        /// Why it cannot be used.
        reason: &'static str,
    },
    /// A buffer passed in has the wrong length.
    #[error("buffer `{name}` has length {got}, expected {expected}")]
    BadLength {
        /// The buffer's name.
        name: &'static str,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
    },
}

/// Result alias of the simulator.
pub type Result<T> = std::result::Result<T, SimError>;
