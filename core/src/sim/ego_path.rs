//! The ego's reference path (`scenario.md` §1.7): straight north on x = 0,
//! a quarter circle of radius 6 about (6, 0), then straight east on y = 6;
//! and the map from path coordinates (arclength s, lateral offset t) to the
//! plane.

use glam::DVec2;
use std::f64::consts::FRAC_PI_2;

/// Radius of the turn (m).
pub const TURN_RADIUS: f64 = 6.0;
/// Arclength where the turn ends: a quarter circle of radius 6, 3π.
pub const TURN_END_S: f64 = TURN_RADIUS * FRAC_PI_2;
/// The ego starts here on the path (at (0, −5)).
pub const START_S: f64 = -5.0;
/// Centre of the goal region entry: the ego succeeds once x > 8 and 5 < y < 7.
pub const GOAL_X: f64 = 8.0;
/// Lower y bound of the goal region.
pub const GOAL_Y_MIN: f64 = 5.0;
/// Upper y bound of the goal region.
pub const GOAL_Y_MAX: f64 = 7.0;

/// A point of the path frame mapped to the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPose {
    /// Position of the point.
    pub pos: DVec2,
    /// Heading of the path's tangent there.
    pub theta: f64,
    /// `cos(theta)`.
    pub cos: f64,
    /// `sin(theta)`.
    pub sin: f64,
}

/// Maps path coordinates (s, t) to the plane. The normal direction of t is
/// the tangent turned by +90°, so t > 0 is the outside of the turn.
pub fn pose(s: f64, t: f64) -> PathPose {
    if s < 0.0 {
        PathPose {
            pos: DVec2::new(-t, s),
            theta: FRAC_PI_2,
            cos: 0.0,
            sin: 1.0,
        }
    } else if s <= TURN_END_S {
        let theta = FRAC_PI_2 - s / TURN_RADIUS;
        let (sin, cos) = (libm::sin(theta), libm::cos(theta));
        let r = TURN_RADIUS + t;
        PathPose {
            pos: DVec2::new(TURN_RADIUS - r * sin, r * cos),
            theta,
            cos,
            sin,
        }
    } else {
        PathPose {
            pos: DVec2::new(TURN_RADIUS + s - TURN_END_S, TURN_RADIUS + t),
            theta: 0.0,
            cos: 1.0,
            sin: 0.0,
        }
    }
}

/// Whether a position is inside the ego's goal region.
pub fn in_goal(p: DVec2) -> bool {
    p.x > GOAL_X && p.y > GOAL_Y_MIN && p.y < GOAL_Y_MAX
}

/// Arclength at which the ego, on the path (t = 0), first enters the goal.
pub fn goal_s() -> f64 {
    TURN_END_S + (GOAL_X - TURN_RADIUS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn path_is_continuous_at_the_joints() {
        let eps = 1e-9;
        for s in [0.0, TURN_END_S] {
            let a = pose(s - eps, 0.0).pos;
            let b = pose(s + eps, 0.0).pos;
            assert!((a - b).length() < 1e-6, "jump at s = {s}: {a} vs {b}");
        }
        assert!((pose(START_S, 0.0).pos - DVec2::new(0.0, -5.0)).length() < 1e-12);
        assert!((pose(TURN_END_S, 0.0).pos - DVec2::new(6.0, 6.0)).length() < 1e-9);
    }

    #[test]
    fn arclength_matches_distance_travelled() {
        // Sum of chord lengths over a fine grid equals the arclength.
        let n = 100_000;
        let (s0, s1) = (START_S, 15.0);
        let mut len = 0.0;
        let mut prev = pose(s0, 0.0).pos;
        for i in 1..=n {
            let p = pose(s0 + (s1 - s0) * i as f64 / n as f64, 0.0).pos;
            len += (p - prev).length();
            prev = p;
        }
        assert!((len - (s1 - s0)).abs() < 1e-6, "{len}");
    }

    #[test]
    fn lateral_offset_is_outward() {
        // On the first straight, t > 0 moves west (x = −t).
        assert_eq!(pose(-3.0, 0.5).pos.x, -0.5);
        // On the last straight, t > 0 moves north.
        assert_eq!(pose(12.0, 0.5).pos.y, 6.5);
        assert!(in_goal(pose(goal_s() + 1e-6, 0.0).pos));
        assert!(!in_goal(pose(goal_s() - 1e-6, 0.0).pos));
    }
}
