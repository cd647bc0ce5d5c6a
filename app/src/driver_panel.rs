//! The drivers panel: compare mode on or off, each ego's driver (manual
//! with its desired speed, a constant or random policy, ego checkpoints),
//! the cross-evaluation's social sets, the social cars' external driver and
//! its share (the rest IDM), the β distribution for newly spawned cars,
//! every driver error, and the checkpoint directory listing.

use crate::checkpoints::Catalogue;
use crate::command::Command;
use crate::drivers::{self, EgoChoice, ExternalChoice, SocialChoice};
use crate::palette;
use crate::runner::Runner;
use crate::social_sets;
use egui::Ui;
use tjunction_core::agents::Role;
use tjunction_core::sim::{ACTION_SPEEDS, BetaDist};

/// The kinds of β distribution offered.
#[derive(Clone, Debug, PartialEq)]
pub enum BetaKind {
    /// One β for every car.
    Fixed,
    /// The guide set {−1, 0, 1, 2, 3} (the training distribution).
    Guide,
    /// {−3, −2, …, 3}, the paper's out-of-distribution set.
    Wide,
    /// Uniform over [lo, hi].
    Uniform,
    /// Another finite set (from the command line).
    Custom(Vec<f64>),
}

/// The β distribution being edited.
#[derive(Clone, Debug, PartialEq)]
pub struct BetaEditor {
    /// Which kind.
    pub kind: BetaKind,
    /// β of [`BetaKind::Fixed`].
    pub fixed: f64,
    /// Lower end of [`BetaKind::Uniform`].
    pub lo: f64,
    /// Upper end of [`BetaKind::Uniform`].
    pub hi: f64,
}

fn wide_set() -> Vec<f64> {
    (-3..=3).map(f64::from).collect()
}

impl BetaEditor {
    /// An editor showing `dist`.
    pub fn from_dist(dist: &BetaDist) -> Self {
        let mut e = Self {
            kind: BetaKind::Fixed,
            fixed: 0.0,
            lo: -3.0,
            hi: 3.0,
        };
        match dist {
            BetaDist::Fixed(b) => e.fixed = *b,
            BetaDist::Uniform { lo, hi } => {
                e.kind = BetaKind::Uniform;
                e.lo = *lo;
                e.hi = *hi;
            }
            BetaDist::Set(v) if *dist == BetaDist::guide_set() => {
                let _ = v;
                e.kind = BetaKind::Guide;
            }
            BetaDist::Set(v) if *v == wide_set() => e.kind = BetaKind::Wide,
            BetaDist::Set(v) => e.kind = BetaKind::Custom(v.clone()),
        }
        e
    }

    /// The distribution shown.
    pub fn dist(&self) -> BetaDist {
        match &self.kind {
            BetaKind::Fixed => BetaDist::Fixed(self.fixed),
            BetaKind::Guide => BetaDist::guide_set(),
            BetaKind::Wide => BetaDist::Set(wide_set()),
            BetaKind::Uniform => BetaDist::Uniform {
                lo: self.lo.min(self.hi),
                hi: self.hi.max(self.lo),
            },
            BetaKind::Custom(v) => BetaDist::Set(v.clone()),
        }
    }
}

/// What the panel keeps between frames.
#[derive(Clone, Debug, PartialEq)]
pub struct DriverPanelState {
    /// The β distribution editor.
    pub beta: BetaEditor,
    /// The share slider's value while it is dragged.
    pub share: f64,
}

impl DriverPanelState {
    /// The state for the runner's current choices.
    pub fn new(runner: &Runner) -> Self {
        Self {
            beta: BetaEditor::from_dist(runner.beta_dist()),
            share: runner.social_choice().share,
        }
    }
}

/// The width of every drop-down of the panel, so that they line up.
const COMBO_WIDTH: f32 = 140.0;

/// Shows the panel.
pub fn show(ui: &mut Ui, runner: &Runner, catalogue: &Catalogue, state: &mut DriverPanelState, out: &mut Vec<Command>) {
    ui.heading("Drivers");
    let mut compare = runner.is_compare();
    if ui
        .checkbox(&mut compare, "compare egos")
        .on_hover_text("a second ego beside the first, in the same traffic (same seed, same social drivers)")
        .changed()
    {
        out.push(Command::SetCompare(compare));
    }
    for i in 0..runner.seats().len() {
        ego_ui(ui, runner, i, catalogue, out);
    }
    if runner.has_manual_ego() {
        manual_ui(ui, runner, out);
    }
    ui.add_space(4.0);
    social_set_ui(ui, runner, out);
    social_ui(ui, runner, catalogue, state, out);
    ui.add_space(4.0);
    beta_ui(ui, state, out);
    let errors: Vec<&str> = runner.errors().collect();
    if !errors.is_empty() {
        ui.add_space(4.0);
        for e in errors {
            ui.colored_label(palette::ERROR, e);
        }
    }
}

/// The accessible label of the driver list of ego `index`: `ego`, then `ego 2`, ….
pub fn ego_label(index: usize) -> String {
    if index == 0 {
        "ego".to_string()
    } else {
        format!("ego {}", index + 1)
    }
}

fn ego_ui(ui: &mut Ui, runner: &Runner, index: usize, catalogue: &Catalogue, out: &mut Vec<Command>) {
    let Some(seat) = runner.seats().get(index) else {
        return;
    };
    let current = seat.choice().clone();
    let mut choice = current.clone();
    egui::ComboBox::from_label(ego_label(index))
        .selected_text(current.to_string())
        .width(COMBO_WIDTH)
        .show_ui(ui, |ui| {
            ui.selectable_value(&mut choice, EgoChoice::Manual, EgoChoice::Manual.to_string());
            for a in 0..ACTION_SPEEDS.len() as u8 {
                ui.selectable_value(&mut choice, EgoChoice::Constant(a), EgoChoice::Constant(a).to_string());
            }
            ui.selectable_value(&mut choice, EgoChoice::Random, "random");
            if catalogue.find(crate::drivers::PLAN_MODEL).is_some() {
                ui.selectable_value(&mut choice, EgoChoice::Plan, EgoChoice::Plan.to_string());
            }
            for e in catalogue.offered_for(Role::Ego) {
                let c = EgoChoice::Checkpoint(e.name.clone());
                let label = c.to_string();
                ui.selectable_value(&mut choice, c, label);
            }
        });
    if choice != current {
        out.push(if index == 0 {
            Command::SetEgo(choice)
        } else {
            Command::SetEgoAt(index, choice)
        });
    }
    if let Some(about) = crate::help::ego_about(&current) {
        ui.weak(about);
    }
}

fn manual_ui(ui: &mut Ui, runner: &Runner, out: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        ui.label("desired speed");
        for a in 0..ACTION_SPEEDS.len() as u8 {
            let r = ui
                .selectable_label(runner.manual_action() == a, drivers::speed_label(a))
                .on_hover_text(format!("key {}", a + 1));
            if r.clicked() {
                out.push(Command::SetManualAction(a));
            }
        }
    });
}

/// The accessible label of the social set list.
pub const SOCIAL_SET_LABEL: &str = "social set";

fn social_set_ui(ui: &mut Ui, runner: &Runner, out: &mut Vec<Command>) {
    let current = social_sets::current(runner.social_choice(), runner.beta_dist());
    let mut chosen = current.map(|s| s.name);
    egui::ComboBox::from_label(SOCIAL_SET_LABEL)
        .selected_text(current.map_or("(other)", |s| s.name))
        .width(COMBO_WIDTH)
        .show_ui(ui, |ui| {
            for set in &social_sets::SOCIAL_SETS {
                ui.selectable_value(&mut chosen, Some(set.name), set.name)
                    .on_hover_text(set.about);
            }
        })
        .response
        .on_hover_text("the cross-evaluation's learned sets: a checkpoint for every car and a β range");
    if let Some(name) = chosen
        && chosen != current.map(|s| s.name)
    {
        out.push(Command::SetSocialSet(name.to_string()));
    }
}

fn social_ui(
    ui: &mut Ui,
    runner: &Runner,
    catalogue: &Catalogue,
    state: &mut DriverPanelState,
    out: &mut Vec<Command>,
) {
    let current = runner.social_choice().clone();
    let mut external = current.external.clone();
    egui::ComboBox::from_label("social")
        .selected_text(match &current.external {
            None => "IDM only".to_string(),
            Some(e) => e.to_string(),
        })
        .width(COMBO_WIDTH)
        .show_ui(ui, |ui| {
            ui.selectable_value(&mut external, None, "IDM only");
            ui.selectable_value(&mut external, Some(ExternalChoice::Random), "random");
            for a in 0..ACTION_SPEEDS.len() as u8 {
                let c = ExternalChoice::Constant(a);
                let label = c.to_string();
                ui.selectable_value(&mut external, Some(c), label);
            }
            for e in catalogue.offered_for(Role::Social) {
                let c = ExternalChoice::Checkpoint(e.name.clone());
                let label = c.to_string();
                ui.selectable_value(&mut external, Some(c), label);
            }
        });
    if external != current.external {
        out.push(Command::SetSocial(SocialChoice {
            external,
            share: state.share,
        }));
    } else if current.external.is_some() {
        let r = ui
            .add(egui::Slider::new(&mut state.share, 0.0..=1.0).text("share (rest IDM)"))
            .on_hover_text("the share of newly spawned cars with this driver");
        let released = r.drag_stopped() || (r.changed() && !r.dragged());
        if released && state.share != current.share {
            out.push(Command::SetSocial(SocialChoice {
                external: current.external.clone(),
                share: state.share,
            }));
        }
    }
    ui.weak("changing the social drivers restarts the episode");
}

fn beta_ui(ui: &mut Ui, state: &mut DriverPanelState, out: &mut Vec<Command>) {
    let before = state.beta.clone();
    let e = &mut state.beta;
    let kind_label = |k: &BetaKind| match k {
        BetaKind::Fixed => "fixed".to_string(),
        BetaKind::Guide => "guide set {-1..3}".to_string(),
        BetaKind::Wide => "set {-3..3}".to_string(),
        BetaKind::Uniform => "uniform".to_string(),
        BetaKind::Custom(v) => format!("set {v:?}"),
    };
    egui::ComboBox::from_label("new β")
        .selected_text(kind_label(&e.kind))
        .width(COMBO_WIDTH)
        .show_ui(ui, |ui| {
            for k in [BetaKind::Fixed, BetaKind::Guide, BetaKind::Wide, BetaKind::Uniform] {
                let label = kind_label(&k);
                ui.selectable_value(&mut e.kind, k, label);
            }
        });
    ui.horizontal(|ui| match e.kind {
        BetaKind::Fixed => {
            ui.add(
                egui::DragValue::new(&mut e.fixed)
                    .range(-3.0..=3.0)
                    .speed(0.05)
                    .prefix("β = "),
            );
        }
        BetaKind::Uniform => {
            ui.add(
                egui::DragValue::new(&mut e.lo)
                    .range(-3.0..=3.0)
                    .speed(0.05)
                    .prefix("lo "),
            );
            ui.add(
                egui::DragValue::new(&mut e.hi)
                    .range(-3.0..=3.0)
                    .speed(0.05)
                    .prefix("hi "),
            );
        }
        _ => {}
    });
    ui.weak(format!(
        "{} for external cars; a car's lock keeps its β",
        drivers::describe_beta(&e.dist())
    ));
    if *e != before && e.dist() != before.dist() {
        out.push(Command::SetBetaDist(e.dist()));
    }
}

/// The checkpoint directory listing, with a rescan button (not for
/// embedded checkpoints, which cannot change).
pub fn checkpoints_ui(ui: &mut Ui, catalogue: &Catalogue, out: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        ui.strong("Checkpoints");
        if catalogue.embedded.is_none() && ui.small_button("rescan").clicked() {
            out.push(Command::Rescan);
        }
    });
    ui.weak(shown_dir(&catalogue.dir));
    if catalogue.embedded.is_some() {
        ui.weak("held in memory (no rescan)");
    }
    if let Some(e) = &catalogue.scan_error {
        ui.weak(e);
    } else if catalogue.entries.is_empty() {
        ui.weak("no manifests (*.json) here yet");
    }
    for entry in &catalogue.entries {
        match &entry.manifest {
            Ok(m) => {
                let role = match entry.role() {
                    Some(Role::Ego) => "ego",
                    Some(Role::Social) => "social",
                    None => "not a policy",
                };
                ui.label(format!("{} ({}, {role})", entry.name, m.kind));
            }
            Err(e) => {
                ui.colored_label(palette::ERROR, e);
            }
        }
    }
}

/// The checkpoint folder as the panel shows it: relative to the working
/// directory when it lies below it (as the README's command has it), so the
/// panel and its screenshots say `policies/checkpoints`, not a build
/// machine's absolute path; else as given.
fn shown_dir(dir: &std::path::Path) -> String {
    let relative = std::env::current_dir()
        .ok()
        .and_then(|cwd| dir.strip_prefix(cwd).ok().map(|p| p.display().to_string()));
    match relative {
        Some(p) if !p.is_empty() => p,
        Some(_) => ".".to_owned(),
        None => dir.display().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::shown_dir;

    #[test]
    fn a_checkpoint_folder_below_the_working_directory_is_shown_relative() {
        let cwd = std::env::current_dir().unwrap();
        let shown = shown_dir(&cwd.join("policies").join("checkpoints"));
        assert_eq!(
            shown,
            std::path::Path::new("policies")
                .join("checkpoints")
                .display()
                .to_string()
        );
        assert_eq!(shown_dir(&cwd), ".");
        let elsewhere = std::path::Path::new("/nonexistent-root/policies/checkpoints");
        assert_eq!(shown_dir(elsewhere), elsewhere.display().to_string());
    }
}
