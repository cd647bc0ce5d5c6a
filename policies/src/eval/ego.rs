//! `eval`: an ego driver (a checkpoint or a built-in policy) against a
//! social set over seeded episodes, as a table or JSON.

use crate::checkpoint;
use crate::eval::episodes::{self, EpisodeSet};
use crate::progress;
use anyhow::{Context, Result};

use std::path::PathBuf;
use tjunction_core::agents::ego_plan;
use tjunction_core::agents::shield::{self, Shield, Shielded};
use tjunction_core::agents::{
    BetaFilterConfig, CausalPlanner, ConstantPolicy, PlannerConfig, Policy, RandomPolicy, Role, load_policy,
};

/// Options of `eval`.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Ego: a checkpoint name, or `wait`, `fast`, `random`, or `ego_plan`
    /// (it reads each car's β with `social_meta` and plans on it).
    #[arg(long)]
    pub ego: String,
    /// Social set: `idm`, or a learned set: `meta`, `meta_wo_guides`,
    /// `a2c_u-1_3`, `meta_u-3_3`, `a2c_u-3_3` (every car learned; see
    /// `social::social_set`).
    #[arg(long, default_value = "idm")]
    pub social: String,
    /// The episodes.
    #[command(flatten)]
    pub set: EpisodeSet,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Put the safety layer on the ego: `go` and `creep` become `wait` while
    /// the ego could still stop short of a lane that a car, at its top
    /// speed, could reach before the ego has cleared it (from positions and
    /// velocities only).
    #[arg(long)]
    pub shield: bool,
    /// The speed (m/s) the shield assumes a car may reach (its present
    /// speed where higher); 0 assumes every car keeps its present speed.
    #[arg(long, default_value_t = shield::TOP_SPEED, requires = "shield")]
    pub shield_top_speed: f64,
    /// Also write every episode's ending (seed, outcome, steps, where the
    /// ego stopped) to this CSV, to find and replay failures.
    #[arg(long)]
    pub episodes_csv: Option<PathBuf>,
}

/// Builds an ego policy from a name.
pub fn ego_policy(name: &str, dir: &std::path::Path, seed: u64) -> Result<Box<dyn Policy>> {
    Ok(match name {
        "wait" => Box::new(ConstantPolicy::new(Role::Ego, 0)?),
        "fast" => Box::new(ConstantPolicy::new(Role::Ego, 2)?),
        "random" => Box::new(RandomPolicy::new(Role::Ego, seed)),
        ego_plan::NAME => Box::new(plan_ego(dir, ego_plan::planner_config(), BetaFilterConfig::default())?),
        _ => {
            let (manifest, bytes) = checkpoint::read(dir, name).with_context(|| {
                if checkpoint::exists(dir, name) {
                    format!("the ego checkpoint `{name}` in {} cannot be read", dir.display())
                } else {
                    format!(
                        "ego `{name}` is neither a built-in policy nor a checkpoint in {}",
                        dir.display()
                    )
                }
            })?;
            load_policy(&manifest, &bytes, Role::Ego)?
        }
    })
}

/// The `ego_plan` with the planner `cfg` and the filter `filter`, its
/// model of every car the meta-policy `social_meta` of `dir`.
pub fn plan_ego(dir: &std::path::Path, cfg: PlannerConfig, filter: BetaFilterConfig) -> Result<CausalPlanner> {
    let meta = crate::drivers::load_social_net(dir, "social_meta", "social_meta")
        .context("the ego_plan models every car with the meta-policy")?;
    Ok(ego_plan::ego_plan(cfg, filter, meta)?)
}

/// Runs `eval`.
pub fn run(args: &EvalArgs) -> Result<()> {
    let mut cfg = args.set.scenario();
    let mut social: Option<Box<dyn Policy>> = None;
    if args.social != "idm" {
        let (mix, policy) = crate::drivers::social_set(&args.social, &args.checkpoints, args.set.seed)?;
        cfg.social = mix;
        social = Some(policy);
    }
    cfg.validate().context("scenario")?;
    let mut ego = ego_policy(&args.ego, &args.checkpoints, args.set.seed)?;
    let mut ego_name = args.ego.clone();
    if args.shield {
        anyhow::ensure!(
            args.shield_top_speed.is_finite() && args.shield_top_speed >= 0.0,
            "--shield-top-speed must be a speed of at least 0 m/s"
        );
        let shield = Shield::new(args.shield_top_speed, shield::MARGIN_S);
        ego = Box::new(Shielded::new(ego, shield)?);
        ego_name.push_str(shield::SUFFIX);
    }
    let bar = progress::bar_unless(args.json, args.set.episodes as u64);
    let r = args
        .set
        .evaluate(&cfg, ego.as_mut(), &mut social, |d| bar.set_position(d as u64))?;
    bar.finish_and_clear();
    if let Some(path) = &args.episodes_csv {
        episodes::write_episodes_csv(path, &r.records)?;
    }
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "ego": ego_name, "social": args.social, "result": r })
        );
    } else {
        println!("{}", r.table(&ego_name, &args.social));
    }
    Ok(())
}
