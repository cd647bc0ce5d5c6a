//! What callers read of a world: the episode's settings and progress, and
//! per slot its vehicle's state, driver and preference; also the switch of
//! the trait-inference history.

use super::{Contact, Driver, EgoPathState, StepOutput, World};
use crate::sim::config::ScenarioConfig;
use crate::sim::history::History;
use crate::sim::slots::N_SLOTS;
use crate::sim::traits::Trait;
use glam::DVec2;

impl World {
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
    #[inline]
    pub fn position(&self, slot: usize) -> DVec2 {
        DVec2::new(self.x[slot], self.y[slot])
    }

    /// Velocity of the vehicle in `slot`.
    #[inline]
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

    /// Whether the driver of a social car does not see the ego: in an
    /// episode, a learned car drawn so with the scenario's `blind_prob` (0
    /// unless a trainer sets it); in a believing ego's copies of the world,
    /// a car it takes for a driver that ignores it
    /// ([`super::Believed::Blind`]). Its observation then has no ego.
    pub fn ignores_ego(&self, slot: usize) -> bool {
        self.ego_blind.get(slot).copied().unwrap_or(false)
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

    /// Corners of the ego's box.
    pub fn ego_corners(&self) -> [DVec2; 4] {
        self.ego_box.corners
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
}
