//! The pinned trajectory hash: one seeded episode, stepped with actions from
//! a fixed random stream, folded into a single number. The native test
//! (`core/tests/determinism.rs`) and the browser build's test (`web/tests/`,
//! run in Node) both compute it here and compare it with
//! [`PINNED_TRAJECTORY_HASH_SEED_42`], so a platform that stepped the world
//! even one bit differently would fail.

use crate::Result;
use crate::rng::Rng;
use crate::sim::{BetaDist, MAX_SOCIAL, N_ACTIONS, ScenarioConfig, SocialMix, World};

/// [`trajectory_hash`]`(42)`. Changing the dynamics, the step order or the
/// random stream changes this number; update it only for an intended
/// change, and say why.
pub const PINNED_TRAJECTORY_HASH_SEED_42: u64 = 0x5a3b_4846_58c3_74a3;

/// Hash of the seeded episode `seed`: the world's state hash after every
/// step, folded, with ego and social actions from a fixed random stream and
/// half the social cars externally driven (β from the guide set, IDM noise
/// 0.1), ended by the step count.
pub fn trajectory_hash(seed: u64) -> Result<u64> {
    let cfg = ScenarioConfig {
        social: SocialMix {
            learned_prob: 0.5,
            beta: BetaDist::guide_set(),
        },
        idm_noise: 0.1,
        ..ScenarioConfig::default()
    };
    let mut world = World::new(cfg, seed)?;
    let mut actions = Rng::new(seed ^ 0xDEAD_BEEF);
    let mut h = world.state_hash();
    loop {
        let ego = actions.below(N_ACTIONS as u64) as u8;
        let mut social = [0u8; MAX_SOCIAL];
        social
            .iter_mut()
            .for_each(|a| *a = actions.below(N_ACTIONS as u64) as u8);
        let done = world.step(ego, &social)?.episode_done;
        h = h.rotate_left(5) ^ world.state_hash();
        if done {
            return Ok(h ^ world.step_count() as u64);
        }
    }
}
