//! The headless screenshot command writes a PNG of the requested size whose
//! pixels are not all one colour. Needs a wgpu adapter (lavapipe:
//! `WGPU_BACKEND=vulkan`).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

#[test]
fn screenshot_writes_a_png_of_the_requested_size() {
    let dir = std::env::temp_dir().join(format!("tjunction-app-{}-shot", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("shot.png");
    let status = Command::new(env!("CARGO_BIN_EXE_tjunction-app"))
        .args(["--screenshot"])
        .arg(&out)
        .args([
            "--seed",
            "3",
            "--steps",
            "40",
            "--size",
            "640x360",
            "--ego",
            "constant:1",
        ])
        .args(["--social", "random@0.5", "--checkpoints"])
        .arg(&dir)
        .status()
        .unwrap();
    assert!(status.success());
    let img = image::open(&out).unwrap().to_rgba8();
    assert_eq!((img.width(), img.height()), (640, 360));
    let first = img.get_pixel(0, 0);
    let distinct = img.pixels().filter(|p| *p != first).count();
    assert!(distinct > 1000, "only {distinct} pixels differ from the first");

    // Too small for the side panels: the control bar and the scene only.
    let small = dir.join("small.png");
    let status = Command::new(env!("CARGO_BIN_EXE_tjunction-app"))
        .arg("--screenshot")
        .arg(&small)
        .args(["--steps", "5", "--size", "240x150", "--checkpoints"])
        .arg(&dir)
        .status()
        .unwrap();
    assert!(status.success());
    let img = image::open(&small).unwrap();
    assert_eq!((img.width(), img.height()), (240, 150));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_arguments_are_refused_cleanly() {
    for args in [
        vec!["--ego", "fly"],
        vec!["--beta", "uniform:3,-3"],
        vec!["--screenshot", "x.png", "--size", "big"],
        vec!["--speed", "1000", "--screenshot", "x.png"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_tjunction-app"))
            .args(&args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
