//! `tjunction-policies`: the native offline trainer and evaluator of
//! tjunction's drivers, and the library behind its binary.

pub mod checkpoint;
pub mod vae;
