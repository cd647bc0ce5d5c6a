//! The social training stages: the guides, the meta-policy (and its
//! ablation), the A2C drivers, each a `Job` for `job::run_job`,
//! and `train-social`, which runs them all and writes the reports.

use super::args::{SocialCommon, TrainA2cArgs, TrainGuidesArgs, TrainMetaArgs, TrainSocialArgs};
use super::job::{Job, StageSummary, run_job};
use super::meta::{GUIDE_DISTANCE, W_REG};
use super::seeds;
use crate::checkpoint;
use crate::drivers::{A2C_BETAS, GUIDE_BETAS, a2c_name, load_guides};
use crate::train::ppo::PpoConfig;
use crate::train::ppo_args::SocialPpoArgs;
use anyhow::Result;
use tjunction_core::nets::policy_net::HeadKind;
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::BetaDist;

/// Runs `train-social-guides`.
pub fn train_guides(args: &TrainGuidesArgs) -> Result<StageSummary> {
    let job = Job {
        name: args.name.clone(),
        kind: "social_guides",
        heads: HeadKind::PerBeta {
            betas: GUIDE_BETAS.to_vec(),
        },
        beta: BetaDist::guide_set(),
        a2c_beta: None,
        samples: args.samples,
        steps: args.common.steps,
        lr: args.ppo.base.lr,
        ppo: args.ppo.config(args.common.update_threads),
        entropy_final: args.ppo.entropy_final(),
        teacher: None,
        seed: args.common.seed,
        notes: serde_json::json!({ "algorithm": "ppo", "guides": GUIDE_BETAS }),
    };
    run_job(&args.common, job)
}

/// Runs `train-social-meta`.
pub fn train_meta(args: &TrainMetaArgs) -> Result<StageSummary> {
    anyhow::ensure!(
        args.w_reg.is_finite() && args.w_reg >= 0.0,
        "--w-reg must be finite and >= 0"
    );
    anyhow::ensure!(
        args.guide_distance.is_finite() && args.guide_distance >= 0.0,
        "--guide-distance must be finite and >= 0"
    );
    let teacher = if args.w_reg > 0.0 {
        let g = load_guides(&args.common.checkpoints, &args.guides)?;
        Some((g, args.w_reg, args.guide_distance))
    } else {
        None
    };
    let guides_note = if args.w_reg > 0.0 {
        serde_json::json!(args.guides)
    } else {
        serde_json::Value::Null
    };
    let job = Job {
        name: args.name.clone(),
        kind: "social_meta",
        heads: HeadKind::BetaConditioned,
        beta: BetaDist::Uniform {
            lo: args.beta_lo,
            hi: args.beta_hi,
        },
        a2c_beta: None,
        samples: args.samples,
        steps: args.common.steps,
        lr: args.ppo.base.lr,
        ppo: args.ppo.config(args.common.update_threads),
        entropy_final: args.ppo.entropy_final(),
        teacher,
        seed: derive_seed(args.common.seed, 1),
        notes: serde_json::json!({
            "algorithm": "ppo",
            "guides": guides_note,
            "w_reg": args.w_reg,
            "guide_distance": args.guide_distance,
            "beta": [args.beta_lo, args.beta_hi],
        }),
    };
    run_job(&args.common, job)
}

/// Runs `train-social-a2c`: one driver per β.
pub fn train_a2c(args: &TrainA2cArgs) -> Result<Vec<StageSummary>> {
    let mut out = Vec::new();
    for &b in &args.betas {
        anyhow::ensure!((-10..=10).contains(&b), "β {b} out of range");
        let job = Job {
            name: a2c_name(b),
            kind: "social_a2c",
            heads: HeadKind::Single,
            beta: BetaDist::Fixed(b as f64),
            a2c_beta: Some(b as f64),
            samples: args.samples,
            steps: args.n_steps,
            lr: args.lr,
            ppo: PpoConfig {
                epochs: 1,
                minibatches: 1,
                lambda: args.lambda,
                entropy_coef: args.entropy,
                update_threads: args.common.update_threads,
                ..PpoConfig::default()
            },
            entropy_final: args.entropy,
            teacher: None,
            seed: derive_seed(args.common.seed, 100 + (b + 10) as u64),
            notes: serde_json::json!({ "algorithm": "a2c", "beta": b }),
        };
        out.push(run_job(&args.common, job)?);
    }
    Ok(out)
}

/// Runs `train-social`: guides, meta-policy, ablation, A2C drivers, reports.
pub fn train_social(args: &TrainSocialArgs) -> Result<()> {
    let c = &args.common;
    anyhow::ensure!(args.meta_seeds >= 1, "--meta-seeds must be at least 1");
    anyhow::ensure!(
        args.meta_seeds == 1 || args.select_episodes >= 1,
        "--select-episodes must be at least 1"
    );
    // A checkpoint counts as done only when its run reached its budget
    // (trainers also checkpoint along the way).
    let skip = |name: &str, target: u64| args.skip_existing && checkpoint::finished(&c.checkpoints, name, target);
    if !skip("social_guides", args.guide_samples) {
        train_guides(&TrainGuidesArgs {
            common: c.clone(),
            name: "social_guides".into(),
            samples: args.guide_samples,
            ppo: SocialPpoArgs::default(),
        })?;
    }
    for (name, w_reg) in [("social_meta", W_REG), ("social_meta_wo_guides", 0.0)] {
        let meta = |common: SocialCommon| TrainMetaArgs {
            common,
            name: name.into(),
            samples: args.meta_samples,
            ppo: SocialPpoArgs::default(),
            guides: "social_guides".into(),
            w_reg,
            guide_distance: GUIDE_DISTANCE,
            beta_lo: -1.0,
            beta_hi: 3.0,
        };
        if args.meta_seeds == 1 {
            if !skip(name, args.meta_samples) {
                train_meta(&meta(c.clone()))?;
            }
            continue;
        }
        if skip(name, args.meta_samples) && crate::train::seeds::shipped(&c.checkpoints, name, args.meta_seeds) {
            continue;
        }
        // What every seed trains from, and the ego of its validation dial.
        let mut inputs = vec!["social_guides", c.ego.as_str()];
        let validation_ego = crate::eval::cross_eval::ego_checkpoint(seeds::VALIDATION_EGO)?;
        if !inputs.contains(&validation_ego) {
            inputs.push(validation_ego);
        }
        let mut scores = Vec::new();
        for i in 0..args.meta_seeds {
            let mut ci = c.clone();
            ci.checkpoints = seeds::seed_dir(&c.checkpoints, i);
            ci.reports = seeds::seed_dir(&c.reports, i);
            ci.seed = crate::train::seeds::seed_of(c.seed, i);
            if !(args.skip_existing && checkpoint::finished(&ci.checkpoints, name, args.meta_samples)) {
                seeds::copy_inputs(&c.checkpoints, &ci.checkpoints, &inputs)?;
                eprintln!(
                    "== `{name}`, seed {} of {} (--seed {})",
                    i + 1,
                    args.meta_seeds,
                    ci.seed
                );
                train_meta(&meta(ci.clone()))?;
            }
            let cells = seeds::validation_cells(&ci.checkpoints, name, args.select_episodes, c.update_threads)?;
            let s = seeds::SeedScore::from_cells(i, ci.seed, &cells)?;
            eprintln!(
                "   validation of `{name}` seed {}: success {:.3} at beta = 2 and 3 (mean), {:.3} at beta = -1",
                i + 1,
                s.cooperative,
                s.adversarial
            );
            scores.push(s);
        }
        let chosen = seeds::ship_best(&c.checkpoints, &c.reports, name, &scores, args.select_episodes)?;
        eprintln!(
            "   ships `{name}` seed {} of {} (--seed {})",
            chosen.index + 1,
            args.meta_seeds,
            chosen.seed
        );
    }
    let betas: Vec<i32> = A2C_BETAS
        .iter()
        .copied()
        .filter(|b| !skip(&a2c_name(*b), args.a2c_samples))
        .collect();
    if !betas.is_empty() {
        train_a2c(&TrainA2cArgs::new(c.clone(), betas, args.a2c_samples))?;
    }
    crate::eval::social_report::social_report(&crate::eval::social_report::SocialReportArgs {
        checkpoints: c.checkpoints.clone(),
        reports: c.reports.clone(),
        ego: c.ego.clone(),
        envs: c.envs,
        samples: args.eval_samples,
        seed: derive_seed(c.seed, 7),
    })
}
