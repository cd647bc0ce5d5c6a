//! The per-vehicle trajectory recorder behind the trait-inference windows:
//! a ring buffer of the last [`HISTORY_LEN`] steps of every social slot.
//!
//! The world records into it after every step; `obs::history` turns it
//! into normalised 20-step windows for the VAE.

use super::slots::N_SLOTS;

/// Length of a history window (steps).
pub const HISTORY_LEN: usize = 20;

/// One recorded step of one vehicle, in its own driving direction.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct HistoryEntry {
    /// x · dir (m): progress along the lane.
    pub x_dir: f32,
    /// vx · dir (m/s): speed along the lane.
    pub v_dir: f32,
    /// Centre-to-centre distance to the vehicle in front (ego included), m;
    /// meaningless when `has_front` is false.
    pub front_dx: f32,
    /// Speed of the front vehicle minus ours, along our direction (m/s).
    pub front_dv: f32,
    /// Whether there was a front vehicle.
    pub has_front: bool,
}

/// Ring buffer over time × slots.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct History {
    entries: [[HistoryEntry; N_SLOTS]; HISTORY_LEN],
    /// Number of valid consecutive entries per slot, ending at the newest.
    len: [u8; N_SLOTS],
    /// Row that holds the newest entry.
    head: usize,
}

impl Default for History {
    fn default() -> Self {
        Self {
            entries: [[HistoryEntry::default(); N_SLOTS]; HISTORY_LEN],
            len: [0; N_SLOTS],
            head: HISTORY_LEN - 1,
        }
    }
}

impl History {
    /// Forgets everything (episode reset).
    pub fn clear(&mut self) {
        self.len = [0; N_SLOTS];
        self.head = HISTORY_LEN - 1;
    }

    /// Starts a new row for this step; slots not written in it are invalid.
    #[inline]
    pub fn advance(&mut self) {
        self.head = (self.head + 1) % HISTORY_LEN;
    }

    /// Writes slot `i`'s entry for the current row.
    #[inline]
    pub fn write(&mut self, i: usize, e: HistoryEntry) {
        self.entries[self.head][i] = e;
        self.len[i] = (self.len[i] + 1).min(HISTORY_LEN as u8);
    }

    /// Marks slot `i` as holding no history (its car left or a new one came).
    #[inline]
    pub fn forget(&mut self, i: usize) {
        self.len[i] = 0;
    }

    /// Number of valid steps of slot `i` (at most [`HISTORY_LEN`]).
    pub fn len(&self, i: usize) -> usize {
        self.len[i] as usize
    }

    /// Whether slot `i` has no history.
    pub fn is_empty(&self, i: usize) -> bool {
        self.len[i] == 0
    }

    /// The entry of slot `i` from `back` steps ago (0 = newest).
    #[inline]
    pub fn get(&self, i: usize, back: usize) -> HistoryEntry {
        let row = (self.head + HISTORY_LEN - back % HISTORY_LEN) % HISTORY_LEN;
        self.entries[row][i]
    }
}
