//! How fast the desktop viewer runs with learned drivers: the first screen
//! (compare mode, `ego_liu2022` beside `ego_ours`, every social car driven by
//! `social_meta`) and one ego alone, at 1× and at the fastest speed, each for
//! a few seconds of 60 Hz frames through the app's own frame (layout,
//! tessellation and the simulation with the window's time budget; no GPU
//! draw). Prints a table: the frame's cost, the frames/s that allows (at most
//! 60, the display's), and the simulation steps/s and × real time at that
//! rate; then the simulation alone (lockstep steps/s without the UI).
//!
//! `cargo run --release -p tjunction-app --example fast_forward [-- SECONDS]`
//! (run it on an idle machine; the browser's figures come from
//! `python3 web/browser_test.py --measure`).

use egui_kittest::Harness;
use std::time::Instant;
use tjunction_app::options::default_checkpoint_dir;
use tjunction_app::runner::{MAX_SPEED, Runner};
use tjunction_app::{AppOptions, SandboxApp};

/// The display's frame rate.
const HZ: f64 = 60.0;
/// The simulator's step (s).
const DT: f64 = 0.1;

fn options(compare: bool, speed: f64) -> AppOptions {
    let mut o = AppOptions {
        checkpoint_dir: default_checkpoint_dir(),
        speed,
        ..AppOptions::first_screen()
    };
    if !compare {
        o.compare.clear();
    }
    o
}

/// (frame cost in s, lockstep steps per frame) over `seconds` of frames.
fn frames(compare: bool, speed: f64, seconds: f64) -> (f64, f64) {
    let mut app = SandboxApp::new(options(compare, speed));
    for e in app.runner().errors() {
        eprintln!("warning: {e}");
    }
    let start = Instant::now();
    app.set_clock(Box::new(move || start.elapsed().as_secs_f64()));
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 760.0))
        .with_step_dt(1.0 / HZ as f32)
        .build_ui_state(|ui, app: &mut SandboxApp| app.ui(ui), app);
    for _ in 0..30 {
        h.step();
    }
    let n = (seconds * HZ) as usize;
    let steps0 = h.state().runner().total_steps();
    let t0 = Instant::now();
    for _ in 0..n {
        h.step();
    }
    let cost = t0.elapsed().as_secs_f64() / n as f64;
    let steps = (h.state().runner().total_steps() - steps0) as f64 / n as f64;
    (cost, steps)
}

/// Lockstep steps/s of the simulation alone, over `seconds`.
fn simulation(compare: bool, seconds: f64) -> f64 {
    let o = options(compare, 1.0);
    let cat = tjunction_app::checkpoints::Catalogue::scan(&o.checkpoint_dir);
    let Ok(mut r) = Runner::with_egos(0, o.egos(), o.social, o.beta, &cat) else {
        return f64::NAN;
    };
    let t0 = Instant::now();
    let (steps, took) = r.step_for(seconds, &|| t0.elapsed().as_secs_f64());
    steps as f64 / took
}

fn main() {
    tjunction_app::process::own_the_threads();
    let seconds: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5.0);
    println!("| scene | speed | frame cost (ms, no GPU draw) | frames/s | steps/s | × real time |");
    println!("|---|---|---|---|---|---|");
    for (compare, label) in [
        (true, "compare, 2 egos, every car learned"),
        (false, "one ego, every car learned"),
    ] {
        for speed in [1.0, MAX_SPEED] {
            let (cost, steps) = frames(compare, speed, seconds);
            let fps = (1.0 / cost).min(HZ);
            println!(
                "| {label} | {speed}× | {:.2} | {fps:.0} | {:.0} | {:.0}× |",
                cost * 1e3,
                steps * fps,
                steps * fps * DT
            );
        }
    }
    println!();
    for (compare, label) in [(true, "compare, 2 egos"), (false, "one ego")] {
        let s = simulation(compare, seconds);
        println!(
            "simulation alone, {label}, every car learned: {s:.0} lockstep steps/s ({:.0}× real time)",
            s * DT
        );
    }
}
