//! The viewer's command line, fuzzed: any arguments, or every option with
//! a random value, are refused with a message (clap's, or the option's) or
//! give options the sandbox is built from and steps with: never a panic.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use clap::Parser;
use proptest::prelude::*;
use std::path::PathBuf;
use tjunction_app::SandboxApp;
use tjunction_app::checkpoints::Catalogue;
use tjunction_app::cli::Cli;

/// Every option that takes a value, and the flags.
const OPTIONS: &[&str] = &[
    "--seed",
    "--checkpoints",
    "--ego",
    "--compare",
    "--social",
    "--beta",
    "--speed",
    "--screenshot",
    "--steps",
    "--size",
    "--inspect",
];
const FLAGS: &[&str] = &[
    "--paused",
    "--no-auto-restart",
    "--no-mirror",
    "--scene-only",
    "--help-panel",
];

/// Values of the kinds a user might type, known-good ones among them.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        "[ -~]{0,12}",
        "\\PC{0,8}",
        Just("ego_plan".to_string()),
        Just("checkpoint:ego_ours+shield".to_string()),
        Just("checkpoint:ego_ours,ego_plan".to_string()),
        Just("constant:1,random".to_string()),
        Just("uniform:-3,3".to_string()),
        Just("set:1,NaN".to_string()),
        Just("checkpoint:social_meta@0.5".to_string()),
        Just("random@2".to_string()),
        Just("64x40".to_string()),
        Just("0x0".to_string()),
        Just("1e309".to_string()),
        Just("-0.5".to_string()),
        Just("NaN".to_string()),
        (0u64..u64::MAX).prop_map(|v| v.to_string()),
    ]
}

fn argv() -> impl Strategy<Value = Vec<String>> {
    let pair = (proptest::sample::select(OPTIONS), value()).prop_map(|(k, v)| vec![k.to_string(), v]);
    let flag = proptest::sample::select(FLAGS).prop_map(|f| vec![f.to_string()]);
    prop_oneof![
        // Anything at all.
        proptest::collection::vec("\\PC{0,16}", 0..4),
        // Known options with random values.
        proptest::collection::vec(prop_oneof![3 => pair, 1 => flag], 0..5)
            .prop_map(|parts| parts.into_iter().flatten().collect()),
    ]
}

fn catalogue() -> Catalogue {
    Catalogue::scan(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../policies/checkpoints"))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn any_arguments_are_refused_with_a_message_or_run(args in argv()) {
        let full = std::iter::once("tjunction-app".to_string()).chain(args.iter().cloned());
        let cli = match Cli::try_parse_from(full) {
            Ok(cli) => cli,
            Err(e) => {
                prop_assert!(!e.to_string().trim().is_empty(), "{args:?}: an empty message");
                return Ok(());
            }
        };
        let mut o = match cli.options() {
            Ok(o) => o,
            Err(e) => {
                prop_assert!(!e.to_string().is_empty(), "{args:?}: an empty message");
                return Ok(());
            }
        };
        prop_assert!(o.speed.is_finite() && o.speed > 0.0, "speed {}", o.speed);
        // The sandbox built from them steps (a driver that cannot be
        // loaded is a message with a fallback, not a panic).
        o.playing = false;
        let mut app = SandboxApp::with_catalogue(o, catalogue());
        for _ in 0..3 {
            app.runner_mut().step_once();
        }
        prop_assert!(app.runner().errors().all(|e| !e.is_empty()));
    }
}
