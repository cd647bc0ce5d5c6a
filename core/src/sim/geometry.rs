//! Road geometry and rectangle tests: the drivable area, the lanes, vehicle
//! boxes, the separating-axis collision test, closest points between two
//! boxes (for the ego's emergency brake) and projection gaps (for IDM).
//!
//! Units are metres; x points east, y north (`scenario.md` §1).

use glam::DVec2;

/// Vehicle length (m).
pub const CAR_LENGTH: f64 = 5.0;
/// Vehicle width (m).
pub const CAR_WIDTH: f64 = 2.0;
/// Half the diagonal of a vehicle box: the radius of its bounding circle.
pub const CAR_RADIUS: f64 = 2.692_582_403_567_252; // sqrt(2.5² + 1²)
/// Speed limit applied whenever a velocity is set (m/s).
pub const MAX_SPEED: f64 = 40.0;

/// y of the lane divider; a car is in the lower lane iff y < this.
pub const LANE_DIVIDER_Y: f64 = 4.0;
/// Centre line of the lower (westbound, −x) lane.
pub const LOWER_LANE_Y: f64 = 2.0;
/// Centre line of the upper (eastbound, +x) lane.
pub const UPPER_LANE_Y: f64 = 6.0;
/// Left end of the active traffic window.
pub const WINDOW_LEFT: f64 = -20.0;
/// Right end of the active traffic window.
pub const WINDOW_RIGHT: f64 = 20.0;

/// The main road rectangle: x ∈ [−100, 100], y ∈ [0, 8].
pub const MAIN_ROAD: (DVec2, DVec2) = (DVec2::new(-100.0, 0.0), DVec2::new(100.0, 8.0));
/// The side-road stub: x ∈ [−2, 2], y ∈ [−10, 0].
pub const SIDE_ROAD: (DVec2, DVec2) = (DVec2::new(-2.0, -10.0), DVec2::new(2.0, 0.0));

/// The two lanes of the main road.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Lane {
    /// y = 2, traffic moves towards −x; cars enter at x = +20.
    Lower,
    /// y = 6, traffic moves towards +x; cars enter at x = −20.
    Upper,
}

impl Lane {
    /// Both lanes, in spawn order.
    pub const ALL: [Lane; 2] = [Lane::Lower, Lane::Upper];

    /// Direction of travel along x (−1 or +1).
    pub fn dir(self) -> f64 {
        match self {
            Lane::Lower => -1.0,
            Lane::Upper => 1.0,
        }
    }

    /// Centre line y.
    pub fn center_y(self) -> f64 {
        match self {
            Lane::Lower => LOWER_LANE_Y,
            Lane::Upper => UPPER_LANE_Y,
        }
    }

    /// Where cars of this lane enter the window.
    pub fn entry_x(self) -> f64 {
        match self {
            Lane::Lower => WINDOW_RIGHT,
            Lane::Upper => WINDOW_LEFT,
        }
    }

    /// The lane a position belongs to.
    pub fn of_y(y: f64) -> Lane {
        if y < LANE_DIVIDER_Y { Lane::Lower } else { Lane::Upper }
    }

    /// Index 0 (lower) or 1 (upper).
    pub fn index(self) -> usize {
        match self {
            Lane::Lower => 0,
            Lane::Upper => 1,
        }
    }
}

/// Whether a point is on the drivable area: strictly inside the main road or
/// the side stub, or on the open seam where the two meet (the union of the
/// two rectangles is what the original tests against; the seam is interior).
pub fn on_road(p: DVec2) -> bool {
    let inside = |(lo, hi): (DVec2, DVec2)| p.x > lo.x && p.x < hi.x && p.y > lo.y && p.y < hi.y;
    inside(MAIN_ROAD) || inside(SIDE_ROAD) || (p.y == 0.0 && p.x > SIDE_ROAD.0.x && p.x < SIDE_ROAD.1.x)
}

/// The four corners of a box of the standard car size at `center`, facing
/// `(cos, sin)` of its heading (counter-clockwise order).
#[inline]
pub fn car_corners(center: DVec2, cos: f64, sin: f64) -> [DVec2; 4] {
    let f = DVec2::new(cos, sin) * (CAR_LENGTH * 0.5);
    let l = DVec2::new(-sin, cos) * (CAR_WIDTH * 0.5);
    [center + f + l, center - f + l, center - f - l, center + f - l]
}

/// Corners of an axis-aligned car box (social cars never rotate).
#[inline]
pub fn aabb_corners(center: DVec2) -> [DVec2; 4] {
    car_corners(center, 1.0, 0.0)
}

#[inline]
fn project(c: &[DVec2; 4], axis: DVec2) -> (f64, f64) {
    let mut lo = c[0].dot(axis);
    let mut hi = lo;
    for p in &c[1..] {
        let d = p.dot(axis);
        lo = lo.min(d);
        hi = hi.max(d);
    }
    (lo, hi)
}

/// Whether two convex quadrilaterals intersect or touch (separating-axis
/// test over the edge normals of both).
pub fn boxes_intersect(a: &[DVec2; 4], b: &[DVec2; 4]) -> bool {
    for poly in [a, b] {
        for i in 0..2 {
            let e = poly[i + 1] - poly[i];
            let axis = DVec2::new(-e.y, e.x);
            let (alo, ahi) = project(a, axis);
            let (blo, bhi) = project(b, axis);
            if ahi < blo || bhi < alo {
                return false;
            }
        }
    }
    true
}

#[inline]
fn closest_on_segment(p: DVec2, a: DVec2, b: DVec2) -> DVec2 {
    let ab = b - a;
    let len2 = ab.length_squared();
    if len2 == 0.0 {
        return a;
    }
    let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
    a + ab * t
}

/// Closest points of two boxes: `(on a, on b, distance)`. The distance is 0
/// when they intersect (the points are then meaningless). For disjoint convex
/// polygons the minimum is attained between a vertex of one and an edge of
/// the other, so checking those 32 pairs is exact.
pub fn closest_points(a: &[DVec2; 4], b: &[DVec2; 4]) -> (DVec2, DVec2, f64) {
    if boxes_intersect(a, b) {
        return (a[0], a[0], 0.0);
    }
    let mut best = (a[0], b[0], f64::INFINITY);
    for i in 0..4 {
        let (b0, b1) = (b[i], b[(i + 1) % 4]);
        let (a0, a1) = (a[i], a[(i + 1) % 4]);
        for j in 0..4 {
            let q = closest_on_segment(a[j], b0, b1);
            let d2 = (a[j] - q).length_squared();
            if d2 < best.2 {
                best = (a[j], q, d2);
            }
            let q = closest_on_segment(b[j], a0, a1);
            let d2 = (b[j] - q).length_squared();
            if d2 < best.2 {
                best = (q, b[j], d2);
            }
        }
    }
    (best.0, best.1, best.2.sqrt())
}

/// An axis-aligned interval `[lo, hi]` (a box's projection on x or y).
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// The interval of half-width `half` around `c`.
    #[inline]
    pub fn around(c: f64, half: f64) -> Self {
        Self {
            lo: c - half,
            hi: c + half,
        }
    }

    /// End-to-end gap to another interval; minus the overlap length when they
    /// overlap (`scenario.md` §3.5, §13.9).
    #[inline]
    pub fn gap(self, other: Interval) -> f64 {
        (self.lo - other.hi).max(other.lo - self.hi)
    }
}

/// The x and y projections of a set of corners.
pub fn bounds(c: &[DVec2; 4]) -> (Interval, Interval) {
    let (xlo, xhi) = project(c, DVec2::X);
    let (ylo, yhi) = project(c, DVec2::Y);
    (Interval { lo: xlo, hi: xhi }, Interval { lo: ylo, hi: yhi })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn road_membership() {
        assert!(on_road(DVec2::new(0.0, -5.0)));
        assert!(
            on_road(DVec2::new(0.0, 0.0)),
            "the seam between stub and road is drivable"
        );
        assert!(on_road(DVec2::new(50.0, 4.0)));
        assert!(!on_road(DVec2::new(3.0, -1.0)));
        assert!(!on_road(DVec2::new(0.0, 8.0)));
        assert!(!on_road(DVec2::new(2.0, -5.0)), "the stub's edge is off-road");
    }

    #[test]
    fn boxes_touching_or_overlapping_intersect() {
        let a = aabb_corners(DVec2::ZERO);
        assert!(
            boxes_intersect(&a, &aabb_corners(DVec2::new(5.0, 0.0))),
            "touching ends"
        );
        assert!(boxes_intersect(&a, &aabb_corners(DVec2::new(4.0, 1.5))));
        assert!(!boxes_intersect(&a, &aabb_corners(DVec2::new(5.01, 0.0))));
        assert!(!boxes_intersect(&a, &aabb_corners(DVec2::new(0.0, 2.01))));
        // A rotated box whose corner pokes into the other.
        let (s, c) = (std::f64::consts::FRAC_PI_4.sin(), std::f64::consts::FRAC_PI_4.cos());
        let r = car_corners(DVec2::new(4.0, 2.5), c, s);
        assert!(boxes_intersect(&a, &r));
        let r = car_corners(DVec2::new(6.0, 4.5), c, s);
        assert!(!boxes_intersect(&a, &r));
    }

    #[test]
    fn closest_points_of_parallel_boxes() {
        let a = aabb_corners(DVec2::ZERO);
        let b = aabb_corners(DVec2::new(8.0, 0.0));
        let (p, q, d) = closest_points(&a, &b);
        assert!((d - 3.0).abs() < 1e-12);
        assert!((p.x - 2.5).abs() < 1e-12 && (q.x - 5.5).abs() < 1e-12);
        let b = aabb_corners(DVec2::new(0.0, 3.0));
        assert!((closest_points(&a, &b).2 - 1.0).abs() < 1e-12);
        assert_eq!(closest_points(&a, &a).2, 0.0);
    }

    #[test]
    fn interval_gap_is_signed() {
        let a = Interval::around(0.0, 1.0);
        assert_eq!(a.gap(Interval::around(5.0, 1.0)), 3.0);
        assert_eq!(a.gap(Interval::around(-5.0, 1.0)), 3.0);
        assert_eq!(a.gap(Interval::around(1.0, 1.0)), -1.0);
    }
}
