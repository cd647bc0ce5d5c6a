//! The scripting API of tests and the app: set a car's preference or
//! driver, clear the road, and place the ego or a social car by hand.

use super::{Driver, EgoPathState, World};
use crate::error::{Result, SimError};
use crate::sim::config::{BetaDist, validate_beta};
use crate::sim::geometry::{Lane, MAX_SPEED};
use crate::sim::slots::{self, N_SLOTS};
use crate::sim::traits::Trait;

impl World {
    /// Sets the preference β of the social car in `slot` (it takes effect in
    /// the next step's rewards and observations).
    pub fn set_beta(&mut self, slot: usize, beta: f64) -> Result<()> {
        validate_beta(beta)?;
        self.check_social_car(slot)?;
        self.beta[slot] = beta;
        Ok(())
    }

    /// Draws the β of learned cars spawned from now on from `beta` (a
    /// curriculum over the dial moves it between updates of a trainer);
    /// cars on the road keep theirs. A uniform range of any width takes one
    /// draw per car, so moving it leaves the rest of the stream where it was.
    pub fn set_beta_dist(&mut self, beta: BetaDist) -> Result<()> {
        beta.validate()?;
        self.cfg.social.beta = beta;
        Ok(())
    }

    /// Hands the social car in `slot` to an external policy with
    /// preference β, or (with `None`) back to its IDM driver.
    pub fn set_external(&mut self, slot: usize, beta: Option<f64>) -> Result<()> {
        self.check_social_car(slot)?;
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

    /// Refuses `slot` unless it holds a social car.
    pub(super) fn check_social_car(&self, slot: usize) -> Result<()> {
        slots::check_social_slot(slot)?;
        if !self.present[slot] {
            Err(SimError::InvalidSlot {
                slot,
                reason: "holds no vehicle",
            })
        } else {
            Ok(())
        }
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
}
