//! One ego of the runner and what is recorded about its world: the ego's
//! driver choice and the driver built from it (with its load error), the
//! trails, the ego's series of the episode, the outcome counters across
//! episodes and the ego's last action. The world itself stays in the
//! runner, beside the other egos' worlds, so the social drivers of all of
//! them act in one batch.

use crate::checkpoints::Catalogue;
use crate::drivers::{self, EgoChoice, EgoDriver};
use crate::stats::{EpisodeSeries, OutcomeStats};
use crate::trails::Trails;
use tjunction_core::sim::{EGO, StepOutput, World};

/// One ego: its driver and its record.
pub struct Seat {
    choice: EgoChoice,
    driver: EgoDriver,
    error: Option<String>,
    trails: Trails,
    series: EpisodeSeries,
    stats: OutcomeStats,
    last_action: u8,
}

impl Seat {
    /// The seat of `choice` for an episode with `seed` of `world`.
    pub fn new(choice: EgoChoice, catalogue: &Catalogue, seed: u64, world: &World) -> Self {
        let built = drivers::build_ego(&choice, catalogue, seed);
        Self {
            choice,
            driver: built.driver,
            error: built.error,
            trails: Trails::new(world),
            series: EpisodeSeries::new(world.velocity(EGO).length()),
            stats: OutcomeStats::default(),
            last_action: 0,
        }
    }

    /// Switches the driver (the record stays).
    pub fn set_choice(&mut self, choice: EgoChoice, catalogue: &Catalogue, seed: u64) {
        let built = drivers::build_ego(&choice, catalogue, seed);
        self.driver = built.driver;
        self.error = built.error;
        self.choice = choice;
    }

    /// Starts the record of a new episode of `world` with `seed`; a random
    /// ego is reseeded from it, so an episode is a function of its seed.
    pub fn reset(&mut self, world: &World, seed: u64) {
        if self.choice == EgoChoice::Random {
            self.driver = drivers::build_ego(&self.choice, &Catalogue::default(), seed).driver;
        }
        self.trails = Trails::new(world);
        self.series = EpisodeSeries::new(world.velocity(EGO).length());
    }

    /// Records the step `out` that `world` just took with the ego's `action`.
    pub fn record(&mut self, world: &World, out: &StepOutput, action: u8) {
        self.last_action = action;
        self.trails.record(world, &out.spawned);
        self.series
            .push(world.step_count(), world.velocity(EGO).length(), out.reward[EGO]);
        if let Some(outcome) = out.outcome {
            self.stats.record(outcome);
        }
    }

    /// Clears the outcome counters.
    pub fn clear_stats(&mut self) {
        self.stats = OutcomeStats::default();
    }

    /// The driver choice.
    pub fn choice(&self) -> &EgoChoice {
        &self.choice
    }

    /// The driver in use.
    pub fn driver(&self) -> &EgoDriver {
        &self.driver
    }

    /// The driver, mutably (to act).
    pub fn driver_mut(&mut self) -> &mut EgoDriver {
        &mut self.driver
    }

    /// Why the choice could not be honoured, if it could not.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Whether the ego is driven by a learned policy (its checkpoint loaded).
    pub fn is_learned(&self) -> bool {
        matches!(self.choice, EgoChoice::Checkpoint(_) | EgoChoice::Plan) && self.error.is_none()
    }

    /// The trails of this ego's world.
    pub fn trails(&self) -> &Trails {
        &self.trails
    }

    /// The ego's series of this episode.
    pub fn series(&self) -> &EpisodeSeries {
        &self.series
    }

    /// Outcome counters across episodes.
    pub fn stats(&self) -> &OutcomeStats {
        &self.stats
    }

    /// The ego's action in the last step of its world.
    pub fn last_action(&self) -> u8 {
        self.last_action
    }

    /// A short name for the UI: the checkpoint's name, or the driver's.
    pub fn label(&self) -> String {
        match &self.choice {
            EgoChoice::Checkpoint(name) if self.error.is_none() => name.clone(),
            EgoChoice::Checkpoint(name) => format!("{name} (not loaded)"),
            EgoChoice::Plan if self.error.is_some() => format!("{} (not loaded)", self.choice),
            other => other.to_string(),
        }
    }

    /// The ego's inferred latent traits per social slot (`[12 × 2]`), if its
    /// driver infers traits.
    pub fn latents(&self) -> Option<&[f32]> {
        match &self.driver {
            EgoDriver::Manual => None,
            EgoDriver::Policy(p) => p.latents(0),
        }
    }

    /// What the ego believes of the car in `slot`, if its driver infers
    /// the drivers and has watched it.
    pub fn beliefs(&self, slot: usize) -> Option<tjunction_core::agents::Belief> {
        match &self.driver {
            EgoDriver::Manual => None,
            EgoDriver::Policy(p) => p.beliefs(0, slot),
        }
    }

    /// The ego's action probabilities behind its last action, if its driver has them.
    pub fn probs(&self) -> Option<[f32; 3]> {
        match &self.driver {
            EgoDriver::Manual => None,
            EgoDriver::Policy(p) => p.probs(0, EGO),
        }
    }
}
