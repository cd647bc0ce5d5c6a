//! Observations: pure functions of a [`World`](crate::sim::World) that write
//! fixed-slot graphs with presence masks into flat `f32` rows, so a batch of
//! agents is one contiguous tensor (`method.md` §3, `scenario.md` §8).
//!
//! - [`ego`]: what the ego sees (physical states only, never β).
//! - [`social`]: what a social agent sees (physical states and every β), in
//!   its own driving frame.
//! - [`history`]: 20-step windows per social car for trait inference.

pub mod ego;
pub mod history;
pub mod layout;
pub mod social;

pub use layout::*;
