//! Temporary runner of the VAE pipeline until the `tjunction-policies`
//! binary has its command-line interface: `collect`, `pretrain-vae` and
//! `vae-report`.

use clap::{Parser, Subcommand};
use tjunction_policies::eval::vae_report::{VaeReportArgs, vae_report};
use tjunction_policies::train::vae::{CollectArgs, PretrainVaeArgs, collect, pretrain_vae};

#[derive(Parser)]
#[command(about = "Collects VAE history windows and pretrains the trait-inference VAE")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Records labelled history windows of IDM cars while the ego waits.
    Collect(CollectArgs),
    /// Trains the VAE on them and saves the `vae` checkpoint and reports.
    PretrainVae(PretrainVaeArgs),
    /// Re-writes the separation report of a saved VAE checkpoint.
    VaeReport(VaeReportArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Collect(a) => collect(&a),
        Command::PretrainVae(a) => pretrain_vae(&a),
        Command::VaeReport(a) => vae_report(&a),
    }
}
