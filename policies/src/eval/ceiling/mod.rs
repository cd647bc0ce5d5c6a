//! `oracle`: the ceilings of every social set, from two planning egos.
//!
//! - The clairvoyant planner ([`clairvoyant`]) plans on copies of the world
//!   and of the social drivers that carry every random generator: it sees
//!   the true future, so its success bounds from above what any ego can
//!   reach, up to its plan library.
//! - The causal planner ([`causal`], `--causal`) knows the drivers' networks
//!   and every car's present state and type, but samples the future draws
//!   itself: what a driver that does not see the future can reach.
//!
//! Both write their rows of `oracle.csv` ([`report`]) and their details to
//! `oracle.json` / `oracle_causal.json`.

pub mod causal;
pub mod clairvoyant;
pub mod report;

use crate::checkpoint::{self, write_atomic};
use crate::eval::episodes::EpisodeSet;
use anyhow::{Context, Result};
use causal::PlannerArgs;
use clairvoyant::Library;
use report::{Ceiling, csv, read_lines};
use std::path::PathBuf;
use std::time::Instant;

/// Options of `oracle`.
#[derive(clap::Args, Debug, Clone)]
pub struct OracleArgs {
    /// Social sets (idm and the learned sets).
    #[arg(long, value_delimiter = ',', default_value = crate::drivers::ALL_SETS_ARG)]
    pub socials: Vec<String>,
    /// The episodes of every set (the cross-evaluation's by default).
    #[command(flatten)]
    pub set: EpisodeSet,
    /// The plans it tries.
    #[command(flatten)]
    pub library: Library,
    /// Plan causally instead: the causal planner, which knows the drivers'
    /// networks and every car's present state and type but samples the
    /// future draws itself (its options below). Its rows replace the
    /// `causal` rows of `oracle.csv` and its details go to `oracle_causal.json`.
    #[arg(long)]
    pub causal: bool,
    /// The causal planner's settings (with `--causal`).
    #[command(flatten)]
    pub planner: PlannerArgs,
    /// Sets planned at once (threads).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Checkpoint directory (the social drivers).
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory: `oracle.csv` and `oracle.json` go there.
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
    /// Also write every episode's ending (as `eval --episodes-csv` does) to
    /// `DIR/<kind>_<set>_episodes.csv`, one file per set, to find and replay
    /// the planner's failures.
    #[arg(long, value_name = "DIR")]
    pub episodes_dir: Option<PathBuf>,
}

/// Writes the episodes of `c` under `dir` (see [`OracleArgs::episodes_dir`]).
fn write_episodes(dir: &std::path::Path, c: &Ceiling) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(format!("{}_{}_episodes.csv", c.kind, c.social));
    crate::eval::episodes::write_episodes_csv(&path, &c.result.records)
}

/// Runs `oracle`.
pub fn run(args: &OracleArgs) -> Result<()> {
    anyhow::ensure!(args.set.episodes > 0, "--episodes must be at least 1");
    anyhow::ensure!(!args.socials.is_empty(), "nothing to plan against");
    args.library.validate()?;
    let start = Instant::now();
    anyhow::ensure!(args.jobs > 0, "--jobs must be at least 1");
    if args.causal {
        args.planner.config()?;
    }
    let jobs = args.jobs;
    let kind = if args.causal { "causal" } else { "clairvoyant" };
    // A work queue: a set that plans quickly leaves its core to the next.
    let results = crate::threads::par_map(
        &args.socials,
        jobs,
        |set| {
            if args.causal {
                causal::ceiling(&args.set, &args.planner, &args.checkpoints, set)
            } else {
                clairvoyant::ceiling(&args.set, &args.library, &args.checkpoints, set)
            }
        },
        // Each set's line as it finishes.
        |_, c, _| {
            eprintln!(
                "{kind} vs {:<15} success {:.3} collision {:.3} timeout {:.3}  ({} episodes, {:.0} plans each, {:.0} s, elapsed {:.0} s)",
                c.social,
                c.result.success.p,
                c.result.collision.p,
                c.result.timeout.p,
                c.result.episodes,
                c.plans_tried_mean,
                c.wall_s,
                start.elapsed().as_secs_f64()
            );
        },
    )?;
    let mut rows: Vec<Ceiling> = Vec::new();
    for c in results {
        anyhow::ensure!(
            c.mismatches == 0,
            "{} of the oracle's episodes against {} did not end as their copies predicted: the copies are not exact",
            c.mismatches,
            c.social
        );
        if let Some(dir) = &args.episodes_dir {
            write_episodes(dir, &c)?;
        }
        rows.push(c);
    }
    std::fs::create_dir_all(&args.reports).with_context(|| format!("creating {}", args.reports.display()))?;
    // The other kind's rows stay, and so do this kind's rows of sets not rerun.
    let kept: Vec<String> = read_lines(&args.reports)?
        .into_iter()
        .filter(|l| {
            let mut f = l.split(',');
            let (k, set) = (f.next().unwrap_or_default(), f.next().unwrap_or_default());
            k != kind || !rows.iter().any(|c| c.social == set)
        })
        .collect();
    write_atomic(&args.reports.join("oracle.csv"), csv(&kept, &rows).as_bytes())?;
    let json_name = if args.causal {
        "oracle_causal.json"
    } else {
        "oracle.json"
    };
    // This kind's sets not rerun stay in its JSON too.
    let rerun: Vec<&str> = rows.iter().map(|c| c.social.as_str()).collect();
    let mut sets = checkpoint::kept_cells(&args.reports.join(json_name), "sets", &rerun);
    for c in &rows {
        sets.push(serde_json::to_value(c)?);
    }
    let mut json = serde_json::json!({
        "episodes": args.set.episodes,
        "seed": args.set.seed,
        "con_prob": args.set.con_prob,
        "sets": sets,
    });
    let (what, settings, described) = if args.causal {
        (
            "a causal planning ego: every few steps it scores each plan of its library on copies of the world whose future draws (spawns, IDM noise, the learned drivers' action samples) it samples itself, knowing the drivers' networks and every car's present state and type, and drives the best; what a driver that does not see the future can reach, up to the planner",
            "planner",
            args.planner.config()?.describe(),
        )
    } else {
        (
            "a clairvoyant planning ego: per episode, the first plan of its library that its copies of the world and of the social drivers saw reach the goal; an upper bound, up to the library, of any ego's success in the set",
            "library",
            args.library.describe(),
        )
    };
    json["what"] = what.into();
    json[settings] = described.into();
    write_atomic(
        &args.reports.join(json_name),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    println!("wrote {}", args.reports.join("oracle.csv").display());
    Ok(())
}
