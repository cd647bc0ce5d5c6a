//! The cross-evaluation's learned social sets that the viewer can drive
//! (`social_set` in `policies/src/drivers.rs`, paper §V-C): the
//! checkpoints that drive every social car and the β distribution new cars
//! draw from. The A2C sets are a network per integer β, each car driven by
//! the one nearest to its β (so dragging an A2C car's β past a half-integer
//! hands it to the next network). The viewer's learned drivers act greedily
//! where the cross-evaluation samples, so its counters are not the report's
//! figures.

use crate::drivers::{ExternalChoice, SocialChoice};
use tjunction_core::sim::BetaDist;

/// What drives a set's cars.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SetDrivers {
    /// One checkpoint for every car; new cars draw β uniformly from the
    /// set's range.
    One(&'static str),
    /// The A2C driver of each integer β of the set's range
    /// (`social_a2c_b{β}`); new cars draw one of those integers, and each car
    /// follows the network nearest its β.
    A2cPerBeta,
}

/// One learned social set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SocialSet {
    /// The set's name in the cross-evaluation (`meta`).
    pub name: &'static str,
    /// The checkpoints driving its cars.
    pub drivers: SetDrivers,
    /// The range of the β distribution of new cars.
    pub beta: (f64, f64),
    /// What it is, for the UI.
    pub about: &'static str,
}

impl SocialSet {
    /// The integers of the β range (the A2C sets' networks).
    fn integer_betas(&self) -> std::ops::RangeInclusive<i32> {
        self.beta.0.ceil() as i32..=self.beta.1.floor() as i32
    }

    /// The social drivers: the checkpoint (or the per-β set) for every car.
    pub fn social(&self) -> SocialChoice {
        let external = match self.drivers {
            SetDrivers::One(ckpt) => ExternalChoice::Checkpoint(ckpt.into()),
            SetDrivers::A2cPerBeta => {
                ExternalChoice::PerBeta(self.integer_betas().map(|b| format!("social_a2c_b{b}")).collect())
            }
        };
        SocialChoice {
            external: Some(external),
            share: 1.0,
        }
    }

    /// The β distribution of new cars.
    pub fn beta_dist(&self) -> BetaDist {
        match self.drivers {
            SetDrivers::One(_) => BetaDist::Uniform {
                lo: self.beta.0,
                hi: self.beta.1,
            },
            SetDrivers::A2cPerBeta => BetaDist::Set(self.integer_betas().map(f64::from).collect()),
        }
    }
}

/// The β range the learned social drivers were trained on, U[−1, 3]: the
/// range of the sets within it, and shaded on the sliders.
pub const TRAINING_RANGE: (f64, f64) = (-1.0, 3.0);

/// The sets offered, the first screen's first.
pub const SOCIAL_SETS: [SocialSet; 5] = [
    SocialSet {
        name: "meta",
        drivers: SetDrivers::One("social_meta"),
        beta: TRAINING_RANGE,
        about: "the guided meta-policy, β ~ U[−1, 3] (its training range)",
    },
    SocialSet {
        name: "meta_wo_guides",
        drivers: SetDrivers::One("social_meta_wo_guides"),
        beta: TRAINING_RANGE,
        about: "the meta-policy trained without guides, β ~ U[−1, 3]",
    },
    SocialSet {
        name: "a2c_u-1_3",
        drivers: SetDrivers::A2cPerBeta,
        beta: TRAINING_RANGE,
        about: "an A2C driver per integer β, β from {−1, …, 3}; a car follows the network nearest its β",
    },
    SocialSet {
        name: "meta_u-3_3",
        drivers: SetDrivers::One("social_meta"),
        beta: (-3.0, 3.0),
        about: "the guided meta-policy out of its range, β ~ U[−3, 3]",
    },
    SocialSet {
        name: "a2c_u-3_3",
        drivers: SetDrivers::A2cPerBeta,
        beta: (-3.0, 3.0),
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
        for set in SOCIAL_SETS.iter().filter(|s| s.drivers == SetDrivers::A2cPerBeta) {
            let BetaDist::Set(betas) = set.beta_dist() else {
                panic!("{}: not a set", set.name)
            };
            let wanted: Vec<String> = betas.iter().map(|b| format!("social_a2c_b{b}")).collect();
            assert_eq!(
                set.social().external,
                Some(ExternalChoice::PerBeta(wanted)),
                "{}: one network per β",
                set.name
            );
        }
        // The shipped checkpoints' names (`a2c_name` in policies).
        assert_eq!(
            find("a2c_u-1_3").unwrap().social().external,
            Some(ExternalChoice::PerBeta(
                [
                    "social_a2c_b-1",
                    "social_a2c_b0",
                    "social_a2c_b1",
                    "social_a2c_b2",
                    "social_a2c_b3"
                ]
                .map(String::from)
                .to_vec()
            ))
        );
    }
}
