//! The shipped guided meta-policy drives the social cars, and a car's β
//! slider changes what that policy does for that car while the episode runs.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use common::{drag_beta_slider, entering_car, harness, options, shipped_dir};
use egui_kittest::kittest::Queryable;
use tjunction_app::drivers::{EgoChoice, ExternalChoice, SocialChoice};
use tjunction_core::sim::{BetaDist, Driver};

/// What a drag showed: the car, the β it got, the policy's action
/// probabilities for it one step later, and the β of every car present
/// before the drag.
struct Drag {
    slot: usize,
    beta: f64,
    probs: [f32; 3],
    spawned: Vec<f64>,
}

/// Starts seed 21 with `social` (β from `beta`) among the shipped
/// checkpoints, drags the entering car's slider to the right (`right`) or
/// left end and steps once.
fn probs_after_drag(social: SocialChoice, beta: BetaDist, right: bool) -> Drag {
    let mut o = options(21);
    o.checkpoint_dir = shipped_dir();
    o.ego = EgoChoice::Constant(0);
    o.social = social;
    o.beta = beta;
    let mut h = harness(o, 0.1);
    h.run();
    assert!(
        h.state().runner().social_policy().is_some(),
        "the shipped social checkpoints load: {:?}",
        h.state().runner().errors().collect::<Vec<_>>()
    );
    for _ in 0..5 {
        h.state_mut().runner_mut().step_once();
    }
    h.run();
    let w = h.state().runner().world();
    let spawned = (1..=12).filter(|&s| w.is_present(s)).map(|s| w.beta(s)).collect();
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
    let probs = h
        .state()
        .runner()
        .social_policy()
        .unwrap()
        .probs(0, slot)
        .expect("probabilities for the car");
    Drag {
        slot,
        beta,
        probs,
        spawned,
    }
}

fn meta_drag(right: bool) -> Drag {
    let social = SocialChoice {
        external: Some(ExternalChoice::Checkpoint("social_meta".into())),
        share: 1.0,
    };
    probs_after_drag(social, options(21).beta, right)
}

fn a2c_drag(right: bool) -> Drag {
    let set = tjunction_app::social_sets::find("a2c_u-3_3").unwrap();
    probs_after_drag(set.social(), set.beta_dist(), right)
}

/// Asserts that the car's action probabilities differ between the two
/// drags (same car, same state), saying `what` otherwise.
fn assert_acts_differently(a: &Drag, b: &Drag, what: &str) {
    let diff: f32 = a.probs.iter().zip(&b.probs).map(|(x, y)| (x - y).abs()).sum();
    assert!(diff > 1e-3, "{what}: {:?} vs {:?}", a.probs, b.probs);
}

#[test]
fn sliders_drive_the_shipped_meta_policy() {
    let (a, b) = (meta_drag(false), meta_drag(true));
    assert_eq!(a.slot, b.slot, "same seed, same car");
    assert_eq!((a.beta, b.beta), (-3.0, 3.0));
    // Same state, different β: the meta-policy must act differently.
    assert_acts_differently(&a, &b, "β had no effect on the meta-policy");
}

#[test]
fn an_a2c_car_dragged_across_the_dial_is_handed_to_another_network() {
    let (a, b) = (a2c_drag(false), a2c_drag(true));
    assert_eq!(a.slot, b.slot, "same seed, same car");
    assert_eq!((a.beta, b.beta), (-3.0, 3.0));
    assert!(!a.spawned.is_empty());
    assert!(
        a.spawned.iter().all(|b| b.fract() == 0.0 && (-3.0..=3.0).contains(b)),
        "new cars draw integer β: {:?}",
        a.spawned
    );
    // The A2C networks take no β input: only a different network can
    // change what the car does in the same state.
    assert_acts_differently(&a, &b, "the β = -3 and +3 networks act alike");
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
