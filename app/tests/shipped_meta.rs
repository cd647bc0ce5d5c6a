//! The shipped guided meta-policy drives the social cars, and a car's β
//! slider changes what that policy does for that car while the episode runs.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use common::{drag_beta_slider, entering_car, harness, options};
use egui_kittest::kittest::Queryable;
use tjunction_app::drivers::{EgoChoice, ExternalChoice, SocialChoice};
use tjunction_core::sim::Driver;

fn shipped_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/checkpoints")
}

/// Drags car `slot`'s slider to the right (`right`) or left end; returns the
/// policy's action probabilities for that car after one more step.
fn probs_after_drag(right: bool) -> (usize, f64, [f32; 3]) {
    let mut o = options(21);
    o.checkpoint_dir = shipped_dir();
    o.ego = EgoChoice::Constant(0);
    o.social = SocialChoice {
        external: Some(ExternalChoice::Checkpoint("social_meta".into())),
        share: 1.0,
    };
    let mut h = harness(o, 0.1);
    h.run();
    assert!(
        h.state().runner().social_policy().is_some(),
        "the shipped social_meta checkpoint loads"
    );
    for _ in 0..5 {
        h.state_mut().runner_mut().step_once();
    }
    h.run();
    let slot = entering_car(h.state());
    assert_eq!(
        h.state().runner().world().driver(slot),
        Driver::External,
        "the car is driven by the policy"
    );
    drag_beta_slider(&mut h, slot, right);
    let beta = h.state().runner().world().beta(slot);
    h.state_mut().runner_mut().step_once();
    h.run();
    let p = h
        .state()
        .runner()
        .social_policy()
        .unwrap()
        .probs(0, slot)
        .expect("probabilities for the car");
    (slot, beta, p)
}

#[test]
fn sliders_drive_the_shipped_meta_policy() {
    let (slot_a, beta_a, pa) = probs_after_drag(false);
    let (slot_b, beta_b, pb) = probs_after_drag(true);
    assert_eq!(slot_a, slot_b, "same seed, same car");
    assert_eq!((beta_a, beta_b), (-3.0, 3.0));
    // Same state, different β: the meta-policy must act differently.
    let diff: f32 = pa.iter().zip(&pb).map(|(a, b)| (a - b).abs()).sum();
    assert!(diff > 1e-3, "β had no effect on the meta-policy: {pa:?} vs {pb:?}");
}

/// Car `slot`'s action probabilities under the shipped `a2c_u-3_3` set
/// after its slider is dragged to one end, and the β it got.
fn a2c_probs_after_drag(right: bool) -> (usize, f64, [f32; 3], Vec<f64>) {
    let set = tjunction_app::social_sets::find("a2c_u-3_3").unwrap();
    let mut o = options(21);
    o.checkpoint_dir = shipped_dir();
    o.ego = EgoChoice::Constant(0);
    o.social = set.social();
    o.beta = set.beta_dist();
    let mut h = harness(o, 0.1);
    h.run();
    assert!(
        h.state().runner().social_policy().is_some(),
        "the shipped A2C networks load as one set: {:?}",
        h.state().runner().errors().collect::<Vec<_>>()
    );
    for _ in 0..5 {
        h.state_mut().runner_mut().step_once();
    }
    h.run();
    let w = h.state().runner().world();
    let spawned: Vec<f64> = (1..=12).filter(|&s| w.is_present(s)).map(|s| w.beta(s)).collect();
    let slot = entering_car(h.state());
    drag_beta_slider(&mut h, slot, right);
    let beta = h.state().runner().world().beta(slot);
    h.state_mut().runner_mut().step_once();
    h.run();
    let p = h
        .state()
        .runner()
        .social_policy()
        .unwrap()
        .probs(0, slot)
        .expect("probabilities for the car");
    (slot, beta, p, spawned)
}

#[test]
fn an_a2c_car_dragged_across_the_dial_is_handed_to_another_network() {
    let (slot_a, beta_a, pa, spawned) = a2c_probs_after_drag(false);
    let (slot_b, beta_b, pb, _) = a2c_probs_after_drag(true);
    assert_eq!(slot_a, slot_b, "same seed, same car");
    assert_eq!((beta_a, beta_b), (-3.0, 3.0));
    assert!(!spawned.is_empty());
    assert!(
        spawned.iter().all(|b| b.fract() == 0.0 && (-3.0..=3.0).contains(b)),
        "new cars draw integer β: {spawned:?}"
    );
    // The A2C networks take no β input: only a different network can
    // change what the car does in the same state.
    let diff: f32 = pa.iter().zip(&pb).map(|(a, b)| (a - b).abs()).sum();
    assert!(diff > 1e-3, "the β = -3 and +3 networks act alike: {pa:?} vs {pb:?}");
}

#[test]
fn the_inspector_shows_the_shipped_egos_inferred_traits() {
    let mut o = options(5);
    o.checkpoint_dir = shipped_dir();
    o.ego = EgoChoice::Checkpoint("ego_liu2022".into());
    o.inspect = Some(0);
    let mut h = harness(o, 0.1);
    h.run();
    // The VAE refreshes the latents every 20 steps; the ego waits at first.
    for _ in 0..21 {
        h.state_mut().runner_mut().step_once();
    }
    h.run();
    let z = h
        .state()
        .runner()
        .ego_latents()
        .expect("ego_liu2022 infers traits")
        .to_vec();
    let w = h.state().runner().world();
    assert!(
        (1..=12).any(|s| w.is_present(s) && z[2 * (s - 1)] != 0.0),
        "some car has a latent: {z:?}"
    );
    assert!(h.query_by_label_contains("inferred latent traits").is_some());
    assert!(h.query_by_label_contains("z₁").is_some(), "the latent table is shown");
}
