//! The app's state and frame: the runner, the checkpoint catalogue, the
//! selection, the seed field, view settings, the caption and help panel and
//! the measured rates; each frame lays out the panels and one view per world
//! (stacked or side by side, whichever draws them larger), collects their
//! commands and the keyboard's, applies them, and advances the simulation
//! by the frame's real time (within a time budget, if the app has a clock).

use crate::checkpoints::Catalogue;
use crate::command::Command;
use crate::controls;
use crate::driver_panel::{self, BetaEditor, DriverPanelState};
use crate::drivers::EgoChoice;
use crate::help;
use crate::inspector;
use crate::options::{AppOptions, DEFAULT_COMPARE_EGO};
use crate::palette;
use crate::plots;
use crate::rate::RateMeter;
use crate::runner::{Runner, SPEEDS};
use crate::scene::{self, SceneInput, SceneTitle, ViewTransform};
use crate::sliders;
use crate::social_sets;
use crate::stats;
use egui::{Pos2, Rect, Ui};
use tjunction_core::rng::splitmix64;
use tjunction_core::sim::{ACTION_SPEEDS, BetaDist, EGO};

/// Height of the plots (points).
const PLOT_HEIGHT: f32 = 78.0;
/// Below this window size (points) only the control bar and the scene are shown.
pub const MIN_PANELS_SIZE: (f32, f32) = (700.0, 420.0);
/// The share of a 60 Hz frame that simulation steps may take when the app
/// has a clock ([`SandboxApp::set_clock`]); the rest draws the frame.
pub const STEP_BUDGET_S: f64 = 0.6 / 60.0;
/// Space between the views of compare mode (points).
const VIEW_GAP: f32 = 4.0;

/// A clock in seconds (any origin), for the frame's time budget.
pub type Clock = Box<dyn Fn() -> f64>;

/// The interactive sandbox.
pub struct SandboxApp {
    runner: Runner,
    catalogue: Catalogue,
    panel: DriverPanelState,
    /// The selected vehicle: world, slot, and the slot's generation then.
    selected: Option<(usize, usize, u32)>,
    seed_text: String,
    shown_seed: u64,
    mirror: bool,
    scene_only: bool,
    help: bool,
    caption: bool,
    message: Option<String>,
    transforms: Vec<ViewTransform>,
    random_state: u64,
    rate: RateMeter,
    clock: Option<Clock>,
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
        let runner = match Runner::with_egos(
            options.seed,
            options.egos(),
            options.social.clone(),
            options.beta.clone(),
            &catalogue,
        ) {
            Ok(r) => r,
            Err(e) => {
                message = Some(format!("{e} — using β = 0"));
                Runner::with_egos(
                    options.seed,
                    options.egos(),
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
            help: options.help,
            caption: true,
            message,
            transforms: Vec::new(),
            random_state: options.seed ^ 0x5EED_CAFE,
            rate: RateMeter::default(),
            clock: None,
        };
        app.runner.speed = nearest_speed(options.speed);
        app.runner.playing = options.playing;
        app.runner.auto_restart = options.auto_restart;
        app.select(options.inspect);
        app
    }

    /// Opens the inspector on the vehicle in `slot` of the first world
    /// (None closes it); a slot without a vehicle selects nothing.
    pub fn select(&mut self, slot: Option<usize>) {
        self.select_in(0, slot);
    }

    /// Opens the inspector on the vehicle in `slot` of world `world`.
    pub fn select_in(&mut self, world: usize, slot: Option<usize>) {
        let present = |s: &usize| self.runner.worlds().get(world).is_some_and(|w| w.is_present(*s));
        self.selected = slot.filter(present).map(|s| (world, s, self.runner.generation(s)));
    }

    /// Gives the app a clock (seconds), so that the simulation steps of a
    /// frame stop after [`STEP_BUDGET_S`] and the frames stay smooth at
    /// high speeds; without one (tests, screenshots) a frame takes every
    /// step its time asks for, up to the runner's cap.
    pub fn set_clock(&mut self, clock: Clock) {
        self.clock = Some(clock);
    }

    /// Whether the help panel is open.
    pub fn help_open(&self) -> bool {
        self.help
    }

    /// The measured frames/s and steps/s.
    pub fn rate(&self) -> &RateMeter {
        &self.rate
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
        self.selected.map(|(_, s, _)| s)
    }

    /// The world of the selected vehicle.
    pub fn selected_world(&self) -> Option<usize> {
        self.selected.map(|(w, _, _)| w)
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

    /// Where the centre of the vehicle in `slot` of the first world was
    /// drawn in the last frame.
    pub fn car_screen_pos(&self, slot: usize) -> Option<Pos2> {
        self.car_screen_pos_in(0, slot)
    }

    /// Where the centre of the vehicle in `slot` of world `world` was drawn
    /// in the last frame.
    pub fn car_screen_pos_in(&self, world: usize, slot: usize) -> Option<Pos2> {
        let t = self.transforms.get(world)?;
        let w = self.runner.worlds().get(world)?;
        w.is_present(slot).then(|| t.to_screen(w.position(slot)))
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
            Command::SetEgoAt(i, choice) => self.runner.set_ego_at(i, choice, &self.catalogue),
            Command::SetCompare(on) => self.set_compare(on),
            Command::SetSocialSet(name) => match social_sets::find(&name) {
                Some(set) => {
                    self.runner.set_beta_dist(set.beta_dist());
                    self.runner.set_social(set.social(), &self.catalogue);
                    self.panel.beta = BetaEditor::from_dist(self.runner.beta_dist());
                    self.panel.share = self.runner.social_choice().share;
                }
                None => self.message = Some(format!("no social set `{name}`")),
            },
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
            Command::SelectIn(w, s) => self.select_in(w, s),
            Command::ToggleHelp => self.help = !self.help,
            Command::HideCaption => self.caption = false,
            Command::Rescan => self.catalogue = self.catalogue.rescan(),
        }
    }

    /// Compare mode on (the first ego and another beside it: `ego_ours`
    /// if the catalogue has it and the first is not it, else the first's
    /// choice again) or off (the first ego only).
    fn set_compare(&mut self, on: bool) {
        let mut egos = self.runner.ego_choices();
        if on == self.runner.is_compare() {
            return;
        }
        if on {
            let other = EgoChoice::Checkpoint(DEFAULT_COMPARE_EGO.into());
            let has_other = self.catalogue.find(DEFAULT_COMPARE_EGO).is_some();
            let second = if has_other && egos[0] != other {
                other
            } else {
                egos[0].clone()
            };
            egos.push(second);
        } else {
            egos.truncate(1);
        }
        self.runner.set_egos(egos, &self.catalogue);
        self.selected = None;
    }

    fn check_selection(&mut self) {
        if let Some((world, slot, generation)) = self.selected {
            let present = self.runner.worlds().get(world).is_some_and(|w| w.is_present(slot));
            if slot != EGO && (generation != self.runner.generation(slot) || !present) {
                self.selected = None;
            }
        }
    }

    /// The screen rectangles of the worlds' views in `area`: stacked or
    /// side by side, whichever draws the intersection larger.
    fn view_rects(area: Rect, n: usize) -> Vec<Rect> {
        if n <= 1 {
            return vec![area];
        }
        let gaps = VIEW_GAP * (n - 1) as f32;
        let stacked = egui::vec2(area.width(), (area.height() - gaps) / n as f32);
        let beside = egui::vec2((area.width() - gaps) / n as f32, area.height());
        let scale = |size: egui::Vec2| ViewTransform::fit(Rect::from_min_size(area.min, size), false).scale;
        (0..n)
            .map(|i| {
                let k = i as f32;
                if scale(stacked) >= scale(beside) {
                    Rect::from_min_size(area.min + egui::vec2(0.0, k * (stacked.y + VIEW_GAP)), stacked)
                } else {
                    Rect::from_min_size(area.min + egui::vec2(k * (beside.x + VIEW_GAP), 0.0), beside)
                }
            })
            .collect()
    }

    /// Draws every world's view into `ui` and returns the click, if any, as
    /// (world, what was clicked).
    fn views(&mut self, ui: &mut Ui) -> Option<(usize, Option<usize>)> {
        let area = ui.available_rect_before_wrap();
        let rects = Self::view_rects(area, self.runner.worlds().len());
        let compare = self.runner.is_compare();
        let last = rects.len() - 1;
        self.transforms.clear();
        let mut click = None;
        for (i, rect) in rects.into_iter().enumerate() {
            let seat = &self.runner.seats()[i];
            let title = compare.then(|| SceneTitle {
                name: format!("{} {}", i + 1, seat.label()),
                about: help::ego_about(seat.choice()),
                stats: seat.stats(),
            });
            let selected = self
                .selected
                .filter(|(w, s, _)| *w == i || *s != EGO)
                .map(|(_, s, _)| s);
            let out = ui
                .scope_builder(egui::UiBuilder::new().max_rect(rect).id_salt(("view", i)), |ui| {
                    scene::show(
                        ui,
                        &SceneInput {
                            world: &self.runner.worlds()[i],
                            trails: seat.trails(),
                            selected,
                            mirror: self.mirror,
                            title,
                            legend: i == last,
                            beliefs: std::array::from_fn(|s| if s == EGO { None } else { seat.beliefs(s) }),
                        },
                    )
                })
                .inner;
            self.transforms.push(out.transform);
            if let Some(c) = out.clicked {
                click = Some((i, c));
            }
        }
        click
    }

    /// One frame: lays out the panels and the scene, applies what they and
    /// the keyboard ask, and advances the simulation by the frame's time.
    pub fn ui(&mut self, ui: &mut Ui) {
        let ctx = ui.ctx().clone();
        let mut cmds = Vec::new();
        let manual = self.runner.has_manual_ego();
        controls::keyboard(&ctx, manual, &mut cmds);
        if self.runner.seed() != self.shown_seed {
            self.shown_seed = self.runner.seed();
            self.seed_text = self.shown_seed.to_string();
        }
        let size = ui.available_size();
        let panels = !self.scene_only && size.x >= MIN_PANELS_SIZE.0 && size.y >= MIN_PANELS_SIZE.1;
        if !self.scene_only {
            egui::Panel::top("controls").show(ui, |ui| {
                controls::bar(
                    ui,
                    &self.runner,
                    &mut self.seed_text,
                    self.mirror,
                    &self.rate,
                    &mut cmds,
                );
                if let Some(m) = &self.message {
                    ui.colored_label(palette::ERROR, m);
                }
            });
        }
        if panels {
            egui::Panel::left("drivers").default_size(200.0).show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    driver_panel::show(ui, &self.runner, &self.catalogue, &mut self.panel, &mut cmds);
                    ui.separator();
                    let outcomes: Vec<_> = self.runner.seats().iter().map(|s| (s.label(), *s.stats())).collect();
                    stats::show(ui, &outcomes);
                    ui.separator();
                    driver_panel::checkpoints_ui(ui, &self.catalogue, &mut cmds);
                });
            });
            egui::Panel::right("cars").default_size(235.0).show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    if let Some((world, slot, _)) = self.selected {
                        inspector::show(ui, &self.runner, world, slot, &mut cmds);
                    }
                    sliders::show(ui, &self.runner, self.selected(), &mut cmds);
                });
            });
            egui::Panel::bottom("plots").show(ui, |ui| {
                plots::show(ui, self.runner.seats(), PLOT_HEIGHT);
            });
        }
        let caption = self.caption && panels;
        let click = egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| {
                if caption {
                    help::caption_ui(ui, &self.runner, &mut cmds);
                }
                self.views(ui)
            })
            .inner;
        if let Some((world, c)) = click {
            cmds.push(Command::SelectIn(world, c));
        }
        let mut help = self.help;
        help::show(&ctx, &mut help);
        if help != self.help {
            cmds.push(Command::ToggleHelp);
        }
        for c in cmds {
            self.apply(c);
        }
        let (dt, time) = ui.input(|i| (i.stable_dt as f64, i.time));
        match &self.clock {
            Some(clock) => {
                let deadline = clock() + STEP_BUDGET_S;
                self.runner.advance_within(dt, &mut || clock() >= deadline);
            }
            None => {
                self.runner.advance(dt);
            }
        }
        self.rate.record(time, self.runner.total_steps());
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
