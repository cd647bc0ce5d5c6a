//! What the screen tells a new user: the caption above the scene (what is
//! shown, what to try) and the help panel (`?`): β, the colours, the
//! drivers and the keys. Both only read the state and return commands.

use crate::command::Command;
use crate::drivers::EgoChoice;
use crate::palette;
use crate::runner::Runner;
use crate::social_sets;
use egui::{Color32, RichText, Ui};

/// The help panel's title (and its accessible label).
pub const HELP_TITLE: &str = "Help";

/// The shipped egos and what each is, in a few words, in the help panel's order.
const EGOS_ABOUT: [(&str, &str); 5] = [
    ("ego_liu2022", "baseline: trained among IDM cars only"),
    ("ego_ours", "ours: trained among the learned social drivers too"),
    ("ego_ours_wo_guides", "ours, its social drivers trained without guides"),
    ("ego_ma2020", "baseline with a trait classifier, trained among IDM cars"),
    (
        "ego_ours_u-3_3",
        "ours over the whole dial: its learned cars' β ~ U(−3, 3)",
    ),
];

/// What a shipped ego is, in a few words.
pub fn ego_about(choice: &EgoChoice) -> Option<&'static str> {
    let name = match choice {
        EgoChoice::Checkpoint(name) => name,
        EgoChoice::Plan => {
            return Some(
                "reads each car from its driving (an IDM driver, or a β of social_meta) and plans on it; the mark under a car: its reading",
            );
        }
        _ => return None,
    };
    EGOS_ABOUT.iter().find(|(n, _)| n == name).map(|(_, about)| *about)
}

/// The caption's text for what `runner` shows.
pub fn caption(runner: &Runner) -> String {
    let social = match social_sets::current(runner.social_choice(), runner.beta_dist()) {
        Some(set) => format!("the learned social set `{}`", set.name),
        None => format!("social drivers: {}", runner.social_choice()),
    };
    if runner.is_compare() {
        format!(
            "Same traffic, {} egos: each view has the same seed and {social}; only the ego differs. \
             Try: drag a car's β on the right (it moves in every view) and see how each ego answers; \
             switch the social set on the left. ? for help.",
            runner.seats().len(),
        )
    } else {
        format!(
            "One ego ({}) among {social}. Try: drag a car's β on the right; tick compare on the left to \
             put a second ego in the same traffic. ? for help.",
            runner.seats()[0].label()
        )
    }
}

/// The caption strip, with a button that hides it.
pub fn caption_ui(ui: &mut Ui, runner: &Runner, out: &mut Vec<Command>) {
    egui::Frame::NONE
        .fill(Color32::from_rgb(32, 40, 56))
        .inner_margin(egui::Margin::symmetric(8, 4))
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                if ui.small_button("×").on_hover_text("hide this caption").clicked() {
                    out.push(Command::HideCaption);
                }
                ui.add(egui::Label::new(RichText::new(caption(runner)).color(palette::LIGHT_TEXT)).wrap());
            });
        });
}

/// The keys, as (key, what it does).
pub const KEYS: [(&str, &str); 9] = [
    ("space", "play / pause"),
    ("→", "one step (pauses)"),
    ("R", "reset with the seed in the field"),
    ("+ or =, −", "playback speed up, down"),
    ("1, 2, 3", "manual ego: desired speed 0, 0.5, 3 m/s"),
    ("↑, ↓", "manual ego: desired speed up, down"),
    ("? or F1", "this help"),
    ("click a car", "inspect it"),
    ("drag a β slider", "change that car's preference, in every world"),
];

fn swatch(ui: &mut Ui, col: Color32, outlined: bool, text: &str) {
    ui.horizontal(|ui| {
        let (r, _) = ui.allocate_exact_size(egui::vec2(16.0, 10.0), egui::Sense::hover());
        ui.painter().rect_filled(r, 1.0, col);
        if outlined {
            ui.painter().rect_stroke(
                r,
                1.0,
                egui::Stroke::new(1.0, Color32::WHITE),
                egui::StrokeKind::Outside,
            );
        }
        ui.label(text);
    });
}

/// The help panel's size in a screen of `screen` points: 760 × 560 at
/// most, smaller on a small screen (it scrolls then).
fn help_size(screen: egui::Vec2) -> egui::Vec2 {
    egui::vec2(
        (screen.x - 40.0).clamp(200.0, 760.0),
        (screen.y - 80.0).clamp(120.0, 560.0),
    )
}

/// The help panel, while `open`; its close button and the `?` key close it.
pub fn show(ctx: &egui::Context, open: &mut bool) {
    egui::Window::new(HELP_TITLE)
        .open(open)
        .collapsible(false)
        .resizable(false)
        .fixed_size(help_size(ctx.content_rect().size()))
        .anchor(egui::Align2::CENTER_CENTER, egui::vec2(0.0, 0.0))
        .vscroll(true)
        .show(ctx, |ui| {
            ui.columns(2, |cols| {
                scene_and_beta(&mut cols[0]);
                colours_drivers_keys(&mut cols[1]);
            });
        });
}

fn scene_and_beta(ui: &mut Ui) {
    ui.strong("What you see");
    ui.label(
        "A T-intersection: the blue ego comes out of the side road and turns across both lanes to the \
         green goal, among social cars. In compare mode each ego drives in a world of its own with the \
         same seed and the same social drivers, stepped together, so the traffic is the same until the \
         egos act differently; the episode restarts in all worlds together, and each view counts its \
         ego's successes, collisions and timeouts.",
    );
    ui.add_space(6.0);
    ui.strong("β, a car's preference");
    ui.label(
        "Each learned social car has its own β from −3 (aggressive: it gains when the ego loses) to +3 \
         (cooperative: it gains with the ego's reward); its reward is its own plus β × the ego's. Drag \
         a car's β slider (right panel) and that car changes at once, in every world. The shaded part \
         of a slider is the range −1 to 3 the social policies were trained on. An IDM car's β only \
         changes its reward, not how it drives.",
    );
    ui.add_space(6.0);
    ui.strong("Drivers");
    for (name, about) in EGOS_ABOUT {
        ui.label(format!("{name}: {about}"));
    }
    ui.label("The ego can also be driven by hand (manual: keys 1/2/3), at a constant speed or at random.");
    ui.label(
        "Social cars: IDM (a car-following model with an aggressive or conservative trait) or a learned \
         checkpoint, for every new car or a share of them. The social sets are the cross-evaluation's:",
    );
    for set in &social_sets::SOCIAL_SETS {
        ui.label(format!("  {}: {}", set.name, set.about));
    }
}

fn colours_drivers_keys(ui: &mut Ui) {
    ui.strong("Colours");
    swatch(ui, palette::EGO_BLUE, false, "the ego");
    swatch(
        ui,
        palette::beta_color(-2.0),
        false,
        "learned car, β < 0: aggressive (darker: stronger)",
    );
    swatch(ui, palette::NEUTRAL, false, "learned car, β = 0");
    swatch(
        ui,
        palette::beta_color(2.0),
        false,
        "learned car, β > 0: cooperative (darker: stronger)",
    );
    swatch(
        ui,
        palette::trait_color(tjunction_core::sim::Trait::Aggressive),
        true,
        "IDM car, aggressive trait (white outline)",
    );
    swatch(
        ui,
        palette::trait_color(tjunction_core::sim::Trait::Conservative),
        true,
        "IDM car, conservative trait (white outline)",
    );
    swatch(ui, palette::SELECTED, false, "outline of the inspected car");
    ui.label("Banners: COLLISION (red), GOAL REACHED (green), TIME LIMIT (grey).");
    ui.add_space(6.0);
    ui.strong("Keys");
    egui::Grid::new("help_keys")
        .num_columns(2)
        .striped(true)
        .show(ui, |ui| {
            for (key, what) in KEYS {
                ui.monospace(key);
                ui.label(what);
                ui.end_row();
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoints::Catalogue;
    use crate::drivers::SocialChoice;
    use tjunction_core::sim::BetaDist;

    #[test]
    fn the_caption_names_the_egos_and_what_to_try() {
        let r = Runner::with_egos(
            0,
            vec![EgoChoice::Constant(0), EgoChoice::Constant(2)],
            SocialChoice::idm(),
            BetaDist::guide_set(),
            &Catalogue::default(),
        )
        .unwrap();
        let c = caption(&r);
        assert!(c.contains("2 egos") && c.contains("β"), "{c}");
        assert!(c.contains("switch the social set"), "{c}");
        assert_eq!(
            ego_about(&EgoChoice::Checkpoint("ego_liu2022".into())),
            Some("baseline: trained among IDM cars only")
        );
    }
}
