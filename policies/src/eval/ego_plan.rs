//! `ego-plan`: the `ego_plan` ([`tjunction_core::agents::ego_plan()`], an ego
//! that reads each car's β from its driving with the meta-policy and plans
//! on it) over the cross-evaluation's episodes of every set.
//!
//! Writes `ego_plan.csv` in the schema of `cross_eval.csv` (its own rows,
//! beyond the paper, with its own out-of-distribution marks: the sets of
//! the meta-policy it models, `meta` and `meta_u-3_3`, are in its model;
//! IDM, the ablation's set and the A2C sets are not) and `ego_plan.json`:
//! the intervals, its settings, wall time and decisions per second, and
//! how fast its posterior finds a learned car's β (the mean absolute error
//! of the posterior mean after 1, 2 and 5 s of watching the car).

use crate::checkpoint::{self, write_atomic};
use crate::drivers::social_set;
use crate::eval::ceiling::causal::PlannerArgs;
use crate::eval::cross_eval::CSV_HEADER;
use crate::eval::ego::plan_ego;
use crate::eval::episodes::{EpisodeSet, EvalResult};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use tjunction_core::agents::{AgentError, BetaFilterConfig, CausalPlanner, Policy, Role, ego_plan};
use tjunction_core::sim::{MAX_SOCIAL, World};

/// The sets whose cars the `ego_plan`'s model (`social_meta`) drives.
pub const IN_MODEL: &[&str] = &["meta", "meta_u-3_3"];

/// Seconds of watching a car after which the posterior's error is read.
pub const MARKS_S: [f64; 3] = [1.0, 2.0, 5.0];

/// The β filter's settings on the command line.
#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct FilterArgs {
    /// β filter: the lowest β of its grid.
    #[arg(long, default_value_t = -3.0, allow_negative_numbers = true)]
    pub grid_lo: f64,
    /// β filter: the highest β of its grid.
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    pub grid_hi: f64,
    /// β filter: the points of its grid (the prior is uniform over them).
    #[arg(long, default_value_t = 13)]
    pub grid_points: usize,
    /// β filter: the weight of the uniform action model in each step's likelihood.
    #[arg(long, default_value_t = BetaFilterConfig::default().uniform_mix)]
    pub uniform_mix: f64,
    /// β filter: how far (m/s) a car's speed may stray from what its action predicts.
    #[arg(long, default_value_t = BetaFilterConfig::default().speed_noise)]
    pub speed_noise: f64,
    /// β filter: the power each step's likelihood is raised to (1: the full likelihood).
    #[arg(long, default_value_t = BetaFilterConfig::default().temperature)]
    pub temperature: f64,
    /// β filter: the prior probability that a car is an IDM driver (half
    /// each trait) rather than a meta-policy driver.
    #[arg(long, default_value_t = BetaFilterConfig::default().idm_prior)]
    pub idm_prior: f64,
    /// β filter: the prior probability that a car is a meta-policy driver
    /// that does not see the ego (a car that will not stop for it); 0
    /// leaves that family of hypotheses out.
    #[arg(long, default_value_t = BetaFilterConfig::default().blind_prior)]
    pub blind_prior: f64,
    /// β filter: take each episode's cars to be all IDM drivers or all
    /// meta-policy drivers, as the robust ego's training mix has them (the
    /// odds that a car is an IDM driver pool every car seen in the episode;
    /// `--idm-prior` is then the episode's prior).
    #[arg(long)]
    pub episode_types: bool,
}

impl FilterArgs {
    /// The filter's configuration, checked.
    pub fn config(&self) -> Result<BetaFilterConfig> {
        anyhow::ensure!(self.grid_points >= 1, "--grid-points must be at least 1");
        let n = self.grid_points;
        let grid = if n == 1 {
            vec![self.grid_lo]
        } else {
            (0..n)
                .map(|i| self.grid_lo + (self.grid_hi - self.grid_lo) * i as f64 / (n - 1) as f64)
                .collect()
        };
        let cfg = BetaFilterConfig {
            grid,
            uniform_mix: self.uniform_mix,
            speed_noise: self.speed_noise,
            temperature: self.temperature,
            idm_prior: self.idm_prior,
            blind_prior: self.blind_prior,
            episode_types: self.episode_types,
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Options of `ego-plan`.
#[derive(clap::Args, Debug, Clone)]
pub struct EgoPlanArgs {
    /// Social sets (idm and the learned sets).
    #[arg(long, value_delimiter = ',', default_value = crate::drivers::ALL_SETS_ARG)]
    pub socials: Vec<String>,
    /// The episodes of every set (the cross-evaluation's by default).
    #[command(flatten)]
    pub set: EpisodeSet,
    /// Its planner's settings.
    #[command(flatten)]
    pub planner: PlannerArgs,
    /// Its filter's settings.
    #[command(flatten)]
    pub filter: FilterArgs,
    /// Sets evaluated at once (threads).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Checkpoint directory (`social_meta`, its model, and the social drivers).
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory: `ego_plan.csv` and `ego_plan.json` go there.
    #[arg(long, default_value = checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
}

/// How far a posterior mean is from the true β after a while of watching.
#[derive(Clone, Debug, Default, Serialize)]
pub struct PosteriorError {
    /// Seconds of watching.
    pub after_s: f64,
    /// Mean absolute error of the posterior mean.
    pub mae: f64,
    /// Mean posterior probability that the car does not see the ego (0
    /// without that family of hypotheses).
    pub blind: f64,
    /// Mean posterior probability that the car is an IDM driver.
    pub idm: f64,
    /// Cars measured.
    pub cars: usize,
}

/// One set's result.
#[derive(Clone, Debug, Serialize)]
pub struct PlanCell {
    /// The set.
    pub social: String,
    /// Whether its cars are beyond the ego's model.
    pub ood: bool,
    /// The evaluation.
    pub result: EvalResult,
    /// Its collisions by the car the ego hit (`idm`, `learned β=B`).
    pub collisions_by_car: Vec<(String, usize)>,
    /// How fast the posterior found the learned cars' β (none among IDM cars).
    pub posterior_error: Vec<PosteriorError>,
    /// Decisions taken, and their rate per second of this set's wall time.
    pub decisions: u64,
    /// Decisions per second of wall time (one thread).
    pub decisions_per_s: f64,
    /// Wall time (s).
    pub wall_s: f64,
}

/// The `ego_plan` and, beside it, the error of its posterior means read
/// after every step against the cars' true β (for the report only: the
/// ego never sees them).
struct Probe {
    inner: CausalPlanner,
    /// Per world and slot: steps the car has been watched.
    age: Vec<u32>,
    marks: Vec<u32>,
    /// Per mark: the summed error, blind and IDM probabilities, the cars.
    err: Vec<(f64, f64, f64, usize)>,
}

impl Policy for Probe {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn role(&self) -> Role {
        Role::Ego
    }

    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError> {
        self.inner.act(worlds, out)?;
        self.age.resize(worlds.len() * MAX_SOCIAL, 0);
        for (e, w) in worlds.iter().enumerate() {
            for k in 0..MAX_SOCIAL {
                let i = e * MAX_SOCIAL + k;
                let Some(tjunction_core::agents::Belief { mean, blind, idm, .. }) = self.inner.beliefs(e, k + 1) else {
                    self.age[i] = 0;
                    continue;
                };
                self.age[i] += 1;
                if let Some(m) = self.marks.iter().position(|&a| a == self.age[i]) {
                    self.err[m].0 += (mean - w.beta(k + 1)).abs();
                    self.err[m].1 += blind;
                    self.err[m].2 += idm;
                    self.err[m].3 += 1;
                }
            }
        }
        Ok(())
    }
}

/// Evaluates the `ego_plan` on one set.
fn eval_set(args: &EgoPlanArgs, social: &str) -> Result<PlanCell> {
    let t0 = Instant::now();
    let mut cfg = args.set.scenario();
    let mut real: Option<Box<dyn Policy>> = None;
    if social != "idm" {
        let (mix, p) = social_set(social, &args.checkpoints, args.set.seed)?;
        cfg.social = mix;
        real = Some(p);
    }
    let inner = plan_ego(
        &args.checkpoints,
        args.planner.config_over(&ego_plan::planner_config())?,
        args.filter.config()?,
    )?;
    let marks: Vec<u32> = MARKS_S.iter().map(|s| (s / cfg.dt).round() as u32).collect();
    let mut probe = Probe {
        inner,
        age: Vec::new(),
        err: vec![(0.0, 0.0, 0.0, 0); marks.len()],
        marks,
    };
    let result = args
        .set
        .evaluate(&cfg, &mut probe, &mut real, |_| {})
        .with_context(|| format!("the ego_plan against {social}"))?;
    let wall_s = t0.elapsed().as_secs_f64();
    let decisions = probe.inner.work().0;
    let posterior_error = if social == "idm" {
        Vec::new()
    } else {
        MARKS_S
            .iter()
            .zip(&probe.err)
            .map(|(&after_s, &(sum, blind, idm, cars))| PosteriorError {
                after_s,
                mae: sum / cars.max(1) as f64,
                blind: blind / cars.max(1) as f64,
                idm: idm / cars.max(1) as f64,
                cars,
            })
            .collect()
    };
    Ok(PlanCell {
        social: social.into(),
        ood: !IN_MODEL.contains(&social),
        collisions_by_car: crate::eval::episodes::collisions_by_car(&result.records),
        result,
        posterior_error,
        decisions,
        decisions_per_s: decisions as f64 / wall_s.max(1e-9),
        wall_s,
    })
}

/// Writes `ego_plan.csv` and `ego_plan.json` with the cells `done` (each
/// with the settings and revision it ran with), keeping the cells of sets
/// not in `done` that an earlier run wrote: a long run's sets land as they
/// finish, and a killed run loses only the set it was on.
fn write_reports(args: &EgoPlanArgs, settings: &serde_json::Value, done: &[PlanCell]) -> Result<()> {
    std::fs::create_dir_all(&args.reports).with_context(|| format!("creating {}", args.reports.display()))?;
    let json_path = args.reports.join("ego_plan.json");
    let rerun: Vec<&str> = done.iter().map(|d| d.social.as_str()).collect();
    let mut cells = checkpoint::kept_cells(&json_path, "cells", &rerun);
    for d in done {
        let mut v = serde_json::to_value(d)?;
        v["settings"] = settings.clone();
        cells.push(v);
    }
    // The cross-evaluation's order of sets.
    let order: Vec<&str> = crate::drivers::ALL_SETS_ARG.split(',').collect();
    let rank = |c: &serde_json::Value| {
        let set = c.get("social").and_then(|s| s.as_str()).unwrap_or_default();
        order.iter().position(|o| *o == set).unwrap_or(order.len())
    };
    cells.sort_by_key(rank);
    let mut text = format!("{CSV_HEADER}\n");
    for c in &cells {
        let p = |k: &str| c["result"][k]["p"].as_f64().unwrap_or(f64::NAN);
        text += &format!(
            "{},{},{:.3},{:.3},{:.3},{}\n",
            tjunction_core::agents::ego_plan::NAME,
            c["social"].as_str().unwrap_or_default(),
            p("success"),
            p("collision"),
            p("timeout"),
            u8::from(c["ood"].as_bool().unwrap_or(true))
        );
    }
    write_atomic(&args.reports.join("ego_plan.csv"), text.as_bytes())?;
    let json = serde_json::json!({
        "what": "the ego_plan: a β filter per car with the meta-policy social_meta as its model of every driver, and the causal planner on copies whose cars get a β drawn from their posterior; it reads no car's true β, trait, driver or random stream. Each cell holds the settings and revision it ran with",
        "cells": cells,
    });
    write_atomic(&json_path, serde_json::to_string_pretty(&json)?.as_bytes())
}

/// Runs `ego-plan`.
pub fn run(args: &EgoPlanArgs) -> Result<()> {
    anyhow::ensure!(args.set.episodes > 0, "--episodes must be at least 1");
    anyhow::ensure!(args.jobs > 0, "--jobs must be at least 1");
    anyhow::ensure!(!args.socials.is_empty(), "nothing to evaluate");
    let planner = args.planner.config_over(&ego_plan::planner_config())?;
    let filter = args.filter.config()?;
    let settings = serde_json::json!({
        "episodes": args.set.episodes,
        "seed": args.set.seed,
        "con_prob": args.set.con_prob,
        "planner": planner.describe(),
        "filter": filter,
        "command": checkpoint::command_line(),
        "git_rev": checkpoint::git_rev(),
    });
    let start = Instant::now();
    let n = args.socials.len();
    let finished = std::sync::Mutex::new(Vec::new());
    let written = std::sync::Mutex::new(Ok(()));
    let cells = crate::threads::par_map(
        &args.socials,
        args.jobs,
        |social| eval_set(args, social),
        |_, c: &PlanCell, f| {
            let label = format!("ego_plan vs {:<15}{}", c.social, if c.ood { " (ood)" } else { "" });
            eprintln!(
                "{}  {:.1} decisions/s",
                c.result.progress_line(f, n, &label, start.elapsed().as_secs_f64()),
                c.decisions_per_s
            );
            if let (Ok(mut done), Ok(mut w)) = (finished.lock(), written.lock()) {
                done.push(c.clone());
                if w.is_ok() {
                    *w = write_reports(args, &settings, &done);
                }
            }
        },
    )?;
    written
        .into_inner()
        .map_err(|_| anyhow::anyhow!("the report lock was poisoned"))??;
    for c in &cells {
        let errs: Vec<String> = c
            .posterior_error
            .iter()
            .map(|p| {
                format!(
                    "{:.0} s: {:.3} ({} cars, P(IDM) {:.2}, P(blind) {:.2})",
                    p.after_s, p.mae, p.cars, p.idm, p.blind
                )
            })
            .collect();
        println!(
            "{:<15} {}  {:.1} decisions/s  posterior |E[β] − β|: {}",
            c.social,
            c.result.rates_csv(),
            c.decisions_per_s,
            if errs.is_empty() { "-".into() } else { errs.join(", ") }
        );
    }
    println!(
        "wrote {} and ego_plan.json",
        args.reports.join("ego_plan.csv").display()
    );
    Ok(())
}
