//! Shapes and offsets of the flat observation rows, and the normalisers.
//!
//! An ego row is `[self (4) | nodes (12 × 4) | mask (12)]`; a social row is
//! `[self (4) | nodes (13 × 6) | mask (13)]`; a history row is
//! `[steps (20 × 4) | mask (20)]`. Networks slice rows with these constants.

use crate::sim::history::HISTORY_LEN;
use crate::sim::{MAX_SOCIAL, N_SLOTS};

/// Positions are divided by this (m).
pub const POS_SCALE: f32 = 20.0;
/// Velocities are divided by this (m/s).
pub const VEL_SCALE: f32 = 3.0;

/// Ego self features: x, y, vx, vy (absolute, normalised).
pub const EGO_SELF_DIM: usize = 4;
/// Per social slot in the ego row: relative x, y; vx, vy.
pub const EGO_NODE_DIM: usize = 4;
/// Number of neighbour slots in an ego row.
pub const EGO_NODES: usize = MAX_SOCIAL;
/// Offset of the nodes in an ego row.
pub const EGO_NODES_OFFSET: usize = EGO_SELF_DIM;
/// Offset of the mask in an ego row.
pub const EGO_MASK_OFFSET: usize = EGO_NODES_OFFSET + EGO_NODES * EGO_NODE_DIM;
/// Length of an ego row.
pub const EGO_OBS_DIM: usize = EGO_MASK_OFFSET + EGO_NODES;

/// Social self features: x·dir, vx·dir, own β, upper-lane flag.
pub const SOCIAL_SELF_DIM: usize = 4;
/// Per slot in a social row (observer frame): relative x, y; vx, vy; β; is-ego.
pub const SOCIAL_NODE_DIM: usize = 6;
/// Number of neighbour slots in a social row (every vehicle slot; the
/// observer's own slot is masked out).
pub const SOCIAL_NODES: usize = N_SLOTS;
/// Offset of the nodes in a social row.
pub const SOCIAL_NODES_OFFSET: usize = SOCIAL_SELF_DIM;
/// Offset of the mask in a social row.
pub const SOCIAL_MASK_OFFSET: usize = SOCIAL_NODES_OFFSET + SOCIAL_NODES * SOCIAL_NODE_DIM;
/// Length of a social row.
pub const SOCIAL_OBS_DIM: usize = SOCIAL_MASK_OFFSET + SOCIAL_NODES;

/// Features per history step: odometry, front distance, front relative speed, speed.
pub const HIST_FEAT_DIM: usize = 4;
/// Steps per history window.
pub const HIST_STEPS: usize = HISTORY_LEN;
/// Offset of the mask in a history row.
pub const HIST_MASK_OFFSET: usize = HIST_STEPS * HIST_FEAT_DIM;
/// Length of a history row.
pub const HIST_OBS_DIM: usize = HIST_MASK_OFFSET + HIST_STEPS;
/// The front distance written when there is no vehicle in front (m), the
/// same for both traits (fixing the original's trait leak, which wrote
/// 16 m for conservative and 11 m for aggressive cars).
pub const NO_FRONT_DISTANCE: f32 = 20.0;
