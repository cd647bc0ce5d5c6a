//! The two IDM driver traits and their yield logic (`scenario.md` §5.4,
//! §6.2, §13.4–13.5): conservative drivers brake for an ego that is entering
//! their lane ahead of them, aggressive drivers ignore it; both adapt their
//! target speed and minimum gap to the car in front.

use super::idm::Front;
use crate::rng::Rng;

/// The IDM trait of a social car.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Trait {
    /// Yields to the ego (\[L\] `yld = True`).
    Conservative,
    /// Ignores the ego.
    Aggressive,
}

/// Desired free-road speed every car starts with (v_des0).
pub const V_DES0: f64 = 3.0;

impl Trait {
    /// Draws a trait with P(conservative) = `p_con`.
    pub fn draw(rng: &mut Rng, p_con: f64) -> Trait {
        if rng.bernoulli(p_con) {
            Trait::Conservative
        } else {
            Trait::Aggressive
        }
    }

    /// The end-to-end spawn gap range of this trait (`scenario.md` §6.2).
    pub fn gap_range(self) -> (f64, f64) {
        match self {
            Trait::Conservative => (4.0, 6.0),
            Trait::Aggressive => (3.0, 5.0),
        }
    }

    /// Whether this driver yields to the ego.
    pub fn yields(self) -> bool {
        self == Trait::Conservative
    }

    /// The target speed given the social car in front (if any).
    #[inline]
    pub fn target_speed(self, social_front: Option<Front>) -> f64 {
        match (self, social_front) {
            (Trait::Conservative, Some(f)) => 1.2 * f.speed,
            (Trait::Conservative, None) => 0.8 * V_DES0,
            (Trait::Aggressive, Some(f)) => 1.5 * f.speed,
            (Trait::Aggressive, None) => V_DES0,
        }
    }

    /// A fresh minimum gap s0 drawn from the fraction range of this trait,
    /// scaled by the gap the car first saw (resampled every step).
    #[inline]
    pub fn sample_s0(self, s_des0: f64, rng: &mut Rng) -> f64 {
        let (lo, hi) = match self {
            Trait::Conservative => (0.5, 0.7),
            Trait::Aggressive => (0.3, 0.5),
        };
        s_des0 * rng.uniform_range(lo, hi)
    }
}

/// How the ego stands relative to a social car, for the yield decision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EgoRelation {
    /// (x_ego − x_self) · dir: positive when the ego is ahead.
    pub ahead: f64,
    /// End-to-end y gap between the two boxes (negative when overlapping).
    pub lateral_gap: f64,
    /// The ego's y velocity towards this car's lane (positive when approaching).
    pub approach_speed: f64,
}

impl EgoRelation {
    /// "Normal driving": the ego is behind, far to the side, or to the side
    /// and not moving towards the lane fast; then nobody yields.
    #[inline]
    pub fn is_normal(&self) -> bool {
        self.ahead < 0.0 || self.lateral_gap > 1.0 || (self.approach_speed <= 0.5 && self.lateral_gap > 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_speeds_follow_the_trait() {
        let f = Some(Front { gap: 5.0, speed: 2.0 });
        assert!((Trait::Conservative.target_speed(f) - 2.4).abs() < 1e-12);
        assert_eq!(Trait::Aggressive.target_speed(f), 3.0);
        assert!((Trait::Conservative.target_speed(None) - 2.4).abs() < 1e-12);
        assert_eq!(Trait::Aggressive.target_speed(None), 3.0);
    }

    #[test]
    fn s0_fractions_stay_in_range() {
        let mut rng = Rng::new(0);
        for _ in 0..1000 {
            let c = Trait::Conservative.sample_s0(10.0, &mut rng);
            let a = Trait::Aggressive.sample_s0(10.0, &mut rng);
            assert!((5.0..7.0).contains(&c) && (3.0..5.0).contains(&a));
        }
    }

    #[test]
    fn yield_relevance() {
        let rel = |ahead, lateral_gap, approach_speed| EgoRelation {
            ahead,
            lateral_gap,
            approach_speed,
        };
        assert!(rel(-1.0, -1.0, 3.0).is_normal(), "ego behind");
        assert!(rel(5.0, 3.5, 3.0).is_normal(), "ego waiting far to the side");
        assert!(rel(5.0, 0.5, 0.2).is_normal(), "ego beside and slow");
        assert!(!rel(5.0, 0.5, 1.0).is_normal(), "ego entering the lane ahead");
        assert!(!rel(5.0, -0.5, 0.0).is_normal(), "ego in the lane ahead");
    }
}
