//! Who drives behind whom: every car's social-only front car, refreshed
//! after each change of the state, the ego as a front car, and the
//! trait-inference history entries built from them.

use super::ego_box::EgoBox;
use super::{NO_FRONT, World};
use crate::sim::geometry::{self, Interval};
use crate::sim::history::HistoryEntry;
use crate::sim::idm::{FRONT_MIN_DIST, FRONT_MIN_OVERLAP, Front};
use crate::sim::slots::{EGO, MAX_SOCIAL, N_SLOTS};
use std::hint::select_unpredictable;

impl World {
    /// Recomputes every car's social-only front car for the current state
    /// (`scenario.md` §5.2).
    pub(crate) fn refresh_fronts(&mut self) {
        let (cars, n) = self.present_cars();
        self.refresh_fronts_of(&cars[..n]);
    }

    /// After a reset or a step: the fronts, then the history entry of the
    /// new state, over one list of the cars present.
    pub(super) fn refresh_fronts_and_history(&mut self) {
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
    pub(super) fn present_cars(&self) -> ([u8; MAX_SOCIAL], usize) {
        let mut cars = [0u8; MAX_SOCIAL];
        let mut n = 0;
        for i in 1..N_SLOTS {
            cars[n.min(MAX_SOCIAL - 1)] = i as u8;
            n += self.present[i] as usize;
        }
        (cars, n)
    }

    /// The social car in front of car `i`, as the last refresh found it.
    #[inline]
    pub(super) fn social_front(&self, i: usize) -> Option<Front> {
        let j = self.front[i];
        (j != NO_FRONT).then(|| Front {
            gap: self.front_gap[i],
            speed: self.vx[j as usize] * self.dir[i],
        })
    }

    /// The ego as a front car of social car `i`, if it passes the in-front rule.
    #[inline]
    pub(super) fn ego_as_front(&self, i: usize, pre: &EgoBox) -> Option<Front> {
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
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests fail loudly by design
    use crate::rng::Rng;
    use crate::sim::slots::{MAX_SOCIAL, N_SLOTS};
    use crate::sim::{ScenarioConfig, World};

    #[test]
    fn a_world_without_history_plays_the_same_episodes_and_records_nothing() {
        let cfg = ScenarioConfig::default();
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
