//! The page's URL options, fuzzed (native; the parser is portable): any
//! query string, random bytes or every known key with a random value,
//! gives options the sandbox can run, with a message for each part it
//! ignored, and the sandbox built from them steps without errors it
//! cannot show: the page keeps running.

#![cfg(not(target_arch = "wasm32"))]
#![allow(clippy::unwrap_used)] // tests fail loudly by design

use proptest::prelude::*;
use std::path::PathBuf;
use tjunction_app::SandboxApp;
use tjunction_app::checkpoints::Catalogue;
use tjunction_web::query::parse;

const KEYS: &[&str] = &[
    "seed",
    "ego",
    "compare",
    "social",
    "beta",
    "speed",
    "paused",
    "no_auto_restart",
    "no_mirror",
    "scene_only",
    "inspect",
    "help",
    "backend",
    "nope",
];

/// Values of the kinds a visitor might type, known-good ones among them.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        "[ -~]{0,12}",
        Just("ego_plan".to_string()),
        Just("checkpoint:ego_ours".to_string()),
        Just("checkpoint:ego_ours,ego_plan".to_string()),
        Just("uniform:-3,3".to_string()),
        Just("checkpoint:social_meta@0.5".to_string()),
        Just("1e309".to_string()),
        Just("-1".to_string()),
        Just("NaN".to_string()),
        Just("%FF%00".to_string()),
        (0u64..u64::MAX).prop_map(|v| v.to_string()),
    ]
}

fn query() -> impl Strategy<Value = String> {
    prop_oneof![
        // Anything at all.
        "\\PC{0,60}",
        // Known keys with random values.
        proptest::collection::vec((proptest::sample::select(KEYS), value()), 0..5)
            .prop_map(|kv| { kv.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join("&") }),
    ]
}

fn catalogue() -> Catalogue {
    Catalogue::scan(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../policies/checkpoints"))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn any_query_gives_options_the_sandbox_runs(q in query()) {
        let p = parse(&q);
        // Whatever was kept is valid.
        prop_assert!(p.app.speed.is_finite() && p.app.speed > 0.0, "speed {}", p.app.speed);
        prop_assert!(p.errors.iter().all(|e| !e.is_empty()));
        if q.contains("nope=") {
            prop_assert!(p.errors.iter().any(|e| e.contains("unknown key")), "{:?}", p.errors);
        }
        // The sandbox built from them steps (failures to load a driver are
        // messages with a fallback, not panics).
        let mut o = p.app;
        o.playing = false;
        let mut app = SandboxApp::with_catalogue(o, catalogue());
        for _ in 0..3 {
            app.runner_mut().step_once();
        }
    }
}
