//! What the `ego_plan` believes of the cars ([`Beliefs`]: its β filter and
//! the copies of the world built on it) and the key of what it observes, by
//! which its own draws are seeded. The causal planner
//! ([`super::planner`]) builds its copies through them when it plans on
//! beliefs instead of the cars' types.

use super::beta_filter::BetaFilter;
use crate::obs::{EGO_OBS_DIM, ego::write_ego_obs};
use crate::rng::{Fnv1a, Rng, derive_seed};
use crate::sim::{Believed, MAX_SOCIAL, SocialMix, World};

/// Steps the ego may stand brake-locked beside a car at rest in a copy
/// before the copy ends as a deadlock (scored −cost/2 by the planner): an
/// IDM car that yields to an ego inside its brake's reach never moves
/// again, and the ego cannot tell an IDM car from a learned one, so its
/// copies end every such lock once it has lasted long enough that a
/// learned car would have moved (3 s).
pub const DEADLOCK_STEPS: u32 = 30;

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
    /// Beliefs read by `filter`, in copies whose cars still to come spawn as `spawns` says.
    pub fn new(filter: BetaFilter, spawns: SocialMix) -> Self {
        Self {
            filter,
            spawns,
            draws: Vec::new(),
            copy_hidden: Vec::new(),
            copy_live: Vec::new(),
        }
    }

    /// Sizes the copies' states for `n` copies.
    pub(super) fn prepare(&mut self, n: usize) {
        let h = self.filter.net().net.hidden();
        self.copy_hidden.clear();
        self.copy_hidden.resize(n * MAX_SOCIAL * h, 0.0);
        self.copy_live.clear();
        self.copy_live.resize(n * MAX_SOCIAL, false);
    }

    /// Draws each car's grid point for `futures` futures of world `env`
    /// from its posterior, stratified: each future takes its own stratum
    /// (1/`futures` of the posterior's mass, in an order shuffled per car),
    /// so that every car's tails, the aggressive one included, are in some
    /// future of every decision. With independent draws a car whose
    /// posterior holds some danger is often drawn harmless in every future,
    /// and an ego that decides again every half second goes, sooner or
    /// later, on such a lucky draw. Generators derived from `decision`.
    pub(super) fn draw_futures(&mut self, env: usize, futures: usize, decision: u64) {
        let mut rng = Rng::new(derive_seed(decision, 0xBE7A));
        let mut strata = vec![[0usize; MAX_SOCIAL]; futures];
        let mut order: Vec<usize> = (0..futures).collect();
        for k in 0..MAX_SOCIAL {
            // Fisher–Yates: which future takes which stratum of car k.
            for i in (1..futures).rev() {
                order.swap(i, rng.below(i as u64 + 1) as usize);
            }
            for (f, s) in strata.iter_mut().enumerate() {
                let u = (order[f] as f64 + rng.uniform()) / futures as f64;
                s[k] = self.filter.quantile(env, k + 1, u);
            }
        }
        self.draws = strata;
    }

    /// Turns `copy` (copy number `k`, of world `env`, on future `f`) into
    /// what the ego believes, and gives its cars their recurrent states.
    pub(super) fn believe(&mut self, copy: &mut World, k: usize, env: usize, f: usize) {
        let draws = &self.draws[f];
        let believed: [Believed; MAX_SOCIAL] = std::array::from_fn(|j| self.filter.hypothesis(env, j + 1, draws[j]));
        if self.filter.config().episode_types {
            // Cars still to come are learned as often as the filter takes this episode's to be.
            self.spawns.learned_prob = self.filter.learned_probability(env);
        }
        copy.believed_copy_of(&believed, &self.spawns);
        copy.cfg.deadlock_steps = DEADLOCK_STEPS;
        let h = self.filter.net().net.hidden();
        for j in 0..MAX_SOCIAL {
            let slot = j + 1;
            let at = (k * MAX_SOCIAL + j) * h;
            // A car taken for a meta-policy driver starts from the state the
            // filter keeps for its hypothesis; an IDM driver has none.
            let live = copy.is_present(slot)
                && self.filter.tracks(env, slot)
                && matches!(believed[j], Believed::Meta(_) | Believed::Blind(_));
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
    let mut h = Fnv1a::default();
    row.iter().for_each(|v| h.eat(v.to_bits() as u64));
    h.eat(world.step_count() as u64);
    h.finish()
}
