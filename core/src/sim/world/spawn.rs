//! Traffic placement: the cars placed at reset, the per-step spawn rule,
//! who drives each new car, and which slot of its lane it takes.

use super::{Driver, StepOutput, World};
use crate::sim::geometry::{self, Lane, MAX_SPEED};
use crate::sim::idm::DEFAULT_S0;
use crate::sim::slots::SLOTS_PER_LANE;
use crate::sim::traits::{Trait, V_DES0};

impl World {
    /// Reset placement (`scenario.md` §6.1, §13.3).
    pub(super) fn place_initial_traffic(&mut self) {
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
                self.draw_blind(slot);
                tr = Trait::draw(&mut self.rng, p);
                let (lo, hi) = tr.gap_range();
                d += self.rng.uniform_range(lo, hi) + geometry::CAR_LENGTH;
                if d >= geometry::WINDOW_RIGHT - geometry::WINDOW_LEFT {
                    break;
                }
            }
        }
    }

    /// The per-step spawn rule (`scenario.md` §6.3, §13.2).
    pub(super) fn spawn(&mut self, out: &mut StepOutput) {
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
                self.draw_blind(slot);
                out.spawned[slot] = true;
                self.history.forget(slot);
            }
        }
    }

    /// Whether the learned car just placed in `slot` ignores the ego
    /// (`blind_prob`); no draw when it is 0 or the car is an IDM driver.
    fn draw_blind(&mut self, slot: usize) {
        let p = self.cfg.blind_prob;
        if p > 0.0 && self.driver[slot] == Driver::External {
            self.ego_blind[slot] = self.rng.bernoulli(p);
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

    pub(super) fn free_slot(&mut self, lane: Lane) -> Option<usize> {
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
        self.ego_blind[slot] = false;
        self.last_entered[lane.index()] = Some(slot);
    }
}
