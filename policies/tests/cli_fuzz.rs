//! The trainer's and the evaluator's scenario options, fuzzed through the
//! command line (in-process, `cli::run`): random values for every option
//! that sets a field of the scenario (`--con-prob`, `--deadlock-steps`,
//! `--reward`, `--fail-reward`, `--social`, `--social-episode-prob`,
//! `--learned-car-prob`, `--clear-road`, the seed; `eval`'s shield and its top speed) are refused with a message naming the option or the field, or
//! accepted and run: never a panic.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use proptest::prelude::*;
use tjunction_policies::cli::{parse_from, run};

/// What an option takes, for values near and beyond its range.
#[derive(Clone, Copy, Debug)]
enum Kind {
    Float,
    Int,
    Name,
    Flag,
}

fn value(kind: Kind) -> BoxedStrategy<String> {
    let anything = "[ -~]{0,10}".boxed();
    match kind {
        Kind::Float => prop_oneof![
            1 => anything,
            1 => proptest::sample::select(vec!["NaN", "inf", "-inf", "1e309", "-0.5", "1.5", "0", "1", "-1e-300"])
                .prop_map(String::from),
            2 => (-2.0f64..3.0).prop_map(|v| v.to_string()),
        ]
        .boxed(),
        Kind::Int => prop_oneof![
            1 => anything,
            1 => proptest::sample::select(vec!["-1", "0", "18446744073709551616", "1.5"]).prop_map(String::from),
            2 => (0u64..u64::MAX).prop_map(|v| v.to_string()),
            2 => (0u64..100).prop_map(|v| v.to_string()),
        ]
        .boxed(),
        Kind::Name => prop_oneof![
            1 => anything,
            2 => proptest::sample::select(vec![
                "idm", "meta", "meta_wo_guides", "a2c_u-1_3", "meta_u-3_3", "paper", "liu2022", "IDM", "", "meta ",
            ])
            .prop_map(String::from),
        ]
        .boxed(),
        Kind::Flag => Just(String::new()).boxed(),
    }
}

/// The scenario's options of `eval` and of `train-ego`.
const EVAL: &[(&str, Kind)] = &[
    ("--con-prob", Kind::Float),
    ("--social", Kind::Name),
    ("--seed", Kind::Int),
    ("--shield-top-speed", Kind::Float),
    ("--shield", Kind::Flag),
];
const TRAIN: &[(&str, Kind)] = &[
    ("--con-prob", Kind::Float),
    ("--deadlock-steps", Kind::Int),
    ("--reward", Kind::Name),
    ("--fail-reward", Kind::Float),
    ("--social", Kind::Name),
    ("--social-episode-prob", Kind::Float),
    ("--learned-car-prob", Kind::Float),
    ("--clear-road", Kind::Flag),
    ("--seed", Kind::Int),
];

/// One to three distinct options of `keys`, each with a value of its kind.
fn options(keys: &'static [(&'static str, Kind)]) -> impl Strategy<Value = Vec<(String, String)>> {
    proptest::sample::subsequence(keys, 1..4).prop_flat_map(|picked| {
        picked
            .into_iter()
            .map(|(k, kind)| value(kind).prop_map(move |v| (k.to_string(), v)))
            .collect::<Vec<_>>()
    })
}

fn checkpoints() -> String {
    format!("{}/checkpoints", env!("CARGO_MANIFEST_DIR"))
}

/// Runs `argv`; an error must say which option or field it refuses.
fn refused_clearly_or_ran(argv: Vec<String>, keys: &[(String, String)]) -> Result<(), TestCaseError> {
    let outcome = parse_from(&argv)
        .map_err(|e| e.to_string())
        .and_then(|cli| run(cli).map_err(|e| format!("{e:#}")));
    if let Err(msg) = outcome {
        let named = keys.iter().any(|(k, _)| {
            let field = k.trim_start_matches("--").replace('-', "_");
            msg.contains(k.as_str()) || msg.contains(&field) || msg.contains(k.trim_start_matches("--"))
        });
        // clap quotes the token it could not take ("unexpected argument '-i'").
        let quoted = msg.contains("unexpected argument '");
        prop_assert!(
            named || quoted || msg.contains("social set") || msg.contains("reward"),
            "{argv:?}: the error does not name what it refuses: {msg}"
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn eval_refuses_a_bad_scenario_clearly_or_runs_it(keys in options(EVAL)) {
        let mut argv: Vec<String> = ["tjunction-policies", "eval", "--ego", "fast", "--episodes", "1"]
            .map(String::from)
            .to_vec();
        argv.extend(["--checkpoints".to_string(), checkpoints()]);
        for (k, v) in &keys {
            argv.push(k.clone());
            if !["--clear-road", "--shield"].contains(&k.as_str()) {
                argv.push(v.clone());
            }
        }
        refused_clearly_or_ran(argv, &keys)?;
    }

    #[test]
    fn train_ego_refuses_a_bad_scenario_clearly_or_trains_on_it(keys in options(TRAIN)) {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().display().to_string();
        let mut argv: Vec<String> = [
            "tjunction-policies", "train-ego", "--vae", "none", "--samples", "16", "--envs", "2", "--steps", "8",
            "--hidden", "8", "--eval-episodes", "0", "--quiet", "--inputs",
        ]
        .map(String::from)
        .to_vec();
        argv.extend([checkpoints(), "--checkpoints".into(), d.clone(), "--reports".into(), d]);
        for (k, v) in &keys {
            argv.push(k.clone());
            if !["--clear-road", "--shield"].contains(&k.as_str()) {
                argv.push(v.clone());
            }
        }
        refused_clearly_or_ran(argv, &keys)?;
    }
}
