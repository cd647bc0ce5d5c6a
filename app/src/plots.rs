//! Live plots of each ego's speed and per-step reward in the current
//! episode (egui_plot), a line per ego in compare mode.

use crate::seat::Seat;
use egui::{Color32, Ui};
use egui_plot::{Legend, Line, Plot, PlotPoints};
use tjunction_core::sim::ACTION_SPEEDS;

/// The egos' line colours, in the order of the views (the first the ego's blue).
const LINE_COLORS: [Color32; 4] = [
    crate::palette::EGO_BLUE,
    Color32::from_rgb(230, 150, 40),
    Color32::from_rgb(190, 90, 220),
    Color32::from_rgb(60, 190, 200),
];
/// The reward line of the single view (its speed line is the ego's blue).
const REWARD_COLOR: Color32 = LINE_COLORS[1];

/// The line colour of ego `i` (the first the ego's blue).
pub fn line_color(i: usize) -> Color32 {
    LINE_COLORS[i % LINE_COLORS.len()]
}

/// The two plots side by side, each `height` points tall.
pub fn show(ui: &mut Ui, seats: &[Seat], height: f32) {
    let compare = seats.len() > 1;
    let name = |i: usize, s: &Seat| {
        if compare {
            format!("{} {}", i + 1, s.label())
        } else {
            "ego".to_string()
        }
    };
    ui.columns(2, |cols| {
        cols[0].label("ego speed (m/s)");
        let mut plot = Plot::new("ego_speed")
            .height(height)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .include_y(0.0)
            .include_y(ACTION_SPEEDS[ACTION_SPEEDS.len() - 1])
            .include_x(0.0);
        if compare {
            plot = plot.legend(Legend::default());
        }
        plot.show(&mut cols[0], |p| {
            for (i, s) in seats.iter().enumerate() {
                p.line(
                    Line::new(name(i, s), PlotPoints::from(s.series().speed.clone()))
                        .color(line_color(i))
                        .width(1.5),
                );
            }
        });
        let returns: Vec<String> = seats
            .iter()
            .map(|s| format!("{:+.3}", s.series().episode_return))
            .collect();
        cols[1].label(format!("ego reward, return {}", returns.join(" / ")));
        Plot::new("ego_reward")
            .height(height)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .include_y(0.0)
            .include_y(0.06)
            .include_x(0.0)
            .show(&mut cols[1], |p| {
                for (i, s) in seats.iter().enumerate() {
                    let col = if compare { line_color(i) } else { REWARD_COLOR };
                    p.line(
                        Line::new(name(i, s), PlotPoints::from(s.series().reward.clone()))
                            .color(col)
                            .width(1.5),
                    );
                }
            });
    });
}
