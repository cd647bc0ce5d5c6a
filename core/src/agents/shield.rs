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
//! then merges into the upper lane (cars driving +x) up to the goal. Once it
//! commits to the lower lane it cannot stop between the lanes (a car is
//! longer than the gap), so entering the lower lane needs both lanes clear.

use super::plan::{CREEP, GO, WAIT};
use super::{AgentError, Policy, Role};
use crate::sim::World;
use crate::sim::ego_path::{self, goal_s};
use crate::sim::geometry::{self, CAR_LENGTH, LANE_DIVIDER_Y, Lane};
use glam::DVec2;

/// The fastest a car is assumed to drive (m/s): the top action speed and the
/// aggressive desired speed (3 m/s), with a margin for IDM overshoot.
pub const TOP_SPEED: f64 = 3.5;

/// Extra time (s) a car's arrival must leave after the ego has cleared.
pub const MARGIN_S: f64 = 0.5;

/// Step of the ego's speed profiles (s): the simulator's.
const DT: f64 = 0.1;

/// Where the ego's path meets one lane.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Crossing {
    lane: Lane,
    /// Arclength at which the ego's box first overlaps the lane.
    s_enter: f64,
    /// Arclength at which it has left it (the goal, for the upper lane).
    s_exit: f64,
    /// The x-range the ego's box sweeps while in the lane.
    x_lo: f64,
    x_hi: f64,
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
    /// `margin_s` seconds between the ego clearing a lane and a car arriving.
    pub fn new(top_speed: f64, margin_s: f64) -> Self {
        let crossing = |lane: Lane| {
            let (y_lo, y_hi) = band(lane);
            let mut c = Crossing {
                lane,
                s_enter: f64::INFINITY,
                s_exit: f64::NEG_INFINITY,
                x_lo: f64::INFINITY,
                x_hi: f64::NEG_INFINITY,
            };
            let (s0, s1) = (ego_path::START_S, goal_s());
            let n = 2000;
            for k in 0..=n {
                let s = s0 + (s1 - s0) * k as f64 / n as f64;
                let p = ego_path::pose(s, 0.0);
                let corners = geometry::car_corners(p.pos, p.cos, p.sin);
                let (x, y) = geometry::bounds(&corners);
                if y.hi > y_lo && y.lo < y_hi {
                    c.s_enter = c.s_enter.min(s);
                    c.s_exit = c.s_exit.max(s);
                    c.x_lo = c.x_lo.min(x.lo);
                    c.x_hi = c.x_hi.max(x.hi);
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
        // The lanes still ahead of the ego's box.
        let ahead: Vec<&Crossing> = self.crossings.iter().filter(|c| e.s < c.s_enter).collect();
        let Some(first) = ahead.first() else {
            return action;
        };
        // After one step of `action`, could the ego still stop short of the lane?
        let v_des = if action == CREEP { 0.5 } else { 3.0 };
        let v1 = e.v_s + (2.0 * (v_des - e.v_s)).clamp(-3.0, 3.0) * DT;
        let s1 = e.s + v1 * DT;
        if s1 + stopping_distance(v1) < first.s_enter - 0.05 {
            return action;
        }
        // Committed: every lane ahead must be clear until the ego, going,
        // has left it. (Creeping through is slower than this: a creep that
        // commits is checked as if it went, then kept only if that is clear.)
        let speed = if action == GO || action == CREEP { 3.0 } else { v_des };
        for c in &ahead {
            let t_clear = time_to(e.s, e.v_s, speed, c.s_exit);
            if self.car_arrives_before(world, c, t_clear + self.margin_s) {
                return WAIT;
            }
        }
        action
    }

    /// Whether a car in `c`'s lane could reach the swept stretch within `t` s.
    fn car_arrives_before(&self, world: &World, c: &Crossing, t: f64) -> bool {
        let (y_lo, y_hi) = band(c.lane);
        let dir = c.lane.dir();
        for slot in 1..=crate::sim::MAX_SOCIAL {
            if !world.is_present(slot) {
                continue;
            }
            let p: DVec2 = world.position(slot);
            if p.y < y_lo || p.y >= y_hi {
                continue;
            }
            let v = world.velocity(slot);
            // The car's nose, and the near end of the stretch on its side.
            let nose = p.x * dir + CAR_LENGTH * 0.5;
            let tail = p.x * dir - CAR_LENGTH * 0.5;
            let (near, far) = if dir > 0.0 {
                (c.x_lo, c.x_hi)
            } else {
                (-c.x_hi, -c.x_lo)
            };
            if tail > far {
                continue; // already past
            }
            let gap = (near - nose).max(0.0);
            let speed = self.top_speed.max((v.x * dir).max(0.0));
            if gap / speed < t {
                return true;
            }
        }
        false
    }
}

/// Distance (m) the ego needs to stop from `v` under `wait` (P-control, −3 m/s² at most).
fn stopping_distance(mut v: f64) -> f64 {
    let mut d = 0.0;
    for _ in 0..200 {
        if v <= 1e-3 {
            break;
        }
        v += (2.0 * (0.0 - v)).clamp(-3.0, 3.0) * DT;
        d += v.max(0.0) * DT;
    }
    d
}

/// Time (s) for the ego at `s`, speed `v`, driving toward `v_des`, to reach `s_target`.
fn time_to(mut s: f64, mut v: f64, v_des: f64, s_target: f64) -> f64 {
    let mut t = 0.0;
    while s < s_target && t < 60.0 {
        v += (2.0 * (v_des - v)).clamp(-3.0, 3.0) * DT;
        s += v.max(0.0) * DT;
        t += DT;
    }
    t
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
        let name = format!("{}+shield", inner.name());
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

    fn probs(&self, env: usize, slot: usize) -> Option<[f32; 3]> {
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
    use crate::sim::traits::Trait;
    use crate::sim::{Driver, ScenarioConfig};

    #[test]
    fn the_crossings_lie_on_the_path_in_order() {
        let s = Shield::default();
        let [lo, up] = s.crossings;
        assert!(lo.s_enter < lo.s_exit && lo.s_exit <= goal_s());
        assert!(up.s_enter > lo.s_enter && up.s_exit == goal_s());
        assert!(lo.x_lo < 0.0 && lo.x_hi > 0.0, "{lo:?}");
        assert!(up.x_hi > 8.0, "{up:?}");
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
