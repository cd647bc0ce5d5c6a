//! A learned ego checkpoint written the way the trainer writes one loads
//! through the app's loader, drives the ego and shows its action
//! probabilities in the inspector; the same weights under a manifest that
//! claims another network size fail with a shape error and the app falls
//! back to the constant ego.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use common::{harness, options, scratch_dir};
use egui_kittest::kittest::Queryable;
use std::path::Path;
use tjunction_app::drivers::{EgoChoice, EgoDriver};
use tjunction_core::agents::{EgoModel, EgoModelConfig};
use tjunction_core::nets::checkpoint;
use tjunction_core::nets::inputs::ego_config;
use tjunction_core::nets::manifest::Manifest;

fn config(hidden: usize) -> EgoModelConfig {
    EgoModelConfig {
        policy: ego_config(hidden),
        vae: None,
        refresh_every: 20,
        labels: None,
    }
}

/// Writes checkpoint `name`: weights of a `weights_hidden` network under a
/// manifest that says `manifest_hidden`.
fn write_ego(dir: &Path, name: &str, weights_hidden: usize, manifest_hidden: usize) {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    EgoModel::new(&config(weights_hidden), vb).unwrap();
    let bytes = checkpoint::to_bytes(&varmap).unwrap();
    let manifest = Manifest {
        name: name.into(),
        kind: "ego".into(),
        model: serde_json::to_value(config(manifest_hidden)).unwrap(),
        command: "test".into(),
        git_rev: String::new(),
        seed: 0,
        samples: 0,
        wall_time_s: 0.0,
        evaluation: serde_json::Value::Null,
        notes: serde_json::Value::Null,
    };
    std::fs::write(dir.join(format!("{name}.safetensors")), bytes).unwrap();
    std::fs::write(dir.join(format!("{name}.json")), manifest.to_json()).unwrap();
}

#[test]
fn a_learned_ego_loads_drives_and_reports_probabilities() {
    let dir = scratch_dir("learned-ego");
    write_ego(&dir, "ego_small", 16, 16);
    let mut o = options(9);
    o.checkpoint_dir = dir.clone();
    o.ego = EgoChoice::Checkpoint("ego_small".into());
    let mut h = harness(o, 0.1);
    h.run();
    assert_eq!(
        h.state().runner().errors().count(),
        0,
        "{:?}",
        h.state().runner().errors().collect::<Vec<_>>()
    );
    assert!(matches!(h.state().runner().ego_driver(), EgoDriver::Policy(_)));
    for _ in 0..3 {
        h.get_by_label("Step").click();
        h.run();
    }
    assert_eq!(h.state().runner().world().step_count(), 3);
    let p = h
        .state()
        .runner()
        .ego_probs()
        .expect("a learned ego reports probabilities");
    assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-4, "{p:?}");
    h.state_mut().select(Some(0));
    h.run();
    assert!(
        h.query_by_label_contains("no trait inference for this driver")
            .is_some()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_wrongly_shaped_checkpoint_shows_the_shape_error() {
    let dir = scratch_dir("wrong-shape");
    write_ego(&dir, "ego_liar", 16, 32);
    let mut o = options(9);
    o.checkpoint_dir = dir.clone();
    o.ego = EgoChoice::Checkpoint("ego_liar".into());
    let mut h = harness(o, 0.1);
    h.run();
    let err = h
        .query_by_label_contains("ego: cannot load checkpoint `ego_liar`")
        .and_then(|n| n.value())
        .expect("error shown");
    assert!(err.contains("shape"), "{err}");
    assert!(err.contains("using the constant 3 m/s ego instead"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
