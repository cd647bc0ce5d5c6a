//! `tjunction-policies`: trains and evaluates tjunction's drivers.
//!
//! `cargo run --release -p tjunction-policies -- SUBCOMMAND --help`

use anyhow::Result;
use clap::{Parser, Subcommand};
use tjunction_policies::{bench, cli_eval, cross_eval, dial, pipeline, qualitative, social, train_ego, vae};

#[derive(Parser, Debug)]
#[command(
    name = "tjunction-policies",
    about = "Train and evaluate tjunction's drivers",
    version
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Record labelled history windows of IDM cars for the trait VAE.
    Collect(vae::CollectArgs),
    /// Pretrain the trait VAE on collected windows.
    PretrainVae(vae::PretrainVaeArgs),
    /// Measure how well a VAE checkpoint's latent separates the traits.
    VaeReport(vae::VaeReportArgs),
    /// Train an ego driver with PPO.
    TrainEgo(train_ego::TrainEgoArgs),
    /// Evaluate an ego driver over seeded episodes.
    Eval(cli_eval::EvalArgs),
    /// Every ego method against every social set (the paper's Fig. 7).
    CrossEval(cross_eval::CrossEvalArgs),
    /// Turn the β dial: an ego among cars all at one β, for every β.
    Dial(dial::DialArgs),
    /// One seeded episode per ego as a strip of frames (the paper's Fig. 8).
    Qualitative(qualitative::QualitativeArgs),
    /// Measure the trainer's throughput.
    BenchTrain(bench::BenchTrainArgs),
    /// Reproduce every checkpoint and report, skipping finished stages.
    Pipeline(pipeline::PipelineArgs),
    /// Train the guiding social policies (one head per β̄ in {-1,0,1,2,3}).
    TrainSocialGuides(social::train::TrainGuidesArgs),
    /// Train the social meta-policy (--w-reg 0: the ablation without guides).
    TrainSocialMeta(social::train::TrainMetaArgs),
    /// Train A2C social drivers, one per integer β.
    TrainSocialA2c(social::train::TrainA2cArgs),
    /// Train every social driver and write the social reports, end to end.
    TrainSocial(social::train::TrainSocialArgs),
    /// Validate the social meta-policy: KL, reward and desired speed vs β.
    SocialReport(social::reports::SocialReportArgs),
}

fn main() -> Result<()> {
    // Before anything else: candle's intra-op threads off and the
    // allocator's thresholds up (see `threads`).
    tjunction_policies::threads::own_the_threads();
    match Cli::parse().command {
        Command::Collect(a) => vae::collect(&a),
        Command::PretrainVae(a) => vae::pretrain_vae(&a),
        Command::VaeReport(a) => vae::vae_report(&a),
        Command::Pipeline(a) => pipeline::run(&a),
        Command::TrainEgo(a) => train_ego::train_ego(&a),
        Command::Eval(a) => cli_eval::run(&a),
        Command::CrossEval(a) => cross_eval::run(&a),
        Command::Dial(a) => dial::run(&a),
        Command::Qualitative(a) => qualitative::run(&a),
        Command::BenchTrain(a) => bench::bench_train(&a),
        Command::TrainSocialGuides(a) => social::train::train_guides(&a).map(|_| ()),
        Command::TrainSocialMeta(a) => social::train::train_meta(&a).map(|_| ()),
        Command::TrainSocialA2c(a) => social::train::train_a2c(&a).map(|_| ()),
        Command::TrainSocial(a) => social::train::train_social(&a),
        Command::SocialReport(a) => social::reports::social_report(&a),
    }
}
