//! `benchmark`: one ego, a shipped name or any checkpoint, through the
//! paper's evaluation: the cross-evaluation's episodes of every set, its
//! out-of-distribution marks (from the checkpoint's manifest), rows in the
//! schema of `cross_eval.csv`. The Python package's `tjunction.benchmark`
//! runs the same episodes for any driver (`EpisodeRun`), so both give a
//! shipped ego's cells of `cross_eval.csv` to the last digit.

use crate::checkpoint::{self, write_atomic};
use crate::eval::cross_eval::{Cell, csv, markdown, run_cell, trained_sets};
use crate::eval::ego::ego_policy;
use crate::eval::episodes::EpisodeSet;
use anyhow::{Context, Result};
use std::path::PathBuf;

/// Options of `benchmark`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchmarkArgs {
    /// The ego: a checkpoint name (in `--checkpoints`), or `ego_plan`.
    #[arg(long)]
    pub ego: String,
    /// Social sets (idm and the learned sets).
    #[arg(long, value_delimiter = ',', default_value = crate::drivers::ALL_SETS_ARG)]
    pub socials: Vec<String>,
    /// The episodes of every set (the cross-evaluation's by default).
    #[command(flatten)]
    pub set: EpisodeSet,
    /// Sets evaluated at once (threads).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Checkpoint directory (the ego and the social drivers).
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Where to write the rows (CSV, the schema of `cross_eval.csv`); none: printed only.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The row name of ego `ego` (a shipped ego's short name, as `cross_eval.csv` has it).
fn short(ego: &str) -> &str {
    ego.strip_prefix("ego_").unwrap_or(ego)
}

/// The sets ego `ego` trained among (IDM alone for a driver without a manifest note).
fn trained(args: &BenchmarkArgs) -> Result<Vec<String>> {
    if args.ego == tjunction_core::agents::ego_plan::NAME {
        return Ok(crate::eval::ego_plan::IN_MODEL.iter().map(|s| s.to_string()).collect());
    }
    let m = checkpoint::read_manifest(&args.checkpoints, &args.ego)
        .with_context(|| format!("the ego `{}` in {}", args.ego, args.checkpoints.display()))?;
    Ok(trained_sets(&m))
}

/// Runs `benchmark`.
pub fn run(args: &BenchmarkArgs) -> Result<()> {
    anyhow::ensure!(args.set.episodes > 0, "--episodes must be at least 1");
    anyhow::ensure!(args.jobs > 0, "--jobs must be at least 1");
    anyhow::ensure!(!args.socials.is_empty(), "nothing to evaluate");
    let sets = trained(args)?;
    // The ego loads before any episode runs, so a bad name fails at once.
    ego_policy(&args.ego, &args.checkpoints, args.set.seed)?;
    let cells = crate::threads::par_map(
        &args.socials,
        args.jobs,
        |social| {
            let mut ego = ego_policy(&args.ego, &args.checkpoints, args.set.seed)?;
            let label = short(&args.ego).to_string();
            run_cell(
                &args.set,
                &args.checkpoints,
                ego.as_mut(),
                label,
                social,
                !sets.contains(social),
            )
        },
        |_, c: &Cell, f| {
            eprintln!(
                "[{f}/{}] {} vs {}: {}",
                args.socials.len(),
                c.ego,
                c.social,
                c.result.rates_csv()
            )
        },
    )?;
    if let Some(out) = &args.out {
        write_atomic(out, csv(&cells).as_bytes()).with_context(|| format!("writing {}", out.display()))?;
    }
    print!("{}", markdown(&cells, &[]));
    Ok(())
}
