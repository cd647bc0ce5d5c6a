//! The Intelligent Driver Model for longitudinal car following
//! (`scenario.md` §5.1, §5.3, §13.1).

/// IDM constants (shared by every social car).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdmParams {
    /// Maximum acceleration a_max (m/s²).
    pub a_max: f64,
    /// Comfortable deceleration b (m/s²).
    pub b: f64,
    /// Hardest deceleration (m/s², positive).
    pub d_max: f64,
    /// Desired time headway T (s).
    pub headway: f64,
    /// Free-road speed gain when there is no car in front.
    pub k_spd: f64,
}

/// The values the original environment constructs its drivers with.
pub const IDM: IdmParams = IdmParams {
    a_max: 3.0,
    b: 2.0,
    d_max: 9.0,
    headway: 1.5,
    k_spd: 1.0,
};

/// Centre-to-centre distance below which a car is not "in front" (s_min).
pub const FRONT_MIN_DIST: f64 = 3.0;
/// Lateral end-to-end gap below which a car counts as in the same lane.
pub const FRONT_MIN_OVERLAP: f64 = 1.0;
/// The IDM's minimum gap s0 a driver is constructed with.
pub const DEFAULT_S0: f64 = 3.0;

/// The car in front as the IDM sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Front {
    /// End-to-end gap to it along the lane (m).
    pub gap: f64,
    /// Its speed along our direction of travel (m/s).
    pub speed: f64,
}

/// Raw IDM acceleration along the direction of travel, clipped to
/// [−d_max, a_max], before noise and the no-reversing rule.
///
/// With `v_des <= 0` the free-road ratio (v/v_des)^4 is taken as 1, so a car
/// whose target speed is zero only brakes (`scenario.md` §13.1).
#[inline]
pub fn accel(p: &IdmParams, v: f64, v_des: f64, s0: f64, front: Option<Front>) -> f64 {
    let a = match front {
        None => p.k_spd * (v_des - v),
        Some(f) => {
            let ratio = if v_des > 0.0 {
                let r = v / v_des;
                let r2 = r * r;
                r2 * r2
            } else {
                1.0
            };
            let s_star = s0 + v * p.headway - v * (f.speed - v) / (2.0 * (p.a_max * p.b).sqrt());
            let q = s_star / f.gap.max(0.1);
            p.a_max * (1.0 - ratio - q * q)
        }
    };
    a.clamp(-p.d_max, p.a_max)
}

/// The no-reversing rule: never let the speed cross zero within a step.
#[inline]
pub fn no_reverse(v: f64, a: f64, dt: f64) -> f64 {
    if v + a * dt < 0.0 { -v / dt } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_road_tracks_desired_speed() {
        assert_eq!(accel(&IDM, 1.0, 3.0, 3.0, None), 2.0);
        assert_eq!(accel(&IDM, 3.0, 3.0, 3.0, None), 0.0);
        assert_eq!(accel(&IDM, 0.0, 20.0, 3.0, None), 3.0, "clipped to a_max");
    }

    #[test]
    fn closing_in_brakes_harder_than_following() {
        let follow = accel(&IDM, 3.0, 3.0, 3.0, Some(Front { gap: 10.0, speed: 3.0 }));
        let closing = accel(&IDM, 3.0, 3.0, 3.0, Some(Front { gap: 10.0, speed: 0.0 }));
        let touching = accel(&IDM, 3.0, 3.0, 3.0, Some(Front { gap: 0.0, speed: 0.0 }));
        assert!(closing < follow && follow < 0.0);
        assert_eq!(touching, -9.0);
    }

    #[test]
    fn zero_target_speed_only_brakes() {
        let a = accel(&IDM, 0.0, 0.0, 3.0, Some(Front { gap: 20.0, speed: 0.0 }));
        let expected = -3.0 * (3.0_f64 / 20.0).powi(2);
        assert!((a - expected).abs() < 1e-15);
        assert_eq!(no_reverse(0.0, a, 0.1), 0.0);
        assert_eq!(no_reverse(0.2, -9.0, 0.1), -2.0);
    }
}
