//! How the causal planner ([`super::planner`]) scores a copy of the world
//! still driving at its horizon: by its progress, except an ego standing
//! inside the lanes among learned cars, or (holding short) one that
//! entered them from outside without crossing.

use super::shield::Shield;
use crate::sim::geometry::Lane;
use crate::sim::{Driver, MAX_SOCIAL, World};

/// Progress (m) that earns the full bonus of a plan still driving.
const PROGRESS_FULL: f64 = 10.0;

/// Below this speed (m/s) an ego inside the lanes at the horizon is stuck there.
const STUCK_SPEED: f64 = 0.5;

/// How copies still driving are scored.
#[derive(Clone, Copy, Debug)]
pub(super) struct Scoring {
    /// Where the ego's box enters the lower lane's band (arclength).
    lane_s: f64,
    collision_cost: f64,
    /// Whether the planner holds short of the lanes (its `hold_short`).
    hold_short: bool,
}

impl Scoring {
    /// The scoring of a planner whose collisions score `-collision_cost`,
    /// holding short or not.
    pub(super) fn new(collision_cost: f64, hold_short: bool) -> Self {
        Self {
            lane_s: Shield::default().entry_s(Lane::Lower),
            collision_cost,
            hold_short,
        }
    }

    /// The score of `copy` still driving, planned from `from`.
    pub(super) fn still_driving(&self, copy: &World, from: &World) -> f64 {
        let e = copy.ego_path_state();
        let from_s = from.ego_path_state().s;
        // Among learned cars an ego standing inside the lanes waits to be
        // hit. Among IDM cars it may stand there: a conservative car it
        // entered in front of waits for it, and so does the lane behind
        // that car, while it waits for a gap in the upper lane; where the
        // car stopped within its brake's reach the copy ends as a deadlock.
        let inside = e.s >= self.lane_s;
        // Holding short: a plan from outside the lanes that leaves the ego
        // inside them at the horizon, moving or not, has entered without
        // crossing; among A2C cars that is how the ego ends up standing
        // where a car that does not stop comes (the trace of 2026-12-25).
        let entered = self.hold_short && from_s < self.lane_s;
        if inside && (e.v_s < STUCK_SPEED || entered) && learned_cars(copy) {
            return -self.collision_cost / 2.0;
        }
        0.2 + 0.5 * ((e.s - from_s) / PROGRESS_FULL).clamp(0.0, 1.0)
    }
}

/// Whether some car of `world` is driven by a learned driver (in a copy:
/// taken for one).
fn learned_cars(world: &World) -> bool {
    (1..=MAX_SOCIAL).any(|s| world.is_present(s) && world.driver(s) == Driver::External)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::agents::plan::{GO, WAIT};
    use crate::rng::derive_seed;
    use crate::sim::ScenarioConfig;

    /// A world of IDM traffic whose ego stands inside the lower lane's band,
    /// its box reaching the lane's cars' (y > 1 m).
    fn standing_inside(lane_s: f64) -> World {
        for k in 0..50 {
            let mut w = World::new(ScenarioConfig::default(), derive_seed(0x57AD, k)).unwrap();
            let mut outcome = None;
            while outcome.is_none() && w.ego_path_state().s < lane_s + 1.5 {
                outcome = w.step(GO, &[WAIT; MAX_SOCIAL]).unwrap().outcome;
            }
            while outcome.is_none() && w.ego_path_state().v_s >= STUCK_SPEED {
                outcome = w.step(WAIT, &[WAIT; MAX_SOCIAL]).unwrap().outcome;
            }
            let reaches = w.ego_corners().iter().any(|p| p.y > 1.0);
            if outcome.is_none() && reaches && (1..=MAX_SOCIAL).any(|s| w.is_present(s)) {
                return w;
            }
        }
        panic!("no episode left the ego standing inside the lanes");
    }

    #[test]
    fn standing_inside_the_lanes_costs_only_among_learned_cars() {
        let scoring = Scoring::new(10.0, true);
        let from = World::new(ScenarioConfig::default(), 1).unwrap();
        let mut w = standing_inside(scoring.lane_s);
        // Among IDM cars a wait like any other, with its progress.
        let idm = scoring.still_driving(&w, &from);
        assert!(idm > 0.2, "{idm}");
        // One learned car on the road, and the ego waits to be hit.
        let slot = (1..=MAX_SOCIAL).find(|&s| w.is_present(s)).unwrap();
        w.set_external(slot, Some(0.0)).unwrap();
        assert_eq!(scoring.still_driving(&w, &from), -scoring.collision_cost / 2.0);
    }

    /// A world of IDM traffic whose ego drives at `go` inside the lower
    /// lane's band (past `lane_s` by a metre, still moving), with a car on the road.
    fn moving_inside(lane_s: f64) -> World {
        for k in 0..50 {
            let mut w = World::new(ScenarioConfig::default(), derive_seed(0x40F1, k)).unwrap();
            let mut outcome = None;
            while outcome.is_none() && w.ego_path_state().s < lane_s + 1.0 {
                outcome = w.step(GO, &[WAIT; MAX_SOCIAL]).unwrap().outcome;
            }
            if outcome.is_none() && w.ego_path_state().v_s >= STUCK_SPEED && (1..=MAX_SOCIAL).any(|s| w.is_present(s)) {
                return w;
            }
        }
        panic!("no episode left the ego moving inside the lanes");
    }

    #[test]
    fn holding_short_scores_entering_without_crossing_as_standing_there() {
        let planner = |hold_short| Scoring::new(10.0, hold_short);
        let (plain, hold) = (planner(false), planner(true));
        let mut w = moving_inside(hold.lane_s);
        let slot = (1..=MAX_SOCIAL).find(|&s| w.is_present(s)).unwrap();
        w.set_external(slot, Some(0.0)).unwrap();
        // Planned from the start, short of the lanes.
        let outside = World::new(ScenarioConfig::default(), 1).unwrap();
        assert!(outside.ego_path_state().s < hold.lane_s);
        assert!(plain.still_driving(&w, &outside) > 0.2);
        assert_eq!(hold.still_driving(&w, &outside), -hold.collision_cost / 2.0);
        // Planned from inside the lanes, or among IDM cars, it is moving like any other copy.
        assert!(hold.still_driving(&w, &w) > 0.0);
        w.set_external(slot, None).unwrap();
        assert!(hold.still_driving(&w, &outside) > 0.2);
    }
}
