//! The vehicle slots every per-vehicle array is indexed by: slot 0 is the
//! ego, slots 1..=6 hold lower-lane cars and 7..=12 upper-lane cars (the
//! original's vehicle IDs).
//!
//! Its own module so that the world and the history recorder, which both
//! size their arrays by it, share it without importing each other.

/// Number of social vehicle slots.
pub const MAX_SOCIAL: usize = 12;
/// Number of vehicle slots, the ego's included.
pub const N_SLOTS: usize = MAX_SOCIAL + 1;
/// The ego's slot.
pub const EGO: usize = 0;
/// Slots per lane.
pub const SLOTS_PER_LANE: usize = MAX_SOCIAL / 2;
