//! The cross-evaluation's learned social sets that the viewer can drive
//! (`social_set` in `policies/src/social/mod.rs`, paper §V-C): the checkpoint
//! that drives every social car and the β distribution new cars draw from.
//! The A2C sets (one network per integer β) are not offered: the viewer
//! drives the social cars with one checkpoint. The viewer's learned drivers
//! act greedily where the cross-evaluation samples, so its counters are not
//! the report's figures.

use crate::drivers::{ExternalChoice, SocialChoice};
use tjunction_core::sim::BetaDist;

/// One learned social set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SocialSet {
    /// The set's name in the cross-evaluation (`meta`).
    pub name: &'static str,
    /// The checkpoint driving every social car.
    pub checkpoint: &'static str,
    /// The range of the uniform β distribution of new cars.
    pub beta: (f64, f64),
    /// What it is, for the UI.
    pub about: &'static str,
}

impl SocialSet {
    /// The social drivers: the checkpoint for every car.
    pub fn social(&self) -> SocialChoice {
        SocialChoice {
            external: Some(ExternalChoice::Checkpoint(self.checkpoint.into())),
            share: 1.0,
        }
    }

    /// The β distribution of new cars.
    pub fn beta_dist(&self) -> BetaDist {
        BetaDist::Uniform {
            lo: self.beta.0,
            hi: self.beta.1,
        }
    }
}

/// The sets offered, the first screen's first.
pub const SOCIAL_SETS: [SocialSet; 3] = [
    SocialSet {
        name: "meta",
        checkpoint: "social_meta",
        beta: (-1.0, 3.0),
        about: "the guided meta-policy, β ~ U[−1, 3] (its training range)",
    },
    SocialSet {
        name: "meta_wo_guides",
        checkpoint: "social_meta_wo_guides",
        beta: (-1.0, 3.0),
        about: "the meta-policy trained without guides, β ~ U[−1, 3]",
    },
    SocialSet {
        name: "meta_u-3_3",
        checkpoint: "social_meta",
        beta: (-3.0, 3.0),
        about: "the guided meta-policy out of its range, β ~ U[−3, 3]",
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
        assert!(find("a2c_u-1_3").is_none());
    }
}
