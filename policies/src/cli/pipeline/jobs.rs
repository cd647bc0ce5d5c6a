//! What each pipeline stage runs ([`run_job`]): the command behind its
//! [`Job`], with the pipeline's directories, seeds and scaled budgets, and
//! small worlds for a scaled-down (CI) run.

use super::args::{PipelineArgs, defaults, strings};
use super::recipes::{Ego, budget};
use super::stages::{Job, SEEDED_EGOS, idm_windows, mixed_windows, social_outputs};
use crate::checkpoint;
use crate::eval::ceiling::{self as oracle, OracleArgs};
use crate::eval::cross_eval::{self, CrossEvalArgs};
use crate::eval::cross_eval_seeds::{self, CrossEvalSeedsArgs};
use crate::eval::dial::{self, DialArgs};
use crate::eval::qualitative::{self, QualitativeArgs};
use crate::train::ego::{self as train_ego, TrainEgoArgs};
use crate::train::seeds;
use crate::train::social::{self as social_train, TrainSocialArgs};
use crate::train::vae::{self, CollectArgs, PretrainVaeArgs};
use anyhow::Result;
use std::path::Path;

/// The pipeline's budgets scaled by `--scale` (at least 1).
pub(super) fn scaled(args: &PipelineArgs, n: u64) -> u64 {
    ((n as f64 * args.scale).round() as u64).max(1)
}

/// Whether this is a scaled-down (CI) run.
fn tiny(args: &PipelineArgs) -> bool {
    args.scale < 1.0
}

/// `a` with the pipeline's checkpoint (as `ckpt_flag`) and report directories.
fn with_dirs(args: &PipelineArgs, mut a: Vec<String>, ckpt_flag: &str) -> Vec<String> {
    a.extend([
        ckpt_flag.to_string(),
        args.checkpoints.display().to_string(),
        "--reports".into(),
        args.reports.display().to_string(),
    ]);
    a
}

/// Runs one stage's job.
pub(super) fn run_job(args: &PipelineArgs, job: &Job) -> Result<()> {
    let ck = args.checkpoints.display().to_string();
    match job {
        Job::CollectIdm => {
            let mut c: CollectArgs = defaults(&strings(&["--seed", "1"]))?;
            c.out = idm_windows(args);
            c.windows = scaled(args, budget::VAE_WINDOWS) as usize;
            vae::collect(&c)
        }
        Job::PretrainVae => pretrain(args, &idm_windows(args), "vae"),
        Job::TrainEgo(e, i) => train(args, e, *i),
        Job::Ship(e) => {
            let c = seeds::ship_best(&args.checkpoints, &args.reports, e.name, args.seeds)?;
            eprintln!(
                "shipping seed {} of `{}` (--seed {}: validation success {:.3}, collision {:.3})",
                c.index + 1,
                e.name,
                c.seed,
                c.success,
                c.collision
            );
            Ok(())
        }
        Job::Social => social(args),
        Job::CollectMixed => {
            let mut c: CollectArgs = defaults(&strings(&[
                "--seed",
                "2",
                "--social",
                "meta",
                "--social-episode-prob",
                "0.5",
                "--checkpoints",
                &ck,
            ]))?;
            c.out = mixed_windows(args);
            c.windows = scaled(args, budget::VAE_WINDOWS) as usize;
            vae::collect(&c)
        }
        Job::PretrainMixed => pretrain(args, &mixed_windows(args), "vae_mixed"),
        Job::CrossEval(seed) => {
            let mut c: CrossEvalArgs = defaults(&with_dirs(args, vec![], "--checkpoints"))?;
            c.set.episodes = scaled(args, budget::CROSS_EVAL_EPISODES).max(2) as usize;
            if let Some(i) = seed {
                c.egos = SEEDED_EGOS.map(String::from).to_vec();
                c.egos_from = Some(seeds::seed_dir(&args.checkpoints, *i));
                c.reports = seeds::seed_dir(&args.reports, *i);
            }
            cross_eval::run(&c)
        }
        Job::CrossEvalSeeds => {
            let tables = (0..args.seeds)
                .map(|i| {
                    let t = seeds::seed_dir(&args.reports, i).join("cross_eval.csv");
                    format!("{i}={}", t.display())
                })
                .collect();
            cross_eval_seeds::run(&CrossEvalSeedsArgs {
                tables,
                reports: args.reports.clone(),
            })
        }
        Job::Oracle => {
            let mut o: OracleArgs = defaults(&with_dirs(args, vec![], "--checkpoints"))?;
            o.set.episodes = scaled(args, budget::ORACLE_EPISODES).max(2) as usize;
            if tiny(args) {
                // A few plans: the episodes of untrained drivers are long.
                o.library.branch_every = 100;
                o.library.go_first = vec![10];
                o.library.creep_first = vec![];
            }
            oracle::run(&o)
        }
        Job::OracleCausal => {
            let mut o: OracleArgs = defaults(&with_dirs(args, strings(&["--causal"]), "--checkpoints"))?;
            o.set.episodes = scaled(args, budget::CAUSAL_EPISODES).max(2) as usize;
            if tiny(args) {
                // Untrained drivers' episodes run to the time limit: a few short plans.
                o.planner.futures = 1;
                o.planner.horizon = 10;
                o.planner.replan_every = 25;
                o.planner.wait_then_go = vec![10];
                o.planner.creep_then_go = vec![];
                o.planner.go_then_wait = vec![];
                o.planner.creep_then_wait = vec![];
            }
            oracle::run(&o)
        }
        Job::Dial(egos) => {
            let mut d: DialArgs = defaults(&with_dirs(args, strings(&["--egos", &egos.join(",")]), "--checkpoints"))?;
            d.set.episodes = scaled(args, budget::DIAL_EPISODES).max(2) as usize;
            dial::run(&d)
        }
        Job::Qualitative => {
            let mut q: QualitativeArgs = defaults(&strings(&["--checkpoints", &ck]))?;
            q.out = args.reports.join("qualitative.png");
            qualitative::run(&q)
        }
    }
}

/// One `train-ego` run of `e`, its budget scaled, into the pipeline's
/// directories or into those of seed index `i`: fresh, unless it resumes a
/// run of this stage that was cut off (a finished run of another budget is
/// retrained from the start, not continued).
fn train(args: &PipelineArgs, e: &Ego, i: Option<usize>) -> Result<()> {
    let seed = seeds::seed_of(e.seed, i.unwrap_or(0));
    let dir = match i {
        None => args.checkpoints.clone(),
        Some(i) => seeds::seed_dir(&args.checkpoints, i),
    };
    let resume = !args.force && train_ego::cut_off(&dir, e.name, scaled(args, e.samples), seed);
    let mut a = strings(&["--name", e.name]);
    if !resume {
        a.push("--fresh".into());
    }
    a.extend(strings(e.flags));
    if let Some(set) = e.social {
        a.extend(["--social".to_string(), set.to_string()]);
    }
    a.extend(["--seed".to_string(), seed.to_string()]);
    match i {
        None => a = with_dirs(args, a, "--checkpoints"),
        Some(i) => {
            let dir = |base: &Path| seeds::seed_dir(base, i).display().to_string();
            a.extend(["--checkpoints".into(), dir(&args.checkpoints)]);
            a.extend(["--reports".into(), dir(&args.reports)]);
            a.extend(["--inputs".into(), args.checkpoints.display().to_string()]);
        }
    }
    let mut ego: TrainEgoArgs = defaults(&a)?;
    ego.samples = scaled(args, e.samples);
    shrink_ego(&mut ego, tiny(args));
    train_ego::train_ego(&ego)
}

/// The social stage: `train-social` with the shipped budgets, scaled.
fn social(args: &PipelineArgs) -> Result<()> {
    let mut s: TrainSocialArgs = defaults(&with_dirs(args, vec![], "--checkpoints"))?;
    s.guide_samples = scaled(args, budget::GUIDES);
    s.meta_samples = scaled(args, budget::META);
    s.a2c_samples = scaled(args, budget::A2C);
    s.eval_samples = scaled(args, budget::SOCIAL_EVAL);
    s.meta_seeds = budget::META_SEEDS;
    s.select_episodes = scaled(args, budget::META_SELECT_EPISODES) as usize;
    // [K]'s anti-stall term in every social car's reward: see `budget::META`.
    s.common.anti_stall = true;
    s.skip_existing = !args.force;
    if tiny(args) {
        s.common.envs = s.common.envs.min(4);
        s.common.steps = s.common.steps.min(8);
        s.common.hidden = s.common.hidden.min(16);
        s.common.quiet = true;
    }
    // A run of the social stage killed midway resumes; any other resume
    // state (a finished run of another budget) is dropped so that its run
    // starts over instead of continuing it.
    let mut stages = Vec::new();
    for (name, target) in social_outputs(&|n| scaled(args, n)) {
        // The meta-policies train each seed in a directory of its own.
        if name.starts_with("social_meta") && s.meta_seeds > 1 {
            for i in 0..s.meta_seeds {
                let dir = crate::train::social::seeds::seed_dir(&s.common.checkpoints, i);
                stages.push((dir, name.clone(), target));
            }
        }
        stages.push((s.common.checkpoints.clone(), name, target));
    }
    for (dir, name, target) in &stages {
        if !checkpoint::finished(dir, name, *target) && social_train::discard_unless_cut_off(dir, name, *target)? {
            eprintln!(
                "`{name}` in {} starts over: its resume state is not of a run of {target} agent-samples cut off",
                dir.display()
            );
        }
    }
    social_train::train_social(&s)
}

/// Small worlds and evaluations for a scaled-down (CI) run.
fn shrink_ego(ego: &mut TrainEgoArgs, tiny: bool) {
    if tiny {
        ego.eval_episodes = ego.eval_episodes.min(20);
        ego.envs = ego.envs.min(8);
        ego.steps = ego.steps.min(16);
        ego.checkpoint_every = 1;
        // A few validations over the second half (about 4).
        let updates = ego.samples / (ego.envs * ego.steps) as u64;
        ego.select.select_every = (updates / 8).max(1);
        ego.select.select_episodes = ego.select.select_episodes.min(10);
        ego.quiet = true;
    }
}

/// Pretrains VAE `name` on `data` with the shipped settings.
fn pretrain(args: &PipelineArgs, data: &Path, name: &str) -> Result<()> {
    let mut a = strings(&[
        "--epochs",
        "3",
        "--max-train",
        "128000",
        "--eval-windows",
        "5000",
        "--seed",
        "0",
        "--max-minutes",
        "6",
        "--name",
        name,
    ]);
    a.extend(["--data".into(), data.display().to_string()]);
    a.extend(["--out-dir".into(), args.checkpoints.display().to_string()]);
    a.extend(["--reports".into(), args.reports.display().to_string()]);
    let mut pre: PretrainVaeArgs = defaults(&a)?;
    if tiny(args) {
        pre.epochs = 1;
        pre.max_train = pre.max_train.map(|m| scaled(args, m as u64) as usize);
        pre.eval_windows = pre.eval_windows.min(2_000);
        pre.hidden = pre.hidden.min(16);
    }
    vae::pretrain_vae(&pre)
}
