//! The β dial changes whether a car yields to the ego: with the shipped
//! learned ego and the shipped guided meta-policy driving every social car,
//! the same seeded scene is run twice, once with the car that the ego must
//! let pass dragged to β = −3 on its slider and once to β = +3, and the two
//! runs read from the state end differently for the ego.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use common::{drag_beta_slider, harness, options, shipped_dir};
use tjunction_app::drivers::{EgoChoice, ExternalChoice, SocialChoice};
use tjunction_core::sim::geometry::{self, SIDE_ROAD};
use tjunction_core::sim::{AgentEvent, Driver, EGO, Lane, N_SLOTS, Outcome};

/// The scene's seed. With the shipped checkpoints, seed 0 is a scene where
/// the car's β decides the episode (see the test's comment for the values).
const SEED: u64 = 0;
/// Step budget per run (the shipped ego ends this scene within ~100 steps).
const MAX_STEPS: u32 = 400;
/// The smallest difference in clearance that counts as a different gap: a
/// tenth of a car length, far above numerical noise.
const MIN_GAP_DIFFERENCE: f64 = 0.5;

/// What one run of the scene did, read from the world after every step.
#[derive(Debug)]
struct Run {
    /// The car whose slider was dragged.
    slot: usize,
    /// Its β after the drag.
    beta: f64,
    /// How the episode ended (None: still running after `MAX_STEPS`).
    outcome: Option<Outcome>,
    /// Steps taken.
    steps: u32,
    /// Whether the ego's collision was with this car.
    hit_by_car: bool,
    /// Minimum distance between the ego's box and the car's box while the
    /// car was on the road (0: they touched).
    min_clearance: f64,
    /// Who crossed first: "ego" when the ego's centre left the lower lane
    /// while the car was still east of the side road, "car" when the car
    /// passed the ego's path first, "neither" otherwise.
    first: &'static str,
}

/// Runs the scene with `SEED`, dragging the chosen car's β slider to its
/// right end (`cooperative`, β = +3) or left end (β = −3) before the first
/// step.
fn run_scene(cooperative: bool) -> Run {
    let mut o = options(SEED);
    o.checkpoint_dir = shipped_dir();
    o.ego = EgoChoice::Checkpoint("ego_liu2022".into());
    o.social = SocialChoice {
        external: Some(ExternalChoice::Checkpoint("social_meta".into())),
        share: 1.0,
    };
    let mut h = harness(o, 0.1);
    h.run();
    let runner = h.state().runner();
    assert!(runner.ego_is_learned(), "the shipped ego_liu2022 checkpoint loads");
    assert!(
        runner.social_policy().is_some(),
        "the shipped social_meta checkpoint loads"
    );

    // The car the ego must let pass: the lower-lane car nearest to the
    // ego's crossing that has not reached it yet (lower-lane cars drive
    // towards −x; the side road ends at x = 2).
    let w = runner.world();
    let slot = (1..N_SLOTS)
        .filter(|s| w.is_present(*s) && Lane::of_y(w.position(*s).y) == Lane::Lower && w.position(*s).x > SIDE_ROAD.1.x)
        .min_by(|a, b| w.position(*a).x.total_cmp(&w.position(*b).x))
        .expect("a lower-lane car approaches the ego's crossing");
    assert_eq!(w.driver(slot), Driver::External, "the car is driven by the meta-policy");

    drag_beta_slider(&mut h, slot, cooperative);
    let beta = h.state().runner().world().beta(slot);

    let mut run = Run {
        slot,
        beta,
        outcome: None,
        steps: 0,
        hit_by_car: false,
        min_clearance: f64::INFINITY,
        first: "neither",
    };
    let mut gone = false;
    let runner = h.state_mut().runner_mut();
    while runner.world().step_count() < MAX_STEPS && runner.step_once() {
        let w = runner.world();
        let out = w.last_step();
        // Once the car has left the road (a later car may reuse its slot),
        // only the outcome is still recorded.
        gone |= !w.is_present(slot) || out.spawned[slot];
        if gone {
            run.outcome = out.outcome;
            if w.is_done() {
                break;
            }
            continue;
        }
        let car = w.position(slot);
        let (_, _, d) = geometry::closest_points(&w.ego_corners(), &geometry::aabb_corners(car));
        run.min_clearance = run.min_clearance.min(d);
        if run.first == "neither" {
            if car.x < w.position(EGO).x {
                run.first = "car";
            } else if Lane::of_y(w.position(EGO).y) == Lane::Upper && car.x > SIDE_ROAD.1.x {
                run.first = "ego";
            }
        }
        if out.outcome == Some(Outcome::Collision) {
            run.hit_by_car = out.event[slot] == AgentEvent::Failed;
        }
        run.outcome = out.outcome;
        if w.is_done() {
            break;
        }
    }
    run.steps = runner.world().step_count();
    assert!(runner.errors().next().is_none(), "the drivers ran without errors");
    run
}

#[test]
fn dragging_a_cars_beta_changes_whether_it_yields_to_the_ego() {
    let aggressive = run_scene(false);
    let cooperative = run_scene(true);
    eprintln!("seed {SEED}, β = −3: {aggressive:?}");
    eprintln!("seed {SEED}, β = +3: {cooperative:?}");
    assert_eq!(aggressive.slot, cooperative.slot, "same seed, same car");
    assert_eq!(
        (aggressive.beta, cooperative.beta),
        (-3.0, 3.0),
        "the drags reach the slider's ends"
    );

    // Direction asserted: a cooperative car (β = +3, rewarded for the ego's
    // reward) leaves the ego at least MIN_GAP_DIFFERENCE more room than an
    // aggressive one (β = −3) does. This holds for any social driver whose
    // β matters in the intended sense, and fails if β has no effect (both
    // runs are then identical). With the shipped checkpoints of 2026-12-21
    // (the 24M meta-policy; measured on seed 0, car 4): at β = −3 the car
    // crosses first, passing 0.61 m from the ego, which then collides with
    // another car (step 103); at β = +3 it holds back, the ego crosses first
    // and reaches its goal (step 83, clearance 1.93 m). With those of
    // 2026-12-16: at β = −3 the car hit the ego (step 47, 0 m); at β = +3 the
    // ego crossed first (step 82, 1.97 m).
    assert!(
        cooperative.min_clearance >= aggressive.min_clearance + MIN_GAP_DIFFERENCE,
        "β = +3 should leave the ego a larger gap than β = −3: {:.2} m vs {:.2} m",
        cooperative.min_clearance,
        aggressive.min_clearance
    );
}
