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

use crate::checkpoints::Catalogue;
use crate::drivers::{self, EgoChoice, EgoDriver, ExternalChoice, SocialChoice};
use crate::seat::Seat;
use crate::stats::{EpisodeSeries, OutcomeStats};
use crate::trails::Trails;
use tjunction_core::agents::Policy;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{
    ACTION_SPEEDS, BetaDist, Driver, MAX_SOCIAL, N_SLOTS, ScenarioConfig, SocialMix, StepOutput, World,
};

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

/// The external social drivers of every world.
enum SocialDrivers {
    /// Every car drives with IDM.
    Idm,
    /// One policy for the cars of every world, in one batch (learned and
    /// constant drivers: the same input gives the same action in any row).
    Shared(Box<dyn Policy>),
    /// One policy per world, each seeded alike (random drivers, whose one
    /// generator would otherwise give each world other draws).
    PerWorld(Vec<Box<dyn Policy>>),
}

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
        let (social_drivers, social_error) = build_social(&social, catalogue, seed, seats.len());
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
        let learned_prob = if matches!(self.social, SocialDrivers::Idm) {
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
        if random && !matches!(self.social, SocialDrivers::Idm) {
            let (social, _) = build_social(&self.social_choice, &Catalogue::default(), seed, self.seats.len());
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
        match &self.social {
            SocialDrivers::Idm => None,
            SocialDrivers::Shared(p) => Some(p.as_ref()),
            SocialDrivers::PerWorld(v) => v.first().map(|p| p.as_ref()),
        }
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
        let (social, error) = build_social(&self.social_choice, catalogue, self.seed, self.seats.len());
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
        let (social, error) = build_social(&choice, catalogue, self.seed, self.seats.len());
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
        match &self.social {
            SocialDrivers::Idm => None,
            SocialDrivers::Shared(p) => p.probs(env, slot),
            SocialDrivers::PerWorld(v) => v.get(env).and_then(|p| p.probs(0, slot)),
        }
    }

    /// Whether every world's episode has ended.
    pub fn all_done(&self) -> bool {
        self.worlds.iter().all(World::is_done)
    }

    /// Takes one lockstep simulation step in every world whose episode
    /// runs; false when all had already ended or a driver failed (the
    /// message is in [`Self::errors`]).
    pub fn step_once(&mut self) -> bool {
        if self.all_done() {
            return false;
        }
        match self.actions() {
            Ok((ego, social)) => self.apply_actions(&ego, &social),
            Err(e) => {
                self.fail(e);
                false
            }
        }
    }

    /// Steps in lockstep for `seconds` by the clock `now` (seconds), each
    /// finished episode reset with the next seed, and returns the lockstep
    /// steps made and the seconds they took by that clock: the simulation
    /// alone, without the UI, as the viewer's benchmarks measure it
    /// (`fast_forward` on the desktop, the page's `tjunction_bench_simulation`
    /// in a browser). Stops early if a driver fails (its message is in
    /// [`Self::errors`]).
    pub fn step_for(&mut self, seconds: f64, now: &dyn Fn() -> f64) -> (u64, f64) {
        let t0 = now();
        let mut steps = 0u64;
        loop {
            let elapsed = now() - t0;
            if elapsed >= seconds {
                return (steps, elapsed);
            }
            if self.step_once() {
                steps += 1;
            } else if self.step_error.is_some() {
                return (steps, now() - t0);
            } else {
                // Every episode finished: the reset is not a step.
                self.reset(self.seed() + 1);
            }
        }
    }

    /// Every world's ego action and social actions (`MAX_SOCIAL` per world).
    fn actions(&mut self) -> Result<(Vec<u8>, Vec<u8>), String> {
        let n = self.worlds.len();
        let mut ego = vec![0u8; n];
        for (i, seat) in self.seats.iter_mut().enumerate() {
            if self.worlds[i].is_done() {
                continue;
            }
            ego[i] = match seat.driver_mut() {
                EgoDriver::Manual => self.manual_action,
                EgoDriver::Policy(p) => {
                    let mut a = [0u8; 1];
                    p.act(&self.worlds[i..=i], &mut a)
                        .map_err(|e| format!("ego policy failed: {e}"))?;
                    a[0]
                }
            };
        }
        let mut social = vec![0u8; n * MAX_SOCIAL];
        let fail = |e| format!("social policy failed: {e}");
        match &mut self.social {
            SocialDrivers::Idm => {}
            // Every world, ended or not, so the batch keeps its size (and
            // each world its rows) from step to step.
            SocialDrivers::Shared(p) => p.act(&self.worlds, &mut social).map_err(fail)?,
            SocialDrivers::PerWorld(v) => {
                for (i, p) in v.iter_mut().enumerate() {
                    if !self.worlds[i].is_done() {
                        p.act(&self.worlds[i..=i], &mut social[i * MAX_SOCIAL..(i + 1) * MAX_SOCIAL])
                            .map_err(fail)?;
                    }
                }
            }
        }
        Ok((ego, social))
    }

    fn apply_actions(&mut self, ego: &[u8], social: &[u8]) -> bool {
        let mut outs: Vec<Option<StepOutput>> = Vec::with_capacity(self.worlds.len());
        for (i, w) in self.worlds.iter_mut().enumerate() {
            if w.is_done() {
                outs.push(None);
                continue;
            }
            match w.step(ego[i], &social[i * MAX_SOCIAL..(i + 1) * MAX_SOCIAL]) {
                Ok(out) => outs.push(Some(out.clone())),
                Err(e) => {
                    self.fail(format!("step failed: {e}"));
                    return false;
                }
            }
        }
        self.total_steps += 1;
        self.after_step(ego, &outs);
        true
    }

    fn fail(&mut self, msg: String) {
        self.step_error = Some(msg);
        self.playing = false;
    }

    fn after_step(&mut self, ego: &[u8], outs: &[Option<StepOutput>]) {
        let world_dist_differs = self.worlds[0].config().social.beta != self.beta_dist;
        for slot in 1..N_SLOTS {
            let spawned: Vec<usize> = (0..outs.len())
                .filter(|i| outs[*i].as_ref().is_some_and(|o| o.spawned[slot]))
                .collect();
            if spawned.is_empty() {
                continue;
            }
            self.locked[slot] = false;
            self.generation[slot] = self.generation[slot].wrapping_add(1);
            let external: Vec<usize> = spawned
                .into_iter()
                .filter(|i| self.worlds[*i].driver(slot) == Driver::External)
                .collect();
            if world_dist_differs && !external.is_empty() {
                // One draw for the car, whichever worlds it entered.
                let b = self.beta_dist.sample(&mut self.beta_rng);
                for i in external {
                    if let Err(e) = self.worlds[i].set_beta(slot, b) {
                        self.step_error = Some(e.to_string());
                    }
                }
            }
        }
        for slot in 1..N_SLOTS {
            if !self.is_present_anywhere(slot) {
                self.locked[slot] = false;
            }
        }
        for (i, out) in outs.iter().enumerate() {
            if let Some(out) = out {
                self.seats[i].record(&self.worlds[i], out, ego[i]);
            }
        }
    }

    /// Advances by one frame of `frame_dt` real seconds (see
    /// [`Self::advance_within`]), with no time budget.
    pub fn advance(&mut self, frame_dt: f64) -> usize {
        self.advance_within(frame_dt, &mut || false)
    }

    /// Advances by one frame of `frame_dt` real seconds: while playing,
    /// takes the whole lockstep steps that fit into the accumulated time ×
    /// speed (at most [`Self::max_steps_per_frame`], and none once
    /// `out_of_time` says the frame's budget is spent: the time left is then
    /// dropped, so a slow machine plays slower but smoothly), and after
    /// every world's episode has ended restarts them all with the next seed
    /// (if set to) or pauses. Returns the steps taken.
    pub fn advance_within(&mut self, frame_dt: f64, out_of_time: &mut dyn FnMut() -> bool) -> usize {
        if !self.playing {
            return 0;
        }
        let sim_dt = frame_dt.clamp(0.0, MAX_FRAME_DT) * self.speed;
        if self.all_done() {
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
        let dt = self.worlds[0].config().dt;
        self.accumulator += sim_dt;
        let mut n = 0;
        let mut capped = false;
        while self.accumulator + 1e-9 >= dt {
            if n >= self.max_steps_per_frame || (n > 0 && out_of_time()) {
                capped = true;
                break;
            }
            self.accumulator -= dt;
            if !self.step_once() {
                break;
            }
            n += 1;
            if self.all_done() {
                self.accumulator = 0.0;
                break;
            }
        }
        if capped {
            self.accumulator = self.accumulator.min(dt);
        }
        n
    }
}

/// The social drivers of `choice` for `worlds` worlds, and the message if
/// it fell back to IDM.
fn build_social(
    choice: &SocialChoice,
    catalogue: &Catalogue,
    seed: u64,
    worlds: usize,
) -> (SocialDrivers, Option<String>) {
    let built = drivers::build_social(choice, catalogue, seed);
    let Some(first) = built.driver else {
        return (SocialDrivers::Idm, built.error);
    };
    if matches!(choice.external, Some(ExternalChoice::Random)) && worlds > 1 {
        let mut all = vec![first];
        for _ in 1..worlds {
            if let Some(p) = drivers::build_social(choice, catalogue, seed).driver {
                all.push(p);
            }
        }
        return (SocialDrivers::PerWorld(all), built.error);
    }
    (SocialDrivers::Shared(first), built.error)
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
    fn step_for_steps_until_its_clock_runs_out_across_episodes() {
        let mut r = runner();
        // A clock that moves 1/8 s (exact in binary) each time it is read:
        // 0 at the start, then once per loop, so 150 s are 1199 loops: more
        // than two episodes of a standing ego (500 steps each), each reset
        // with the next seed, and the two resets are not steps.
        let t = std::cell::Cell::new(-0.125);
        let now = || {
            t.set(t.get() + 0.125);
            t.get()
        };
        let seed = r.seed();
        let before = r.total_steps();
        let (steps, seconds) = r.step_for(150.0, &now);
        assert_eq!(steps, 1197);
        assert_eq!(seconds, 150.0, "the time of the read that ended it");
        assert_eq!(r.total_steps() - before, steps, "the count is the steps made");
        assert_eq!(
            r.seed(),
            seed + 2,
            "two finished episodes, each reset with the next seed"
        );
        assert_eq!(r.errors().count(), 0);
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

    /// The social cars of `w` (slot, position, velocity, β, driver), bit for bit.
    fn traffic(w: &World) -> Vec<(usize, [u64; 5], bool)> {
        (1..N_SLOTS)
            .filter(|s| w.is_present(*s))
            .map(|s| {
                let (p, v) = (w.position(s), w.velocity(s));
                let bits = [p.x, p.y, v.x, v.y, w.beta(s)].map(f64::to_bits);
                (s, bits, w.driver(s) == Driver::External)
            })
            .collect()
    }

    fn compare(egos: [EgoChoice; 2], social: &str) -> Runner {
        Runner::with_egos(
            8,
            egos.to_vec(),
            social.parse().unwrap(),
            BetaDist::Uniform { lo: -1.0, hi: 3.0 },
            &Catalogue::default(),
        )
        .unwrap()
    }

    #[test]
    fn compare_worlds_share_seed_traffic_and_beta() {
        // Two egos that wait: nothing differs, so the traffic (random
        // drivers, one copy per world from the same seed) stays the same.
        let mut r = compare([EgoChoice::Constant(0), EgoChoice::Constant(0)], "random@0.5");
        assert!(r.is_compare());
        for _ in 0..80 {
            assert!(r.step_once());
            assert_eq!(traffic(&r.worlds()[0]), traffic(&r.worlds()[1]));
        }
        assert_eq!(r.total_steps(), 80);
        let car = (1..N_SLOTS).find(|s| r.world().is_present(*s)).unwrap();
        r.set_beta(car, -2.5).unwrap();
        assert!(
            r.worlds().iter().all(|w| w.beta(car) == -2.5),
            "the same car in both worlds"
        );
        r.set_beta_dist(BetaDist::Fixed(1.5));
        assert_eq!(traffic(&r.worlds()[0]), traffic(&r.worlds()[1]));
        assert!(r.set_beta(0, 1.0).is_err() || !r.is_present_anywhere(0));
    }

    #[test]
    fn compare_worlds_restart_together_and_count_per_ego() {
        // A waiting ego (a timeout) beside one that drives on at 3 m/s.
        let mut r = compare([EgoChoice::Constant(0), EgoChoice::Constant(2)], "idm");
        let first: Vec<_> = r.worlds().iter().map(traffic).collect();
        assert_eq!(first[0], first[1], "same seed, same cars");
        r.playing = true;
        r.speed = MAX_SPEED;
        let mut fast_done_at = None;
        for _ in 0..2000 {
            r.advance(0.25);
            if fast_done_at.is_none() && r.worlds()[1].is_done() {
                fast_done_at = Some(r.worlds()[1].step_count());
                assert!(!r.worlds()[0].is_done(), "the waiting ego is still on its way");
            }
            if r.seed() != 8 {
                break;
            }
        }
        assert!(fast_done_at.is_some());
        assert_eq!(r.seed(), 9, "both restarted with the next seed");
        assert!(r.worlds().iter().all(|w| w.step_count() == 0));
        assert_eq!(r.seats()[0].stats().total(), 1);
        assert_eq!(r.seats()[1].stats().total(), 1);
        assert_eq!(r.seats()[0].stats().timeout, 1);
        assert_eq!(r.seats()[1].stats().timeout, 0);
    }

    #[test]
    fn a_frame_budget_cuts_the_steps_and_drops_the_rest() {
        let mut r = runner();
        r.playing = true;
        r.speed = MAX_SPEED;
        let mut calls = 0;
        let n = r.advance_within(0.25, &mut || {
            calls += 1;
            calls > 3
        });
        assert_eq!(n, 4, "stops once the budget is spent");
        assert!(r.advance(0.0) <= 1, "the rest (all but a step) was dropped");
    }
}
