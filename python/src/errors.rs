//! How Rust errors reach Python: as exceptions carrying the whole Rust
//! message (its context chain included), never as a panic.
//!
//! Bad input (a β out of range, an unknown social set, a bad config, a
//! missing or corrupt checkpoint, a buffer of the wrong shape) is a
//! `ValueError`; a network that produced non-finite numbers is a
//! `RuntimeError`.

use pyo3::PyErr;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use tjunction_core::agents::AgentError;

/// A `ValueError` with `e`'s message and its causes (`a: b: c`).
pub fn value_err(e: impl Into<anyhow::Error>) -> PyErr {
    PyValueError::new_err(format!("{:#}", e.into()))
}

/// An error from a policy: a network failure is a `RuntimeError`, the rest
/// (a bad checkpoint, a bad buffer) a `ValueError`.
pub fn agent_err(e: AgentError) -> PyErr {
    match e {
        AgentError::Net(m) => PyRuntimeError::new_err(format!("network error: {m}")),
        other => value_err(other),
    }
}

/// A `ValueError` with a message.
pub fn bad(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}
