//! Determinism: the same seed gives the same episode bit for bit, and a
//! pinned trajectory hash catches any change to the dynamics or the random
//! stream (the browser build checks the same hash).

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use tjunction_core::env::BatchEnv;
use tjunction_core::obs::EGO_OBS_DIM;
use tjunction_core::rng::Rng;
use tjunction_core::sim::{BetaDist, MAX_SOCIAL, ScenarioConfig, SocialMix, World};

/// Hash of a seeded episode: the state hash after every step, folded, with
/// ego actions from a fixed random stream and social cars half learned.
pub fn trajectory_hash(seed: u64) -> u64 {
    let cfg = ScenarioConfig {
        social: SocialMix {
            learned_prob: 0.5,
            beta: BetaDist::guide_set(),
        },
        idm_noise: 0.1,
        ..ScenarioConfig::default()
    };
    let mut world = World::new(cfg, seed).unwrap();
    let mut actions = Rng::new(seed ^ 0xDEAD_BEEF);
    let mut h = world.state_hash();
    loop {
        let ego = actions.below(3) as u8;
        let mut social = [0u8; MAX_SOCIAL];
        social.iter_mut().for_each(|a| *a = actions.below(3) as u8);
        let done = world.step(ego, &social).unwrap().episode_done;
        h = h.rotate_left(5) ^ world.state_hash();
        if done {
            return h ^ world.step_count() as u64;
        }
    }
}

#[test]
fn same_seed_same_trajectory() {
    assert_eq!(trajectory_hash(42), trajectory_hash(42));
    assert_ne!(trajectory_hash(42), trajectory_hash(43));
}

#[test]
fn pinned_trajectory_hash() {
    // Changing the dynamics, the step order or the random stream changes
    // this number; update it only for an intended change, and say why.
    assert_eq!(
        trajectory_hash(42),
        PINNED_HASH_SEED_42,
        "got {:#x}",
        trajectory_hash(42)
    );
}

const PINNED_HASH_SEED_42: u64 = 0x5a3b_4846_58c3_74a3;

#[test]
fn batch_env_replays_exactly() {
    let run = || {
        let mut env = BatchEnv::new(ScenarioConfig::default(), 4, 9).unwrap();
        let mut rng = Rng::new(1);
        let mut obs = vec![0f32; 4 * EGO_OBS_DIM];
        let mut ends = Vec::new();
        for _ in 0..1500 {
            let acts: Vec<u8> = (0..4).map(|_| rng.below(3) as u8).collect();
            env.step(&acts, &[0u8; 4 * MAX_SOCIAL]).unwrap();
            ends.extend(env.ended.iter().flatten().copied());
        }
        env.write_ego_obs(&mut obs).unwrap();
        (obs, ends)
    };
    let (a, ea) = run();
    let (b, eb) = run();
    assert_eq!(a, b);
    assert_eq!(ea, eb);
    assert!(ea.len() >= 4, "episodes should have ended and been reset: {}", ea.len());
}
