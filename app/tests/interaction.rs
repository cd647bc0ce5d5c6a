//! Interaction tests through the egui_kittest harness (no renderer):
//! sliders change a car's β in the simulation, play/pause/step drive the
//! step counter at the fixed dt whatever the frame rate, the manual ego
//! follows its keys, and broken checkpoints show their error and fall back.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use common::{drag_beta_slider, entering_car, harness, options, scratch_dir};
use egui::Key;
use egui_kittest::kittest::Queryable;
use tjunction_app::drivers::{EgoChoice, ExternalChoice, SocialChoice};
use tjunction_core::sim::N_SLOTS;

fn steps(h: &egui_kittest::Harness<'_, tjunction_app::SandboxApp>) -> u32 {
    h.state().runner().world().step_count()
}

#[test]
fn dragging_a_slider_changes_that_cars_beta() {
    let mut h = harness(options(11), 0.1);
    h.run();
    let slot = entering_car(h.state());
    let others: Vec<(usize, f64)> = (1..N_SLOTS)
        .filter(|s| *s != slot && h.state().runner().world().is_present(*s))
        .map(|s| (s, h.state().runner().world().beta(s)))
        .collect();
    assert!(!others.is_empty());
    drag_beta_slider(&mut h, slot, true);
    assert_eq!(h.state().runner().world().beta(slot), 3.0, "dragged to the right end");
    for (s, b) in others {
        assert_eq!(h.state().runner().world().beta(s), b, "car {s} untouched");
    }
    for s in 1..N_SLOTS {
        if s != slot && h.state().runner().world().is_present(s) {
            assert_eq!(h.state().runner().world().beta(s), 0.0, "car {s} untouched");
        }
    }
    // Back to the left end while the episode runs.
    h.state_mut().runner_mut().step_once();
    h.run();
    drag_beta_slider(&mut h, slot, false);
    assert_eq!(h.state().runner().world().beta(slot), -3.0);
}

#[test]
fn play_pause_and_step_drive_the_step_counter() {
    let mut h = harness(options(2), 0.1);
    h.run();
    assert_eq!(steps(&h), 0);
    h.run_steps(5);
    assert_eq!(steps(&h), 0, "paused: frames take no steps");
    h.get_by_label("Step").click();
    h.run();
    assert_eq!(steps(&h), 1);
    h.key_press(Key::ArrowRight);
    h.run();
    assert_eq!(steps(&h), 2);
    h.key_press(Key::Space);
    h.step();
    assert!(h.state().runner().playing);
    let before = steps(&h);
    h.run_steps(10);
    assert_eq!(steps(&h) - before, 10, "1x at 10 frames/s: one 0.1 s step per frame");
    h.get_by_label_contains("Pause").click();
    h.step();
    assert!(!h.state().runner().playing);
    let paused_at = steps(&h);
    h.run_steps(5);
    assert_eq!(steps(&h), paused_at);
    // Step pauses too, and R resets to the seed in the field.
    h.key_press(Key::R);
    h.run();
    assert_eq!(steps(&h), 0);
}

#[test]
fn steps_follow_time_not_frames() {
    // 20 frames/s: at 1x one 0.1 s step every other frame.
    let mut h = harness(options(2), 0.05);
    h.run();
    h.state_mut().runner_mut().playing = true;
    h.run_steps(20);
    assert_eq!(steps(&h), 10);
    h.state_mut().runner_mut().speed = 4.0;
    h.run_steps(20);
    assert_eq!(steps(&h), 10 + 40, "4x: two steps per frame");
    h.state_mut().runner_mut().speed = 0.25;
    h.run_steps(40);
    assert_eq!(steps(&h), 50 + 5, "0.25x: a step every 8 frames");
}

#[test]
fn manual_ego_follows_its_keys() {
    let mut o = options(2);
    o.ego = EgoChoice::Manual;
    let mut h = harness(o, 0.1);
    h.run();
    assert_eq!(h.state().runner().manual_action(), 0);
    h.key_press(Key::Num3);
    h.run();
    assert_eq!(h.state().runner().manual_action(), 2);
    h.key_press(Key::ArrowDown);
    h.run();
    assert_eq!(h.state().runner().manual_action(), 1);
    for _ in 0..5 {
        h.key_press(Key::ArrowRight);
    }
    h.run();
    assert_eq!(h.state().runner().last_ego_action(), 1);
    assert!(h.state().runner().world().velocity(0).length() > 0.0);
}

const MANIFEST: &str = r#"{
  "name": "NAME", "kind": "KIND", "model": {}, "command": "test", "git_rev": "x",
  "seed": 1, "samples": 0, "wall_time_s": 0.0
}"#;

fn write_checkpoint(dir: &std::path::Path, name: &str, kind: &str, weights: &[u8]) {
    let m = MANIFEST.replace("NAME", name).replace("KIND", kind);
    std::fs::write(dir.join(format!("{name}.json")), m).unwrap();
    std::fs::write(dir.join(format!("{name}.safetensors")), weights).unwrap();
}

#[test]
fn corrupt_checkpoints_show_their_error_and_fall_back() {
    let dir = scratch_dir("corrupt");
    write_checkpoint(&dir, "broken_social", "social_meta", b"these are not safetensors");
    write_checkpoint(&dir, "broken_ego", "ego", b"\xff\xff\xff\xff");
    // A valid (empty) safetensors file whose model cannot be built from it.
    write_checkpoint(&dir, "empty_ego", "ego", b"\x02\x00\x00\x00\x00\x00\x00\x00{}");
    std::fs::write(dir.join("garbled.json"), "{ this is not json").unwrap();

    let mut o = options(4);
    o.checkpoint_dir = dir.clone();
    o.social = SocialChoice {
        external: Some(ExternalChoice::Checkpoint("broken_social".into())),
        share: 1.0,
    };
    o.ego = EgoChoice::Checkpoint("broken_ego".into());
    let mut h = harness(o, 0.1);
    h.run();
    let social_err = h
        .query_by_label_contains("social cars: cannot load checkpoint `broken_social`")
        .and_then(|n| n.value())
        .expect("social error shown");
    assert!(social_err.contains("not a valid safetensors file"), "{social_err}");
    assert!(social_err.contains("using IDM instead"), "{social_err}");
    let ego_err = h
        .query_by_label_contains("ego: cannot load checkpoint `broken_ego`")
        .and_then(|n| n.value())
        .expect("ego error shown");
    assert!(ego_err.contains("not a valid safetensors file"), "{ego_err}");
    assert!(ego_err.contains("using the constant 3 m/s ego instead"), "{ego_err}");
    assert!(h.query_by_label_contains("corrupt manifest").is_some());
    let runner = h.state().runner();
    assert!(runner.social_policy().is_none(), "fell back to IDM");
    assert_eq!(runner.world().config().social.learned_prob, 0.0);
    // The app still runs.
    h.get_by_label("Step").click();
    h.run();
    assert_eq!(steps(&h), 1);

    // Choosing it in the UI shows its error.
    h.get_by_label("ego").click();
    h.run();
    h.get_by_label("checkpoint empty_ego").click();
    h.run();
    assert_eq!(
        h.state().runner().ego_choice(),
        &EgoChoice::Checkpoint("empty_ego".into())
    );
    let err = h
        .query_by_label_contains("ego: cannot load checkpoint `empty_ego`")
        .and_then(|n| n.value())
        .expect("ego error shown");
    assert!(err.contains("using the constant 3 m/s ego instead"), "{err}");
    // A missing checkpoint is an error too.
    h.state_mut()
        .apply(tjunction_app::command::Command::SetEgo(EgoChoice::Checkpoint(
            "nope".into(),
        )));
    h.run();
    assert!(h.query_by_label_contains("checkpoint `nope` not found").is_some());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn locked_cars_keep_beta_when_the_distribution_changes() {
    let mut o = options(5);
    o.social = "random".parse().unwrap();
    o.beta = tjunction_core::sim::BetaDist::Fixed(0.0);
    let mut h = harness(o, 0.1);
    h.run();
    let cars: Vec<usize> = (1..N_SLOTS)
        .filter(|s| h.state().runner().world().is_present(*s))
        .collect();
    h.get_by_label(&tjunction_app::sliders::lock_label(cars[0])).click();
    h.run();
    assert!(h.state().runner().is_locked(cars[0]));
    h.state_mut().apply(tjunction_app::command::Command::SetBetaDist(
        tjunction_core::sim::BetaDist::Fixed(-2.0),
    ));
    h.run();
    assert_eq!(h.state().runner().world().beta(cars[0]), 0.0);
    assert_eq!(h.state().runner().world().beta(cars[1]), -2.0);
}
