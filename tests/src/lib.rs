//! End-to-end tests that span tjunction's crates live in `tests/`; this
//! library is empty on purpose.
