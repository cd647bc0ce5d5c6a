//! The simulation runner: one world per ego (one in the single view, two or
//! more in compare mode), all with the same seed and the same social
//! drivers, stepped in lockstep at the simulator's fixed dt however fast the
//! screen redraws (real time × speed is accumulated and whole steps are
//! taken, at most [`Runner::max_steps_per_frame`] per frame), with the
//! bookkeeping around each step: driver actions (the social cars of every
//! world in one batch), β for new cars and locks (one per slot, shared by
//! the worlds, so the same car has the same β in each), each ego's trails,
//! series and outcome counters, and restarting every world together. No UI
//! here.
//!
//! Until the egos' behaviour differs, the worlds are the same: the same
//! seed spawns the same cars, a learned social policy acts greedily and
//! sees each world in its own rows of the batch, a random one runs one copy
//! per world from the same seed, and β draws are made once per car.
//!
//! This file holds the runner's state, its episodes and what the UI reads
//! and changes; `stepping` takes the steps, `social` holds the social
//! drivers of every world.

mod social;
mod stepping;

use crate::checkpoints::Catalogue;
use crate::drivers::{EgoChoice, EgoDriver, ExternalChoice, SocialChoice};
use crate::seat::Seat;
use crate::stats::{EpisodeSeries, OutcomeStats};
use crate::trails::Trails;
use social::SocialDrivers;
use tjunction_core::agents::Policy;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{ACTION_SPEEDS, BetaDist, Driver, N_SLOTS, ScenarioConfig, SocialMix, World};

/// Most simulation steps taken in one frame by default; time beyond that
/// is dropped so a slow frame never snowballs.
pub const MAX_STEPS_PER_FRAME: usize = 64;
/// Longest frame time accounted (s); longer gaps (a sleeping laptop) are cut.
pub const MAX_FRAME_DT: f64 = 0.25;
/// Simulated seconds an ended episode stays on screen before an automatic restart.
pub const RESTART_HOLD_S: f64 = 1.0;
/// The playback speeds offered (multiples of real time).
pub const SPEEDS: [f64; 11] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0];
/// The fastest playback speed.
pub const MAX_SPEED: f64 = SPEEDS[SPEEDS.len() - 1];

/// The worlds, their egos and drivers, and everything recorded about them.
pub struct Runner {
    base: ScenarioConfig,
    worlds: Vec<World>,
    seats: Vec<Seat>,
    seed: u64,
    manual_action: u8,
    social_choice: SocialChoice,
    social: SocialDrivers,
    beta_dist: BetaDist,
    beta_rng: Rng,
    locked: [bool; N_SLOTS],
    generation: [u32; N_SLOTS],
    social_error: Option<String>,
    step_error: Option<String>,
    /// Whether time runs.
    pub playing: bool,
    /// Playback speed (multiple of real time).
    pub speed: f64,
    /// Whether an ended episode is followed by the next seed's.
    pub auto_restart: bool,
    /// Most lockstep steps taken in one frame.
    pub max_steps_per_frame: usize,
    accumulator: f64,
    done_hold: f64,
    total_steps: u64,
}

impl Runner {
    /// A runner for the default scenario with one world for `ego`, reset
    /// with `seed`.
    pub fn new(
        seed: u64,
        ego: EgoChoice,
        social: SocialChoice,
        beta_dist: BetaDist,
        catalogue: &Catalogue,
    ) -> Result<Self, String> {
        Self::with_egos(seed, vec![ego], social, beta_dist, catalogue)
    }

    /// A runner for the default scenario with one world per ego of `egos`
    /// (at least one), side by side in lockstep, reset with `seed`.
    pub fn with_egos(
        seed: u64,
        egos: Vec<EgoChoice>,
        social: SocialChoice,
        beta_dist: BetaDist,
        catalogue: &Catalogue,
    ) -> Result<Self, String> {
        if egos.is_empty() {
            return Err("the runner needs at least one ego".into());
        }
        let base = ScenarioConfig::default();
        let probe = ScenarioConfig {
            social: SocialMix {
                learned_prob: 0.0,
                beta: beta_dist.clone(),
            },
            ..base.clone()
        };
        let world = World::new(probe, seed).map_err(|e| e.to_string())?;
        let seats: Vec<Seat> = egos
            .into_iter()
            .map(|e| Seat::new(e, catalogue, seed, &world))
            .collect();
        let (social_drivers, social_error) = SocialDrivers::build(&social, catalogue, seed, seats.len());
        let mut r = Self {
            base,
            worlds: vec![world; seats.len()],
            seats,
            seed,
            manual_action: 0,
            social_choice: social,
            social: social_drivers,
            beta_dist,
            beta_rng: Rng::new(0),
            locked: [false; N_SLOTS],
            generation: [0; N_SLOTS],
            social_error,
            step_error: None,
            playing: false,
            speed: 1.0,
            auto_restart: true,
            max_steps_per_frame: MAX_STEPS_PER_FRAME,
            accumulator: 0.0,
            done_hold: 0.0,
            total_steps: 0,
        };
        r.reset(seed);
        Ok(r)
    }

    /// The scenario config a new episode is built with.
    fn config(&self) -> ScenarioConfig {
        let learned_prob = if self.social.is_idm() {
            0.0
        } else {
            self.social_choice.learned_prob()
        };
        ScenarioConfig {
            social: SocialMix {
                learned_prob,
                beta: self.beta_dist.clone(),
            },
            ..self.base.clone()
        }
    }

    /// Starts a new episode with `seed` in every world (built-in random
    /// drivers are reseeded from it, so an episode is a function of its seed).
    pub fn reset(&mut self, seed: u64) {
        let world = match World::new(self.config(), seed) {
            Ok(w) => w,
            Err(e) => {
                self.step_error = Some(format!("cannot start an episode: {e}"));
                return;
            }
        };
        self.worlds = vec![world; self.seats.len()];
        self.seed = seed;
        for (seat, world) in self.seats.iter_mut().zip(&self.worlds) {
            seat.reset(world, seed);
        }
        let random = matches!(self.social_choice.external, Some(ExternalChoice::Random));
        if random && !self.social.is_idm() {
            let (social, _) = SocialDrivers::build(&self.social_choice, &Catalogue::default(), seed, self.seats.len());
            self.social = social;
        }
        self.beta_rng = Rng::new(derive_seed(seed, 0xBE7A));
        self.locked = [false; N_SLOTS];
        for g in &mut self.generation {
            *g = g.wrapping_add(1);
        }
        self.accumulator = 0.0;
        self.done_hold = 0.0;
        self.step_error = None;
    }

    /// The first world (the only one outside compare mode).
    pub fn world(&self) -> &World {
        &self.worlds[0]
    }

    /// Every world, one per ego, in the order of the egos.
    pub fn worlds(&self) -> &[World] {
        &self.worlds
    }

    /// Every ego with its record, in the order of the worlds.
    pub fn seats(&self) -> &[Seat] {
        &self.seats
    }

    /// Whether two or more egos drive side by side.
    pub fn is_compare(&self) -> bool {
        self.seats.len() > 1
    }

    /// The seed of the current episode.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Lockstep steps taken since the runner was made (every episode).
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// The trails of the first world.
    pub fn trails(&self) -> &Trails {
        self.seats[0].trails()
    }

    /// The first ego's series of this episode.
    pub fn series(&self) -> &EpisodeSeries {
        self.seats[0].series()
    }

    /// The first ego's outcome counters across episodes.
    pub fn stats(&self) -> &OutcomeStats {
        self.seats[0].stats()
    }

    /// The first ego's driver choice.
    pub fn ego_choice(&self) -> &EgoChoice {
        self.seats[0].choice()
    }

    /// The driver choices of every ego.
    pub fn ego_choices(&self) -> Vec<EgoChoice> {
        self.seats.iter().map(|s| s.choice().clone()).collect()
    }

    /// Whether the first ego is driven by a learned policy (its checkpoint loaded).
    pub fn ego_is_learned(&self) -> bool {
        self.seats[0].is_learned()
    }

    /// The first ego's driver in use.
    pub fn ego_driver(&self) -> &EgoDriver {
        self.seats[0].driver()
    }

    /// Whether any ego is driven by the keys.
    pub fn has_manual_ego(&self) -> bool {
        self.seats.iter().any(|s| matches!(s.driver(), EgoDriver::Manual))
    }

    /// The social driver choice.
    pub fn social_choice(&self) -> &SocialChoice {
        &self.social_choice
    }

    /// The external social policy of the first world, if any.
    pub fn social_policy(&self) -> Option<&dyn Policy> {
        self.social.first()
    }

    /// The β distribution for newly spawned externally driven cars.
    pub fn beta_dist(&self) -> &BetaDist {
        &self.beta_dist
    }

    /// The manual ego action.
    pub fn manual_action(&self) -> u8 {
        self.manual_action
    }

    /// The first ego's action in the last step.
    pub fn last_ego_action(&self) -> u8 {
        self.seats[0].last_action()
    }

    /// Every current problem, for the UI: driver fallbacks, step failures.
    pub fn errors(&self) -> impl Iterator<Item = &str> {
        self.seats.iter().filter_map(|s| s.error()).chain(
            [&self.social_error, &self.step_error]
                .into_iter()
                .filter_map(|e| e.as_deref()),
        )
    }

    /// Whether the car in `slot` keeps its β when the distribution changes.
    pub fn is_locked(&self, slot: usize) -> bool {
        self.locked.get(slot).copied().unwrap_or(false)
    }

    /// A number that changes whenever `slot` gets a new vehicle (or the
    /// episode restarts), so a selection can tell the car it chose is gone.
    pub fn generation(&self, slot: usize) -> u32 {
        self.generation.get(slot).copied().unwrap_or(0)
    }

    /// Whether a vehicle is in `slot` in any world.
    pub fn is_present_anywhere(&self, slot: usize) -> bool {
        slot < N_SLOTS && self.worlds.iter().any(|w| w.is_present(slot))
    }

    /// The first world that has a vehicle in `slot`.
    pub fn world_with(&self, slot: usize) -> Option<&World> {
        self.worlds.iter().find(|w| slot < N_SLOTS && w.is_present(slot))
    }

    /// Locks or unlocks the β of the car in `slot`.
    pub fn set_locked(&mut self, slot: usize, locked: bool) {
        if let Some(l) = self.locked.get_mut(slot) {
            *l = locked;
        }
    }

    /// Sets the β of the car in `slot` while the episode runs, in every
    /// world that has it; an error if none has.
    pub fn set_beta(&mut self, slot: usize, beta: f64) -> Result<(), String> {
        if !self.is_present_anywhere(slot) {
            // The world's own message for an empty slot.
            return self.worlds[0].set_beta(slot, beta).map_err(|e| e.to_string());
        }
        for w in &mut self.worlds {
            if w.is_present(slot) {
                w.set_beta(slot, beta).map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    }

    /// Changes the β distribution: newly spawned cars draw from it, and the
    /// externally driven cars on the road that are not locked redraw now
    /// (one draw per car, the same in every world).
    pub fn set_beta_dist(&mut self, dist: BetaDist) {
        self.beta_dist = dist;
        for slot in 1..N_SLOTS {
            let external = |w: &World| w.is_present(slot) && w.driver(slot) == Driver::External;
            if self.locked[slot] || !self.worlds.iter().any(external) {
                continue;
            }
            let b = self.beta_dist.sample(&mut self.beta_rng);
            for w in self.worlds.iter_mut().filter(|w| external(w)) {
                if let Err(e) = w.set_beta(slot, b) {
                    self.step_error = Some(e.to_string());
                }
            }
        }
    }

    /// Sets the manual egos' action (an index into [`ACTION_SPEEDS`]).
    pub fn set_manual_action(&mut self, action: u8) {
        if (action as usize) < ACTION_SPEEDS.len() {
            self.manual_action = action;
        }
    }

    /// Switches the first ego's driver (see [`Self::set_ego_at`]).
    pub fn set_ego(&mut self, choice: EgoChoice, catalogue: &Catalogue) {
        self.set_ego_at(0, choice, catalogue);
    }

    /// Switches the driver of ego `index`. With one ego the episode goes
    /// on; in compare mode every world restarts with the same seed and the
    /// counters start over, so they count the same episodes for each ego.
    pub fn set_ego_at(&mut self, index: usize, choice: EgoChoice, catalogue: &Catalogue) {
        let Some(seat) = self.seats.get_mut(index) else {
            return;
        };
        seat.set_choice(choice, catalogue, self.seed);
        if self.is_compare() {
            self.clear_stats();
            self.reset(self.seed);
        }
    }

    /// Replaces the egos (one world each; at least one, else nothing
    /// changes), restarting every world with the same seed and the counters
    /// from zero.
    pub fn set_egos(&mut self, egos: Vec<EgoChoice>, catalogue: &Catalogue) {
        if egos.is_empty() {
            return;
        }
        self.seats = egos
            .into_iter()
            .map(|e| Seat::new(e, catalogue, self.seed, &self.worlds[0]))
            .collect();
        let (social, error) = SocialDrivers::build(&self.social_choice, catalogue, self.seed, self.seats.len());
        self.social = social;
        self.social_error = error;
        self.reset(self.seed);
    }

    /// Clears every ego's outcome counters.
    pub fn clear_stats(&mut self) {
        for s in &mut self.seats {
            s.clear_stats();
        }
    }

    /// Switches the social drivers and restarts the episode with the same seed.
    pub fn set_social(&mut self, choice: SocialChoice, catalogue: &Catalogue) {
        let (social, error) = SocialDrivers::build(&choice, catalogue, self.seed, self.seats.len());
        self.social = social;
        self.social_error = error;
        self.social_choice = choice;
        self.reset(self.seed);
    }

    /// The first ego's inferred latent traits per social slot (`[12 × 2]`), if it infers traits.
    pub fn ego_latents(&self) -> Option<&[f32]> {
        self.seats[0].latents()
    }

    /// The first ego's action probabilities behind its last action, if its driver has them.
    pub fn ego_probs(&self) -> Option<[f32; 3]> {
        self.seats[0].probs()
    }

    /// The action probabilities of the externally driven car in `slot` of the first world.
    pub fn social_probs(&self, slot: usize) -> Option<[f32; 3]> {
        self.social_probs_at(0, slot)
    }

    /// The action probabilities of the externally driven car in `slot` of world `env`.
    pub fn social_probs_at(&self, env: usize, slot: usize) -> Option<[f32; 3]> {
        let w = self.worlds.get(env)?;
        if !w.is_present(slot) || w.driver(slot) != Driver::External {
            return None;
        }
        self.social.probs(env, slot)
    }
}

#[cfg(test)]
mod tests;
