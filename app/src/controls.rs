//! The control bar (play/pause, single step, speed, seed, reset, a new
//! random seed, automatic restarts, mirroring, the help button and the
//! measured frames/s and steps/s while playing) and the keyboard shortcuts: space plays
//! or pauses, → steps, R resets, +/− change the speed, ? or F1 opens or
//! closes the help, and for a manual ego 1/2/3 pick the desired speed and
//! ↑/↓ change it.

use crate::command::Command;
use crate::rate::RateMeter;
use crate::runner::{Runner, SPEEDS};
use egui::{Key, Modifiers, Ui};

/// "0.25×", "4×".
pub fn speed_label(speed: f64) -> String {
    format!("{speed}×")
}

/// The accessible label of the help button.
pub const HELP_BUTTON: &str = "? help";

/// "60 fps · 1000 steps/s (100× real time)", once measured.
pub fn rate_label(rate: &RateMeter, dt: f64) -> Option<String> {
    let fps = rate.frames_per_s()?;
    let steps = rate.steps_per_s()?;
    Some(format!(
        "{fps:.0} fps · {steps:.0} steps/s ({:.0}× real time)",
        steps * dt
    ))
}

/// The control bar; `seed_text` is the seed field's text.
pub fn bar(
    ui: &mut Ui,
    runner: &Runner,
    seed_text: &mut String,
    mirror: bool,
    rate: &RateMeter,
    out: &mut Vec<Command>,
) {
    ui.horizontal_wrapped(|ui| {
        if ui
            .button(HELP_BUTTON)
            .on_hover_text("? or F1: what the screen shows, β, colours, drivers, keys")
            .clicked()
        {
            out.push(Command::ToggleHelp);
        }
        let play = if runner.playing { "Pause" } else { "Play" };
        if ui.button(play).on_hover_text("space").clicked() {
            out.push(Command::TogglePlay);
        }
        if ui
            .button("Step")
            .on_hover_text("right arrow: one step of 0.1 s")
            .clicked()
        {
            out.push(Command::Step);
        }
        let mut speed = runner.speed;
        egui::ComboBox::from_label("speed")
            .selected_text(speed_label(speed))
            .width(64.0)
            .show_ui(ui, |ui| {
                for s in SPEEDS {
                    ui.selectable_value(&mut speed, s, speed_label(s));
                }
            });
        if speed != runner.speed {
            out.push(Command::SetSpeed(speed));
        }
        ui.separator();
        let label = ui.label("seed");
        ui.add(egui::TextEdit::singleline(seed_text).desired_width(90.0))
            .labelled_by(label.id);
        if ui.button("Reset").on_hover_text("R: restart with this seed").clicked() {
            out.push(Command::Reset);
        }
        if ui.button("New random seed").clicked() {
            out.push(Command::NewRandomSeed);
        }
        let mut auto = runner.auto_restart;
        if ui
            .checkbox(&mut auto, "auto-restart")
            .on_hover_text("after an episode ends, start the next seed")
            .changed()
        {
            out.push(Command::SetAutoRestart(auto));
        }
        let mut m = mirror;
        if ui
            .checkbox(&mut m, "mirror")
            .on_hover_text("mirror the view in x: a left turn in right-hand traffic")
            .changed()
        {
            out.push(Command::SetMirror(m));
        }
        if let Some(text) = rate_label(rate, runner.world().config().dt).filter(|_| runner.playing) {
            ui.separator();
            ui.weak(text).on_hover_text(
                "measured over the last second: frames drawn, simulation steps taken (every world together)",
            );
        }
    });
}

/// Reads the shortcuts, unless a text field has the keyboard; consumes the
/// keys so a focused button does not also react to them.
pub fn keyboard(ctx: &egui::Context, manual_ego: bool, out: &mut Vec<Command>) {
    if ctx.text_edit_focused() {
        return;
    }
    ctx.input_mut(|i| {
        let mut take = |key: Key| i.consume_key(Modifiers::NONE, key);
        if take(Key::Space) {
            out.push(Command::TogglePlay);
        }
        if take(Key::ArrowRight) {
            out.push(Command::Step);
        }
        if take(Key::R) {
            out.push(Command::Reset);
        }
        if take(Key::Plus) || take(Key::Equals) {
            out.push(Command::NudgeSpeed(1));
        }
        if take(Key::Minus) {
            out.push(Command::NudgeSpeed(-1));
        }
        if take(Key::Questionmark) || take(Key::F1) {
            out.push(Command::ToggleHelp);
        }
        if manual_ego {
            for (key, action) in [(Key::Num1, 0), (Key::Num2, 1), (Key::Num3, 2)] {
                if take(key) {
                    out.push(Command::SetManualAction(action));
                }
            }
            if take(Key::ArrowUp) {
                out.push(Command::NudgeManual(1));
            }
            if take(Key::ArrowDown) {
                out.push(Command::NudgeManual(-1));
            }
        }
    });
}
