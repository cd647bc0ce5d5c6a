//! What anyone watching a car can work out of its next step, and a copy of
//! the world built from what the ego can see only.
//!
//! An external driver's desired speed is one of [`ACTION_SPEEDS`], and the
//! car's acceleration follows from it, its speed and the car in front of it,
//! all visible. So [`World::external_next_speeds`] says how fast the car
//! would move after one step under each action; a filter that reads which
//! action a car took compares them with the speed it then shows.
//!
//! An IDM driver's acceleration follows from its trait, its speed, the car
//! in front and the ego in the same way: [`World::idm_next_speed`] is the
//! speed it would show under each trait.
//!
//! [`World::believed_copy_of`] turns a copy of the world into what an ego
//! that plans on its own beliefs may simulate: every car driven as the ego
//! takes it to be (a meta-policy driver of a β, seeing the ego or not, or
//! an IDM driver of a trait), every other hidden quantity (traits, IDM state, the episode's
//! draws of drivers) set to one value that does not depend on the real
//! world's.

use super::step::capped;
use super::{ACTION_SPEEDS, Driver, N_ACTIONS, World};
use crate::error::Result;
use crate::sim::config::{ScenarioConfig, SocialMix};
use crate::sim::idm::{self, DEFAULT_S0, Front, IDM};
use crate::sim::slots::N_SLOTS;
use crate::sim::traits::{Trait, V_DES0};

impl World {
    /// The speed along its lane that the social car in `slot` would have
    /// after one step under each action of an external driver, from the
    /// present state (its speed, its lateral motion, the car in front of
    /// it). Fails on a slot without a car.
    pub fn external_next_speeds(&self, slot: usize) -> Result<[f64; N_ACTIONS]> {
        self.check_social_car(slot)?;
        let front = self.social_front(slot);
        Ok(ACTION_SPEEDS.map(|v_des| self.next_lane_speed(slot, v_des, DEFAULT_S0, front)))
    }

    /// The speed along its lane that the social car in `slot` would have
    /// after one step as an IDM driver of trait `tr` with minimum gap `s0`
    /// (where a car is in front of it), from the present state: its target
    /// speed, the car in front and, for a conservative driver, the ego if it
    /// is entering the lane ahead. The IDM noise is left out. Fails on a
    /// slot without a car.
    pub fn idm_next_speed(&self, slot: usize, tr: Trait, s0: f64) -> Result<f64> {
        self.check_social_car(slot)?;
        let sf = self.social_front(slot);
        let front = self.idm_front(slot, tr, sf, &self.ego_box);
        let s0 = if s0.is_finite() { s0 } else { DEFAULT_S0 };
        Ok(self.next_lane_speed(slot, tr.target_speed(sf), s0, front))
    }

    /// The speed along its lane car `slot` shows after one step of the IDM
    /// towards `v_des` with minimum gap `s0` behind `front`, as the step
    /// integrates it (no noise).
    fn next_lane_speed(&self, slot: usize, v_des: f64, s0: f64, front: Option<Front>) -> f64 {
        let (dir, dt) = (self.dir[slot], self.cfg.dt);
        let v = self.vx[slot] * dir;
        let a = idm::no_reverse(v, idm::accel(&IDM, v, v_des, s0, front), dt) * dir;
        capped(self.vx[slot] + a * dt, self.vy[slot] + self.lane_keeping(slot) * dt).0 * dir
    }

    /// Makes this world (a copy of a real one) what a believing ego may
    /// simulate: the car in slot `k` is driven as `believed[k - 1]` says
    /// (an external driver with a preference, or an IDM driver of a trait),
    /// every other hidden quantity (traits, IDM state, the episode's draws
    /// of drivers) is set to one value that does not depend on the real
    /// world's, and the cars still to come spawn as `spawns` says (its own
    /// draws, every episode alike). The physical state (positions,
    /// velocities, headings, the ego) is kept; draws still to come are the
    /// caller's to reseed ([`World::reseed_future`]).
    pub fn believed_copy_of(&mut self, believed: &[Believed], spawns: &SocialMix) {
        for i in 1..N_SLOTS {
            self.trait_[i] = Trait::Conservative;
            self.s0[i] = DEFAULT_S0;
            self.s_des0[i] = f64::INFINITY;
            self.seen[i] = false;
            self.v_des[i] = V_DES0;
            self.driver[i] = Driver::Idm;
            self.beta[i] = 0.0;
            self.ego_blind[i] = false;
            if !self.present[i] {
                continue;
            }
            match believed.get(i - 1) {
                Some(Believed::Idm { tr, s_des0 }) => {
                    self.trait_[i] = *tr;
                    if s_des0.is_finite() {
                        self.s_des0[i] = *s_des0;
                        self.seen[i] = true;
                    }
                }
                Some(Believed::Meta(b)) => {
                    self.driver[i] = Driver::External;
                    self.beta[i] = if b.is_finite() { *b } else { 0.0 };
                }
                Some(Believed::Blind(b)) => {
                    self.driver[i] = Driver::External;
                    self.beta[i] = if b.is_finite() { *b } else { 0.0 };
                    self.ego_blind[i] = true;
                }
                None => self.driver[i] = Driver::External,
            }
        }
        let cfg: &mut ScenarioConfig = &mut self.cfg;
        cfg.social = spawns.clone();
        cfg.social_episode_prob = 1.0;
        cfg.shared_beta_prob = 0.0;
        // Whether a car will ignore the ego is no more known than its β.
        cfg.blind_prob = 0.0;
        self.episode_social = true;
        self.episode_beta = None;
        self.ego_contact = None;
    }
}

/// What a believing ego takes a car to be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Believed {
    /// A meta-policy driver with this preference.
    Meta(f64),
    /// A meta-policy driver with this preference that does not see the ego
    /// (its observation has no ego): a car that will not stop for it.
    Blind(f64),
    /// An IDM driver of this trait, which first saw the gap `s_des0` in
    /// front of it (infinite: none).
    Idm {
        /// Its trait.
        tr: Trait,
        /// The gap it first saw.
        s_des0: f64,
    },
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::obs::{SOCIAL_MASK_OFFSET, SOCIAL_OBS_DIM, social::write_social_obs};
    use crate::sim::slots::EGO;

    fn ego_mask(w: &World, slot: usize) -> f32 {
        let mut row = [0f32; SOCIAL_OBS_DIM];
        write_social_obs(w, slot, &mut row).unwrap();
        row[SOCIAL_MASK_OFFSET + EGO]
    }

    #[test]
    fn a_car_believed_blind_sees_no_ego_and_the_rest_do() {
        let mut w = World::new(ScenarioConfig::default(), 7).unwrap();
        while (1..N_SLOTS).filter(|&s| w.is_present(s)).count() < 2 {
            w.step(0, &[0; N_SLOTS - 1]).unwrap();
        }
        let cars: Vec<usize> = (1..N_SLOTS).filter(|&s| w.is_present(s)).collect();
        assert!(cars.iter().all(|&s| !w.ignores_ego(s) && ego_mask(&w, s) == 1.0));
        let (blind, seeing) = (cars[0], cars[1]);
        let mut believed = [Believed::Meta(1.0); N_SLOTS - 1];
        believed[blind - 1] = Believed::Blind(-2.0);
        let mut copy = w.clone();
        copy.believed_copy_of(&believed, &w.cfg.social);
        assert!(copy.ignores_ego(blind) && !copy.ignores_ego(seeing));
        assert_eq!((copy.beta(blind), copy.driver(blind)), (-2.0, Driver::External));
        assert_eq!((ego_mask(&copy, blind), ego_mask(&copy, seeing)), (0.0, 1.0));
        // A copy made again with other beliefs forgets it.
        copy.believed_copy_of(&[Believed::Meta(0.0); N_SLOTS - 1], &w.cfg.social);
        assert!(!copy.ignores_ego(blind) && ego_mask(&copy, blind) == 1.0);
    }
}
