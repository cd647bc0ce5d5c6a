//! `pipeline`'s options ([`PipelineArgs`]) and how a stage builds the
//! options of the command it runs (`defaults`).

use crate::checkpoint;
use anyhow::{Context, Result};
use clap::Parser;
use std::path::PathBuf;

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
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
    /// Where collected training data goes (ignored by git).
    #[arg(long, default_value = "data")]
    pub data: PathBuf,
    /// Scale every stage's amount of data and training by this factor
    /// (1 = the shipped checkpoints; CI uses a tiny value).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Training seeds of `ego_liu2022`, `ego_ours_wo_guides` and `ego_ours`
    /// (1: one seed each, trained straight into `--checkpoints`; the
    /// shipped results use 3).
    #[arg(long, default_value_t = 1)]
    pub seeds: usize,
    /// Print every stage and whether it would run or be skipped, and run
    /// nothing (a report after a stage that would run may be redone too,
    /// once that stage has written its checkpoints).
    #[arg(long)]
    pub dry_run: bool,
}

#[derive(Parser)]
pub(super) struct Wrap<T: clap::Args> {
    #[command(flatten)]
    inner: T,
}

/// The defaults of an argument struct, with extra flags.
pub(super) fn defaults<T: clap::Args>(extra: &[String]) -> Result<T> {
    let argv = std::iter::once("pipeline".to_string()).chain(extra.iter().cloned());
    Ok(Wrap::<T>::try_parse_from(argv)
        .context("building stage arguments")?
        .inner)
}

pub(super) fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}
