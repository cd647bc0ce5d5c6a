//! Colours, following the paper's Fig. 8: the ego blue, aggressive social
//! cars (β < 0) red and cooperative ones (β > 0) green, darker the stronger
//! the preference; IDM cars by their trait (aggressive red, conservative
//! green, one medium shade each, drawn with a white outline).

use egui::Color32;
use tjunction_core::frame;
use tjunction_core::sim::{Driver, Trait, World};

/// The ego.
pub const EGO_BLUE: Color32 = Color32::from_rgb(frame::EGO_BLUE[0], frame::EGO_BLUE[1], frame::EGO_BLUE[2]);
/// A learned car with β = 0.
pub const NEUTRAL: Color32 = Color32::from_rgb(frame::NEUTRAL[0], frame::NEUTRAL[1], frame::NEUTRAL[2]);
/// The |β| at which the colour is darkest.
pub const BETA_FULL: f64 = frame::BETA_FULL;
/// The shaded training range of β on the sliders.
pub const TRAINING_BAND: Color32 = Color32::from_rgb(90, 150, 200);
/// Collisions.
pub const COLLISION: Color32 = Color32::from_rgb(255, 60, 30);
/// Success.
pub const GOAL: Color32 = Color32::from_rgb(60, 220, 90);
/// An ego's reading of a car's β (the `ego_plan`'s estimate ± spread).
pub const BELIEF: Color32 = Color32::from_rgb(120, 220, 255);
/// The selected car's outline.
pub const SELECTED: Color32 = Color32::from_rgb(255, 215, 0);
/// Error messages in the panels.
pub const ERROR: Color32 = Color32::from_rgb(230, 80, 60);
/// Text on the dark backgrounds: the caption, the views' labels and legend.
pub const LIGHT_TEXT: Color32 = Color32::from_gray(235);

fn rgb(c: frame::Rgb) -> Color32 {
    Color32::from_rgb(c[0], c[1], c[2])
}

/// The colour of preference β: red below 0, green above, darker with |β|
/// (the frames' colours, [`frame::beta_rgb`]).
pub fn beta_color(beta: f64) -> Color32 {
    rgb(frame::beta_rgb(beta))
}

/// The colour of an IDM driver's trait.
pub fn trait_color(tr: Trait) -> Color32 {
    rgb(frame::trait_rgb(tr))
}

/// The fill colour of the vehicle in `slot`.
pub fn car_color(world: &World, slot: usize) -> Color32 {
    rgb(frame::car_rgb(world, slot))
}

/// A short description of a car's driver: "IDM conservative" or "β = +1.50".
pub fn driver_label(world: &World, slot: usize) -> String {
    match world.driver(slot) {
        Driver::Idm => match world.trait_of(slot) {
            Trait::Aggressive => "IDM aggressive".into(),
            Trait::Conservative => "IDM conservative".into(),
        },
        Driver::External => format!("external, β = {:+.2}", world.beta(slot)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stronger_preferences_are_darker() {
        let lum = |c: Color32| c.r() as u32 + c.g() as u32 + c.b() as u32;
        assert!(lum(beta_color(-3.0)) < lum(beta_color(-0.5)));
        assert!(lum(beta_color(3.0)) < lum(beta_color(0.5)));
        assert!(beta_color(-1.0).r() > beta_color(-1.0).g());
        assert!(beta_color(1.0).g() > beta_color(1.0).r());
        assert_eq!(beta_color(-5.0), beta_color(-3.0));
    }
}
