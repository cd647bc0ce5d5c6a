//! `tjunction-core`: a fast, deterministic multi-agent simulator of the
//! uncontrolled T-intersection of Lee et al. (ITSC 2023) and Liu et al.
//! (ICRA 2022), with the observations its learned drivers see.
//!
//! One episode of the default scenario: the ego waits three seconds at the
//! stop line, then asks for 3 m/s until the episode ends; the social cars
//! are IDM drivers, so the social actions are ignored.
//!
//! ```
//! use tjunction_core::obs::{EGO_OBS_DIM, ego::write_ego_obs};
//! use tjunction_core::sim::{EGO, MAX_SOCIAL, Outcome, ScenarioConfig, World};
//!
//! /// The outcome, length and ego return of the episode seeded `seed`.
//! fn episode(seed: u64) -> tjunction_core::Result<(Outcome, u32, f64)> {
//!     let mut world = World::new(ScenarioConfig::default(), seed)?;
//!     let mut obs = [0f32; EGO_OBS_DIM]; // what a learned ego would see
//!     let mut ego_return = 0.0;
//!     loop {
//!         write_ego_obs(&world, &mut obs)?;
//!         // Actions index the desired speeds 0, 0.5 and 3 m/s.
//!         let action = if world.step_count() < 30 { 0 } else { 2 };
//!         let out = world.step(action, &[0; MAX_SOCIAL])?;
//!         ego_return += out.reward[EGO];
//!         if out.episode_done {
//!             break;
//!         }
//!     }
//!     let outcome = world.last_step().outcome.expect("an ended episode has an outcome");
//!     Ok((outcome, world.step_count(), ego_return))
//! }
//!
//! let (outcome, steps, ego_return) = episode(7)?;
//! println!("{outcome:?} after {steps} steps (return {ego_return:+.2})");
//! assert!(steps <= 500, "the time limit is 500 steps");
//! // The same seed and actions give the same episode, on every platform.
//! assert_eq!(episode(7)?, (outcome, steps, ego_return));
//! # Ok::<(), tjunction_core::SimError>(())
//! ```
//!
//! - [`sim`]: the world (geometry, ego path and controller, IDM drivers and
//!   traits, spawning, collisions, rewards) stepped as struct-of-arrays.
//! - [`obs`]: fixed-slot graph observations with masks for the ego and the
//!   social agents, and 20-step history windows for trait inference.
//! - [`env`](mod@env): many independent worlds stepped in one call, writing
//!   observations straight into flat network-ready buffers.
//! - [`rng`]: the seeded generator behind every random draw.
//! - [`determinism`]: the pinned trajectory hash every platform must reproduce.
//!
//! The crate is portable (it builds for `wasm32-unknown-unknown`): it uses
//! no threads, clocks or files, and transcendental functions come from
//! `libm`, so a seed gives the same episode bit for bit on every platform.
//!
//! The book (`docs/`, `mdbook serve docs`) describes the scenario, every
//! observation coordinate, the rewards and the seeding rules in prose.

#![deny(rustdoc::broken_intra_doc_links)]

pub mod agents;
pub mod determinism;
pub mod env;
pub mod error;
pub mod frame;
pub mod nets;
pub mod obs;
pub mod rng;
pub mod sim;

pub use error::{Result, SimError};
