//! `pipeline`: reproduces the project's checkpoints and reports from
//! nothing, stage by stage, skipping stages whose outputs exist (unless
//! `--force`). Stages so far: trait-window collection, VAE pretraining and
//! the baseline ego `ego_liu2022` (Liu et al. 2022) against IDM traffic.

use crate::checkpoint;
use crate::train_ego::{self, TrainEgoArgs};
use crate::vae::{self, CollectArgs, PretrainVaeArgs};
use anyhow::{Context, Result};
use clap::Parser;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `pipeline`.
#[derive(clap::Args, Debug, Clone)]
pub struct PipelineArgs {
    /// Redo stages whose outputs already exist.
    #[arg(long)]
    pub force: bool,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory.
    #[arg(long, default_value = "policies/reports")]
    pub reports: PathBuf,
    /// Where collected training data goes (ignored by git).
    #[arg(long, default_value = "data")]
    pub data: PathBuf,
    /// Scale every stage's amount of data and training by this factor
    /// (1 = the shipped checkpoints; CI uses a tiny value).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
}

#[derive(Parser)]
struct Wrap<T: clap::Args> {
    #[command(flatten)]
    inner: T,
}

/// The defaults of an argument struct, with extra flags.
fn defaults<T: clap::Args>(extra: &[String]) -> Result<T> {
    let argv = std::iter::once("pipeline".to_string()).chain(extra.iter().cloned());
    Ok(Wrap::<T>::try_parse_from(argv)
        .context("building stage arguments")?
        .inner)
}

/// Runs `pipeline`.
pub fn run(args: &PipelineArgs) -> Result<()> {
    anyhow::ensure!(args.scale > 0.0 && args.scale.is_finite(), "--scale must be positive");
    let start = Instant::now();
    let dirs = |a: &mut Vec<String>, ckpt_flag: &str| {
        a.extend([ckpt_flag.to_string(), args.checkpoints.display().to_string()]);
        a.extend(["--reports".into(), args.reports.display().to_string()]);
    };
    let scaled = |n: u64| ((n as f64 * args.scale).round() as u64).max(1);
    let stages = 3;
    let stage = |k: usize, name: &str| {
        eprintln!(
            "\n== stage {k}/{stages}: {name}  (elapsed {:.0} s)",
            start.elapsed().as_secs_f64()
        );
    };

    // The settings of the shipped checkpoints.
    let data = args.data.join("vae_windows.safetensors").display().to_string();
    let mut collect: CollectArgs = defaults(&["--windows", "500000", "--seed", "1", "--out", &data].map(String::from))?;
    collect.windows = scaled(collect.windows as u64) as usize;
    stage(1, "collect trait-inference windows");
    let vae_done = !args.force && checkpoint::exists(&args.checkpoints, "vae");
    if vae_done {
        eprintln!("skipped: checkpoint `vae` exists");
    } else if !args.force && collect.out.is_file() {
        eprintln!("skipped: {} exists", collect.out.display());
    } else {
        vae::collect(&collect)?;
    }

    stage(2, "pretrain the trait VAE");
    if !vae_done {
        let mut a: Vec<String> = [
            "--data",
            &collect.out.display().to_string(),
            "--epochs",
            "3",
            "--max-train",
            "128000",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(["--eval-windows", "5000", "--seed", "0"].map(String::from));
        dirs(&mut a, "--out-dir");
        let mut pre: PretrainVaeArgs = defaults(&a)?;
        pre.epochs = pre.epochs.max(1);
        if args.scale < 1.0 {
            pre.epochs = 1;
            pre.max_train = pre.max_train.map(|m| scaled(m as u64) as usize);
            pre.eval_windows = pre.eval_windows.min(2_000);
        }
        vae::pretrain_vae(&pre)?;
    } else {
        eprintln!("skipped: checkpoint `vae` exists");
    }

    stage(3, "train the baseline ego ego_liu2022 against IDM traffic");
    if args.force || !checkpoint::exists(&args.checkpoints, "ego_liu2022") {
        let mut a: Vec<String> = ["--fresh", "--samples", "4000000", "--lr", "1e-3", "--seed", "50"]
            .map(String::from)
            .to_vec();
        dirs(&mut a, "--checkpoints");
        let mut ego: TrainEgoArgs = defaults(&a)?;
        ego.samples = scaled(ego.samples);
        if args.scale < 1.0 {
            ego.eval_episodes = ego.eval_episodes.min(20);
            ego.envs = ego.envs.min(8);
            ego.steps = ego.steps.min(16);
            ego.checkpoint_every = 1;
        }
        train_ego::train_ego(&ego)?;
    } else {
        eprintln!("skipped: checkpoint `ego_liu2022` exists");
    }
    eprintln!("\npipeline done in {:.0} s", start.elapsed().as_secs_f64());
    Ok(())
}
