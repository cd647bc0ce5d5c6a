//! The cross-evaluation's learned social sets that the viewer can drive
//! (`social_set` in `policies/src/social/mod.rs`, paper §V-C): the
//! checkpoints that drive every social car and the β distribution new cars
//! draw from. The A2C sets are a network per integer β, each car driven by
//! the one nearest to its β (so dragging an A2C car's β past a half-integer
//! hands it to the next network). The viewer's learned drivers act greedily
//! where the cross-evaluation samples, so its counters are not the report's
//! figures.

use crate::drivers::{ExternalChoice, SocialChoice};
use tjunction_core::sim::BetaDist;

/// One learned social set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SocialSet {
    /// The set's name in the cross-evaluation (`meta`).
    pub name: &'static str,
    /// The checkpoints driving the social cars: one drives every car; with
    /// several, each car is driven by the one nearest to its β.
    pub checkpoints: &'static [&'static str],
    /// The range of the β distribution of new cars.
    pub beta: (f64, f64),
    /// Whether new cars draw β from the integers of the range (the A2C
    /// sets) rather than uniformly from it.
    pub integer_beta: bool,
    /// What it is, for the UI.
    pub about: &'static str,
}

impl SocialSet {
    /// The social drivers: the checkpoint (or the per-β set) for every car.
    pub fn social(&self) -> SocialChoice {
        let external = match self.checkpoints {
            [one] => ExternalChoice::Checkpoint((*one).into()),
            set => ExternalChoice::PerBeta(set.iter().map(|n| (*n).into()).collect()),
        };
        SocialChoice {
            external: Some(external),
            share: 1.0,
        }
    }

    /// The β distribution of new cars.
    pub fn beta_dist(&self) -> BetaDist {
        let (lo, hi) = self.beta;
        if self.integer_beta {
            BetaDist::Set((lo.ceil() as i32..=hi.floor() as i32).map(f64::from).collect())
        } else {
            BetaDist::Uniform { lo, hi }
        }
    }
}

/// The sets offered, the first screen's first.
pub const SOCIAL_SETS: [SocialSet; 5] = [
    SocialSet {
        name: "meta",
        checkpoints: &["social_meta"],
        beta: (-1.0, 3.0),
        integer_beta: false,
        about: "the guided meta-policy, β ~ U[−1, 3] (its training range)",
    },
    SocialSet {
        name: "meta_wo_guides",
        checkpoints: &["social_meta_wo_guides"],
        beta: (-1.0, 3.0),
        integer_beta: false,
        about: "the meta-policy trained without guides, β ~ U[−1, 3]",
    },
    SocialSet {
        name: "a2c_u-1_3",
        checkpoints: &[
            "social_a2c_b-1",
            "social_a2c_b0",
            "social_a2c_b1",
            "social_a2c_b2",
            "social_a2c_b3",
        ],
        beta: (-1.0, 3.0),
        integer_beta: true,
        about: "an A2C driver per integer β, β from {−1, …, 3}; a car follows the network nearest its β",
    },
    SocialSet {
        name: "meta_u-3_3",
        checkpoints: &["social_meta"],
        beta: (-3.0, 3.0),
        integer_beta: false,
        about: "the guided meta-policy out of its range, β ~ U[−3, 3]",
    },
    SocialSet {
        name: "a2c_u-3_3",
        checkpoints: &[
            "social_a2c_b-3",
            "social_a2c_b-2",
            "social_a2c_b-1",
            "social_a2c_b0",
            "social_a2c_b1",
            "social_a2c_b2",
            "social_a2c_b3",
        ],
        beta: (-3.0, 3.0),
        integer_beta: true,
        about: "an A2C driver per integer β, β from {−3, …, 3}; a car follows the network nearest its β",
    },
];

/// The set named `name`.
pub fn find(name: &str) -> Option<&'static SocialSet> {
    SOCIAL_SETS.iter().find(|s| s.name == name)
}

/// The set that these social drivers and β distribution are, if any.
pub fn current(social: &SocialChoice, beta: &BetaDist) -> Option<&'static SocialSet> {
    SOCIAL_SETS
        .iter()
        .find(|s| s.social() == *social && s.beta_dist() == *beta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_are_found_by_name_and_by_their_drivers() {
        let meta = find("meta").unwrap();
        assert_eq!(current(&meta.social(), &meta.beta_dist()), Some(meta));
        let wide = find("meta_u-3_3").unwrap();
        assert_eq!(current(&wide.social(), &wide.beta_dist()), Some(wide));
        assert_eq!(current(&SocialChoice::idm(), &meta.beta_dist()), None);
        let a2c = find("a2c_u-3_3").unwrap();
        assert_eq!(current(&a2c.social(), &a2c.beta_dist()), Some(a2c));
        assert_eq!(a2c.beta_dist(), BetaDist::Set((-3..=3).map(f64::from).collect()));
        assert!(find("a2c").is_none());
    }

    #[test]
    fn the_sets_are_the_cross_evaluations_in_its_order() {
        // policies' SOCIAL_SETS; the app cannot depend on policies.
        let names: Vec<_> = SOCIAL_SETS.iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            ["meta", "meta_wo_guides", "a2c_u-1_3", "meta_u-3_3", "a2c_u-3_3"]
        );
        for set in SOCIAL_SETS.iter().filter(|s| s.integer_beta) {
            let BetaDist::Set(betas) = set.beta_dist() else {
                panic!("{}: not a set", set.name)
            };
            let wanted: Vec<String> = betas.iter().map(|b| format!("social_a2c_b{b}")).collect();
            assert_eq!(set.checkpoints, wanted.as_slice(), "{}: one network per β", set.name);
        }
    }
}
