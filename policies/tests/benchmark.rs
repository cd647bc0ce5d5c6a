//! `benchmark`: a shipped ego's row, through the benchmark, is its row of
//! the shipped `cross_eval.csv` to the last digit.

#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn a_shipped_ego_gets_its_cross_evaluation_row() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.csv");
    let checkpoints = root().join("checkpoints");
    tjunction_policies::cli::run_args([
        "benchmark",
        "--ego",
        "ego_liu2022",
        "--socials",
        "idm",
        "--checkpoints",
        checkpoints.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let got = std::fs::read_to_string(&out).unwrap();
    let shipped = std::fs::read_to_string(root().join("reports/cross_eval.csv")).unwrap();
    let row = shipped.lines().find(|l| l.starts_with("liu2022,idm,")).unwrap();
    assert_eq!(
        got.lines().collect::<Vec<_>>(),
        ["ego,social,success,collision,timeout,ood", row]
    );
    // An unknown ego fails before any episode, naming it.
    let e = tjunction_policies::cli::run_args([
        "benchmark",
        "--ego",
        "ego_nope",
        "--checkpoints",
        checkpoints.to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains("ego_nope"), "{e:#}");
}
