//! Snapshot tests rendered with wgpu (lavapipe works): the initial scene,
//! the scene after seeded steps, the inspector open on a clicked car, and at
//! the window's size compare mode (the first screen: two shipped egos in the
//! same traffic), a β slider moved in both worlds, and the help panel.
//! Run with `WGPU_BACKEND=vulkan`; `UPDATE_SNAPSHOTS=1` rewrites the PNGs
//! under `tests/snapshots/`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use common::{drag_beta_slider, entering_car, first_screen, options, wgpu_harness, wgpu_harness_sized};
use egui_kittest::kittest::Queryable;

/// The desktop window's size (points = pixels).
const WINDOW: (f32, f32) = (1280.0, 760.0);

#[test]
fn initial_scene() {
    let mut h = wgpu_harness(options(7));
    h.run();
    assert_eq!(h.state().runner().world().step_count(), 0);
    h.snapshot("initial_scene");
}

#[test]
fn scene_after_seeded_steps() {
    let mut h = wgpu_harness(options(7));
    for _ in 0..60 {
        assert!(h.state_mut().runner_mut().step_once());
    }
    h.run();
    assert_eq!(h.state().runner().world().step_count(), 60);
    h.snapshot("after_60_steps");
}

#[test]
fn inspector_open_on_a_clicked_car() {
    let mut h = wgpu_harness(options(7));
    for _ in 0..20 {
        h.state_mut().runner_mut().step_once();
    }
    h.run();
    let slot = entering_car(h.state());
    let p = h.state().car_screen_pos(slot).expect("car is drawn");
    h.hover_at(p);
    h.drag_at(p);
    h.drop_at(p);
    h.run();
    assert_eq!(h.state().selected(), Some(slot));
    let title = tjunction_app::inspector::title(slot);
    assert!(h.query_by_label(&title).is_some(), "no window titled {title}");
    h.snapshot("inspector_open");
}

#[test]
fn compare_mode_with_two_egos() {
    let mut h = wgpu_harness_sized(first_screen(0), WINDOW);
    for _ in 0..40 {
        assert!(h.state_mut().runner_mut().step_once());
    }
    h.run();
    let r = h.state().runner();
    assert_eq!(r.worlds().len(), 2);
    assert!(r.seats().iter().all(|s| s.is_learned()));
    assert!(r.worlds().iter().all(|w| w.step_count() == 40));
    h.snapshot("compare_two_egos");
}

#[test]
fn compare_mode_beta_moved_in_both_worlds() {
    let mut h = wgpu_harness_sized(first_screen(0), WINDOW);
    for _ in 0..5 {
        h.state_mut().runner_mut().step_once();
    }
    h.run();
    let slot = entering_car(h.state());
    drag_beta_slider(&mut h, slot, false);
    for w in h.state().runner().worlds() {
        assert_eq!(w.beta(slot), -3.0, "the same car's β in both worlds");
    }
    for _ in 0..15 {
        h.state_mut().runner_mut().step_once();
    }
    h.state_mut().select(Some(slot));
    h.run();
    for w in h.state().runner().worlds() {
        assert!(!w.is_present(slot) || w.beta(slot) == -3.0);
    }
    h.snapshot("compare_beta_moved");
}

#[test]
fn help_panel() {
    let mut h = wgpu_harness_sized(first_screen(0), WINDOW);
    h.run();
    h.key_press(egui::Key::Questionmark);
    h.run();
    assert!(h.state().help_open());
    assert!(h.query_by_label(tjunction_app::help::HELP_TITLE).is_some());
    h.snapshot("help_panel");
}
