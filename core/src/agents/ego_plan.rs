//! `ego_plan`: an ego that reads each car's β from its driving and plans.
//!
//! It is the causal planner ([`super::planner`]) with what it knows of the
//! cars replaced by what it can see: a [`BetaFilter`] watches every car with
//! the meta-policy π(a | o, β) and the two IDM traits as its models of
//! drivers, and each copy of the world the planner simulates has every car
//! driven as a hypothesis drawn from the car's posterior (stratified, the
//! same draws for every plan of a future): the meta-policy at a β, with the
//! recurrent state the filter keeps for that β, or an IDM driver of a
//! trait; the world's future draws are sampled. Cars still to come spawn as
//! the filter's prior has them. It never reads a car's true β, trait,
//! driver or random stream, nor the episode's seed: its own draws are keyed
//! to what it observes.

use super::AgentError;
use super::beliefs::Beliefs;
use super::beta_filter::{BetaFilter, BetaFilterConfig};
use super::learned_ego::Sampling;
use super::learned_social::{LearnedSocial, SocialNet};
use super::planner::{CausalPlanner, PlannerConfig};
use crate::sim::{BetaDist, SocialMix};

/// The name of the ego.
pub const NAME: &str = "ego_plan";

/// The planner settings the `ego_plan` drives with unless told otherwise:
/// the causal planner's defaults without [`PlannerConfig::hold_short`]. Its
/// evaluated rows ran so; among its model's cars holding short only adds
/// waits to an ego that already waits too much (the record
/// `causal-hold-short-2026-12-25`).
pub fn planner_config() -> PlannerConfig {
    PlannerConfig {
        hold_short: false,
        ..PlannerConfig::default()
    }
}

/// The `ego_plan`: the causal planner with `cfg`, planning on what the
/// filter with `filter` infers, with the meta-policy `meta` as its model
/// of every car. Fails on bad settings or a network not conditioned on β.
pub fn ego_plan(cfg: PlannerConfig, filter: BetaFilterConfig, meta: SocialNet) -> Result<CausalPlanner, AgentError> {
    // Cars still to come: meta-policy drivers (β uniform over the grid) or
    // IDM drivers (the road's traits), as the filter's prior has them.
    let spawns = SocialMix {
        learned_prob: 1.0 - filter.idm_prior,
        beta: BetaDist::Set(filter.grid.clone()),
    };
    let filter = BetaFilter::new(filter, meta.clone())?;
    let sim = LearnedSocial::new("ego_plan's model of the drivers", meta, Sampling::Greedy);
    let beliefs = Beliefs::new(filter, spawns);
    Ok(CausalPlanner::new(cfg, None)?.with_beliefs(NAME, beliefs, sim))
}
