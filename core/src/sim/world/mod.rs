//! The world: one T-intersection episode as struct-of-arrays over vehicle
//! slots, with reset, the step of `scenario.md` §2.3, rewards and done flags
//! per agent, and a small scripting API for tests and the app.
//!
//! Vehicles live in the slots of [`super::slots`] (re-exported here).
//! Everything is in fixed arrays, so a step allocates nothing. This file
//! holds the world's state and its reset; what acts on it is cut by what
//! it does:
//!
//! - `step`: the step and its stages (drivers, integration, collisions,
//!   rewards, removal and spawning).
//! - `fronts`: every car's front car, and the history entries built on them.
//! - `spawn`: the cars placed at reset and the per-step spawn rule.
//! - `editing`: the scripting API (`place_ego`, `place_social`, `set_beta`, ...).
//! - `accessors`: what callers read, per episode and per slot.
//! - `ego_box`: the ego's box and its bounding intervals.
//! - `output`: what a step reports ([`StepOutput`], [`Outcome`]).
//! - `predict`: what a watcher can work out of a car's next step, and a
//!   copy of the world built from what the ego sees only.

mod accessors;
mod editing;
mod ego_box;
mod fronts;
mod output;
mod predict;
mod spawn;
mod step;

use self::ego_box::EgoBox;
use super::config::ScenarioConfig;
use super::ego_path::{self, START_S};
use super::history::History;
use super::idm::DEFAULT_S0;
use super::traits::Trait;
use crate::error::Result;
use crate::rng::Rng;
use glam::DVec2;
use std::f64::consts::FRAC_PI_2;

pub use self::output::{AgentEvent, Outcome, StepOutput};
pub use self::predict::Believed;
pub use super::slots::{EGO, MAX_SOCIAL, N_SLOTS, SLOTS_PER_LANE};

/// The discrete action space of every agent: desired speed (m/s).
pub const ACTION_SPEEDS: [f64; 3] = [0.0, 0.5, 3.0];
/// Number of actions.
pub const N_ACTIONS: usize = ACTION_SPEEDS.len();

/// `World::front` of a car with no social car in front of it.
const NO_FRONT: u8 = u8::MAX;

/// The driver of a social car.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub enum Driver {
    /// The built-in IDM driver with its trait.
    Idm,
    /// An external policy chooses the desired speed each step.
    External,
}

/// The ego's state in path coordinates.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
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
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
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
    // Drivers that do not see the ego: set in a believing ego's copies
    // only (`believed_copy_of`), never in an episode.
    #[serde(default)]
    pub(crate) ego_blind: [bool; N_SLOTS],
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
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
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
            ego_blind: [false; N_SLOTS],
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

    /// Sets the ego's path state and what follows from it: its pose,
    /// velocity, heading (the path's, turned by the slip angle, at most
    /// 10°) and box.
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

    /// A 64-bit FNV-1a hash of the full physical state and step count, for
    /// determinism checks across runs and platforms.
    pub fn state_hash(&self) -> u64 {
        let mut h = crate::rng::Fnv1a::default();
        let mut eat = |v: u64| h.eat(v);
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
        h.finish()
    }
}
