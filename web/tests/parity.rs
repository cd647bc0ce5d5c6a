//! Parity of the browser build (wasm32, run in Node by
//! `wasm-bindgen-test-runner`): the seeded episode of the native
//! determinism test gives the same trajectory hash here, and the shipped
//! checkpoints load with the desktop's checks through the page's catalogue
//! (`tjunction_web::shipped`; Node has no page to fetch from, so the test
//! compiles the files in). On other targets this file
//! is empty (the native side is `core/tests/determinism.rs`).
//!
//! `cargo test --release -p tjunction-web --target wasm32-unknown-unknown --test parity`
//! with `CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner`.

#![cfg(target_arch = "wasm32")]
#![allow(clippy::unwrap_used)] // tests fail loudly by design

use tjunction_app::drivers::load_checkpoint_policy;
use tjunction_core::determinism::{PINNED_TRAJECTORY_HASH_SEED_42, trajectory_hash};
use tjunction_web::shipped::{self, Fetched};
use wasm_bindgen_test::wasm_bindgen_test;

/// The shipped checkpoints as the page would fetch them.
macro_rules! shipped {
    ($($name:literal),* $(,)?) => {
        vec![$(Fetched {
            name: $name.to_string(),
            manifest: include_str!(concat!("../../policies/checkpoints/", $name, ".json")).to_string(),
            weights: include_bytes!(concat!("../../policies/checkpoints/", $name, ".safetensors")).to_vec(),
        }),*]
    };
}

fn fetched() -> Vec<Fetched> {
    shipped![
        "ego_liu2022",
        "ego_ma2020",
        "ego_ours",
        "ego_ours_wo_guides",
        "social_a2c_b-1",
        "social_a2c_b-2",
        "social_a2c_b-3",
        "social_a2c_b0",
        "social_a2c_b1",
        "social_a2c_b2",
        "social_a2c_b3",
        "social_guides",
        "social_meta",
        "social_meta_wo_guides",
        "vae",
        "vae_mixed",
    ]
}

#[wasm_bindgen_test]
fn trajectory_hash_matches_the_native_pin() {
    let h = trajectory_hash(42).unwrap();
    assert_eq!(h, PINNED_TRAJECTORY_HASH_SEED_42, "got {h:#x}");
    assert_ne!(trajectory_hash(43).unwrap(), h);
}

#[wasm_bindgen_test]
fn shipped_policies_load_and_drive() {
    let cat = shipped::catalogue(fetched());
    assert_eq!(cat.entries.len(), 16);
    let mut policies = 0;
    for entry in &cat.entries {
        if let Some(role) = entry.role() {
            load_checkpoint_policy(&cat, &entry.name, role).unwrap();
            policies += 1;
        }
    }
    assert_eq!(policies, cat.entries.len() - 2, "all but the two VAEs are policies");
    // The page's default scenario runs its learned drivers without errors.
    let mut o = tjunction_web::query::default_options();
    o.playing = false;
    let mut app = tjunction_app::SandboxApp::with_catalogue(o, cat);
    for seed in 0..100 {
        if !app.runner_mut().step_once() {
            assert_eq!(app.runner().errors().count(), 0);
            app.runner_mut().reset(seed);
        }
    }
    assert_eq!(app.runner().errors().collect::<Vec<_>>(), Vec::<&str>::new());
}
