//! How fast the `ego_plan` decides in the browser's build (wasm32 in Node,
//! one thread): the steps of `policies/examples/plan_speed.rs` (its
//! default 200, among greedy meta-policy cars, the same seeds), printed as
//! decisions per second and times real time. A benchmark, not a timed
//! test: it asserts only that it planned.
//!
//! `CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner cargo test --release -p tjunction-web --target wasm32-unknown-unknown --test plan_speed`

#![cfg(target_arch = "wasm32")]
#![allow(clippy::unwrap_used)] // tests fail loudly by design

use tjunction_app::drivers::{EgoChoice, EgoDriver, build_ego, load_checkpoint_policy};
use tjunction_core::agents::Role;
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{BetaDist, MAX_SOCIAL, ScenarioConfig, SocialMix, World};
use tjunction_web::shipped::{self, Fetched};
use wasm_bindgen_test::{console_log, wasm_bindgen_test};

const STEPS: u64 = 200;

#[wasm_bindgen_test]
fn the_ego_plan_decides_in_the_browser_build() {
    let fetched = vec![Fetched {
        name: "social_meta".into(),
        manifest: include_str!("../../policies/checkpoints/social_meta.json").into(),
        weights: include_bytes!("../../policies/checkpoints/social_meta.safetensors").to_vec(),
    }];
    let cat = shipped::catalogue(fetched);
    let EgoDriver::Policy(mut ego) = build_ego(&EgoChoice::Plan, &cat, 0).driver else {
        panic!("the ego_plan did not load");
    };
    assert_eq!(ego.name(), "ego_plan");
    let mut social = load_checkpoint_policy(&cat, "social_meta", Role::Social).unwrap();
    let cfg = ScenarioConfig {
        social: SocialMix {
            learned_prob: 1.0,
            beta: BetaDist::Uniform { lo: -1.0, hi: 3.0 },
        },
        ..ScenarioConfig::default()
    };
    let (mut a, mut acts) = ([0u8], vec![0u8; MAX_SOCIAL]);
    let (mut steps, mut episode) = (0u64, 0u64);
    let mut w = World::new(cfg.clone(), derive_seed(0x5BEED, 0)).unwrap();
    let t0 = js_sys::Date::now();
    while steps < STEPS {
        ego.act(std::slice::from_ref(&w), &mut a).unwrap();
        social.act(std::slice::from_ref(&w), &mut acts).unwrap();
        steps += 1;
        if w.step(a[0], &acts).unwrap().outcome.is_some() {
            episode += 1;
            w = World::new(cfg.clone(), derive_seed(0x5BEED, episode)).unwrap();
        }
    }
    let s = (js_sys::Date::now() - t0) / 1e3;
    console_log!(
        "ego_plan, wasm32 in Node, one thread: {steps} steps in {s:.2} s (a decision every 5 steps): about {:.1} decisions/s, {:.2}× real time",
        steps as f64 / 5.0 / s,
        steps as f64 * 0.1 / s
    );
    assert!((1..=MAX_SOCIAL).any(|k| ego.beliefs(0, k).is_some()));
}
