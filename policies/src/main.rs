//! `tjunction-policies`: trains and evaluates tjunction's drivers.
//!
//! `cargo run --release -p tjunction-policies -- SUBCOMMAND --help`

use anyhow::Result;
use tjunction_policies::cli::{parse_from, run};

fn main() -> Result<()> {
    // Before anything else: candle's intra-op threads off and the
    // allocator's thresholds up (see `threads`).
    tjunction_policies::threads::own_the_threads();
    // Negative numbers are values (`--con-prob -0.5` is refused by name).
    run(parse_from(std::env::args_os()).unwrap_or_else(|e| e.exit()))
}
