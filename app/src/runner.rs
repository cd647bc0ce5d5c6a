//! The simulation runner: one world with its drivers, stepped at the
//! simulator's fixed dt however fast the screen redraws (real time × speed
//! is accumulated and whole steps are taken, at most
//! [`MAX_STEPS_PER_FRAME`] per frame), with the bookkeeping around each
//! step: driver actions, β for new cars and locks, trails, the ego's
//! series, outcome counters and automatic restarts. No UI here.

use crate::checkpoints::Catalogue;
use crate::drivers::{self, EgoChoice, EgoDriver, SocialChoice};
use crate::stats::{EpisodeSeries, OutcomeStats};
use crate::trails::Trails;
use tjunction_core::agents::Policy;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{
    ACTION_SPEEDS, BetaDist, Driver, EGO, MAX_SOCIAL, N_SLOTS, ScenarioConfig, SocialMix, StepOutput, World,
};

/// Most simulation steps taken in one frame; time beyond that is dropped so
/// a slow frame never snowballs.
pub const MAX_STEPS_PER_FRAME: usize = 64;
/// Longest frame time accounted (s); longer gaps (a sleeping laptop) are cut.
pub const MAX_FRAME_DT: f64 = 0.25;
/// Simulated seconds an ended episode stays on screen before an automatic restart.
pub const RESTART_HOLD_S: f64 = 1.0;
/// The playback speeds offered (multiples of real time).
pub const SPEEDS: [f64; 9] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0];

/// One world, its drivers and everything recorded about it.
pub struct Runner {
    base: ScenarioConfig,
    world: World,
    seed: u64,
    ego_choice: EgoChoice,
    ego: EgoDriver,
    manual_action: u8,
    social_choice: SocialChoice,
    social: Option<Box<dyn Policy>>,
    beta_dist: BetaDist,
    beta_rng: Rng,
    locked: [bool; N_SLOTS],
    generation: [u32; N_SLOTS],
    trails: Trails,
    series: EpisodeSeries,
    stats: OutcomeStats,
    ego_error: Option<String>,
    social_error: Option<String>,
    step_error: Option<String>,
    /// Whether time runs.
    pub playing: bool,
    /// Playback speed (multiple of real time).
    pub speed: f64,
    /// Whether an ended episode is followed by the next seed's.
    pub auto_restart: bool,
    accumulator: f64,
    done_hold: f64,
    last_ego_action: u8,
}

impl Runner {
    /// A runner for the default scenario with these drivers, reset with `seed`.
    pub fn new(
        seed: u64,
        ego: EgoChoice,
        social: SocialChoice,
        beta_dist: BetaDist,
        catalogue: &Catalogue,
    ) -> Result<Self, String> {
        let base = ScenarioConfig::default();
        let probe = ScenarioConfig {
            social: SocialMix {
                learned_prob: 0.0,
                beta: beta_dist.clone(),
            },
            ..base.clone()
        };
        let world = World::new(probe, seed).map_err(|e| e.to_string())?;
        let built_ego = drivers::build_ego(&ego, catalogue, seed);
        let built_social = drivers::build_social(&social, catalogue, seed);
        let mut r = Self {
            base,
            trails: Trails::new(&world),
            series: EpisodeSeries::new(0.0),
            world,
            seed,
            ego_choice: ego,
            ego: built_ego.driver,
            manual_action: 0,
            social_choice: social,
            social: built_social.driver,
            beta_dist,
            beta_rng: Rng::new(0),
            locked: [false; N_SLOTS],
            generation: [0; N_SLOTS],
            stats: OutcomeStats::default(),
            ego_error: built_ego.error,
            social_error: built_social.error,
            step_error: None,
            playing: false,
            speed: 1.0,
            auto_restart: true,
            accumulator: 0.0,
            done_hold: 0.0,
            last_ego_action: 0,
        };
        r.reset(seed);
        Ok(r)
    }

    /// The scenario config a new episode is built with.
    fn config(&self) -> ScenarioConfig {
        let learned_prob = if self.social.is_some() {
            self.social_choice.learned_prob()
        } else {
            0.0
        };
        ScenarioConfig {
            social: SocialMix {
                learned_prob,
                beta: self.beta_dist.clone(),
            },
            ..self.base.clone()
        }
    }

    /// Starts a new episode with `seed` (built-in random drivers are
    /// reseeded from it, so an episode is a function of its seed).
    pub fn reset(&mut self, seed: u64) {
        match World::new(self.config(), seed) {
            Ok(w) => self.world = w,
            Err(e) => {
                self.step_error = Some(format!("cannot start an episode: {e}"));
                return;
            }
        }
        self.seed = seed;
        let empty = Catalogue::default();
        if self.ego_choice == EgoChoice::Random {
            self.ego = drivers::build_ego(&self.ego_choice, &empty, seed).driver;
        }
        if matches!(self.social_choice.external, Some(drivers::ExternalChoice::Random)) && self.social.is_some() {
            self.social = drivers::build_social(&self.social_choice, &empty, seed).driver;
        }
        self.beta_rng = Rng::new(derive_seed(seed, 0xBE7A));
        self.locked = [false; N_SLOTS];
        for g in &mut self.generation {
            *g = g.wrapping_add(1);
        }
        self.trails = Trails::new(&self.world);
        self.series = EpisodeSeries::new(self.world.velocity(EGO).length());
        self.accumulator = 0.0;
        self.done_hold = 0.0;
        self.step_error = None;
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The seed of the current episode.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The trails.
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

    /// The ego's driver choice.
    pub fn ego_choice(&self) -> &EgoChoice {
        &self.ego_choice
    }

    /// Whether the ego is driven by a learned policy (its checkpoint loaded).
    pub fn ego_is_learned(&self) -> bool {
        matches!(self.ego_choice, EgoChoice::Checkpoint(_)) && self.ego_error.is_none()
    }

    /// The ego's driver in use.
    pub fn ego_driver(&self) -> &EgoDriver {
        &self.ego
    }

    /// The social driver choice.
    pub fn social_choice(&self) -> &SocialChoice {
        &self.social_choice
    }

    /// The external social policy in use, if any.
    pub fn social_policy(&self) -> Option<&dyn Policy> {
        self.social.as_deref()
    }

    /// The β distribution for newly spawned externally driven cars.
    pub fn beta_dist(&self) -> &BetaDist {
        &self.beta_dist
    }

    /// The manual ego action.
    pub fn manual_action(&self) -> u8 {
        self.manual_action
    }

    /// The ego's action in the last step.
    pub fn last_ego_action(&self) -> u8 {
        self.last_ego_action
    }

    /// Every current problem, for the UI: driver fallbacks, step failures.
    pub fn errors(&self) -> impl Iterator<Item = &str> {
        [&self.ego_error, &self.social_error, &self.step_error]
            .into_iter()
            .filter_map(|e| e.as_deref())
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

    /// Locks or unlocks the β of the car in `slot`.
    pub fn set_locked(&mut self, slot: usize, locked: bool) {
        if let Some(l) = self.locked.get_mut(slot) {
            *l = locked;
        }
    }

    /// Sets the β of the car in `slot` while the episode runs.
    pub fn set_beta(&mut self, slot: usize, beta: f64) -> Result<(), String> {
        self.world.set_beta(slot, beta).map_err(|e| e.to_string())
    }

    /// Changes the β distribution: newly spawned cars draw from it, and the
    /// externally driven cars on the road that are not locked redraw now.
    pub fn set_beta_dist(&mut self, dist: BetaDist) {
        self.beta_dist = dist;
        for slot in 1..N_SLOTS {
            if self.world.is_present(slot) && self.world.driver(slot) == Driver::External && !self.locked[slot] {
                let b = self.beta_dist.sample(&mut self.beta_rng);
                if let Err(e) = self.world.set_beta(slot, b) {
                    self.step_error = Some(e.to_string());
                }
            }
        }
    }

    /// Sets the manual ego's action (an index into [`ACTION_SPEEDS`]).
    pub fn set_manual_action(&mut self, action: u8) {
        if (action as usize) < ACTION_SPEEDS.len() {
            self.manual_action = action;
        }
    }

    /// Switches the ego's driver (the episode goes on).
    pub fn set_ego(&mut self, choice: EgoChoice, catalogue: &Catalogue) {
        let built = drivers::build_ego(&choice, catalogue, self.seed);
        self.ego = built.driver;
        self.ego_error = built.error;
        self.ego_choice = choice;
    }

    /// Switches the social drivers and restarts the episode with the same seed.
    pub fn set_social(&mut self, choice: SocialChoice, catalogue: &Catalogue) {
        let built = drivers::build_social(&choice, catalogue, self.seed);
        self.social = built.driver;
        self.social_error = built.error;
        self.social_choice = choice;
        self.reset(self.seed);
    }

    /// The ego policy's inferred latent traits per social slot (`[12 × 2]`), if it infers traits.
    pub fn ego_latents(&self) -> Option<&[f32]> {
        match &self.ego {
            EgoDriver::Manual => None,
            EgoDriver::Policy(p) => p.latents(0),
        }
    }

    /// The ego's action probabilities behind its last action, if its driver has them.
    pub fn ego_probs(&self) -> Option<[f32; 3]> {
        match &self.ego {
            EgoDriver::Manual => None,
            EgoDriver::Policy(p) => p.probs(0, EGO),
        }
    }

    /// The action probabilities of the externally driven car in `slot`.
    pub fn social_probs(&self, slot: usize) -> Option<[f32; 3]> {
        if !self.world.is_present(slot) || self.world.driver(slot) != Driver::External {
            return None;
        }
        self.social.as_ref().and_then(|p| p.probs(0, slot))
    }

    /// Takes one simulation step; false when the episode had already ended
    /// or a driver failed (the message is in [`Self::errors`]).
    pub fn step_once(&mut self) -> bool {
        if self.world.is_done() {
            return false;
        }
        let worlds = std::slice::from_ref(&self.world);
        let ego_action = match &mut self.ego {
            EgoDriver::Manual => Ok(self.manual_action),
            EgoDriver::Policy(p) => {
                let mut a = [0u8; 1];
                p.act(worlds, &mut a)
                    .map(|()| a[0])
                    .map_err(|e| format!("ego policy failed: {e}"))
            }
        };
        let mut social = [0u8; MAX_SOCIAL];
        let social_ok = match &mut self.social {
            Some(p) => p
                .act(worlds, &mut social)
                .map_err(|e| format!("social policy failed: {e}")),
            None => Ok(()),
        };
        let ego_action = match (ego_action, social_ok) {
            (Ok(a), Ok(())) => a,
            (Err(e), _) | (_, Err(e)) => {
                self.fail(e);
                return false;
            }
        };
        let out: StepOutput = match self.world.step(ego_action, &social) {
            Ok(out) => out.clone(),
            Err(e) => {
                self.fail(format!("step failed: {e}"));
                return false;
            }
        };
        self.last_ego_action = ego_action;
        self.after_step(&out);
        true
    }

    fn fail(&mut self, msg: String) {
        self.step_error = Some(msg);
        self.playing = false;
    }

    fn after_step(&mut self, out: &StepOutput) {
        let world_dist_differs = self.world.config().social.beta != self.beta_dist;
        for slot in 1..N_SLOTS {
            if !out.spawned[slot] {
                continue;
            }
            self.locked[slot] = false;
            self.generation[slot] = self.generation[slot].wrapping_add(1);
            if world_dist_differs && self.world.driver(slot) == Driver::External {
                let b = self.beta_dist.sample(&mut self.beta_rng);
                if let Err(e) = self.world.set_beta(slot, b) {
                    self.step_error = Some(e.to_string());
                }
            }
        }
        for slot in 1..N_SLOTS {
            if !self.world.is_present(slot) {
                self.locked[slot] = false;
            }
        }
        self.trails.record(&self.world, &out.spawned);
        self.series.push(
            self.world.step_count(),
            self.world.velocity(EGO).length(),
            out.reward[EGO],
        );
        if let Some(outcome) = out.outcome {
            self.stats.record(outcome);
        }
    }

    /// Advances by one frame of `frame_dt` real seconds: while playing,
    /// takes the whole steps that fit into the accumulated time × speed, and
    /// after an ended episode restarts with the next seed (if set to) or
    /// pauses. Returns the steps taken.
    pub fn advance(&mut self, frame_dt: f64) -> usize {
        if !self.playing {
            return 0;
        }
        let sim_dt = frame_dt.clamp(0.0, MAX_FRAME_DT) * self.speed;
        if self.world.is_done() {
            if self.auto_restart {
                self.done_hold += sim_dt;
                if self.done_hold >= RESTART_HOLD_S {
                    self.reset(self.seed.wrapping_add(1));
                }
            } else {
                self.playing = false;
            }
            return 0;
        }
        let dt = self.world.config().dt;
        self.accumulator += sim_dt;
        let mut n = 0;
        while self.accumulator + 1e-9 >= dt && n < MAX_STEPS_PER_FRAME {
            self.accumulator -= dt;
            if !self.step_once() {
                break;
            }
            n += 1;
            if self.world.is_done() {
                self.accumulator = 0.0;
                break;
            }
        }
        if n == MAX_STEPS_PER_FRAME {
            self.accumulator = self.accumulator.min(dt);
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runner() -> Runner {
        Runner::new(
            3,
            EgoChoice::Constant(0),
            SocialChoice::idm(),
            BetaDist::Fixed(0.0),
            &Catalogue::default(),
        )
        .unwrap()
    }

    #[test]
    fn steps_follow_accumulated_time_not_frames() {
        let mut r = runner();
        assert_eq!(r.advance(1.0 / 60.0), 0, "paused");
        r.playing = true;
        let mut steps = 0;
        for _ in 0..60 {
            steps += r.advance(1.0 / 60.0);
        }
        assert_eq!(steps, 10, "one second of real time at 1x is 10 steps");
        r.speed = 64.0;
        assert_eq!(r.advance(0.25), MAX_STEPS_PER_FRAME, "capped");
        assert_eq!(r.world().step_count() as usize, 10 + MAX_STEPS_PER_FRAME);
    }

    #[test]
    fn episodes_are_counted_and_restarted() {
        let mut r = runner();
        r.set_ego(EgoChoice::Constant(2), &Catalogue::default());
        r.playing = true;
        r.speed = 64.0;
        for _ in 0..200 {
            r.advance(0.25);
            if r.stats().total() > 0 {
                break;
            }
        }
        assert_eq!(r.stats().total(), 1);
        assert!(r.world().is_done());
        r.advance(0.25);
        assert_eq!(r.seed(), 4, "restarted with the next seed");
        assert_eq!(r.world().step_count(), 0);
    }

    #[test]
    fn beta_dist_change_spares_locked_cars() {
        let mut r = Runner::new(
            5,
            EgoChoice::Constant(0),
            "random".parse().unwrap(),
            BetaDist::Fixed(0.0),
            &Catalogue::default(),
        )
        .unwrap();
        let cars: Vec<usize> = (1..N_SLOTS).filter(|s| r.world().is_present(*s)).collect();
        assert!(cars.len() >= 2);
        r.set_locked(cars[0], true);
        r.set_beta_dist(BetaDist::Fixed(2.0));
        assert_eq!(r.world().beta(cars[0]), 0.0);
        assert_eq!(r.world().beta(cars[1]), 2.0);
        for _ in 0..100 {
            r.step_once();
        }
        for s in 1..N_SLOTS {
            if r.world().is_present(s) && !r.is_locked(s) {
                assert_eq!(r.world().beta(s), 2.0, "slot {s}");
            }
        }
    }
}
