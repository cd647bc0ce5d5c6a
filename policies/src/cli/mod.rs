//! The command line of `tjunction-policies`: its subcommands and their
//! dispatch, in the library so the binary and other front ends (the Python
//! package's `tjunction.run`) run the same code with the same flags.

pub mod pipeline;

use crate::bench;
use crate::eval::{
    benchmark, ceiling as oracle, cross_eval, cross_eval_seeds, dial, ego as cli_eval, ego_plan, qualitative,
    social_report, vae_report,
};
use crate::train::{ego as train_ego, social, vae};
use anyhow::Result;
use clap::{Parser, Subcommand};

/// The command line of `tjunction-policies`.
#[derive(Parser, Debug)]
#[command(
    name = "tjunction-policies",
    about = "Train and evaluate tjunction's drivers",
    version
)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Record labelled history windows of IDM cars for the trait VAE.
    Collect(vae::CollectArgs),
    /// Pretrain the trait VAE on collected windows.
    PretrainVae(vae::PretrainVaeArgs),
    /// Measure how well a VAE checkpoint's latent separates the traits.
    VaeReport(vae_report::VaeReportArgs),
    /// Train an ego driver with PPO.
    TrainEgo(train_ego::TrainEgoArgs),
    /// Evaluate an ego driver over seeded episodes.
    Eval(cli_eval::EvalArgs),
    /// One ego (any checkpoint) through the paper's evaluation, as rows of `cross_eval.csv`.
    Benchmark(benchmark::BenchmarkArgs),
    /// Every ego method against every social set (the paper's Fig. 7).
    CrossEval(cross_eval::CrossEvalArgs),
    /// Merge per-seed cross-evaluations: mean and spread over seeds per cell.
    CrossEvalSeeds(cross_eval_seeds::CrossEvalSeedsArgs),
    /// The ceiling of every social set: a clairvoyant ego that plans on
    /// copies of the world and of the social drivers.
    Oracle(oracle::OracleArgs),
    /// The ego that reads each car's β from its driving and plans on it
    /// (`ego_plan`), against every social set.
    EgoPlan(ego_plan::EgoPlanArgs),
    /// Turn the β dial: an ego among cars all at one β, for every β.
    Dial(dial::DialArgs),
    /// One seeded episode per ego as a strip of frames (the paper's Fig. 8).
    Qualitative(qualitative::QualitativeArgs),
    /// Measure the trainer's throughput.
    BenchTrain(bench::BenchTrainArgs),
    /// Reproduce every checkpoint and report, skipping finished stages.
    Pipeline(pipeline::PipelineArgs),
    /// Train the guiding social policies (one head per β̄ in {-1,0,1,2,3}).
    TrainSocialGuides(social::TrainGuidesArgs),
    /// Train the social meta-policy (--w-reg 0: the ablation without guides).
    TrainSocialMeta(social::TrainMetaArgs),
    /// Train A2C social drivers, one per integer β.
    TrainSocialA2c(social::TrainA2cArgs),
    /// Train every social driver and write the social reports, end to end.
    TrainSocial(social::TrainSocialArgs),
    /// Validate the social meta-policy: KL, reward and desired speed vs β.
    SocialReport(social_report::SocialReportArgs),
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Collect(a) => vae::collect(&a),
        Command::PretrainVae(a) => vae::pretrain_vae(&a),
        Command::VaeReport(a) => vae_report::vae_report(&a),
        Command::Pipeline(a) => pipeline::run(&a),
        Command::TrainEgo(a) => train_ego::train_ego(&a),
        Command::Eval(a) => cli_eval::run(&a),
        Command::Benchmark(a) => benchmark::run(&a),
        Command::CrossEval(a) => cross_eval::run(&a),
        Command::CrossEvalSeeds(a) => cross_eval_seeds::run(&a),
        Command::Oracle(a) => oracle::run(&a),
        Command::EgoPlan(a) => ego_plan::run(&a),
        Command::Dial(a) => dial::run(&a),
        Command::Qualitative(a) => qualitative::run(&a),
        Command::BenchTrain(a) => bench::bench_train(&a),
        Command::TrainSocialGuides(a) => social::train_guides(&a).map(|_| ()),
        Command::TrainSocialMeta(a) => social::train_meta(&a).map(|_| ()),
        Command::TrainSocialA2c(a) => social::train_a2c(&a).map(|_| ()),
        Command::TrainSocial(a) => social::train_social(&a),
        Command::SocialReport(a) => social_report::social_report(&a),
    }
}

/// What [`run_args`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Ran {
    /// The subcommand ran to completion.
    Done,
    /// The arguments asked for help or the version: the text to show.
    Info(String),
}

/// The command line of [`Cli`], where every option that takes a value also
/// takes a negative number: `--con-prob -0.5` reaches the option's own
/// check, which names it, instead of passing for an unknown flag `-0`.
pub fn command() -> clap::Command {
    fn negatives(cmd: clap::Command) -> clap::Command {
        cmd.mut_args(|a| {
            if a.get_action().takes_values() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        })
        .mut_subcommands(negatives)
    }
    negatives(<Cli as clap::CommandFactory>::command())
}

/// Parses `args` (the program name first) with [`command`].
pub fn parse_from<I, T>(args: I) -> Result<Cli, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let mut matches = command().try_get_matches_from(args)?;
    <Cli as clap::FromArgMatches>::from_arg_matches_mut(&mut matches)
}

/// Parses `argv` (without the program name) as `tjunction-policies` does
/// and runs it; a bad argument is an error with clap's message.
pub fn run_args<I, T>(argv: I) -> Result<Ran>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let args: Vec<std::ffi::OsString> = std::iter::once(std::ffi::OsString::from("tjunction-policies"))
        .chain(argv.into_iter().map(Into::into))
        .collect();
    let command = args
        .iter()
        .map(|a| a.to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join(" ");
    match parse_from(&args) {
        Ok(cli) => crate::checkpoint::with_command_line(command, || run(cli)).map(|()| Ran::Done),
        Err(e) => match e.kind() {
            clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion => {
                Ok(Ran::Info(e.render().to_string()))
            }
            _ => Err(anyhow::anyhow!("{}", e.render())),
        },
    }
}
