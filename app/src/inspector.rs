//! The inspector of the selected vehicle, docked above the cars panel: speed, gap ahead, lane,
//! driver, β or trait, desired speed, last reward and the action
//! probabilities of its policy this step; for the ego its own action
//! probabilities, the emergency brake and a section for inferred latent
//! traits. In compare mode it shows the car in the world it was clicked in.

use crate::command::Command;
use crate::drivers::speed_label;
use crate::palette;
use crate::runner::Runner;
use egui::Ui;
use tjunction_core::sim::{Driver, EGO, Lane};

/// The window title for `slot`.
pub fn title(slot: usize) -> String {
    if slot == EGO {
        "Inspector: ego".into()
    } else {
        format!("Inspector: car {slot}")
    }
}

/// `v` to one decimal, without a "-0.0".
fn tenths(v: f64) -> String {
    let r = (v * 10.0).round() / 10.0;
    format!("{:.1}", if r == 0.0 { 0.0 } else { r })
}

fn probs_ui(ui: &mut Ui, probs: Option<[f32; 3]>, none: &str) {
    match probs {
        Some(p) => {
            for (a, v) in p.iter().enumerate() {
                ui.horizontal(|ui| {
                    ui.label(format!("{:>7}", speed_label(a as u8)));
                    ui.add(egui::ProgressBar::new(*v).desired_width(110.0).text(format!("{v:.2}")));
                });
            }
        }
        None => {
            ui.weak(none);
        }
    }
}

/// Shows the inspector for `slot` of world `env` in `ui`, with a button that closes it.
pub fn show(ui: &mut Ui, runner: &Runner, env: usize, slot: usize, out: &mut Vec<Command>) {
    let (Some(world), Some(seat)) = (runner.worlds().get(env), runner.seats().get(env)) else {
        return;
    };
    egui::Frame::group(ui.style()).show(ui, |ui| {
        ui.horizontal(|ui| {
            ui.heading(title(slot));
            if ui.small_button("close").clicked() {
                out.push(Command::Select(None));
            }
        });
        if runner.is_compare() {
            ui.weak(format!("in world {} (ego {})", env + 1, seat.label()));
        }
        if !world.is_present(slot) {
            ui.label("this car has left the road");
            return;
        }
        let v = world.velocity(slot).length();
        egui::Grid::new("inspector_grid")
            .num_columns(2)
            .striped(true)
            .show(ui, |ui| {
                ui.label("speed");
                ui.label(format!("{v:.2} m/s"));
                ui.end_row();
                let p = world.position(slot);
                ui.label("position");
                ui.label(format!("({}, {}) m", tenths(p.x), tenths(p.y)));
                ui.end_row();
                if slot == EGO {
                    let e = world.ego_path_state();
                    ui.label("path s / offset");
                    ui.label(format!("{:.2} m / {:+.2} m", e.s, e.t));
                    ui.end_row();
                    ui.label("driver");
                    ui.label(seat.driver().name());
                    ui.end_row();
                    ui.label("last action");
                    ui.label(speed_label(seat.last_action()));
                    ui.end_row();
                    ui.label("emergency brake");
                    ui.label(if world.last_step().ego_braked { "fired" } else { "off" });
                    ui.end_row();
                } else {
                    let lane = match Lane::of_y(world.position(slot).y) {
                        Lane::Lower => "lower",
                        Lane::Upper => "upper",
                    };
                    ui.label("lane");
                    ui.label(lane);
                    ui.end_row();
                    ui.label("gap ahead");
                    let gap = world.front_gap(slot);
                    ui.label(if gap.is_finite() {
                        format!("{gap:.2} m")
                    } else {
                        "no car ahead".into()
                    });
                    ui.end_row();
                    ui.label("driver");
                    ui.label(palette::driver_label(world, slot));
                    ui.end_row();
                    ui.label("β");
                    ui.label(format!("{:+.2}", world.beta(slot)));
                    ui.end_row();
                    if world.driver(slot) == Driver::Idm {
                        ui.label("IDM desired speed");
                        ui.label(format!("{:.2} m/s", world.desired_speed(slot)));
                        ui.end_row();
                    }
                }
                ui.label("last reward");
                ui.label(format!("{:+.4}", world.last_step().reward[slot]));
                ui.end_row();
            });
        ui.separator();
        ui.strong("action probabilities this step");
        if slot == EGO {
            let none = match seat.driver() {
                crate::drivers::EgoDriver::Manual => {
                    format!("manual: desired speed {}", speed_label(runner.manual_action()))
                }
                crate::drivers::EgoDriver::Policy(_) => "this policy reports none".into(),
            };
            probs_ui(ui, seat.probs(), &none);
            ui.separator();
            ui.strong("inferred latent traits");
            match seat.latents() {
                Some(z) => {
                    egui::Grid::new("latents").num_columns(3).show(ui, |ui| {
                        ui.weak("car");
                        ui.weak("z₁");
                        ui.weak("z₂");
                        ui.end_row();
                        for (k, zk) in z.chunks_exact(2).enumerate() {
                            if world.is_present(k + 1) {
                                ui.label(format!("#{}", k + 1));
                                ui.label(format!("{:+.2}", zk[0]));
                                ui.label(format!("{:+.2}", zk[1]));
                                ui.end_row();
                            }
                        }
                    });
                }
                None => {
                    ui.weak("no trait inference for this driver");
                }
            }
        } else if world.driver(slot) == Driver::Idm {
            ui.weak("IDM driver: no action distribution");
        } else {
            probs_ui(ui, runner.social_probs_at(env, slot), "this policy reports none");
        }
    });
}
