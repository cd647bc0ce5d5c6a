//! The app's state and frame: the runner, the checkpoint catalogue, the
//! selection, the seed field and view settings; each frame lays out the
//! panels, collects their commands and the keyboard's, applies them, and
//! advances the simulation by the frame's real time.

use crate::checkpoints::Catalogue;
use crate::command::Command;
use crate::controls;
use crate::driver_panel::{self, DriverPanelState};
use crate::drivers::{EgoChoice, EgoDriver};
use crate::inspector;
use crate::options::AppOptions;
use crate::plots;
use crate::runner::{Runner, SPEEDS};
use crate::scene::{self, SceneInput, ViewTransform};
use crate::sliders;
use crate::stats;
use egui::{Pos2, Ui};
use tjunction_core::rng::splitmix64;
use tjunction_core::sim::{ACTION_SPEEDS, BetaDist, EGO};

/// Height of the plots (points).
const PLOT_HEIGHT: f32 = 78.0;
/// Below this window size (points) only the control bar and the scene are shown.
pub const MIN_PANELS_SIZE: (f32, f32) = (700.0, 420.0);

/// The interactive sandbox.
pub struct SandboxApp {
    runner: Runner,
    catalogue: Catalogue,
    panel: DriverPanelState,
    selected: Option<(usize, u32)>,
    seed_text: String,
    shown_seed: u64,
    mirror: bool,
    scene_only: bool,
    message: Option<String>,
    transform: Option<ViewTransform>,
    random_state: u64,
}

impl SandboxApp {
    /// The app for `options`, with the checkpoints of its checkpoint
    /// directory. Never fails: a bad β distribution falls back to β = 0, bad
    /// drivers to IDM or the constant ego, each with a message.
    pub fn new(options: AppOptions) -> Self {
        let catalogue = Catalogue::scan(&options.checkpoint_dir);
        Self::with_catalogue(options, catalogue)
    }

    /// The app for `options` with the checkpoints of `catalogue` (the web
    /// build passes the embedded ones; `options.checkpoint_dir` is unused).
    /// Never fails, as [`SandboxApp::new`].
    pub fn with_catalogue(options: AppOptions, catalogue: Catalogue) -> Self {
        let mut message = None;
        let runner = match Runner::new(
            options.seed,
            options.ego.clone(),
            options.social.clone(),
            options.beta.clone(),
            &catalogue,
        ) {
            Ok(r) => r,
            Err(e) => {
                message = Some(format!("{e} — using β = 0"));
                Runner::new(
                    options.seed,
                    options.ego.clone(),
                    options.social.clone(),
                    BetaDist::Fixed(0.0),
                    &catalogue,
                )
                .unwrap_or_else(|_| Self::bare_runner(options.seed, &catalogue))
            }
        };
        let mut app = Self {
            panel: DriverPanelState::new(&runner),
            runner,
            catalogue,
            selected: None,
            seed_text: options.seed.to_string(),
            shown_seed: options.seed,
            mirror: options.mirror,
            scene_only: options.scene_only,
            message,
            transform: None,
            random_state: options.seed ^ 0x5EED_CAFE,
        };
        app.runner.speed = nearest_speed(options.speed);
        app.runner.playing = options.playing;
        app.runner.auto_restart = options.auto_restart;
        app.select(options.inspect);
        app
    }

    /// Opens the inspector on the vehicle in `slot` (None closes it); a slot
    /// without a vehicle selects nothing.
    pub fn select(&mut self, slot: Option<usize>) {
        self.selected = slot
            .filter(|s| self.runner.world().is_present(*s))
            .map(|s| (s, self.runner.generation(s)));
    }

    fn bare_runner(seed: u64, catalogue: &Catalogue) -> Runner {
        // The default drivers with β = 0 always build.
        match Runner::new(
            seed,
            EgoChoice::Manual,
            Default::default(),
            BetaDist::Fixed(0.0),
            catalogue,
        ) {
            Ok(r) => r,
            Err(e) => unreachable!("the default scenario is valid: {e}"),
        }
    }

    /// The simulation runner.
    pub fn runner(&self) -> &Runner {
        &self.runner
    }

    /// The simulation runner, mutably (scripts and tests).
    pub fn runner_mut(&mut self) -> &mut Runner {
        &mut self.runner
    }

    /// The checkpoint catalogue.
    pub fn catalogue(&self) -> &Catalogue {
        &self.catalogue
    }

    /// The selected vehicle, if it is still the one chosen.
    pub fn selected(&self) -> Option<usize> {
        self.selected.map(|(s, _)| s)
    }

    /// Shows `message` in the control bar, as a bad seed's is (after the
    /// message already shown, if any), until a command replaces it.
    pub fn show_message(&mut self, message: &str) {
        self.message = Some(match self.message.take() {
            Some(m) => format!("{m}; {message}"),
            None => message.to_string(),
        });
    }

    /// The UI-level message (a bad seed, a bad β distribution), if any.
    pub fn message(&self) -> Option<&str> {
        self.message.as_deref()
    }

    /// Where the centre of the vehicle in `slot` was drawn in the last frame.
    pub fn car_screen_pos(&self, slot: usize) -> Option<Pos2> {
        let t = self.transform?;
        self.runner
            .world()
            .is_present(slot)
            .then(|| t.to_screen(self.runner.world().position(slot)))
    }

    /// Applies one command.
    pub fn apply(&mut self, cmd: Command) {
        match cmd {
            Command::TogglePlay => self.runner.playing = !self.runner.playing,
            Command::Step => {
                self.runner.playing = false;
                self.runner.step_once();
            }
            Command::Reset => match self.seed_text.trim().parse::<u64>() {
                Ok(seed) => {
                    self.message = None;
                    self.runner.reset(seed);
                }
                Err(_) => {
                    self.message = Some(format!(
                        "seed `{}` is not a whole number from 0 to {}",
                        self.seed_text.trim(),
                        u64::MAX
                    ));
                }
            },
            Command::NewRandomSeed => {
                let seed = splitmix64(&mut self.random_state) % 1_000_000;
                self.seed_text = seed.to_string();
                self.runner.reset(seed);
            }
            Command::SetSpeed(s) => self.runner.speed = nearest_speed(s),
            Command::NudgeSpeed(d) => {
                let i = SPEEDS.iter().position(|s| *s == self.runner.speed).unwrap_or(2) as i32;
                let j = (i + d).clamp(0, SPEEDS.len() as i32 - 1) as usize;
                self.runner.speed = SPEEDS[j];
            }
            Command::SetAutoRestart(b) => self.runner.auto_restart = b,
            Command::SetMirror(b) => self.mirror = b,
            Command::SetEgo(choice) => self.runner.set_ego(choice, &self.catalogue),
            Command::SetManualAction(a) => self.runner.set_manual_action(a),
            Command::NudgeManual(d) => {
                let a = (self.runner.manual_action() as i32 + d).clamp(0, ACTION_SPEEDS.len() as i32 - 1);
                self.runner.set_manual_action(a as u8);
            }
            Command::SetSocial(choice) => {
                self.panel.share = choice.share;
                self.runner.set_social(choice, &self.catalogue);
            }
            Command::SetBetaDist(dist) => self.runner.set_beta_dist(dist),
            Command::SetBeta(slot, b) => {
                if let Err(e) = self.runner.set_beta(slot, b) {
                    self.message = Some(e);
                }
            }
            Command::SetLock(slot, l) => self.runner.set_locked(slot, l),
            Command::Select(s) => self.select(s),
            Command::Rescan => self.catalogue = self.catalogue.rescan(),
        }
    }

    fn check_selection(&mut self) {
        if let Some((slot, generation)) = self.selected
            && slot != EGO
            && (generation != self.runner.generation(slot) || !self.runner.world().is_present(slot))
        {
            self.selected = None;
        }
    }

    /// One frame: lays out the panels and the scene, applies what they and
    /// the keyboard ask, and advances the simulation by the frame's time.
    pub fn ui(&mut self, ui: &mut Ui) {
        let ctx = ui.ctx().clone();
        let mut cmds = Vec::new();
        let manual = matches!(self.runner.ego_driver(), EgoDriver::Manual);
        controls::keyboard(&ctx, manual, &mut cmds);
        if self.runner.seed() != self.shown_seed {
            self.shown_seed = self.runner.seed();
            self.seed_text = self.shown_seed.to_string();
        }
        let size = ui.available_size();
        let panels = !self.scene_only && size.x >= MIN_PANELS_SIZE.0 && size.y >= MIN_PANELS_SIZE.1;
        if !self.scene_only {
            egui::Panel::top("controls").show(ui, |ui| {
                controls::bar(ui, &self.runner, &mut self.seed_text, self.mirror, &mut cmds);
                if let Some(m) = &self.message {
                    ui.colored_label(egui::Color32::from_rgb(230, 80, 60), m);
                }
            });
        }
        if panels {
            egui::Panel::left("drivers").default_size(200.0).show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    driver_panel::show(ui, &self.runner, &self.catalogue, &mut self.panel, &mut cmds);
                    ui.separator();
                    stats::show(ui, self.runner.stats());
                    ui.separator();
                    driver_panel::checkpoints_ui(ui, &self.catalogue, &mut cmds);
                });
            });
            egui::Panel::right("cars").default_size(235.0).show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    if let Some(slot) = self.selected() {
                        inspector::show(ui, &self.runner, slot, &mut cmds);
                    }
                    sliders::show(ui, &self.runner, self.selected(), &mut cmds);
                });
            });
            egui::Panel::bottom("plots").show(ui, |ui| {
                plots::show(ui, self.runner.series(), PLOT_HEIGHT);
            });
        }
        let central = egui::CentralPanel::default().frame(egui::Frame::NONE).show(ui, |ui| {
            scene::show(
                ui,
                &SceneInput {
                    world: self.runner.world(),
                    trails: self.runner.trails(),
                    selected: self.selected(),
                    mirror: self.mirror,
                },
            )
        });
        let out = central.inner;
        self.transform = Some(out.transform);
        if let Some(click) = out.clicked {
            cmds.push(Command::Select(click));
        }
        for c in cmds {
            self.apply(c);
        }
        let dt = ui.input(|i| i.stable_dt) as f64;
        self.runner.advance(dt);
        self.check_selection();
        if self.runner.playing {
            ctx.request_repaint();
        }
    }
}

/// The offered speed closest to `s`.
pub fn nearest_speed(s: f64) -> f64 {
    let mut best = SPEEDS[2];
    for v in SPEEDS {
        if (v.ln() - s.max(1e-6).ln()).abs() < (best.ln() - s.max(1e-6).ln()).abs() {
            best = v;
        }
    }
    best
}
