//! The step of `scenario.md` §2.3, cut into its stages: every driver acts
//! on the pre-step state (the ego's brake, the social cars' IDM or
//! external policy), the state is integrated, then come collisions, goals,
//! rewards, and the removal and spawning of cars. Each stage is its own
//! method, called once per step in the original order, on fixed arrays.

use super::ego_box::EgoBox;
use super::{ACTION_SPEEDS, AgentEvent, Contact, Driver, EgoPathState, N_ACTIONS, Outcome, StepOutput, World};
use crate::error::{Result, SimError};
use crate::sim::ego_controller::{self, PathAccel};
use crate::sim::ego_path;
use crate::sim::geometry::{self, CAR_RADIUS, Interval, Lane, MAX_SPEED};
use crate::sim::idm::Front;
use crate::sim::idm::{self, DEFAULT_S0, IDM};
use crate::sim::slots::{EGO, MAX_SOCIAL, N_SLOTS};
use crate::sim::traits::{EgoRelation, Trait};
use glam::DVec2;

/// How the ego's episode stands after a step: what the collision, road and
/// goal tests and the time limit found.
#[derive(Clone, Copy)]
struct Ending {
    ego_hit: bool,
    off_road: bool,
    deadlock: bool,
    goal: bool,
    timeout: bool,
}

impl Ending {
    /// The ego failed: it hit a car, left the road or is deadlocked.
    #[inline]
    fn ego_failed(self) -> bool {
        self.ego_hit || self.off_road || self.deadlock
    }

    /// The ego's own episode ended (failure or goal; the time limit aside).
    #[inline]
    fn ego_terminal(self) -> bool {
        self.ego_failed() || self.goal
    }

    /// The episode ended for every agent.
    #[inline]
    fn episode_done(self) -> bool {
        self.ego_terminal() || self.timeout
    }

    /// How the episode ended, if it did (the original's precedence).
    #[inline]
    fn outcome(self) -> Option<Outcome> {
        self.episode_done().then_some({
            if self.timeout {
                Outcome::Timeout
            } else if self.ego_hit {
                Outcome::Collision
            } else if self.off_road {
                Outcome::OffRoad
            } else if self.deadlock {
                Outcome::Deadlock
            } else {
                Outcome::Success
            }
        })
    }
}

/// A velocity scaled down to [`MAX_SPEED`] if it is faster.
#[inline]
pub(super) fn capped(mut vx: f64, mut vy: f64) -> (f64, f64) {
    let sp2 = vx * vx + vy * vy;
    if sp2 > MAX_SPEED * MAX_SPEED {
        let k = MAX_SPEED / sp2.sqrt();
        vx *= k;
        vy *= k;
    }
    (vx, vy)
}

impl World {
    /// Advances the episode by one step of `dt`.
    ///
    /// `ego_action` indexes [`ACTION_SPEEDS`]; `social_actions[k]` is the
    /// action of slot `k + 1` and is used only for cars with an external
    /// driver. Refuses bad actions and steps after the episode ended.
    pub fn step(&mut self, ego_action: u8, social_actions: &[u8]) -> Result<&StepOutput> {
        self.check_step(ego_action, social_actions)?;
        let (cars, n_cars) = self.present_cars();
        let cars = &cars[..n_cars];
        let mut out = StepOutput {
            active: self.present,
            ..StepOutput::default()
        };

        // 1–2. Every driver acts on the pre-step state.
        let pre = self.ego_box;
        let blocker = self.brake_blocker(cars, &pre);
        let e = self.ego;
        let ego_acc = if blocker.is_some() {
            ego_controller::brake(e.v_s, e.v_t)
        } else {
            ego_controller::track(ACTION_SPEEDS[ego_action as usize], e.v_s, e.t, e.v_t)
        };
        let (ax, ay) = self.social_accels(cars, social_actions, &pre);

        // 3. Integrate (trapezoid on position).
        self.integrate(cars, &ax, &ay, ego_acc);
        out.ego_braked = blocker.is_some();
        let deadlock = self.count_lock(blocker);

        // 4–6. Collisions, off-road, goal.
        let (ego_hit, social_failed) = self.collisions(cars);
        let ego_p = self.position(EGO);
        self.step += 1;
        let end = Ending {
            ego_hit,
            off_road: !geometry::on_road(ego_p),
            deadlock,
            goal: ego_path::in_goal(ego_p),
            timeout: self.step >= self.cfg.time_limit,
        };
        self.rewards(cars, &social_failed, end, &mut out);

        // 7–8. Remove finished cars and spawn, unless the episode is over.
        if !end.ego_terminal() {
            self.remove_finished_and_spawn(cars, &mut out);
        }
        out.episode_done = end.episode_done();
        out.outcome = end.outcome();
        self.done = out.episode_done;
        self.refresh_fronts_and_history();
        self.out = out;
        Ok(&self.out)
    }

    /// Refuses a step with the wrong number of social actions, an action
    /// out of range for the ego or an externally driven car, or after the
    /// episode ended.
    #[inline]
    fn check_step(&self, ego_action: u8, social_actions: &[u8]) -> Result<()> {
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
        Ok(())
    }

    /// The ego's emergency brake on the pre-step state: the first of the
    /// present cars `cars` that makes the ego's state unsafe, if the brake
    /// is on and one does (the deadlock rule watches that car).
    #[inline]
    fn brake_blocker(&self, cars: &[u8], pre: &EgoBox) -> Option<usize> {
        if !self.cfg.brake_enabled {
            return None;
        }
        let ego_vel = self.velocity(EGO);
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
                return Some(j);
            }
        }
        None
    }

    /// The accelerations of the present social cars `cars` (x, y; indexed
    /// by slot): each one's driver along its lane, and lane keeping across.
    #[inline]
    fn social_accels(&mut self, cars: &[u8], social_actions: &[u8], pre: &EgoBox) -> ([f64; N_SLOTS], [f64; N_SLOTS]) {
        let mut ax = [0.0; N_SLOTS];
        let mut ay = [0.0; N_SLOTS];
        for &i in cars {
            let i = i as usize;
            ax[i] = self.social_accel(i, social_actions[i - 1], pre);
            ay[i] = self.lane_keeping(i);
        }
        (ax, ay)
    }

    /// Moves the present social cars `cars` (accelerations `ax`, `ay`) and
    /// the ego (path accelerations `ego_acc`) over `dt`: speeds capped at
    /// [`MAX_SPEED`], trapezoid on position.
    #[inline]
    fn integrate(&mut self, cars: &[u8], ax: &[f64; N_SLOTS], ay: &[f64; N_SLOTS], ego_acc: PathAccel) {
        let dt = self.cfg.dt;
        for &i in cars {
            let i = i as usize;
            let (nvx, nvy) = capped(self.vx[i] + ax[i] * dt, self.vy[i] + ay[i] * dt);
            self.x[i] += 0.5 * (self.vx[i] + nvx) * dt;
            self.y[i] += 0.5 * (self.vy[i] + nvy) * dt;
            self.vx[i] = nvx;
            self.vy[i] = nvy;
        }
        let e = self.ego;
        let (nvs, nvt) = capped(e.v_s + ego_acc.a_s * dt, e.v_t + ego_acc.a_t * dt);
        self.set_ego_state(EgoPathState {
            s: e.s + 0.5 * (e.v_s + nvs) * dt,
            t: e.t + 0.5 * (e.v_t + nvt) * dt,
            v_s: nvs,
            v_t: nvt,
        });
    }

    /// After the integration: counts the steps the ego has been held by its
    /// brake at rest beside `blocker` (the car that fired it) at rest, and
    /// says whether that has become a deadlock.
    #[inline]
    fn count_lock(&mut self, blocker: Option<usize>) -> bool {
        // Brake-locked at rest beside a car at rest: nothing can move again.
        let at_rest = |vx: f64, vy: f64| vx * vx + vy * vy < 1e-6;
        let locked = blocker.is_some_and(|j| at_rest(self.ego.v_s, self.ego.v_t) && at_rest(self.vx[j], self.vy[j]));
        self.locked_steps = if locked { self.locked_steps + 1 } else { 0 };
        self.cfg.deadlock_steps > 0 && self.locked_steps >= self.cfg.deadlock_steps
    }

    /// The collisions of the post-step state among the ego and the present
    /// social cars `cars`: whether the ego hit one (the first it hits, in
    /// slot order, becomes [`World::ego_contact`]) and, per slot, which
    /// social cars collided (with the ego or one another).
    #[inline]
    fn collisions(&mut self, cars: &[u8]) -> (bool, [bool; N_SLOTS]) {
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
        (ego_hit, social_failed)
    }

    /// Rewards, events and done flags of the ego and the present social
    /// cars `cars` into `out`, from the post-step speeds, before anything
    /// is removed.
    #[inline]
    fn rewards(&self, cars: &[u8], social_failed: &[bool; N_SLOTS], end: Ending, out: &mut StepOutput) {
        let (ego_failed, goal, episode_done) = (end.ego_failed(), end.goal, end.episode_done());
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
    }

    /// Removes the cars of `cars` whose episode ended in `out` (goal or
    /// collision), then spawns new ones if traffic is on.
    #[inline]
    fn remove_finished_and_spawn(&mut self, cars: &[u8], out: &mut StepOutput) {
        for &i in cars {
            let i = i as usize;
            if out.event[i] != AgentEvent::None {
                self.present[i] = false;
                self.history.forget(i);
            }
        }
        if self.cfg.traffic {
            self.spawn(out);
        }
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
                (tr.target_speed(sf), self.idm_front(i, tr, sf, pre), true)
            }
        };
        self.v_des[i] = v_des;
        let mut a = idm::accel(&IDM, v, v_des, self.s0[i], front);
        if noisy && self.cfg.idm_noise > 0.0 {
            a += self.cfg.idm_noise * self.rng.normal();
        }
        idm::no_reverse(v, a, self.cfg.dt) * dir
    }

    /// The lateral acceleration that keeps social car `i` on its lane's centre.
    #[inline]
    pub(super) fn lane_keeping(&self, i: usize) -> f64 {
        let lane_y = Lane::of_y(self.y[i]).center_y();
        (2.0 * (lane_y - self.y[i]) - 2.0 * self.vy[i]).clamp(-1.0, 1.0)
    }

    /// The front an IDM driver of trait `tr` in slot `i` follows, its social
    /// front car being `sf`: the ego instead, where a yielding driver sees
    /// it entering the lane closer ahead (pre-step box `pre`).
    #[inline]
    pub(super) fn idm_front(&self, i: usize, tr: Trait, sf: Option<Front>, pre: &EgoBox) -> Option<Front> {
        if tr.yields()
            && !self.ego_relation(i, pre).is_normal()
            && let Some(e) = self.ego_as_front(i, pre)
            && sf.is_none_or(|f| e.gap < f.gap)
        {
            Some(e)
        } else {
            sf
        }
    }

    /// How the ego stands relative to social car `i` (pre-step), for its
    /// yield decision.
    #[inline]
    pub(super) fn ego_relation(&self, i: usize, pre: &EgoBox) -> EgoRelation {
        let car_y = Interval::around(self.y[i], geometry::CAR_WIDTH * 0.5);
        let side = if self.y[i] - self.y[EGO] >= 0.0 { 1.0 } else { -1.0 };
        EgoRelation {
            ahead: (self.x[EGO] - self.x[i]) * self.dir[i],
            lateral_gap: pre.y.gap(car_y),
            approach_speed: self.vy[EGO] * side,
        }
    }
}
