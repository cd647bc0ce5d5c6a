//! What anyone watching a car can work out of its next step, and a copy of
//! the world built from what the ego can see only.
//!
//! An external driver's desired speed is one of [`ACTION_SPEEDS`], and the
//! car's acceleration follows from it, its speed and the car in front of it,
//! all visible. So [`World::external_next_speeds`] says how fast the car
//! would move after one step under each action; a filter that reads which
//! action a car took compares them with the speed it then shows.
//!
//! [`World::believed_copy_of`] turns a copy of the world into what an ego
//! that plans on its own beliefs may simulate: every car handed to an
//! external driver with a preference the ego chose, every hidden quantity
//! (traits, IDM state, the episode's draws of drivers) set to one value
//! that does not depend on the real world's.

use super::step::capped;
use super::{ACTION_SPEEDS, Driver, N_ACTIONS, World};
use crate::error::Result;
use crate::sim::config::{ScenarioConfig, SocialMix};
use crate::sim::geometry::Lane;
use crate::sim::idm::{self, DEFAULT_S0, IDM};
use crate::sim::slots::N_SLOTS;
use crate::sim::traits::{Trait, V_DES0};

impl World {
    /// The speed along its lane that the social car in `slot` would have
    /// after one step under each action of an external driver, from the
    /// present state (its speed, its lateral motion, the car in front of
    /// it). Fails on a slot without a car.
    pub fn external_next_speeds(&self, slot: usize) -> Result<[f64; N_ACTIONS]> {
        self.check_social_car(slot)?;
        let dir = self.dir[slot];
        let v = self.vx[slot] * dir;
        let front = self.social_front(slot);
        let lane_y = Lane::of_y(self.y[slot]).center_y();
        let ay = (2.0 * (lane_y - self.y[slot]) - 2.0 * self.vy[slot]).clamp(-1.0, 1.0);
        let dt = self.cfg.dt;
        let mut out = [0.0; N_ACTIONS];
        for (o, &v_des) in out.iter_mut().zip(ACTION_SPEEDS.iter()) {
            let a = idm::no_reverse(v, idm::accel(&IDM, v, v_des, DEFAULT_S0, front), dt) * dir;
            *o = capped(self.vx[slot] + a * dt, self.vy[slot] + ay * dt).0 * dir;
        }
        Ok(out)
    }

    /// Makes this world (a copy of a real one) what a believing ego may
    /// simulate: the car in slot `k` is driven externally with preference
    /// `betas[k - 1]` (`NaN` where no car is), every car has the same trait
    /// and no IDM state, and the cars still to come spawn as `spawns` says
    /// (its own draws, every episode alike). The physical state (positions,
    /// velocities, headings, the ego) is kept; draws still to come are the
    /// caller's to reseed ([`World::reseed_future`]).
    pub fn believed_copy_of(&mut self, betas: &[f64], spawns: &SocialMix) {
        for i in 1..N_SLOTS {
            self.trait_[i] = Trait::Conservative;
            self.s0[i] = DEFAULT_S0;
            self.s_des0[i] = f64::INFINITY;
            self.seen[i] = false;
            self.v_des[i] = V_DES0;
            if self.present[i] {
                self.driver[i] = Driver::External;
                self.beta[i] = betas.get(i - 1).copied().filter(|b| b.is_finite()).unwrap_or(0.0);
            } else {
                self.driver[i] = Driver::Idm;
                self.beta[i] = 0.0;
            }
        }
        let cfg: &mut ScenarioConfig = &mut self.cfg;
        cfg.social = spawns.clone();
        cfg.social_episode_prob = 1.0;
        cfg.shared_beta_prob = 0.0;
        self.episode_social = true;
        self.episode_beta = None;
        self.ego_contact = None;
    }
}
