//! `tjunction-core`: a fast, deterministic multi-agent simulator of the
//! uncontrolled T-intersection of Lee et al. (ITSC 2023) and Liu et al.
//! (ICRA 2022), with the observations its learned drivers see.
//!
//! - [`sim`]: the world (geometry, ego path and controller, IDM drivers and
//!   traits, spawning, collisions, rewards) stepped as struct-of-arrays.
//! - [`obs`]: fixed-slot graph observations with masks for the ego and the
//!   social agents, and 20-step history windows for trait inference.
//! - [`env`]: many independent worlds stepped in one call, writing
//!   observations straight into flat network-ready buffers.
//! - [`rng`]: the seeded generator behind every random draw.
//! - [`determinism`]: the pinned trajectory hash every platform must reproduce.
//!
//! The crate is portable (it builds for `wasm32-unknown-unknown`): it uses
//! no threads, clocks or files, and transcendental functions come from
//! `libm`, so a seed gives the same episode bit for bit on every platform.

pub mod agents;
pub mod determinism;
pub mod env;
pub mod error;
pub mod nets;
pub mod obs;
pub mod rng;
pub mod sim;

pub use error::{Result, SimError};
