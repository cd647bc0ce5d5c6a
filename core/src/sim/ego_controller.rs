//! The ego's low-level path controller and its built-in emergency brake
//! (`scenario.md` §3.3): the policy picks a desired path speed, this turns
//! it into accelerations along and across the path.

use super::geometry::closest_points;
use glam::DVec2;

/// Accelerations along (`a_s`) and across (`a_t`) the path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathAccel {
    /// Along the path.
    pub a_s: f64,
    /// Across the path.
    pub a_t: f64,
}

/// The tracking controller's speed P-control: the acceleration along the
/// path from `v_s` toward `v_des` (also what the shield assumes the ego does).
#[inline]
pub fn speed_accel(v_des: f64, v_s: f64) -> f64 {
    (2.0 * (v_des - v_s)).clamp(-3.0, 3.0)
}

/// The tracking controller: speed P-control to `v_des`, lateral PD to t = 0.
#[inline]
pub fn track(v_des: f64, v_s: f64, t: f64, v_t: f64) -> PathAccel {
    PathAccel {
        a_s: speed_accel(v_des, v_s),
        a_t: (2.0 * (0.0 - t) - 2.0 * v_t).clamp(-3.0, 3.0),
    }
}

/// The emergency brake: strong deceleration of both path velocities.
#[inline]
pub fn brake(v_s: f64, v_t: f64) -> PathAccel {
    PathAccel {
        a_s: (-5.0 * v_s).clamp(-6.0, 6.0),
        a_t: (-5.0 * v_t).clamp(-6.0, 6.0),
    }
}

/// Whether one other car makes the ego's state unsafe: the closest points of
/// the two boxes are within `concern` and either within `safe` or closing
/// faster than 1 m/s. Boxes that touch are unsafe (the original divides by
/// a zero distance there).
#[inline]
pub fn unsafe_with(
    ego: &[DVec2; 4],
    ego_vel: DVec2,
    other: &[DVec2; 4],
    other_vel: DVec2,
    concern: f64,
    safe: f64,
) -> bool {
    let (p1, p2, d) = closest_points(ego, other);
    if d <= 0.0 {
        return true;
    }
    if d >= concern {
        return false;
    }
    let u = (p1 - p2) / d;
    let closing = (ego_vel - other_vel).dot(u);
    d < safe || closing < -1.0
}

#[cfg(test)]
mod tests {
    use super::super::geometry::{aabb_corners, car_corners};
    use super::*;

    #[test]
    fn controller_saturates_and_settles() {
        assert_eq!(track(3.0, 0.0, 0.0, 0.0).a_s, 3.0);
        assert_eq!(track(0.0, 3.0, 0.0, 0.0).a_s, -3.0);
        assert_eq!(track(3.0, 3.0, 0.0, 0.0), PathAccel { a_s: 0.0, a_t: 0.0 });
        assert!(track(0.0, 0.0, 0.5, 0.0).a_t < 0.0);
        assert_eq!(brake(1.0, 0.0).a_s, -5.0);
        assert_eq!(brake(3.0, 0.0).a_s, -6.0);
    }

    #[test]
    fn approaching_car_is_unsafe_receding_is_not() {
        // Ego pointing north: its box spans y in [-3.5, 1.5]. A car whose
        // box starts `g` metres above it sits at y = 2.5 + g.
        let ego = car_corners(DVec2::new(0.0, -1.0), 0.0, 1.0);
        let at_gap = |g: f64| aabb_corners(DVec2::new(0.0, 2.5 + g));
        let still = DVec2::ZERO;
        let (_, _, d) = closest_points(&ego, &at_gap(0.9));
        assert!((d - 0.9).abs() < 1e-12);
        assert!(!unsafe_with(&ego, still, &at_gap(0.9), still, 1.0, 0.8));
        assert!(unsafe_with(&ego, DVec2::new(0.0, 2.0), &at_gap(0.9), still, 1.0, 0.8));
        assert!(!unsafe_with(&ego, DVec2::new(0.0, -2.0), &at_gap(0.9), still, 1.0, 0.8));
        assert!(unsafe_with(&ego, still, &at_gap(0.5), still, 1.0, 0.8));
        assert!(unsafe_with(&ego, still, &at_gap(0.0), still, 1.0, 0.8), "touching");
        assert!(!unsafe_with(&ego, DVec2::new(0.0, 5.0), &at_gap(1.5), still, 1.0, 0.8));
    }
}
