//! Snapshot tests rendered with wgpu (lavapipe works): the initial scene,
//! the scene after seeded steps, and the inspector open on a clicked car.
//! Run with `WGPU_BACKEND=vulkan`; `UPDATE_SNAPSHOTS=1` rewrites the PNGs
//! under `tests/snapshots/`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use common::{entering_car, options, wgpu_harness};
use egui_kittest::kittest::Queryable;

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
