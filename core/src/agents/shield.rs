//! A safety layer any ego can wear: [`Shield`] turns `go` and `creep` into
//! `wait` while the ego, still short of a lane, could not stop before it
//! and some car in that lane could reach the stretch of road the ego sweeps
//! through it before the ego has cleared it, the car at its top speed.
//!
//! It reads only what a driver sees: the positions and velocities of the
//! cars present (their lane is their y), never their driver, β, trait or
//! random stream. [`Shielded`] wraps any ego [`Policy`] with it.
//!
//! The ego's path crosses the lower lane (cars driving −x) in its turn and
//! then merges into the upper lane (cars driving +x), whose traffic it
//! drives with after the turn; the stretch it sweeps there is the merge.
//! Once it commits to the lower lane it is not meant to stop inside it, so
//! entering the lower lane needs both stretches clear. Which stretch the
//! ego covers when comes from its `go` speed profile (3 m/s, ±3 m/s²).

use super::plan::{CREEP, GO, WAIT};
use super::{AgentError, Policy, Role};
// The ego's speed profiles step at the simulator's default step.
use crate::sim::config::DEFAULT_DT as DT;
use crate::sim::ego_controller::speed_accel;
use crate::sim::ego_path::{self, goal_s};
use crate::sim::geometry::{self, CAR_LENGTH, LANE_DIVIDER_Y, Lane};
use crate::sim::{ACTION_SPEEDS, N_ACTIONS, World};
use glam::DVec2;

/// The fastest a car is assumed to drive (m/s, or its present speed if
/// higher): the top action speed of the learned cars and the aggressive
/// IDM desired speed.
pub const TOP_SPEED: f64 = ACTION_SPEEDS[N_ACTIONS - 1];

/// What a shielded ego's name ends with (`ego_ours+shield`).
pub const SUFFIX: &str = "+shield";

/// Extra time (s) a car's arrival must leave after the ego has left a stretch.
pub const MARGIN_S: f64 = 0.5;

/// Where the ego's path meets one lane: from which arclength its box
/// overlaps the lane's band, and which stretch of the lane (x-range of the
/// part of its box inside the band) it covers at each arclength.
#[derive(Clone, Debug, PartialEq)]
struct Crossing {
    lane: Lane,
    /// Arclength at which the ego's box first overlaps the lane.
    s_enter: f64,
    /// Samples `(s, x_lo, x_hi)` at every [`sample_step`] from `s_enter` on,
    /// while the box overlaps the lane (for the upper lane, to the end of
    /// the turn: after it the ego drives with that lane's traffic).
    stretch: Vec<(f64, f64, f64)>,
}

impl Crossing {
    /// The stretch the ego's box covers at arclength `s`, if it is in the lane there.
    fn at(&self, s: f64) -> Option<(f64, f64)> {
        let &(s0, _, _) = self.stretch.first()?;
        let k = ((s - s0) / sample_step()).round();
        if k < 0.0 || k as usize >= self.stretch.len() {
            return None;
        }
        let (_, lo, hi) = self.stretch[k as usize];
        Some((lo, hi))
    }
}

/// Samples of the ego's path from its start to the goal.
const SAMPLES: usize = 2000;

/// Arclength between two samples of the path (m).
fn sample_step() -> f64 {
    (goal_s() - ego_path::START_S) / SAMPLES as f64
}

/// The x-range of the part of the convex polygon `poly` with `y_lo <= y <= y_hi`, if any.
fn clipped_x_range(poly: &[DVec2; 4], y_lo: f64, y_hi: f64) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let mut take = |x: f64| {
        lo = lo.min(x);
        hi = hi.max(x);
    };
    for i in 0..4 {
        let (p, q) = (poly[i], poly[(i + 1) % 4]);
        if p.y >= y_lo && p.y <= y_hi {
            take(p.x);
        }
        // Where the edge crosses either boundary.
        for y in [y_lo, y_hi] {
            if (p.y - y) * (q.y - y) < 0.0 {
                take(p.x + (q.x - p.x) * (y - p.y) / (q.y - p.y));
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The safety layer (see the module's documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct Shield {
    crossings: [Crossing; 2],
    top_speed: f64,
    margin_s: f64,
}

impl Default for Shield {
    fn default() -> Self {
        Self::new(TOP_SPEED, MARGIN_S)
    }
}

/// The y-band of a lane.
fn band(lane: Lane) -> (f64, f64) {
    match lane {
        Lane::Lower => (0.0, LANE_DIVIDER_Y),
        Lane::Upper => (LANE_DIVIDER_Y, 2.0 * LANE_DIVIDER_Y),
    }
}

impl Shield {
    /// A shield assuming cars drive at most `top_speed` m/s and asking
    /// `margin_s` seconds between the ego leaving a stretch and a car arriving.
    pub fn new(top_speed: f64, margin_s: f64) -> Self {
        let crossing = |lane: Lane| {
            let (y_lo, y_hi) = band(lane);
            let mut c = Crossing {
                lane,
                s_enter: f64::INFINITY,
                stretch: Vec::new(),
            };
            let (s0, s1) = (ego_path::START_S, goal_s());
            for k in 0..=SAMPLES {
                let s = s0 + (s1 - s0) * k as f64 / SAMPLES as f64;
                let p = ego_path::pose(s, 0.0);
                let corners = geometry::car_corners(p.pos, p.cos, p.sin);
                // In the upper lane the ego drives with the traffic once its
                // turn is done: what it sweeps there is the merge.
                if lane == Lane::Upper && s > ego_path::TURN_END_S {
                    break;
                }
                if let Some((x_lo, x_hi)) = clipped_x_range(&corners, y_lo, y_hi) {
                    c.s_enter = c.s_enter.min(s);
                    c.stretch.push((s, x_lo, x_hi));
                }
            }
            c
        };
        Self {
            crossings: [crossing(Lane::Lower), crossing(Lane::Upper)],
            top_speed,
            margin_s,
        }
    }

    /// The arclength at which the ego's box first overlaps `lane`.
    pub fn entry_s(&self, lane: Lane) -> f64 {
        self.crossings[lane.index()].s_enter
    }

    /// The action to take instead of `action` in `world` (the same, or `wait`).
    pub fn filter(&self, world: &World, action: u8) -> u8 {
        if action == WAIT || world.is_done() {
            return action;
        }
        let e = world.ego_path_state();
        // The lanes the ego's box has not entered yet: the crossings lie on
        // the path in order, so they are the last ones (a slice, not a
        // vector: the causal planner's gap plans ask this every copy-step).
        let next = self
            .crossings
            .iter()
            .position(|c| e.s < c.s_enter)
            .unwrap_or(self.crossings.len());
        let ahead = &self.crossings[next..];
        let Some(first) = ahead.first() else {
            return action;
        };
        // After one step of `action`, could the ego still stop short of the lane?
        let v_des = if action == CREEP {
            ACTION_SPEEDS[CREEP as usize]
        } else {
            GO_SPEED
        };
        let v1 = e.v_s + speed_accel(v_des, e.v_s) * DT;
        let s1 = e.s + v1 * DT;
        if s1 + stopping_distance(v1) < first.s_enter - 0.05 {
            return action;
        }
        // Committed (and once in the lower lane it cannot stop short of the
        // upper one): going from here, the ego must be out of each stretch
        // before any car of its lane could be in it.
        let (mut s, mut v, mut t) = (e.s, e.v_s, 0.0);
        while s < goal_s() && t < 30.0 {
            for c in ahead {
                if let Some((lo, hi)) = c.at(s)
                    && self.car_can_be_in(world, c.lane, lo, hi, t + self.margin_s)
                {
                    return WAIT;
                }
            }
            v += speed_accel(GO_SPEED, v) * DT;
            s += v.max(0.0) * DT;
            t += DT;
        }
        action
    }

    /// Whether a car of `lane` could cover some of `[x_lo, x_hi]` within `t`
    /// seconds: it drives forward at `top_speed` at most (or faster, if it is
    /// now), and may also stay where it is.
    fn car_can_be_in(&self, world: &World, lane: Lane, x_lo: f64, x_hi: f64, t: f64) -> bool {
        let (y_lo, y_hi) = band(lane);
        let dir = lane.dir();
        // The stretch along the lane's direction.
        let (a, b) = if dir > 0.0 { (x_lo, x_hi) } else { (-x_hi, -x_lo) };
        for slot in 1..=crate::sim::MAX_SOCIAL {
            if !world.is_present(slot) {
                continue;
            }
            let p: DVec2 = world.position(slot);
            if p.y < y_lo || p.y >= y_hi {
                continue;
            }
            let v = world.velocity(slot);
            let (nose, tail) = (p.x * dir + CAR_LENGTH * 0.5, p.x * dir - CAR_LENGTH * 0.5);
            let speed = self.top_speed.max(v.x * dir);
            if tail <= b && nose + speed * t >= a {
                return true;
            }
        }
        false
    }
}

/// The ego's `go` speed (m/s).
const GO_SPEED: f64 = ACTION_SPEEDS[GO as usize];

/// Distance (m) the ego needs to stop from `v` under `wait` (P-control, −3 m/s² at most).
fn stopping_distance(mut v: f64) -> f64 {
    let mut d = 0.0;
    for _ in 0..200 {
        if v <= 1e-3 {
            break;
        }
        v += speed_accel(ACTION_SPEEDS[WAIT as usize], v) * DT;
        d += v.max(0.0) * DT;
    }
    d
}

/// An ego policy wearing the [`Shield`].
pub struct Shielded {
    inner: Box<dyn Policy>,
    shield: Shield,
    name: String,
    /// Actions the shield replaced so far.
    overrides: u64,
}

impl Shielded {
    /// `inner` (an ego policy) with `shield`.
    pub fn new(inner: Box<dyn Policy>, shield: Shield) -> Result<Self, AgentError> {
        if inner.role() != Role::Ego {
            return Err(AgentError::Net(format!(
                "the shield is for ego drivers, and `{}` drives social cars",
                inner.name()
            )));
        }
        let name = format!("{}{SUFFIX}", inner.name());
        Ok(Self {
            inner,
            shield,
            name,
            overrides: 0,
        })
    }

    /// Actions the shield replaced so far.
    pub fn overrides(&self) -> u64 {
        self.overrides
    }
}

impl Policy for Shielded {
    fn name(&self) -> &str {
        &self.name
    }

    fn role(&self) -> Role {
        Role::Ego
    }

    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError> {
        self.inner.act(worlds, out)?;
        for (w, a) in worlds.iter().zip(out.iter_mut()) {
            let b = self.shield.filter(w, *a);
            if b != *a {
                self.overrides += 1;
                *a = b;
            }
        }
        Ok(())
    }

    fn probs(&self, env: usize, slot: usize) -> Option<[f32; N_ACTIONS]> {
        self.inner.probs(env, slot)
    }

    fn value(&self, env: usize) -> Option<f32> {
        self.inner.value(env)
    }

    fn latents(&self, env: usize) -> Option<&[f32]> {
        self.inner.latents(env)
    }

    fn try_clone(&self) -> Option<Box<dyn Policy>> {
        Some(Box::new(Self {
            inner: self.inner.try_clone()?,
            shield: self.shield.clone(),
            name: self.name.clone(),
            overrides: self.overrides,
        }))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::agents::plan::GO;
    use crate::sim::traits::Trait;
    use crate::sim::{Driver, ScenarioConfig};

    #[test]
    fn the_crossings_lie_on_the_path_in_order() {
        let s = Shield::default();
        let [lo, up] = &s.crossings;
        assert!(lo.s_enter < up.s_enter && up.s_enter < goal_s());
        // The lower lane is swept from x < 0 to x > 0 and left before the goal;
        // the upper lane is swept up to the goal.
        assert!(lo.stretch.iter().any(|(_, a, b)| *a < 0.0 && *b > 0.0), "{lo:?}");
        assert!(lo.stretch.last().unwrap().0 < goal_s() - 1.0);
        assert!(up.stretch.last().unwrap().0 <= ego_path::TURN_END_S, "{up:?}");
        let square = [
            DVec2::new(0.0, 0.0),
            DVec2::new(2.0, 0.0),
            DVec2::new(2.0, 2.0),
            DVec2::new(0.0, 2.0),
        ];
        assert_eq!(clipped_x_range(&square, 1.0, 3.0), Some((0.0, 2.0)));
        assert_eq!(clipped_x_range(&square, 3.0, 4.0), None);
    }

    #[test]
    fn it_blocks_a_crossing_into_an_oncoming_car_and_allows_an_empty_road() {
        let shield = Shield::default();
        let mut w = World::new(ScenarioConfig::default(), 1).unwrap();
        w.clear_traffic();
        // At the stop line, at rest: going commits to the lower lane.
        w.place_ego(-2.6, 0.0).unwrap();
        assert_eq!(shield.filter(&w, GO), GO, "an empty road");
        // A car in the lower lane 6 m to the right, driving toward the ego.
        w.place_social(Lane::Lower, 6.0 + CAR_LENGTH, 3.0, Trait::Aggressive, Driver::Idm, 0.0)
            .unwrap();
        assert_eq!(shield.filter(&w, GO), WAIT);
        assert_eq!(shield.filter(&w, WAIT), WAIT);
        // Far back on the side road, going is still safe: it can stop later.
        w.place_ego(ego_path::START_S, 0.0).unwrap();
        assert_eq!(shield.filter(&w, GO), GO);
    }

    #[test]
    fn it_reads_no_type_of_any_car() {
        // Two worlds alike in every position and velocity, with other β and
        // drivers, get the same decisions.
        let shield = Shield::default();
        let mut a = World::new(ScenarioConfig::default(), 9).unwrap();
        a.clear_traffic();
        let mut b = a.clone();
        a.place_social(Lane::Upper, -12.0, 3.0, Trait::Aggressive, Driver::External, -3.0)
            .unwrap();
        b.place_social(Lane::Upper, -12.0, 3.0, Trait::Conservative, Driver::Idm, 0.0)
            .unwrap();
        for s in [-4.0, -3.0, -2.6, -2.0, -1.0] {
            for v in [0.0, 0.5, 3.0] {
                a.place_ego(s, v).unwrap();
                b.place_ego(s, v).unwrap();
                for act in [WAIT, CREEP, GO] {
                    assert_eq!(shield.filter(&a, act), shield.filter(&b, act), "s {s} v {v} a {act}");
                }
            }
        }
    }
}
