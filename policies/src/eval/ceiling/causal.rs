//! `oracle --causal`: the ceiling of a social set that a driver who does
//! not see the future can be held to, measured with the causal planner
//! ([`tjunction_core::agents::CausalPlanner`]) over the cross-evaluation's
//! episodes.

use super::report::Ceiling;
use crate::drivers::{learned_social_set, social_set};
use crate::eval::episodes::EpisodeSet;
use anyhow::{Context, Result};
use std::time::Instant;
use tjunction_core::agents::plan::GapRule;
use tjunction_core::agents::{CausalPlanner, PlanLibrary, PlannerConfig, Policy, Sampling};

/// The gap rules of `--gap-go` (none: `none`).
#[derive(Clone, Debug, PartialEq)]
pub struct GapRules(pub Vec<GapRule>);

/// Gap rules from `SPEED:MARGIN,...` (numbers, not negative) or `none`.
fn parse_gap_rules(text: &str) -> Result<GapRules, String> {
    if text.trim() == "none" {
        return Ok(GapRules(Vec::new()));
    }
    let rule = |part: &str| {
        let bad = || format!("`{part}`: a gap rule is SPEED:MARGIN, two numbers not negative (for example 0:1)");
        let (speed, margin) = part.split_once(':').ok_or_else(bad)?;
        let rule = GapRule {
            speed: speed.trim().parse().map_err(|_| bad())?,
            margin_s: margin.trim().parse().map_err(|_| bad())?,
        };
        if rule.is_valid() { Ok(rule) } else { Err(bad()) }
    };
    text.split(',').map(rule).collect::<Result<Vec<_>, _>>().map(GapRules)
}

/// The causal planner's settings on the command line.
#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct PlannerArgs {
    /// Causal planner: sampled futures per plan.
    #[arg(long, default_value_t = PlannerConfig::default().futures)]
    pub futures: usize,
    /// Causal planner: steps between decisions.
    #[arg(long, default_value_t = PlannerConfig::default().replan_every)]
    pub replan_every: u32,
    /// Causal planner: steps simulated ahead.
    #[arg(long, default_value_t = PlannerConfig::default().horizon)]
    pub horizon: u32,
    /// Causal planner: the score of a collision is minus this (reaching the goal scores 1).
    #[arg(long, default_value_t = PlannerConfig::default().collision_cost)]
    pub collision_cost: f64,
    /// Causal planner: lengths (steps) of the wait-then-go plans.
    #[arg(long, value_delimiter = ',', default_value = "5,10,20,40")]
    pub wait_then_go: Vec<u32>,
    /// Causal planner: lengths (steps) of the creep-then-go plans.
    #[arg(long, value_delimiter = ',', default_value = "5,10,20")]
    pub creep_then_go: Vec<u32>,
    /// Causal planner: lengths (steps) of the go-then-wait plans.
    #[arg(long, value_delimiter = ',', default_value = "5,10,20")]
    pub go_then_wait: Vec<u32>,
    /// Causal planner: lengths (steps) of the creep-then-wait plans.
    #[arg(long, value_delimiter = ',', default_value = "10,20")]
    pub creep_then_wait: Vec<u32>,
    /// Causal planner: plans that go under a gap rule, `SPEED:MARGIN` each, comma-separated (the fastest a car is taken to drive, m/s, unless faster now; the seconds to spare), for example `0:1,3:1`, or `none` (the default)
    #[arg(long, value_name = "RULES", value_parser = parse_gap_rules)]
    pub gap_go: Option<GapRules>,
    /// Causal planner: base of its own random draws (the futures it samples).
    #[arg(long, default_value_t = PlannerConfig::default().seed)]
    pub planner_seed: u64,
    /// Causal planner: how many of the best-scoring plans to score again on fresh futures before driving one (0: none).
    #[arg(long, default_value_t = PlannerConfig::default().verify_plans)]
    pub verify_plans: usize,
    /// Causal planner: fresh futures for each plan scored again.
    #[arg(long, default_value_t = PlannerConfig::default().verify_futures)]
    pub verify_futures: usize,
    /// Causal planner: among learned cars, enter the lanes only on a plan that crosses them within the horizon (a plan that leaves the ego inside them at the horizon scores as standing there); `--hold-short false` to enter on any plan. Default: on for `oracle --causal`, off for `ego-plan`
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub hold_short: Option<bool>,
}

impl PlannerArgs {
    /// The planner's configuration, checked (the causal planner's defaults
    /// where the command line is silent).
    pub fn config(&self) -> Result<PlannerConfig> {
        self.config_over(&PlannerConfig::default())
    }

    /// The planner's configuration, checked, with the settings that have
    /// no default of their own on the command line (holding short) from `base`.
    pub fn config_over(&self, base: &PlannerConfig) -> Result<PlannerConfig> {
        let cfg = PlannerConfig {
            futures: self.futures,
            replan_every: self.replan_every,
            horizon: self.horizon,
            collision_cost: self.collision_cost,
            library: PlanLibrary {
                wait_then_go: self.wait_then_go.clone(),
                creep_then_go: self.creep_then_go.clone(),
                go_then_wait: self.go_then_wait.clone(),
                creep_then_wait: self.creep_then_wait.clone(),
                gap_go: match &self.gap_go {
                    Some(GapRules(rules)) => rules.clone(),
                    None => base.library.gap_go.clone(),
                },
            },
            seed: self.planner_seed,
            verify_plans: self.verify_plans,
            verify_futures: self.verify_futures,
            hold_short: self.hold_short.unwrap_or(base.hold_short),
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// The causal planner for the social set `social` (`idm` or a learned set),
/// its model of the drivers read from `dir`, and the set's scenario.
pub fn planner_for(
    social: &str,
    dir: &std::path::Path,
    cfg: PlannerConfig,
    scenario: &mut tjunction_core::sim::ScenarioConfig,
) -> Result<CausalPlanner> {
    let model = if social == "idm" {
        None
    } else {
        // It names the sets on an unknown one.
        let (mix, model) = learned_social_set(social, dir, Sampling::Greedy)?;
        scenario.social = mix;
        Some(model)
    };
    Ok(CausalPlanner::new(cfg, model)?)
}

/// The causal planner's result on set `social` over the episodes of `set`,
/// with the settings of `planner` and the drivers in `checkpoints`.
pub fn ceiling(
    set: &EpisodeSet,
    planner: &PlannerArgs,
    checkpoints: &std::path::Path,
    social: &str,
) -> Result<Ceiling> {
    let t0 = Instant::now();
    let mut scenario = set.scenario();
    let config = planner.config()?;
    let mut planner = planner_for(social, checkpoints, config, &mut scenario)?;
    let mut real: Option<Box<dyn Policy>> = None;
    if social != "idm" {
        real = Some(social_set(social, checkpoints, set.seed)?.1);
    }
    let result = set
        .evaluate(&scenario, &mut planner, &mut real, |_| {})
        .with_context(|| format!("the causal planner against {social}"))?;
    let (decisions, simulated) = planner.work();
    let episodes = result.episodes.max(1) as f64;
    Ok(Ceiling {
        kind: "causal".into(),
        social: social.into(),
        plans_tried_mean: decisions as f64 * planner.plans().len() as f64 / episodes,
        copy_steps_mean: simulated as f64 / episodes,
        mismatches: 0,
        committed: Vec::new(),
        result,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        planner: PlannerArgs,
    }

    #[test]
    fn the_command_line_defaults_are_the_planners() {
        let cli = Cli::try_parse_from(["x"]).unwrap();
        assert_eq!(cli.planner.config().unwrap(), PlannerConfig::default());
        let cli = Cli::try_parse_from(["x", "--futures", "0"]).unwrap();
        assert!(cli.planner.config().is_err());
        let cli = Cli::try_parse_from(["x", "--verify-plans", "3", "--verify-futures", "12"]).unwrap();
        let cfg = cli.planner.config().unwrap();
        assert_eq!((cfg.verify_plans, cfg.verify_futures), (3, 12));
        assert!(cfg.describe().contains("the best 3 scored again on 12 fresh futures"));
        // Holding short: the planner's default, unless the command's own base says otherwise.
        let off = PlannerConfig {
            hold_short: false,
            ..PlannerConfig::default()
        };
        assert!(Cli::try_parse_from(["x"]).unwrap().planner.config().unwrap().hold_short);
        assert!(
            !Cli::try_parse_from(["x"])
                .unwrap()
                .planner
                .config_over(&off)
                .unwrap()
                .hold_short
        );
        for (args, hold) in [
            (&["x", "--hold-short"][..], true),
            (&["x", "--hold-short", "false"], false),
        ] {
            let cli = Cli::try_parse_from(args).unwrap();
            assert_eq!(cli.planner.config_over(&off).unwrap().hold_short, hold, "{args:?}");
            assert_eq!(cli.planner.config().unwrap().hold_short, hold, "{args:?}");
        }
        let cli = Cli::try_parse_from(["x", "--verify-plans", "3"]).unwrap();
        let e = cli.planner.config().unwrap_err().to_string();
        assert!(e.contains("fresh future"), "{e}");
    }

    #[test]
    fn gap_rules_parse_or_say_what_they_should_be() {
        let rule = |speed, margin_s| GapRule { speed, margin_s };
        let with_gap = PlannerConfig {
            library: PlanLibrary {
                gap_go: vec![rule(0.0, 1.0)],
                ..PlanLibrary::default()
            },
            ..PlannerConfig::default()
        };
        let gaps = |args: &[&str], base: &PlannerConfig| {
            let cli = Cli::try_parse_from(args).unwrap();
            cli.planner.config_over(base).unwrap().library.gap_go
        };
        // Silent: the base's rules; `none`: none; a list: those.
        assert_eq!(gaps(&["x"], &PlannerConfig::default()), vec![]);
        assert_eq!(gaps(&["x"], &with_gap), vec![rule(0.0, 1.0)]);
        assert_eq!(gaps(&["x", "--gap-go", "none"], &with_gap), vec![]);
        assert_eq!(
            gaps(&["x", "--gap-go", "3:0.5,0:2"], &with_gap),
            vec![rule(3.0, 0.5), rule(0.0, 2.0)]
        );
        let described = Cli::try_parse_from(["x", "--gap-go", "0:1"])
            .unwrap()
            .planner
            .config()
            .unwrap()
            .describe();
        assert!(described.contains("go at a gap (cars at 0 m/s, 1 s)"), "{described}");
        for bad in ["1", "a:1", "1:-1", "-2:1", "0:1,", "inf:1"] {
            let arg = format!("--gap-go={bad}");
            let e = Cli::try_parse_from(["x", arg.as_str()]).err().map(|e| e.to_string());
            assert!(e.as_deref().is_some_and(|e| e.contains("SPEED:MARGIN")), "{bad}: {e:?}");
        }
    }
}
