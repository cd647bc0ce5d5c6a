//! Many independent worlds stepped in one call ([`BatchEnv`]), with
//! auto-reset and observation writers that fill flat, network-ready
//! buffers (`[envs × row]`) in place.

pub mod batch;

pub use batch::{BatchEnv, EpisodeEnd};
