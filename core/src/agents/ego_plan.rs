//! `ego_plan`: an ego that reads each car's β from its driving and plans.
//!
//! It is the causal planner ([`super::planner`]) with what it knows of the
//! cars replaced by what it can see: a [`BetaFilter`] watches every car with
//! the meta-policy π(a | o, β) as its model of drivers, and each copy of
//! the world the planner simulates has every car handed to that model with
//! a β drawn from the car's posterior (the same draws for every plan of a
//! future), the recurrent state the filter keeps for that β, and the
//! world's future draws sampled. Cars still to come spawn as meta-policy
//! cars with β uniform over the grid (the filter's prior). It never reads a
//! car's true β, trait, driver or random stream, nor the episode's seed:
//! its own draws are keyed to what it observes.

use super::AgentError;
use super::beta_filter::{BetaFilter, BetaFilterConfig};
use super::learned_ego::Sampling;
use super::learned_social::{LearnedSocial, SocialNet};
use super::planner::{CausalPlanner, PlannerConfig};
use crate::obs::{EGO_OBS_DIM, ego::write_ego_obs};
use crate::rng::{Rng, derive_seed};
use crate::sim::{BetaDist, MAX_SOCIAL, SocialMix, World};

/// The name of the ego.
pub const NAME: &str = "ego_plan";

/// The `ego_plan`: the causal planner with `cfg`, planning on what the
/// filter with `filter` infers, with the meta-policy `meta` as its model
/// of every car. Fails on bad settings or a network not conditioned on β.
pub fn ego_plan(cfg: PlannerConfig, filter: BetaFilterConfig, meta: SocialNet) -> Result<CausalPlanner, AgentError> {
    let spawns = SocialMix {
        learned_prob: 1.0,
        beta: BetaDist::Set(filter.grid.clone()),
    };
    let filter = BetaFilter::new(filter, meta.clone())?;
    let sim = LearnedSocial::new("ego_plan's model of the drivers", meta, Sampling::Greedy);
    let beliefs = Beliefs {
        filter,
        spawns,
        draws: Vec::new(),
        copy_hidden: Vec::new(),
        copy_live: Vec::new(),
    };
    Ok(CausalPlanner::new(cfg, None)?.with_beliefs(NAME, beliefs, sim))
}

/// What the `ego_plan` believes of the cars, and the copies built on it.
#[derive(Clone, Debug)]
pub struct Beliefs {
    /// The β filter.
    pub filter: BetaFilter,
    /// How the cars still to come spawn in its copies.
    spawns: SocialMix,
    /// Per future of the decision being built: each slot's grid point.
    draws: Vec<[usize; MAX_SOCIAL]>,
    /// `[copies × 12 × H]` the recurrent states the copies' cars start with.
    pub(super) copy_hidden: Vec<f32>,
    /// `[copies × 12]` which of them belong to the car.
    pub(super) copy_live: Vec<bool>,
}

impl Beliefs {
    /// Sizes the copies' states for `n` copies.
    pub(super) fn prepare(&mut self, n: usize) {
        let h = self.filter.net().net.hidden();
        self.copy_hidden.clear();
        self.copy_hidden.resize(n * MAX_SOCIAL * h, 0.0);
        self.copy_live.clear();
        self.copy_live.resize(n * MAX_SOCIAL, false);
    }

    /// Draws each car's grid point for `futures` futures of world `env`
    /// from its posterior, with generators derived from `decision`.
    pub(super) fn draw_futures(&mut self, env: usize, futures: usize, decision: u64) {
        self.draws.clear();
        for f in 0..futures {
            let mut rng = Rng::new(derive_seed(decision, 0xBE7A_0000 + f as u64));
            self.draws
                .push(std::array::from_fn(|k| self.filter.draw(env, k + 1, &mut rng)));
        }
    }

    /// Turns `copy` (copy number `k`, of world `env`, on future `f`) into
    /// what the ego believes, and gives its cars their recurrent states.
    pub(super) fn believe(&mut self, copy: &mut World, k: usize, env: usize, f: usize) {
        let grid = self.filter.grid();
        let draws = &self.draws[f];
        let betas: [f64; MAX_SOCIAL] = std::array::from_fn(|j| grid[draws[j]]);
        copy.believed_copy_of(&betas, &self.spawns);
        let h = self.filter.net().net.hidden();
        for j in 0..MAX_SOCIAL {
            let slot = j + 1;
            let at = (k * MAX_SOCIAL + j) * h;
            let live = copy.is_present(slot) && self.filter.tracks(env, slot);
            self.copy_live[k * MAX_SOCIAL + j] = live;
            if live {
                self.copy_hidden[at..at + h].copy_from_slice(self.filter.hidden_at(env, slot, draws[j]));
            }
        }
    }
}

/// A key of what the ego observes of `world` now (its observation row and
/// the step): the seed of its own draws, so that they depend on nothing it
/// cannot see.
pub fn observed_key(world: &World) -> u64 {
    let mut row = [0f32; EGO_OBS_DIM];
    // The row's length is right by construction.
    let _ = write_ego_obs(world, &mut row);
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in row
        .iter()
        .map(|v| v.to_bits() as u64)
        .chain([world.step_count() as u64])
    {
        for b in v.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}
