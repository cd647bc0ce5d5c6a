//! One row per social car on the road: its colour and number (click to
//! inspect), a β slider over −3..3 with the training range −1..3 shaded,
//! the value, and a lock that keeps the car's β when the β distribution
//! changes. Moving a slider changes that car's preference at once, in every
//! world (compare mode: the same car in each world; a car that is on the
//! road in one world only is listed with that world's values).

use crate::command::Command;
use crate::palette;
use crate::runner::Runner;
use crate::social_sets::TRAINING_RANGE;
use egui::{Color32, Rect, Response, Sense, Stroke, Ui, Vec2, Widget, pos2, vec2};
use tjunction_core::sim::{Driver, Lane, N_SLOTS};

/// The slider's range.
pub const BETA_RANGE: (f64, f64) = (-3.0, 3.0);
/// Slider values snap to multiples of this.
pub const BETA_STEP: f64 = 0.05;

/// The accessible label of the β slider of the car in `slot`.
pub fn slider_label(slot: usize) -> String {
    format!("beta of car {slot}")
}

/// The accessible label of the lock of the car in `slot`.
pub fn lock_label(slot: usize) -> String {
    format!("lock beta of car {slot}")
}

/// A horizontal β slider with the training range marked, and what an ego
/// believes of the car's β (its estimate ± spread) under the rail.
pub struct BetaSlider<'a> {
    value: &'a mut f64,
    label: String,
    color: Color32,
    belief: Option<(f64, f64)>,
}

impl<'a> BetaSlider<'a> {
    /// A slider editing `value`, announced as `label`, with a handle of `color`.
    pub fn new(value: &'a mut f64, label: String, color: Color32) -> Self {
        Self {
            value,
            label,
            color,
            belief: None,
        }
    }

    /// Shows an ego's posterior mean and standard deviation of the β.
    pub fn belief(mut self, belief: Option<(f64, f64)>) -> Self {
        self.belief = belief;
        self
    }
}

const PAD: f32 = 7.0;

fn x_of(rect: Rect, v: f64) -> f32 {
    let f = ((v - BETA_RANGE.0) / (BETA_RANGE.1 - BETA_RANGE.0)).clamp(0.0, 1.0) as f32;
    rect.left() + PAD + f * (rect.width() - 2.0 * PAD)
}

fn value_at(rect: Rect, x: f32) -> f64 {
    let f = ((x - rect.left() - PAD) / (rect.width() - 2.0 * PAD)).clamp(0.0, 1.0) as f64;
    let v = BETA_RANGE.0 + f * (BETA_RANGE.1 - BETA_RANGE.0);
    ((v / BETA_STEP).round() * BETA_STEP).clamp(BETA_RANGE.0, BETA_RANGE.1)
}

impl Widget for BetaSlider<'_> {
    fn ui(self, ui: &mut Ui) -> Response {
        let width = ui.available_width().clamp(60.0, 100.0);
        let (rect, mut response) = ui.allocate_exact_size(vec2(width, 18.0), Sense::click_and_drag());
        if let Some(p) = response.interact_pointer_pos() {
            let v = value_at(rect, p.x);
            if v != *self.value {
                *self.value = v;
                response.mark_changed();
            }
        }
        let value = *self.value;
        let label = self.label.clone();
        response.widget_info(|| egui::WidgetInfo::slider(true, value, &label));
        if ui.is_rect_visible(rect) {
            let painter = ui.painter();
            let cy = rect.center().y;
            let visuals = ui.style().interact(&response);
            let rail = Rect::from_min_max(
                pos2(x_of(rect, BETA_RANGE.0), cy - 2.0),
                pos2(x_of(rect, BETA_RANGE.1), cy + 2.0),
            );
            painter.rect_filled(rail, 2.0, ui.visuals().widgets.inactive.bg_fill);
            let band = Rect::from_min_max(
                pos2(x_of(rect, TRAINING_RANGE.0), cy - 3.5),
                pos2(x_of(rect, TRAINING_RANGE.1), cy + 3.5),
            );
            painter.rect_filled(band, 2.0, palette::TRAINING_BAND.gamma_multiply(0.55));
            let zero = x_of(rect, 0.0);
            painter.line_segment(
                [pos2(zero, cy - 6.0), pos2(zero, cy + 6.0)],
                Stroke::new(1.0, ui.visuals().text_color()),
            );
            if let Some((mean, sd)) = self.belief {
                // The ego's reading: a whisker of ±1 sd and a ring at the mean, below the rail.
                let y = cy + 6.5;
                let ink = Stroke::new(1.5, palette::BELIEF);
                painter.line_segment([pos2(x_of(rect, mean - sd), y), pos2(x_of(rect, mean + sd), y)], ink);
                painter.circle_stroke(pos2(x_of(rect, mean), y), 3.0, ink);
            }
            painter.circle(
                pos2(x_of(rect, value), cy),
                6.0,
                self.color,
                Stroke::new(1.5, visuals.fg_stroke.color),
            );
        }
        response
    }
}

/// The cars panel: a row per social car on the road.
pub fn show(ui: &mut Ui, runner: &Runner, selected: Option<usize>, out: &mut Vec<Command>) {
    ui.heading("Social cars");
    ui.label(format!(
        "β from {} to {}; shaded: training range {} to {}",
        BETA_RANGE.0, BETA_RANGE.1, TRAINING_RANGE.0, TRAINING_RANGE.1
    ))
    .on_hover_text(
        "β < 0 aggressive, β > 0 cooperative. For IDM cars β only changes their reward, not how they drive.",
    );
    let mut slots: Vec<(usize, &tjunction_core::sim::World)> = (1..N_SLOTS)
        .filter_map(|s| runner.world_with(s).map(|w| (s, w)))
        .collect();
    slots.sort_by_key(|(s, w)| (Lane::of_y(w.position(*s).y).index(), *s));
    if slots.is_empty() {
        ui.weak("no social cars on the road");
    }
    egui::Grid::new("beta_rows")
        .num_columns(4)
        .spacing(vec2(6.0, 4.0))
        .show(ui, |ui| {
            for (slot, world) in slots {
                let col = palette::car_color(world, slot);
                ui.horizontal(|ui| {
                    let (sw, _) = ui.allocate_exact_size(Vec2::new(10.0, 10.0), Sense::hover());
                    ui.painter().rect_filled(sw, 2.0, col);
                    let lane = match Lane::of_y(world.position(slot).y) {
                        Lane::Lower => "lower lane",
                        Lane::Upper => "upper lane",
                    };
                    let r = ui
                        .selectable_label(selected == Some(slot), format!("#{slot}"))
                        .on_hover_text(format!(
                            "car {slot}, {lane}, {}; click to inspect",
                            palette::driver_label(world, slot)
                        ));
                    if r.clicked() {
                        out.push(Command::Select(Some(slot)));
                    }
                });
                let mut beta = world.beta(slot);
                let belief = runner.seats().iter().find_map(|s| s.beliefs(slot));
                // The ring shows a β the ego reads; not while it takes the car for an IDM driver.
                let ring = belief.filter(|b| b.idm <= 0.5).map(|b| (b.mean, b.sd));
                let slider = BetaSlider::new(&mut beta, slider_label(slot), col).belief(ring);
                if ui.add(slider).changed() {
                    out.push(Command::SetBeta(slot, beta));
                }
                let tag = if world.driver(slot) == Driver::Idm { "IDM" } else { "" };
                let r = ui.label(format!("{beta:+.2} {tag}"));
                if let Some(b) = belief {
                    r.on_hover_text(format!(
                        "the ego_plan takes this car for an IDM driver with probability {:.0}%, else reads its β as {:+.2} ± {:.2} (the ring under the slider)",
                        100.0 * b.idm,
                        b.mean,
                        b.sd
                    ));
                }
                let mut locked = runner.is_locked(slot);
                let r = ui
                    .checkbox(&mut locked, "lock")
                    .on_hover_text("keep this β when the β distribution changes");
                r.widget_info(|| egui::WidgetInfo::selected(egui::Role::CheckBox, true, locked, lock_label(slot)));
                if r.changed() {
                    out.push(Command::SetLock(slot, locked));
                }
                ui.end_row();
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slider_positions_invert() {
        let rect = Rect::from_min_size(pos2(0.0, 0.0), vec2(120.0, 18.0));
        for v in [-3.0, -1.0, 0.0, 1.25, 3.0] {
            assert!((value_at(rect, x_of(rect, v)) - v).abs() < 1e-9);
        }
        assert_eq!(value_at(rect, -50.0), -3.0);
        assert_eq!(value_at(rect, 500.0), 3.0);
    }
}
