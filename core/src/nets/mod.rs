//! Neural networks in candle: the models of `method.md` §4–5, built from a
//! `VarBuilder`, and checkpoint loading from bytes with checks.

pub mod checkpoint;
pub mod manifest;
pub mod vae;
