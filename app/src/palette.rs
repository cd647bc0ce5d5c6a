//! Colours, following the paper's Fig. 8: the ego blue, aggressive social
//! cars (β < 0) red and cooperative ones (β > 0) green, darker the stronger
//! the preference; IDM cars by their trait (aggressive red, conservative
//! green, one medium shade each, drawn with a white outline).

use egui::Color32;
use tjunction_core::sim::{Driver, EGO, Trait, World};

/// The ego.
pub const EGO_BLUE: Color32 = Color32::from_rgb(40, 100, 230);
/// A learned car with β = 0.
pub const NEUTRAL: Color32 = Color32::from_rgb(214, 212, 200);
/// The |β| at which the colour is darkest.
pub const BETA_FULL: f64 = 3.0;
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

fn lerp(a: Color32, b: Color32, t: f64) -> Color32 {
    let t = t.clamp(0.0, 1.0) as f32;
    let mix = |x: u8, y: u8| (x as f32 + (y as f32 - x as f32) * t).round() as u8;
    Color32::from_rgb(mix(a.r(), b.r()), mix(a.g(), b.g()), mix(a.b(), b.b()))
}

/// The colour of preference β: red below 0, green above, darker with |β|.
pub fn beta_color(beta: f64) -> Color32 {
    let t = (beta.abs() / BETA_FULL).clamp(0.0, 1.0);
    if beta < 0.0 {
        lerp(Color32::from_rgb(250, 185, 178), Color32::from_rgb(125, 8, 8), t)
    } else if beta > 0.0 {
        lerp(Color32::from_rgb(185, 236, 182), Color32::from_rgb(8, 100, 30), t)
    } else {
        NEUTRAL
    }
}

/// The colour of an IDM driver's trait.
pub fn trait_color(tr: Trait) -> Color32 {
    match tr {
        Trait::Aggressive => Color32::from_rgb(222, 86, 66),
        Trait::Conservative => Color32::from_rgb(86, 178, 96),
    }
}

/// The fill colour of the vehicle in `slot`.
pub fn car_color(world: &World, slot: usize) -> Color32 {
    if slot == EGO {
        EGO_BLUE
    } else {
        match world.driver(slot) {
            Driver::External => beta_color(world.beta(slot)),
            Driver::Idm => trait_color(world.trait_of(slot)),
        }
    }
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
