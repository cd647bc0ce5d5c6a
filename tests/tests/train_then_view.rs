//! Across the crates: the trainer (`tjunction-policies`) trains a tiny ego
//! and writes its checkpoint, the core loads it with its checks, and the
//! viewer (`tjunction-app`) drives the ego with it and shows its action
//! probabilities.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use clap::Parser;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use tjunction_app::drivers::EgoChoice;
use tjunction_app::{AppOptions, SandboxApp};
use tjunction_core::agents::{Role, load_policy};
use tjunction_policies::train::ego::{TrainEgoArgs, train_ego};

#[derive(Parser)]
struct Wrap {
    #[command(flatten)]
    args: TrainEgoArgs,
}

#[test]
fn a_freshly_trained_ego_drives_the_viewer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().display().to_string();
    let argv = [
        "x",
        "--name",
        "tiny_ego",
        "--vae",
        "none",
        "--samples",
        "256",
        "--envs",
        "4",
        "--steps",
        "8",
        "--hidden",
        "8",
        "--eval-episodes",
        "2",
        "--quiet",
        "--checkpoints",
        &d,
        "--reports",
        &d,
    ];
    train_ego(&Wrap::try_parse_from(argv).unwrap().args).unwrap();

    // The core loads what the trainer wrote, with every check.
    let (manifest, bytes) = tjunction_policies::checkpoint::read(dir.path(), "tiny_ego").unwrap();
    assert_eq!(manifest.samples, 256);
    assert!(load_policy(&manifest, &bytes, Role::Ego).is_ok());

    // The viewer drives the ego with it.
    let options = AppOptions {
        seed: 2,
        checkpoint_dir: dir.path().to_path_buf(),
        ego: EgoChoice::Checkpoint("tiny_ego".into()),
        playing: false,
        inspect: Some(0),
        ..AppOptions::default()
    };
    let mut h = Harness::builder()
        .with_size(egui::vec2(800.0, 500.0))
        .with_step_dt(0.1)
        .build_ui_state(|ui, app: &mut SandboxApp| app.ui(ui), SandboxApp::new(options));
    h.run();
    assert!(
        h.state().runner().ego_is_learned(),
        "the checkpoint loaded without error"
    );
    for _ in 0..3 {
        h.state_mut().runner_mut().step_once();
    }
    h.run();
    let p = h
        .state()
        .runner()
        .ego_probs()
        .expect("the learned ego reports its action probabilities");
    assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-4, "{p:?}");
    assert_eq!(h.state().runner().world().step_count(), 3);
    assert!(h.query_by_label_contains("action probabilities this step").is_some());
}
