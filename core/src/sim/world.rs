//! The world: one T-intersection episode as struct-of-arrays over vehicle
//! slots, with reset, the step of `scenario.md` §2.3, rewards and done flags
//! per agent, and a small scripting API for tests and the app.
//!
//! Vehicles live in the slots of [`super::slots`] (re-exported here).
//! Everything is in fixed arrays, so a step allocates nothing.

use super::config::{ScenarioConfig, validate_beta};
use super::ego_controller;
use super::ego_path::{self, START_S};
use super::geometry::{self, CAR_RADIUS, Interval, Lane, MAX_SPEED};
use super::history::{History, HistoryEntry};
use super::idm::{self, DEFAULT_S0, FRONT_MIN_DIST, FRONT_MIN_OVERLAP, Front, IDM};
pub use super::slots::{EGO, MAX_SOCIAL, N_SLOTS, SLOTS_PER_LANE};
use super::traits::{EgoRelation, Trait, V_DES0};
use crate::error::{Result, SimError};
use crate::rng::Rng;
use glam::DVec2;
use std::f64::consts::FRAC_PI_2;
use std::hint::select_unpredictable;

/// The discrete action space of every agent: desired speed (m/s).
pub const ACTION_SPEEDS: [f64; 3] = [0.0, 0.5, 3.0];
/// Number of actions.
pub const N_ACTIONS: usize = ACTION_SPEEDS.len();

const NO_FRONT: u8 = u8::MAX;

/// How an episode ended (the original's precedence: timeout, then
/// collision, off-road, goal).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// The ego reached its goal.
    Success,
    /// The ego hit another vehicle.
    Collision,
    /// The ego's centre left the road (evaluations count it as a collision).
    OffRoad,
    /// The time limit was reached.
    Timeout,
    /// The ego was locked at rest by its emergency brake beside a car at
    /// rest (only with [`ScenarioConfig::deadlock_steps`] set).
    Deadlock,
}

impl Outcome {
    /// Collision or off-road, the "collision" column of every evaluation
    /// (and a deadlock, which only training switches on).
    pub fn is_failure(self) -> bool {
        matches!(self, Outcome::Collision | Outcome::OffRoad | Outcome::Deadlock)
    }
}

/// What happened to one agent in a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum AgentEvent {
    /// Nothing terminal.
    #[default]
    None,
    /// Reached its goal (the ego's region, or the end of a social car's window).
    Goal,
    /// Collided (for the ego, also leaving the road).
    Failed,
}

/// The driver of a social car.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Driver {
    /// The built-in IDM driver with its trait.
    Idm,
    /// An external policy chooses the desired speed each step.
    External,
}

/// Everything a step produced, per slot. Rewards, events and done flags
/// refer to the agent that occupied the slot when the step began
/// (`active`); observations taken after the step see the new occupant when
/// `spawned` is set.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOutput {
    /// Whether a vehicle occupied the slot when the step began.
    pub active: [bool; N_SLOTS],
    /// Base reward r^i (slot 0: the ego's r⁰).
    pub base_reward: [f64; N_SLOTS],
    /// Final reward: r⁰ for the ego, r^i + β_i·r⁰ for social agents.
    pub reward: [f64; N_SLOTS],
    /// Whether that agent's episode ended this step.
    pub done: [bool; N_SLOTS],
    /// What ended it.
    pub event: [AgentEvent; N_SLOTS],
    /// Whether a new vehicle entered the slot this step.
    pub spawned: [bool; N_SLOTS],
    /// Whether the episode ended (for every agent).
    pub episode_done: bool,
    /// How it ended, if it did.
    pub outcome: Option<Outcome>,
    /// Whether the ego's emergency brake fired.
    pub ego_braked: bool,
}

impl Default for StepOutput {
    fn default() -> Self {
        Self {
            active: [false; N_SLOTS],
            base_reward: [0.0; N_SLOTS],
            reward: [0.0; N_SLOTS],
            done: [false; N_SLOTS],
            event: [AgentEvent::None; N_SLOTS],
            spawned: [false; N_SLOTS],
            episode_done: false,
            outcome: None,
            ego_braked: false,
        }
    }
}

/// The ego's state in path coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EgoPathState {
    /// Arclength along the path (m).
    pub s: f64,
    /// Lateral offset (m).
    pub t: f64,
    /// Speed along the path (m/s).
    pub v_s: f64,
    /// Speed across the path (m/s).
    pub v_t: f64,
}

/// One T-intersection episode.
#[derive(Clone, Debug)]
pub struct World {
    pub(crate) cfg: ScenarioConfig,
    pub(crate) rng: Rng,
    pub(crate) step: u32,
    pub(crate) seed: u64,
    // Vehicle state, struct-of-arrays over slots.
    pub(crate) present: [bool; N_SLOTS],
    pub(crate) x: [f64; N_SLOTS],
    pub(crate) y: [f64; N_SLOTS],
    pub(crate) vx: [f64; N_SLOTS],
    pub(crate) vy: [f64; N_SLOTS],
    pub(crate) heading: [f64; N_SLOTS],
    // Social drivers.
    pub(crate) dir: [f64; N_SLOTS],
    pub(crate) trait_: [Trait; N_SLOTS],
    pub(crate) driver: [Driver; N_SLOTS],
    pub(crate) beta: [f64; N_SLOTS],
    pub(crate) s0: [f64; N_SLOTS],
    pub(crate) s_des0: [f64; N_SLOTS],
    pub(crate) seen: [bool; N_SLOTS],
    pub(crate) v_des: [f64; N_SLOTS],
    // Social-only front car of every slot for the current state
    // (refreshed at the end of every step, reused by the next one).
    pub(crate) front: [u8; N_SLOTS],
    pub(crate) front_gap: [f64; N_SLOTS],
    // Ego.
    pub(crate) ego: EgoPathState,
    pub(crate) ego_box: EgoBox,
    // Spawning: the most recently entered slot and next ID per lane.
    pub(crate) last_entered: [Option<usize>; 2],
    pub(crate) next_id: [usize; 2],
    pub(crate) out: StepOutput,
    pub(crate) history: History,
    // Whether steps record `history` (see `set_history`).
    pub(crate) keeps_history: bool,
    pub(crate) done: bool,
    // Whether this episode's spawns follow `cfg.social` (see `social_episode_prob`).
    pub(crate) episode_social: bool,
    // The β every learned car of this episode gets, when drawn (see `shared_beta_prob`).
    pub(crate) episode_beta: Option<f64>,
    // Consecutive steps the ego has been brake-locked at rest beside a car at rest.
    pub(crate) locked_steps: u32,
    // The car the ego hit, once it has.
    pub(crate) ego_contact: Option<Contact>,
}

/// The car the ego collided with, as it was at the collision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Its slot.
    pub slot: usize,
    /// Its driver.
    pub driver: Driver,
    /// Its preference β.
    pub beta: f64,
    /// Its speed (m/s).
    pub speed: f64,
}

/// The ego's box and its projections, kept in step with the ego's state.
#[derive(Clone, Copy, Debug)]
pub(crate) struct EgoBox {
    corners: [DVec2; 4],
    x: Interval,
    y: Interval,
}

impl EgoBox {
    fn new(center: DVec2, heading: f64) -> Self {
        let corners = geometry::car_corners(center, libm::cos(heading), libm::sin(heading));
        let (x, y) = geometry::bounds(&corners);
        Self { corners, x, y }
    }

    /// A lower bound of the distance from this box to the axis-aligned car
    /// box at `c`: the distance between their bounding boxes (the ego's
    /// box lies inside its own), 0 if those overlap. (Adding the gaps on
    /// the ego's own axes skipped few more exact distances than it cost.)
    fn distance_lower_bound(&self, c: DVec2) -> f64 {
        let gx = self.x.gap(Interval::around(c.x, geometry::CAR_LENGTH * 0.5)).max(0.0);
        let gy = self.y.gap(Interval::around(c.y, geometry::CAR_WIDTH * 0.5)).max(0.0);
        (gx * gx + gy * gy).sqrt()
    }
}

impl World {
    /// A world for `cfg`, reset with `seed`. Fails on an invalid config.
    pub fn new(cfg: ScenarioConfig, seed: u64) -> Result<Self> {
        cfg.validate()?;
        let mut w = Self {
            cfg,
            rng: Rng::new(seed),
            step: 0,
            seed,
            present: [false; N_SLOTS],
            x: [0.0; N_SLOTS],
            y: [0.0; N_SLOTS],
            vx: [0.0; N_SLOTS],
            vy: [0.0; N_SLOTS],
            heading: [0.0; N_SLOTS],
            dir: [0.0; N_SLOTS],
            trait_: [Trait::Conservative; N_SLOTS],
            driver: [Driver::Idm; N_SLOTS],
            beta: [0.0; N_SLOTS],
            s0: [DEFAULT_S0; N_SLOTS],
            s_des0: [f64::INFINITY; N_SLOTS],
            seen: [false; N_SLOTS],
            v_des: [0.0; N_SLOTS],
            front: [NO_FRONT; N_SLOTS],
            front_gap: [f64::INFINITY; N_SLOTS],
            ego: EgoPathState {
                s: START_S,
                t: 0.0,
                v_s: 0.0,
                v_t: 0.0,
            },
            ego_box: EgoBox::new(DVec2::ZERO, 0.0),
            last_entered: [None; 2],
            next_id: [0; 2],
            out: StepOutput::default(),
            history: History::default(),
            keeps_history: true,
            done: false,
            episode_social: true,
            episode_beta: None,
            locked_steps: 0,
            ego_contact: None,
        };
        w.reset(seed);
        Ok(w)
    }

    /// Starts a new episode; the whole episode is a function of `seed` and
    /// the actions taken.
    pub fn reset(&mut self, seed: u64) {
        self.rng = Rng::new(seed);
        self.seed = seed;
        self.step = 0;
        self.done = false;
        self.locked_steps = 0;
        self.ego_contact = None;
        self.out = StepOutput::default();
        self.present = [false; N_SLOTS];
        self.last_entered = [None; 2];
        self.next_id = [0; 2];
        self.history.clear();
        let p = self.cfg.social_episode_prob;
        // No draw at 1, so the streams of every other configuration are unchanged.
        self.episode_social = p >= 1.0 || self.rng.bernoulli(p);
        // No draw at 0, so the streams of every other configuration are unchanged.
        let q = self.cfg.shared_beta_prob;
        self.episode_beta =
            (q > 0.0 && (q >= 1.0 || self.rng.bernoulli(q))).then(|| self.cfg.social.beta.sample(&mut self.rng));
        self.set_ego_state(EgoPathState {
            s: START_S,
            t: 0.0,
            v_s: 0.0,
            v_t: 0.0,
        });
        self.present[EGO] = true;
        if self.cfg.traffic {
            self.place_initial_traffic();
        }
        self.refresh_fronts_and_history();
    }

    /// Replaces the generator of every draw still to come (spawns, their
    /// drivers and traits, IDM noise) by one seeded with `seed`, keeping the
    /// present state and the episode's [`World::seed`]. A causal planner's
    /// copy of the world uses it so that it cannot see the real future.
    pub fn reseed_future(&mut self, seed: u64) {
        self.rng = Rng::new(seed);
    }

    /// The configuration.
    pub fn config(&self) -> &ScenarioConfig {
        &self.cfg
    }

    /// Steps taken in this episode.
    pub fn step_count(&self) -> u32 {
        self.step
    }

    /// The seed the episode was reset with.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Whether this episode's spawns follow the config's social mix (drawn
    /// at reset with `social_episode_prob`); otherwise all its cars are IDM.
    pub fn episode_uses_social_mix(&self) -> bool {
        self.episode_social
    }

    /// The β shared by every learned car of this episode, if it was drawn
    /// (`shared_beta_prob`); `None` when each car draws its own.
    pub fn episode_beta(&self) -> Option<f64> {
        self.episode_beta
    }

    /// Whether the episode has ended (further steps are refused).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// What the last step produced.
    pub fn last_step(&self) -> &StepOutput {
        &self.out
    }

    /// Whether a vehicle occupies `slot`.
    pub fn is_present(&self, slot: usize) -> bool {
        slot < N_SLOTS && self.present[slot]
    }

    /// Centre position of the vehicle in `slot`.
    pub fn position(&self, slot: usize) -> DVec2 {
        DVec2::new(self.x[slot], self.y[slot])
    }

    /// Velocity of the vehicle in `slot`.
    pub fn velocity(&self, slot: usize) -> DVec2 {
        DVec2::new(self.vx[slot], self.vy[slot])
    }

    /// Heading of the vehicle in `slot` (rad).
    pub fn heading(&self, slot: usize) -> f64 {
        self.heading[slot]
    }

    /// Direction of travel along x of a social car (−1 lower, +1 upper).
    pub fn direction(&self, slot: usize) -> f64 {
        self.dir[slot]
    }

    /// The IDM trait of a social car (for learned cars: the trait drawn for
    /// its spawn gap, which does not affect how it drives).
    pub fn trait_of(&self, slot: usize) -> Trait {
        self.trait_[slot]
    }

    /// Who drives a social car.
    pub fn driver(&self, slot: usize) -> Driver {
        self.driver[slot]
    }

    /// The car the ego collided with in this episode, as it was then (none
    /// before a collision).
    pub fn ego_contact(&self) -> Option<Contact> {
        self.ego_contact
    }

    /// Preference β of a social car.
    pub fn beta(&self, slot: usize) -> f64 {
        self.beta[slot]
    }

    /// The desired speed a social car's IDM used in the last step.
    pub fn desired_speed(&self, slot: usize) -> f64 {
        self.v_des[slot]
    }

    /// End-to-end gap to the social car in front (∞ if none).
    pub fn front_gap(&self, slot: usize) -> f64 {
        self.front_gap[slot]
    }

    /// The ego's path state.
    pub fn ego_path_state(&self) -> EgoPathState {
        self.ego
    }

    /// The recorded trajectories.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// Whether steps record the trait-inference history (on by default).
    /// Off, [`Self::history`] stays empty from the next reset or step on:
    /// for a caller that never reads it (no trait inference), which saves
    /// the per-step recording. It never changes the dynamics or the state
    /// hash.
    pub fn set_history(&mut self, on: bool) {
        if !on {
            self.history.clear();
        }
        self.keeps_history = on;
    }

    /// Number of social cars present.
    pub fn social_count(&self) -> usize {
        self.present[1..].iter().filter(|p| **p).count()
    }

    /// Sets the preference β of the social car in `slot` (it takes effect in
    /// the next step's rewards and observations).
    pub fn set_beta(&mut self, slot: usize, beta: f64) -> Result<()> {
        validate_beta(beta)?;
        self.check_social_slot(slot)?;
        self.beta[slot] = beta;
        Ok(())
    }

    /// Hands the social car in `slot` to an external policy with
    /// preference β, or (with `None`) back to its IDM driver.
    pub fn set_external(&mut self, slot: usize, beta: Option<f64>) -> Result<()> {
        self.check_social_slot(slot)?;
        match beta {
            Some(b) => {
                validate_beta(b)?;
                self.driver[slot] = Driver::External;
                self.beta[slot] = b;
            }
            None => self.driver[slot] = Driver::Idm,
        }
        Ok(())
    }

    fn check_social_slot(&self, slot: usize) -> Result<()> {
        if slot == EGO || slot >= N_SLOTS {
            Err(SimError::InvalidSlot {
                slot,
                reason: "is not a social slot (1..=12)",
            })
        } else if !self.present[slot] {
            Err(SimError::InvalidSlot {
                slot,
                reason: "holds no vehicle",
            })
        } else {
            Ok(())
        }
    }

    fn set_ego_state(&mut self, e: EgoPathState) {
        self.ego = e;
        let pose = ego_path::pose(e.s, e.t);
        self.x[EGO] = pose.pos.x;
        self.y[EGO] = pose.pos.y;
        self.vx[EGO] = e.v_s * pose.cos - e.v_t * pose.sin;
        self.vy[EGO] = e.v_s * pose.sin + e.v_t * pose.cos;
        self.heading[EGO] = pose.theta + libm::atan2(e.v_t, e.v_s).clamp(-FRAC_PI_2 / 9.0, FRAC_PI_2 / 9.0);
        self.ego_box = EgoBox::new(pose.pos, self.heading[EGO]);
    }

    /// Scripting: removes every social car.
    pub fn clear_traffic(&mut self) {
        for i in 1..N_SLOTS {
            self.present[i] = false;
            self.history.forget(i);
        }
        self.last_entered = [None; 2];
        self.refresh_fronts();
    }

    /// Scripting: puts the ego at arclength `s` with path speed `v_s`.
    pub fn place_ego(&mut self, s: f64, v_s: f64) -> Result<()> {
        if !s.is_finite() || !v_s.is_finite() || !(0.0..=MAX_SPEED).contains(&v_s) {
            return Err(SimError::InvalidConfig {
                field: "ego",
                value: format!("s = {s}, v = {v_s}"),
                reason: "s must be finite and the speed in [0, 40]",
            });
        }
        self.set_ego_state(EgoPathState {
            s,
            t: 0.0,
            v_s,
            v_t: 0.0,
        });
        self.refresh_fronts();
        Ok(())
    }

    /// Scripting: places a social car in `lane` at `x` with speed `speed`
    /// along the lane, as the lane's newest car; returns its slot.
    pub fn place_social(
        &mut self,
        lane: Lane,
        x: f64,
        speed: f64,
        tr: Trait,
        driver: Driver,
        beta: f64,
    ) -> Result<usize> {
        validate_beta(beta)?;
        if !x.is_finite() || !(0.0..=MAX_SPEED).contains(&speed) {
            return Err(SimError::InvalidConfig {
                field: "social car",
                value: format!("x = {x}, speed = {speed}"),
                reason: "x must be finite and the speed in [0, 40]",
            });
        }
        let slot = self.free_slot(lane).ok_or(SimError::InvalidSlot {
            slot: 0,
            reason: "lane already holds 6 cars",
        })?;
        self.add_car(slot, lane, x, speed, tr, driver, beta);
        self.refresh_fronts();
        self.history.forget(slot);
        Ok(slot)
    }

    fn free_slot(&mut self, lane: Lane) -> Option<usize> {
        let li = lane.index();
        let base = 1 + li * SLOTS_PER_LANE;
        for k in 0..SLOTS_PER_LANE {
            let id = (self.next_id[li] + k) % SLOTS_PER_LANE;
            if !self.present[base + id] {
                self.next_id[li] = (id + 1) % SLOTS_PER_LANE;
                return Some(base + id);
            }
        }
        None
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn add_car(
        &mut self,
        slot: usize,
        lane: Lane,
        x: f64,
        speed: f64,
        tr: Trait,
        driver: Driver,
        beta: f64,
    ) {
        let dir = lane.dir();
        self.present[slot] = true;
        self.x[slot] = x;
        self.y[slot] = lane.center_y();
        self.vx[slot] = speed.min(MAX_SPEED) * dir;
        self.vy[slot] = 0.0;
        self.heading[slot] = if dir > 0.0 { 0.0 } else { std::f64::consts::PI };
        self.dir[slot] = dir;
        self.trait_[slot] = tr;
        self.driver[slot] = driver;
        self.beta[slot] = beta;
        self.s0[slot] = DEFAULT_S0;
        self.s_des0[slot] = f64::INFINITY;
        self.seen[slot] = false;
        self.v_des[slot] = V_DES0;
        self.last_entered[lane.index()] = Some(slot);
    }

    /// Recomputes every car's social-only front car for the current state
    /// (`scenario.md` §5.2).
    pub(crate) fn refresh_fronts(&mut self) {
        let (cars, n) = self.present_cars();
        self.refresh_fronts_of(&cars[..n]);
    }

    /// After a reset or a step: the fronts, then the history entry of the
    /// new state, over one list of the cars present.
    fn refresh_fronts_and_history(&mut self) {
        let (cars, n) = self.present_cars();
        self.refresh_fronts_of(&cars[..n]);
        if self.keeps_history {
            self.record_history(&cars[..n]);
        }
    }

    /// [`Self::refresh_fronts`] for the present cars `cars`.
    fn refresh_fronts_of(&mut self, cars: &[u8]) {
        self.front = [NO_FRONT; N_SLOTS];
        self.front_gap = [f64::INFINITY; N_SLOTS];
        for &i in cars {
            let i = i as usize;
            let (xi, yi, di) = (self.x[i], self.y[i], self.dir[i]);
            // Without branches (the cars' order is random, so a
            // skip-and-compare loop mispredicted; `select_unpredictable`
            // keeps LLVM from turning the selects back into branches): the
            // first car of smallest gap wins, as before.
            let (mut best, mut arg) = (f64::INFINITY, NO_FRONT);
            for &j in cars {
                let ahead = (self.x[j as usize] - xi) * di;
                // Both boxes are axis-aligned of the same size, so the
                // end-to-end gaps are centre distances minus the extents.
                let gap = ahead - geometry::CAR_LENGTH;
                let front = (j as usize != i)
                    & (ahead > FRONT_MIN_DIST)
                    & ((self.y[j as usize] - yi).abs() - geometry::CAR_WIDTH < FRONT_MIN_OVERLAP);
                let closer = front & (gap < best);
                // The select on the bits: a float select compiles to a branch.
                best = f64::from_bits(select_unpredictable(closer, gap.to_bits(), best.to_bits()));
                arg = select_unpredictable(closer, j, arg);
            }
            self.front_gap[i] = best;
            self.front[i] = arg;
        }
    }

    /// The slots of the social cars present, ascending, and their count:
    /// loops over them instead of testing every slot, whose presence is
    /// data the branch predictor cannot learn.
    #[inline]
    fn present_cars(&self) -> ([u8; MAX_SOCIAL], usize) {
        let mut cars = [0u8; MAX_SOCIAL];
        let mut n = 0;
        for i in 1..N_SLOTS {
            cars[n.min(MAX_SOCIAL - 1)] = i as u8;
            n += self.present[i] as usize;
        }
        (cars, n)
    }

    fn social_front(&self, i: usize) -> Option<Front> {
        let j = self.front[i];
        (j != NO_FRONT).then(|| Front {
            gap: self.front_gap[i],
            speed: self.vx[j as usize] * self.dir[i],
        })
    }

    /// The ego as a front car of social car `i`, if it passes the in-front rule.
    fn ego_as_front(&self, i: usize, pre: &EgoBox) -> Option<Front> {
        let di = self.dir[i];
        let ahead = (self.x[EGO] - self.x[i]) * di;
        let car_y = Interval::around(self.y[i], geometry::CAR_WIDTH * 0.5);
        if ahead > FRONT_MIN_DIST && pre.y.gap(car_y) < FRONT_MIN_OVERLAP {
            let car_x = Interval::around(self.x[i], geometry::CAR_LENGTH * 0.5);
            Some(Front {
                gap: pre.x.gap(car_x),
                speed: self.vx[EGO] * di,
            })
        } else {
            None
        }
    }

    fn ego_relation(&self, i: usize, pre: &EgoBox) -> EgoRelation {
        let car_y = Interval::around(self.y[i], geometry::CAR_WIDTH * 0.5);
        let side = if self.y[i] - self.y[EGO] >= 0.0 { 1.0 } else { -1.0 };
        EgoRelation {
            ahead: (self.x[EGO] - self.x[i]) * self.dir[i],
            lateral_gap: pre.y.gap(car_y),
            approach_speed: self.vy[EGO] * side,
        }
    }

    /// Corners of the ego's box.
    pub fn ego_corners(&self) -> [DVec2; 4] {
        self.ego_box.corners
    }

    /// Longitudinal acceleration of social car `i` (along x, signed).
    fn social_accel(&mut self, i: usize, action: u8, pre: &EgoBox) -> f64 {
        let dir = self.dir[i];
        let v = self.vx[i] * dir;
        let sf = self.social_front(i);
        let (v_des, front, noisy) = match self.driver[i] {
            Driver::External => {
                self.s0[i] = DEFAULT_S0;
                (ACTION_SPEEDS[action as usize], sf, false)
            }
            Driver::Idm => {
                let tr = self.trait_[i];
                if !self.seen[i] {
                    self.seen[i] = true;
                    self.s_des0[i] = sf.map_or(f64::INFINITY, |f| f.gap);
                }
                if sf.is_some() && self.s_des0[i].is_finite() {
                    self.s0[i] = tr.sample_s0(self.s_des0[i], &mut self.rng);
                }
                let mut front = sf;
                if tr.yields()
                    && !self.ego_relation(i, pre).is_normal()
                    && let Some(e) = self.ego_as_front(i, pre)
                    && front.is_none_or(|f| e.gap < f.gap)
                {
                    front = Some(e);
                }
                (tr.target_speed(sf), front, true)
            }
        };
        self.v_des[i] = v_des;
        let mut a = idm::accel(&IDM, v, v_des, self.s0[i], front);
        if noisy && self.cfg.idm_noise > 0.0 {
            a += self.cfg.idm_noise * self.rng.normal();
        }
        idm::no_reverse(v, a, self.cfg.dt) * dir
    }

    /// Advances the episode by one step of `dt`.
    ///
    /// `ego_action` indexes [`ACTION_SPEEDS`]; `social_actions[k]` is the
    /// action of slot `k + 1` and is used only for cars with an external
    /// driver. Refuses bad actions and steps after the episode ended.
    pub fn step(&mut self, ego_action: u8, social_actions: &[u8]) -> Result<&StepOutput> {
        if social_actions.len() != MAX_SOCIAL {
            return Err(SimError::BadLength {
                name: "social_actions",
                got: social_actions.len(),
                expected: MAX_SOCIAL,
            });
        }
        if ego_action as usize >= N_ACTIONS {
            return Err(SimError::InvalidAction {
                agent: "ego".into(),
                action: ego_action,
                n: N_ACTIONS,
            });
        }
        let bad = |i: usize| {
            self.present[i] & (self.driver[i] == Driver::External) & (social_actions[i - 1] as usize >= N_ACTIONS)
        };
        if let Some(i) = (1..N_SLOTS).find(|&i| bad(i)) {
            return Err(SimError::InvalidAction {
                agent: format!("social slot {i}"),
                action: social_actions[i - 1],
                n: N_ACTIONS,
            });
        }
        if self.done {
            return Err(SimError::InvalidSlot {
                slot: EGO,
                reason: "episode is over: reset the world first",
            });
        }
        let dt = self.cfg.dt;
        let (cars, n_cars) = self.present_cars();
        let cars = &cars[..n_cars];
        let mut out = StepOutput {
            active: self.present,
            ..StepOutput::default()
        };

        // 1–2. Every driver acts on the pre-step state.
        let pre = self.ego_box;
        let ego_vel = self.velocity(EGO);
        let mut braking = false;
        // The car that fired the brake, for the deadlock rule.
        let mut blocker = EGO;
        if self.cfg.brake_enabled {
            let reach = 2.0 * CAR_RADIUS + self.cfg.brake_concern;
            // A car whose box is surely beyond the concern distance (by a
            // lower bound of the distance, with a margin far above rounding)
            // cannot fire the brake: the exact box distance is then skipped,
            // with the same outcome.
            let clear = self.cfg.brake_concern + 1e-9;
            for &j in cars {
                let j = j as usize;
                let c = self.position(j);
                if (c - self.position(EGO)).length_squared() > reach * reach {
                    continue;
                }
                if pre.distance_lower_bound(c) > clear {
                    continue;
                }
                let other = geometry::aabb_corners(c);
                if ego_controller::unsafe_with(
                    &pre.corners,
                    ego_vel,
                    &other,
                    self.velocity(j),
                    self.cfg.brake_concern,
                    self.cfg.brake_safe,
                ) {
                    braking = true;
                    blocker = j;
                    break;
                }
            }
        }
        let e = self.ego;
        let acc = if braking {
            ego_controller::brake(e.v_s, e.v_t)
        } else {
            ego_controller::track(ACTION_SPEEDS[ego_action as usize], e.v_s, e.t, e.v_t)
        };
        let mut ax = [0.0; N_SLOTS];
        let mut ay = [0.0; N_SLOTS];
        for &i in cars {
            let i = i as usize;
            ax[i] = self.social_accel(i, social_actions[i - 1], &pre);
            let lane_y = Lane::of_y(self.y[i]).center_y();
            ay[i] = (2.0 * (lane_y - self.y[i]) - 2.0 * self.vy[i]).clamp(-1.0, 1.0);
        }

        // 3. Integrate (trapezoid on position).
        for &i in cars {
            let i = i as usize;
            let (mut nvx, mut nvy) = (self.vx[i] + ax[i] * dt, self.vy[i] + ay[i] * dt);
            let sp2 = nvx * nvx + nvy * nvy;
            if sp2 > MAX_SPEED * MAX_SPEED {
                let k = MAX_SPEED / sp2.sqrt();
                nvx *= k;
                nvy *= k;
            }
            self.x[i] += 0.5 * (self.vx[i] + nvx) * dt;
            self.y[i] += 0.5 * (self.vy[i] + nvy) * dt;
            self.vx[i] = nvx;
            self.vy[i] = nvy;
        }
        let (mut nvs, mut nvt) = (e.v_s + acc.a_s * dt, e.v_t + acc.a_t * dt);
        let sp2 = nvs * nvs + nvt * nvt;
        if sp2 > MAX_SPEED * MAX_SPEED {
            let k = MAX_SPEED / sp2.sqrt();
            nvs *= k;
            nvt *= k;
        }
        self.set_ego_state(EgoPathState {
            s: e.s + 0.5 * (e.v_s + nvs) * dt,
            t: e.t + 0.5 * (e.v_t + nvt) * dt,
            v_s: nvs,
            v_t: nvt,
        });
        out.ego_braked = braking;
        // Brake-locked at rest beside a car at rest: nothing can move again.
        let at_rest = |vx: f64, vy: f64| vx * vx + vy * vy < 1e-6;
        let locked = braking && at_rest(nvs, nvt) && at_rest(self.vx[blocker], self.vy[blocker]);
        self.locked_steps = if locked { self.locked_steps + 1 } else { 0 };
        let deadlock = self.cfg.deadlock_steps > 0 && self.locked_steps >= self.cfg.deadlock_steps;

        // 4–6. Collisions, off-road, goal.
        let ego_c = self.ego_box.corners;
        let ego_p = self.position(EGO);
        let mut ego_hit = false;
        let mut social_failed = [false; N_SLOTS];
        for (k, &i) in cars.iter().enumerate() {
            let i = i as usize;
            let c = self.position(i);
            if (c - ego_p).length_squared() <= 4.0 * CAR_RADIUS * CAR_RADIUS
                && geometry::boxes_intersect(&ego_c, &geometry::aabb_corners(c))
            {
                if !ego_hit {
                    self.ego_contact = Some(Contact {
                        slot: i,
                        driver: self.driver[i],
                        beta: self.beta[i],
                        speed: DVec2::new(self.vx[i], self.vy[i]).length(),
                    });
                }
                ego_hit = true;
                social_failed[i] = true;
            }
            // Without branches: which pairs touch is data the predictor
            // cannot learn.
            for &j in &cars[k + 1..] {
                let j = j as usize;
                let touch = ((self.x[j] - c.x).abs() <= geometry::CAR_LENGTH)
                    & ((self.y[j] - c.y).abs() <= geometry::CAR_WIDTH);
                social_failed[i] |= touch;
                social_failed[j] |= touch;
            }
        }
        let off_road = !geometry::on_road(ego_p);
        let goal = ego_path::in_goal(ego_p);
        self.step += 1;
        let timeout = self.step >= self.cfg.time_limit;
        let ego_failed = ego_hit || off_road || deadlock;
        let ego_terminal = ego_failed || goal;
        let episode_done = ego_terminal || timeout;

        // Rewards (post-step speeds), before anything is removed.
        let rc = &self.cfg.reward;
        let r0 = if ego_failed {
            rc.fail
        } else if goal {
            rc.goal
        } else {
            rc.speed * self.velocity(EGO).length() + rc.ego_step
        };
        out.base_reward[EGO] = r0;
        out.reward[EGO] = r0;
        out.event[EGO] = if ego_failed {
            AgentEvent::Failed
        } else if goal {
            AgentEvent::Goal
        } else {
            AgentEvent::None
        };
        out.done[EGO] = episode_done;
        for &i in cars {
            let i = i as usize;
            let left = (self.x[i] - self.dir[i] * geometry::WINDOW_RIGHT) * self.dir[i] > 0.0;
            let (ri, ev) = if social_failed[i] {
                (rc.fail, AgentEvent::Failed)
            } else if left {
                (rc.goal, AgentEvent::Goal)
            } else {
                let mut r = rc.speed * self.velocity(i).length();
                if rc.anti_stall && self.front_gap[i] >= 18.0 && self.velocity(i).length() < 1.0 {
                    r -= 0.1;
                }
                (r, AgentEvent::None)
            };
            out.base_reward[i] = ri;
            out.reward[i] = ri + self.beta[i] * r0;
            out.event[i] = ev;
            out.done[i] = episode_done || ev != AgentEvent::None;
        }

        // 7–8. Remove finished cars and spawn, unless the episode is over.
        if !ego_terminal {
            for &i in cars {
                let i = i as usize;
                if out.event[i] != AgentEvent::None {
                    self.present[i] = false;
                    self.history.forget(i);
                }
            }
            if self.cfg.traffic {
                self.spawn(&mut out);
            }
        }
        out.episode_done = episode_done;
        out.outcome = episode_done.then_some({
            if timeout {
                Outcome::Timeout
            } else if ego_hit {
                Outcome::Collision
            } else if off_road {
                Outcome::OffRoad
            } else if deadlock {
                Outcome::Deadlock
            } else {
                Outcome::Success
            }
        });
        self.done = episode_done;
        self.refresh_fronts_and_history();
        self.out = out;
        Ok(&self.out)
    }

    /// Reset placement (`scenario.md` §6.1, §13.3).
    fn place_initial_traffic(&mut self) {
        let p = self.cfg.reset_con_prob;
        for lane in Lane::ALL {
            let dir = lane.dir();
            let mut tr = Trait::draw(&mut self.rng, p);
            let (lo, hi) = tr.gap_range();
            // Distance from the lane's exit end (−dir side), growing toward its entry.
            let mut d = self.rng.uniform() * (hi - lo);
            loop {
                let x = dir * (geometry::WINDOW_RIGHT - d);
                let Some(slot) = self.free_slot(lane) else { break };
                let (driver, beta) = self.draw_driver();
                self.add_car(slot, lane, x, V_DES0, tr, driver, beta);
                tr = Trait::draw(&mut self.rng, p);
                let (lo, hi) = tr.gap_range();
                d += self.rng.uniform_range(lo, hi) + geometry::CAR_LENGTH;
                if d >= geometry::WINDOW_RIGHT - geometry::WINDOW_LEFT {
                    break;
                }
            }
        }
    }

    fn draw_driver(&mut self) -> (Driver, f64) {
        let mix = &self.cfg.social;
        if self.episode_social && mix.learned_prob > 0.0 && self.rng.bernoulli(mix.learned_prob) {
            let b = match self.episode_beta {
                Some(b) => b,
                None => mix.beta.sample(&mut self.rng),
            };
            (Driver::External, b)
        } else {
            (Driver::Idm, 0.0)
        }
    }

    /// The per-step spawn rule (`scenario.md` §6.3, §13.2).
    fn spawn(&mut self, out: &mut StepOutput) {
        for lane in Lane::ALL {
            let tr = Trait::draw(&mut self.rng, self.cfg.con_prob);
            let (lo, hi) = tr.gap_range();
            let g = self.rng.uniform_range(lo, hi);
            let dir = lane.dir();
            let entry = lane.entry_x();
            // Distance the newest car has travelled from the entry point.
            let room = match self.last_entered[lane.index()] {
                Some(j) if self.present[j] => (self.x[j] - entry) * dir,
                _ => f64::INFINITY,
            };
            if room > g + geometry::CAR_LENGTH
                && let Some(slot) = self.free_slot(lane)
            {
                let (driver, beta) = self.draw_driver();
                self.add_car(slot, lane, entry, V_DES0, tr, driver, beta);
                out.spawned[slot] = true;
                self.history.forget(slot);
            }
        }
    }

    /// Appends the current state of the present cars `cars` to the
    /// trait-inference history. The front search here includes the ego
    /// (`scenario.md` §8.2).
    fn record_history(&mut self, cars: &[u8]) {
        self.history.advance();
        let pre = self.ego_box;
        for &i in cars {
            let i = i as usize;
            let d = self.dir[i];
            let mut front: Option<(f64, f64)> = None;
            let j = self.front[i];
            if j != NO_FRONT {
                let j = j as usize;
                front = Some(((self.x[j] - self.x[i]) * d, (self.vx[j] - self.vx[i]) * d));
            }
            if self.ego_as_front(i, &pre).is_some() {
                let dx = (self.x[EGO] - self.x[i]) * d;
                if front.is_none_or(|(fdx, _)| dx < fdx) {
                    front = Some((dx, (self.vx[EGO] - self.vx[i]) * d));
                }
            }
            let (front_dx, front_dv) = front.unwrap_or((0.0, 0.0));
            self.history.write(
                i,
                HistoryEntry {
                    x_dir: (self.x[i] * d) as f32,
                    v_dir: (self.vx[i] * d) as f32,
                    front_dx: front_dx as f32,
                    front_dv: front_dv as f32,
                    has_front: front.is_some(),
                },
            );
        }
    }

    /// A 64-bit FNV-1a hash of the full physical state and step count, for
    /// determinism checks across runs and platforms.
    pub fn state_hash(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |v: u64| {
            for b in v.to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        eat(self.step as u64);
        for i in 0..N_SLOTS {
            eat(self.present[i] as u64);
            if self.present[i] {
                for v in [
                    self.x[i],
                    self.y[i],
                    self.vx[i],
                    self.vy[i],
                    self.heading[i],
                    self.beta[i],
                ] {
                    eat(v.to_bits());
                }
            }
        }
        h
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests fail loudly by design
    use super::*;

    #[test]
    fn the_brake_filter_never_exceeds_the_box_distance() {
        let mut rng = Rng::new(5);
        let mut met = 0;
        for _ in 0..20_000 {
            // Square to the road in a quarter of the placements.
            let heading = if rng.bernoulli(0.25) {
                std::f64::consts::FRAC_PI_2 * rng.below(4) as f64
            } else {
                rng.uniform_range(-3.2, 3.2)
            };
            let ego = EgoBox::new(
                DVec2::new(rng.uniform_range(-3.0, 3.0), rng.uniform_range(-3.0, 3.0)),
                heading,
            );
            let c = DVec2::new(rng.uniform_range(-12.0, 12.0), rng.uniform_range(-12.0, 12.0));
            let (_, _, d) = geometry::closest_points(&ego.corners, &geometry::aabb_corners(c));
            let lb = ego.distance_lower_bound(c);
            assert!(lb <= d + 1e-12, "bound {lb} above the distance {d}");
            met += usize::from(d > 0.0 && (d - lb).abs() < 1e-9);
        }
        // Placements with the ego square to the road are bounded exactly.
        assert!(met > 0, "never exact");
        let ego = EgoBox::new(DVec2::ZERO, 0.0);
        assert!((ego.distance_lower_bound(DVec2::new(0.0, 2.5)) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_world_without_history_plays_the_same_episodes_and_records_nothing() {
        let cfg = crate::sim::ScenarioConfig::default();
        let (mut on, mut off) = (World::new(cfg.clone(), 7).unwrap(), World::new(cfg, 7).unwrap());
        off.set_history(false);
        let mut rng = Rng::new(3);
        let social = [0u8; MAX_SOCIAL];
        let mut recorded = 0;
        for step in 0..3000 {
            let a = rng.below(3) as u8;
            let (a_on, a_off) = (
                on.step(a, &social).unwrap().outcome,
                off.step(a, &social).unwrap().outcome,
            );
            assert_eq!(a_on, a_off, "step {step}");
            assert_eq!(on.state_hash(), off.state_hash(), "step {step}");
            recorded += (1..N_SLOTS).filter(|&i| !on.history().is_empty(i)).count();
            assert!((1..N_SLOTS).all(|i| off.history().is_empty(i)), "step {step}");
            if a_on.is_some() {
                on.reset(step as u64);
                off.reset(step as u64);
            }
        }
        assert!(recorded > 0, "the world with history recorded none");
    }
}
