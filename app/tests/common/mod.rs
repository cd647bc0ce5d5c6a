//! Shared helpers of the app's integration tests: app options that do not
//! depend on the machine, harnesses with and without the wgpu renderer, and
//! scratch directories.

#![allow(dead_code)]

use egui_kittest::Harness;
use std::path::PathBuf;
use tjunction_app::drivers::EgoChoice;
use tjunction_app::options::CHECKPOINT_SUBDIR;
use tjunction_app::{AppOptions, SandboxApp};

/// Snapshot size (points = pixels).
pub const SIZE: (f32, f32) = (800.0, 500.0);

/// Options for a paused app with seed `seed`, a constant 0.5 m/s ego and
/// a checkpoint directory that does not exist (its message is the same on
/// every machine).
pub fn options(seed: u64) -> AppOptions {
    AppOptions {
        seed,
        checkpoint_dir: PathBuf::from("no-checkpoints-here"),
        ego: EgoChoice::Constant(1),
        playing: false,
        ..AppOptions::default()
    }
}

/// A harness without a renderer (interaction tests), one frame = `step_dt` s.
pub fn harness(options: AppOptions, step_dt: f32) -> Harness<'static, SandboxApp> {
    Harness::builder()
        .with_size(egui::vec2(SIZE.0, SIZE.1))
        .with_pixels_per_point(1.0)
        .with_step_dt(step_dt)
        .build_ui_state(|ui, app: &mut SandboxApp| app.ui(ui), SandboxApp::new(options))
}

/// A harness that renders with wgpu (snapshot tests).
pub fn wgpu_harness(options: AppOptions) -> Harness<'static, SandboxApp> {
    wgpu_harness_sized(options, SIZE)
}

/// A harness that renders with wgpu at `size` points (snapshot tests).
pub fn wgpu_harness_sized(options: AppOptions, size: (f32, f32)) -> Harness<'static, SandboxApp> {
    Harness::builder()
        .with_size(egui::vec2(size.0, size.1))
        .with_pixels_per_point(1.0)
        .with_step_dt(0.1)
        .with_render_cursor(false)
        .wgpu()
        .build_ui_state(|ui, app: &mut SandboxApp| app.ui(ui), SandboxApp::new(options))
}

/// The shipped checkpoints, as a path relative to the crate (tests run
/// there), so that what the panel shows of it is the same on every machine.
pub fn shipped_dir() -> PathBuf {
    PathBuf::from("..").join(CHECKPOINT_SUBDIR)
}

/// The first screen (compare mode: `ego_liu2022` beside `ego_ours` among the
/// set `meta`) with the shipped checkpoints and `seed`, paused.
pub fn first_screen(seed: u64) -> AppOptions {
    AppOptions {
        seed,
        checkpoint_dir: shipped_dir(),
        playing: false,
        ..AppOptions::first_screen()
    }
}

/// A fresh, empty scratch directory for test `name`.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tjunction-app-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The first social car on the road.
pub fn first_car(app: &SandboxApp) -> usize {
    (1..tjunction_core::sim::N_SLOTS)
        .find(|s| app.runner().world().is_present(*s))
        .expect("a social car on the road")
}

/// The social car that entered last (furthest from leaving), so it stays
/// on the road for a while.
pub fn entering_car(app: &SandboxApp) -> usize {
    let w = app.runner().world();
    (1..tjunction_core::sim::N_SLOTS)
        .filter(|s| w.is_present(*s))
        .min_by(|a, b| {
            let key = |s: usize| w.position(s).x * w.direction(s);
            key(*a).total_cmp(&key(*b))
        })
        .expect("a social car on the road")
}

/// Drags car `slot`'s β slider past its right end (`right`) or its left
/// end, as a person would, and lets the app take the drop.
pub fn drag_beta_slider(h: &mut Harness<'static, SandboxApp>, slot: usize, right: bool) {
    use egui_kittest::kittest::Queryable;
    let rect = h.get_by_label(&tjunction_app::sliders::slider_label(slot)).rect();
    let x = if right { rect.right() + 20.0 } else { rect.left() - 20.0 };
    let to = egui::pos2(x, rect.center().y);
    h.hover_at(rect.center());
    h.drag_at(rect.center());
    h.hover_at(to);
    h.drop_at(to);
    h.run();
}
