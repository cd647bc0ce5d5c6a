//! `tjunction-policies`' command line, built in this crate so that the
//! end-to-end kill tests (`tests/kill_resume.rs`) can run a trainer as a
//! process of its own and SIGKILL it.

use anyhow::Result;
use tjunction_policies::cli::{parse_from, run};

fn main() -> Result<()> {
    tjunction_policies::threads::own_the_threads();
    // Negative numbers are values (`--con-prob -0.5` is refused by name).
    run(parse_from(std::env::args_os()).unwrap_or_else(|e| e.exit()))
}
