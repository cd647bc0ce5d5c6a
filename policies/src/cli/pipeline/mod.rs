//! `pipeline`: reproduces every checkpoint and report of the project from
//! nothing, stage by stage in the order of `method.md` §6, skipping stages
//! whose outputs exist (unless `--force`), with the elapsed time and an
//! estimate of the time left before every stage. A report counts as
//! existing only while it is not older than the checkpoints it was made
//! from, so retraining an ego or shipping another seed redoes the
//! evaluations that describe it.
//!
//! Stages: IDM trait windows → the VAE → the baseline ego `ego_liu2022` →
//! the social drivers and their reports (`train-social`) → mixed windows
//! (IDM and meta-policy cars) → `vae_mixed` → the robust egos `ego_ours`
//! and `ego_ours_wo_guides` → the Ma et al. 2020 baseline `ego_ma2020` →
//! the ceiling of every social set (`oracle`) → the cross-evaluation → the
//! qualitative figure; the dial check runs after
//! the social drivers (with the baseline ego) and again at the end (with
//! the robust egos too); last, the causal planner on every set
//! (`oracle --causal`), the costliest evaluation, which nothing reads.
//!
//! With `--seeds N` above 1, `ego_liu2022`, `ego_ours_wo_guides` and
//! `ego_ours` train N seeds each, every seed in a directory of its own
//! ([`crate::train::seeds`]); each ships its best-validated seed, and the
//! cross-evaluation runs for every seed and is merged into
//! `cross_eval_seeds.csv` with the mean and spread over seeds. The social
//! drivers and `ego_ma2020` stay one seed.
//!
//! One file a part: the options ([`args`]), the recipes and budgets
//! (`recipes`), the stages (`stages`), what marks one done (`outputs`) and
//! what each runs (`jobs`).

pub mod args;
mod jobs;
mod outputs;
mod recipes;
mod stages;

pub use args::PipelineArgs;

use crate::checkpoint;
use anyhow::Result;
use std::time::Instant;

/// Runs `pipeline`.
pub fn run(args: &PipelineArgs) -> Result<()> {
    anyhow::ensure!(args.scale > 0.0 && args.scale.is_finite(), "--scale must be positive");
    anyhow::ensure!(args.seeds >= 1, "--seeds must be at least 1");
    let start = Instant::now();
    let stages = stages::stages(args, &|n| jobs::scaled(args, n))?;
    let n = stages.len();
    // The estimate: the remaining stages' scale-1 times, times the scale,
    // corrected by how the finished stages compared with theirs.
    let (mut spent_expected, mut spent_actual) = (0.0f64, 0.0f64);
    for (k, stage) in stages.iter().enumerate() {
        let left: f64 = stages[k..]
            .iter()
            .filter(|s| !outputs::is_done(args, &s.output))
            .map(|s| s.expected_s)
            .sum::<f64>()
            * args.scale;
        let ratio = if spent_expected > 0.0 {
            spent_actual / spent_expected
        } else {
            1.0
        };
        eprintln!(
            "\n== stage {}/{n}: {}  (elapsed {:.0} s, about {:.0} min left)",
            k + 1,
            stage.title,
            start.elapsed().as_secs_f64(),
            left * ratio / 60.0
        );
        if outputs::is_done(args, &stage.output) {
            eprintln!("skipped: {} exists", outputs::describe(&stage.output));
            continue;
        }
        if let outputs::Output::Report(f, inputs) | outputs::Output::DialWith(f, _, inputs) = &stage.output
            && let Some(newer) = outputs::newer_input(f, inputs)
        {
            eprintln!(
                "redoing: {} is older than {}, which it was made from",
                f.display(),
                newer.display()
            );
        }
        if args.dry_run {
            eprintln!("would run");
            continue;
        }
        // A training stage that starts with checkpoints in place (a run cut
        // off, or finished parts that it skips) takes less than a whole
        // stage: it says nothing about how fast this machine runs stages.
        let partial = match &stage.output {
            outputs::Output::Trained(dir, v) => v.iter().any(|(name, _)| checkpoint::exists(dir, name)),
            _ => false,
        };
        let t0 = Instant::now();
        jobs::run_job(args, &stage.job)?;
        if !partial {
            spent_expected += stage.expected_s * args.scale;
            spent_actual += t0.elapsed().as_secs_f64();
        }
    }
    eprintln!("\npipeline done in {:.0} s", start.elapsed().as_secs_f64());
    Ok(())
}
