//! `tjunction-policies`: trains and evaluates tjunction's drivers.
//!
//! `cargo run --release -p tjunction-policies -- SUBCOMMAND --help`

use anyhow::Result;
use clap::Parser;
use tjunction_policies::cli::{Cli, run};

fn main() -> Result<()> {
    // Before anything else: candle's intra-op threads off and the
    // allocator's thresholds up (see `threads`).
    tjunction_policies::threads::own_the_threads();
    run(Cli::parse())
}
