//! `run`: a `tjunction-policies` subcommand in this process (same flags,
//! same code, same checkpoints and manifests), with the GIL released, so a
//! node of a cluster needs the wheel and nothing else.

use crate::errors::value_err;
use pyo3::prelude::*;
use tjunction_policies::cli::{Ran, run_args};

/// Runs `tjunction-policies ARGV...` in this process and returns the help
/// or version text when the arguments asked for it (else `None`). A bad
/// argument or a failed run raises `ValueError` with the message the
/// binary prints.
#[pyfunction]
pub fn run(py: Python<'_>, argv: Vec<String>) -> PyResult<Option<String>> {
    match py.detach(move || run_args(argv)) {
        Ok(Ran::Done) => Ok(None),
        Ok(Ran::Info(text)) => Ok(Some(text)),
        Err(e) => Err(value_err(e)),
    }
}
