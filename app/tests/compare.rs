//! Compare mode through the egui_kittest harness (no renderer): the first
//! screen loads both shipped egos in worlds with the same traffic, a β slider
//! moves the same car in both worlds, the worlds step in lockstep (the
//! social cars of both in one batch give what each world alone gives), they
//! restart together and count per ego, and compare mode, the second ego and
//! the social set are switched from the drivers panel.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use common::{drag_beta_slider, entering_car, first_screen, harness, options, shipped_dir};
use egui::Key;
use egui_kittest::kittest::Queryable;
use tjunction_app::drivers::EgoChoice;
use tjunction_app::help::HELP_TITLE;
use tjunction_app::runner::{MAX_SPEED, Runner};
use tjunction_app::social_sets;
use tjunction_core::sim::{BetaDist, N_SLOTS, World};

/// The social cars of `w` (slot, position, velocity, β), bit for bit.
fn traffic(w: &World) -> Vec<(usize, [u64; 5])> {
    (1..N_SLOTS)
        .filter(|s| w.is_present(*s))
        .map(|s| {
            let (p, v) = (w.position(s), w.velocity(s));
            (s, [p.x, p.y, v.x, v.y, w.beta(s)].map(f64::to_bits))
        })
        .collect()
}

#[test]
fn the_first_screen_compares_the_shipped_egos_in_the_same_traffic() {
    let mut h = harness(first_screen(0), 0.1);
    h.run();
    let r = h.state().runner();
    assert!(r.is_compare());
    assert_eq!(
        r.ego_choices(),
        [
            EgoChoice::Checkpoint("ego_liu2022".into()),
            EgoChoice::Checkpoint("ego_ours".into())
        ]
    );
    assert!(r.seats().iter().all(|s| s.is_learned()), "both egos load");
    assert!(r.social_policy().is_some(), "social_meta loads");
    assert_eq!(
        social_sets::current(r.social_choice(), r.beta_dist()).map(|s| s.name),
        Some("meta")
    );
    assert_eq!(r.errors().count(), 0, "{:?}", r.errors().collect::<Vec<_>>());
    assert_eq!(traffic(&r.worlds()[0]), traffic(&r.worlds()[1]));
    // Each view is headed by its ego and its counters, and the caption says
    // what to try.
    assert!(h.query_by_label_contains("Same traffic, 2 egos").is_some());
}

#[test]
fn a_beta_slider_moves_the_same_car_in_both_worlds() {
    let mut h = harness(first_screen(0), 0.1);
    h.run();
    for _ in 0..5 {
        h.state_mut().runner_mut().step_once();
    }
    h.run();
    let slot = entering_car(h.state());
    for right in [true, false] {
        drag_beta_slider(&mut h, slot, right);
        let want = if right { 3.0 } else { -3.0 };
        let worlds = h.state().runner().worlds();
        assert_eq!(worlds.len(), 2);
        for (i, w) in worlds.iter().enumerate() {
            assert!(w.is_present(slot), "car {slot} in world {i}");
            assert_eq!(w.beta(slot), want, "car {slot}'s β in world {i}");
        }
    }
}

#[test]
fn batched_lockstep_worlds_are_each_what_one_world_alone_is() {
    // The same ego twice: nothing differs, so both worlds stay bit for bit
    // the same, and the same as the one world of a single view, through a
    // whole episode (the social cars of both worlds run in one batch).
    let cat = tjunction_app::checkpoints::Catalogue::scan(&shipped_dir());
    let set = &social_sets::SOCIAL_SETS[0];
    let ego = EgoChoice::Checkpoint("ego_liu2022".into());
    let mut pair = Runner::with_egos(3, vec![ego.clone(), ego.clone()], set.social(), set.beta_dist(), &cat).unwrap();
    let mut single = Runner::new(3, ego, set.social(), set.beta_dist(), &cat).unwrap();
    assert_eq!(pair.errors().count(), 0);
    let mut steps = 0;
    while single.step_once() {
        assert!(pair.step_once());
        steps += 1;
        let [a, b] = pair.worlds() else { unreachable!() };
        assert_eq!(a.state_hash(), b.state_hash(), "step {steps}");
        assert_eq!(a.state_hash(), single.world().state_hash(), "step {steps}");
    }
    assert!(pair.all_done() && steps > 10, "{steps} steps");
}

#[test]
fn worlds_restart_together_and_count_each_ego_at_fast_forward() {
    // A waiting ego beside one that drives on, among random drivers (one
    // copy per world from the same seed).
    let mut o = options(4);
    o.ego = EgoChoice::Constant(0);
    o.compare = vec![EgoChoice::Constant(2)];
    o.social = "random@0.5".parse().unwrap();
    o.speed = MAX_SPEED;
    o.playing = true;
    let mut h = harness(o, 0.25);
    h.step();
    assert_eq!(h.state().runner().speed, MAX_SPEED);
    let mut seeds = vec![h.state().runner().seed()];
    for _ in 0..400 {
        h.step();
        let r = h.state().runner();
        if r.seed() != *seeds.last().unwrap() {
            assert!(r.worlds().iter().all(|w| w.step_count() < 64), "restarted together");
            assert_eq!(traffic(&r.worlds()[0]), traffic(&r.worlds()[1]));
            seeds.push(r.seed());
        }
        if seeds.len() > 3 {
            break;
        }
    }
    assert!(seeds.len() > 3, "episodes went by: {seeds:?}");
    let r = h.state().runner();
    let (a, b) = (r.seats()[0].stats(), r.seats()[1].stats());
    assert_eq!(a.total(), b.total(), "the same episodes for both egos");
    assert!(a.total() >= 3);
    assert_eq!(a.timeout, a.total(), "the waiting ego times out: {a:?}");
    assert!(b.timeout < b.total(), "the other one does not: {b:?}");
}

#[test]
fn compare_mode_and_the_social_set_are_switched_in_the_drivers_panel() {
    let mut o = options(6);
    o.checkpoint_dir = shipped_dir();
    o.ego = EgoChoice::Checkpoint("ego_liu2022".into());
    let mut h = harness(o, 0.1);
    h.run();
    assert!(!h.state().runner().is_compare());
    h.get_by_label("compare egos").click();
    h.run();
    let r = h.state().runner();
    assert!(r.is_compare());
    assert_eq!(r.ego_choices()[1], EgoChoice::Checkpoint("ego_ours".into()));
    assert!(h.query_by_label("ego 2").is_some(), "a driver list per ego");

    h.get_by_label(tjunction_app::driver_panel::SOCIAL_SET_LABEL).click();
    h.run();
    h.get_by_label("meta_u-3_3").click();
    h.run();
    let r = h.state().runner();
    assert_eq!(r.beta_dist(), &BetaDist::Uniform { lo: -3.0, hi: 3.0 });
    assert_eq!(r.social_choice(), &social_sets::find("meta_u-3_3").unwrap().social());
    assert!(r.social_policy().is_some());
    assert_eq!(traffic(&r.worlds()[0]), traffic(&r.worlds()[1]));

    // A car clicked in the second view is inspected in that world.
    for _ in 0..20 {
        h.state_mut().runner_mut().step_once();
    }
    h.run();
    let slot = entering_car(h.state());
    let p = h.state().car_screen_pos_in(1, slot).expect("drawn in the second view");
    assert_ne!(Some(p), h.state().car_screen_pos_in(0, slot), "two views");
    h.hover_at(p);
    h.drag_at(p);
    h.drop_at(p);
    h.run();
    assert_eq!(h.state().selected(), Some(slot));
    assert_eq!(h.state().selected_world(), Some(1));
    assert!(h.query_by_label_contains("in world 2").is_some());

    h.get_by_label("compare egos").click();
    h.run();
    assert!(!h.state().runner().is_compare());
}

#[test]
fn the_help_panel_opens_with_the_key_and_the_button() {
    let mut h = harness(options(1), 0.1);
    h.run();
    assert!(!h.state().help_open());
    assert!(h.query_by_label(HELP_TITLE).is_none());
    h.key_press(Key::Questionmark);
    h.run();
    assert!(h.state().help_open());
    assert!(h.query_by_label(HELP_TITLE).is_some());
    assert!(h.query_by_label_contains("β, a car's preference").is_some());
    h.key_press(Key::F1);
    h.run();
    assert!(!h.state().help_open());
    h.get_by_label(tjunction_app::controls::HELP_BUTTON).click();
    h.run();
    assert!(h.state().help_open());
}
