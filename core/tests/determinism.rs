//! Determinism: the same seed gives the same episode bit for bit, and a
//! pinned trajectory hash catches any change to the dynamics or the random
//! stream (the browser build checks the same hash).

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use tjunction_core::determinism::{self, PINNED_TRAJECTORY_HASH_SEED_42};
use tjunction_core::env::BatchEnv;
use tjunction_core::obs::EGO_OBS_DIM;
use tjunction_core::rng::Rng;
use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig};

fn trajectory_hash(seed: u64) -> u64 {
    determinism::trajectory_hash(seed).unwrap()
}

#[test]
fn same_seed_same_trajectory() {
    assert_eq!(trajectory_hash(42), trajectory_hash(42));
    assert_ne!(trajectory_hash(42), trajectory_hash(43));
}

#[test]
fn pinned_trajectory_hash() {
    // Changing the dynamics, the step order or the random stream changes
    // this number; update it (in core/src/determinism.rs) only for an
    // intended change, and say why.
    assert_eq!(
        trajectory_hash(42),
        PINNED_TRAJECTORY_HASH_SEED_42,
        "got {:#x}",
        trajectory_hash(42)
    );
}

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
