//! The runner's external social drivers, for every world at once: none
//! (IDM), one policy for the cars of all worlds in one batch, or one copy
//! per world seeded alike (random drivers); built from a [`SocialChoice`],
//! with the message when it fell back to IDM.

use crate::checkpoints::Catalogue;
use crate::drivers::{self, ExternalChoice, SocialChoice};
use tjunction_core::agents::Policy;
use tjunction_core::sim::{MAX_SOCIAL, World};

/// The external social drivers of every world.
pub(super) enum SocialDrivers {
    /// Every car drives with IDM.
    Idm,
    /// One policy for the cars of every world, in one batch (learned and
    /// constant drivers: the same input gives the same action in any row).
    Shared(Box<dyn Policy>),
    /// One policy per world, each seeded alike (random drivers, whose one
    /// generator would otherwise give each world other draws).
    PerWorld(Vec<Box<dyn Policy>>),
}

impl SocialDrivers {
    /// The social drivers of `choice` for `worlds` worlds, and the message
    /// if it fell back to IDM.
    pub(super) fn build(
        choice: &SocialChoice,
        catalogue: &Catalogue,
        seed: u64,
        worlds: usize,
    ) -> (Self, Option<String>) {
        let built = drivers::build_social(choice, catalogue, seed);
        let Some(first) = built.driver else {
            return (Self::Idm, built.error);
        };
        if matches!(choice.external, Some(ExternalChoice::Random)) && worlds > 1 {
            let mut all = vec![first];
            for _ in 1..worlds {
                if let Some(p) = drivers::build_social(choice, catalogue, seed).driver {
                    all.push(p);
                }
            }
            return (Self::PerWorld(all), built.error);
        }
        (Self::Shared(first), built.error)
    }

    /// Whether every car drives with IDM.
    pub(super) fn is_idm(&self) -> bool {
        matches!(self, Self::Idm)
    }

    /// The policy of the first world, if any.
    pub(super) fn first(&self) -> Option<&dyn Policy> {
        match self {
            Self::Idm => None,
            Self::Shared(p) => Some(p.as_ref()),
            Self::PerWorld(v) => v.first().map(|p| p.as_ref()),
        }
    }

    /// The action probabilities the policy of world `env` had for the car
    /// in `slot`, if it has them.
    pub(super) fn probs(&self, env: usize, slot: usize) -> Option<[f32; 3]> {
        match self {
            Self::Idm => None,
            Self::Shared(p) => p.probs(env, slot),
            Self::PerWorld(v) => v.get(env).and_then(|p| p.probs(0, slot)),
        }
    }

    /// Writes the social actions of `worlds` into `social` (`MAX_SOCIAL`
    /// per world; IDM cars' rows are left as they are).
    pub(super) fn act(&mut self, worlds: &[World], social: &mut [u8]) -> Result<(), String> {
        let fail = |e| format!("social policy failed: {e}");
        match self {
            Self::Idm => {}
            // Every world, ended or not, so the batch keeps its size (and
            // each world its rows) from step to step.
            Self::Shared(p) => p.act(worlds, social).map_err(fail)?,
            Self::PerWorld(v) => {
                for (i, p) in v.iter_mut().enumerate() {
                    if !worlds[i].is_done() {
                        p.act(&worlds[i..=i], &mut social[i * MAX_SOCIAL..(i + 1) * MAX_SOCIAL])
                            .map_err(fail)?;
                    }
                }
            }
        }
        Ok(())
    }
}
