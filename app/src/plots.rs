//! Live plots of the ego's speed and per-step reward in the current
//! episode (egui_plot).

use crate::stats::EpisodeSeries;
use egui::Ui;
use egui_plot::{Line, Plot, PlotPoints};

/// The two plots side by side, each `height` points tall.
pub fn show(ui: &mut Ui, series: &EpisodeSeries, height: f32) {
    ui.columns(2, |cols| {
        cols[0].label("ego speed (m/s)");
        Plot::new("ego_speed")
            .height(height)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .include_y(0.0)
            .include_y(3.0)
            .include_x(0.0)
            .show(&mut cols[0], |p| {
                p.line(
                    Line::new("speed", PlotPoints::from(series.speed.clone()))
                        .color(crate::palette::EGO_BLUE)
                        .width(1.5),
                );
            });
        cols[1].label(format!("ego reward, return {:+.3}", series.episode_return));
        Plot::new("ego_reward")
            .height(height)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .include_y(0.0)
            .include_y(0.06)
            .include_x(0.0)
            .show(&mut cols[1], |p| {
                p.line(
                    Line::new("reward", PlotPoints::from(series.reward.clone()))
                        .color(egui::Color32::from_rgb(230, 150, 40))
                        .width(1.5),
                );
            });
    });
}
