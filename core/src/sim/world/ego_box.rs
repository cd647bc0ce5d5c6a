//! The ego's box in the world frame and its bounding intervals, kept with
//! the ego's state so the brake, the yield rule and the collision test
//! share one computation of its corners per step.

use crate::sim::geometry::{self, Interval};
use glam::DVec2;

/// The ego's box and its projections, kept in step with the ego's state.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug)]
pub(crate) struct EgoBox {
    /// Its corners in the world frame.
    pub(super) corners: [DVec2; 4],
    /// Its extent along x.
    pub(super) x: Interval,
    /// Its extent along y.
    pub(super) y: Interval,
}

impl EgoBox {
    /// The box of the ego centred at `center`, turned to `heading` (rad).
    #[inline]
    pub(super) fn new(center: DVec2, heading: f64) -> Self {
        let corners = geometry::car_corners(center, libm::cos(heading), libm::sin(heading));
        let (x, y) = geometry::bounds(&corners);
        Self { corners, x, y }
    }

    /// A lower bound of the distance from this box to the axis-aligned car
    /// box at `c`: the distance between their bounding boxes (the ego's
    /// box lies inside its own), 0 if those overlap. (Adding the gaps on
    /// the ego's own axes skipped few more exact distances than it cost.)
    #[inline]
    pub(super) fn distance_lower_bound(&self, c: DVec2) -> f64 {
        let gx = self.x.gap(Interval::around(c.x, geometry::CAR_LENGTH * 0.5)).max(0.0);
        let gy = self.y.gap(Interval::around(c.y, geometry::CAR_WIDTH * 0.5)).max(0.0);
        (gx * gx + gy * gy).sqrt()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests fail loudly by design
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn the_brake_filter_never_exceeds_the_box_distance() {
        let mut rng = Rng::new(5);
        let mut met = 0;
        for _ in 0..20_000 {
            // Square to the road in a quarter of the placements.
            let heading = if rng.bernoulli(0.25) {
                std::f64::consts::FRAC_PI_2 * rng.below(4) as f64
            } else {
                rng.uniform_range(-3.2, 3.2)
            };
            let ego = EgoBox::new(
                DVec2::new(rng.uniform_range(-3.0, 3.0), rng.uniform_range(-3.0, 3.0)),
                heading,
            );
            let c = DVec2::new(rng.uniform_range(-12.0, 12.0), rng.uniform_range(-12.0, 12.0));
            let (_, _, d) = geometry::closest_points(&ego.corners, &geometry::aabb_corners(c));
            let lb = ego.distance_lower_bound(c);
            assert!(lb <= d + 1e-12, "bound {lb} above the distance {d}");
            met += usize::from(d > 0.0 && (d - lb).abs() < 1e-9);
        }
        // Placements with the ego square to the road are bounded exactly.
        assert!(met > 0, "never exact");
        let ego = EgoBox::new(DVec2::ZERO, 0.0);
        assert!((ego.distance_lower_bound(DVec2::new(0.0, 2.5)) - 0.5).abs() < 1e-12);
    }
}
