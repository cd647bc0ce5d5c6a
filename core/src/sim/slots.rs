//! The vehicle slots every per-vehicle array is indexed by: slot 0 is the
//! ego, slots 1..=6 hold lower-lane cars and 7..=12 upper-lane cars (the
//! original's vehicle IDs); and the check that a slot is a social one.
//!
//! Its own module so that the world and the history recorder, which both
//! size their arrays by it, share it without importing each other.

use crate::error::{Result, SimError};

/// Number of social vehicle slots.
pub const MAX_SOCIAL: usize = 12;
/// Number of vehicle slots, the ego's included.
pub const N_SLOTS: usize = MAX_SOCIAL + 1;
/// The ego's slot.
pub const EGO: usize = 0;
/// Slots per lane.
pub const SLOTS_PER_LANE: usize = MAX_SOCIAL / 2;

/// Refuses `slot` unless it is a social one: the error every per-slot
/// scripting call and observation writer gives for the ego's slot or one
/// past the last.
pub(crate) fn check_social_slot(slot: usize) -> Result<()> {
    if slot == EGO || slot >= N_SLOTS {
        Err(SimError::InvalidSlot {
            slot,
            reason: "is not a social slot (1..=12)",
        })
    } else {
        Ok(())
    }
}

// The message above names the slots: it must change with MAX_SOCIAL.
const _: () = assert!(MAX_SOCIAL == 12);
