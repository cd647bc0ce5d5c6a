//! Builds a [`Policy`] from a checkpoint's manifest and weight bytes: the
//! manifest's `kind` and `model` say what to rebuild, and every tensor is
//! checked on load. Used by the evaluator, the app and the browser.

use super::learned_ego::{EgoModelConfig, LearnedEgo, Sampling};
use super::learned_social::{LearnedSocial, SOCIAL_KINDS, SocialModelConfig, SocialNet};
use super::{AgentError, Policy, Role};
use crate::nets::manifest::Manifest;

/// Checkpoint kinds of ego drivers. Every ego is kind `ego`; its model
/// config says where its trait features come from (VAE, labels or none).
pub const EGO_KINDS: &[&str] = &["ego"];

/// Loads the policy of checkpoint `manifest` for `role` (greedy actions).
pub fn load_policy(manifest: &Manifest, bytes: &[u8], role: Role) -> Result<Box<dyn Policy>, AgentError> {
    let err = |reason: String| AgentError::Load {
        name: manifest.name.clone(),
        reason,
    };
    match (manifest.kind.as_str(), role) {
        ("ego", Role::Ego) => {
            let cfg: EgoModelConfig = serde_json::from_value(manifest.model.clone())
                .map_err(|e| err(format!("bad model description in the manifest: {e}")))?;
            Ok(Box::new(LearnedEgo::from_bytes(
                &manifest.name,
                cfg,
                bytes,
                Sampling::Greedy,
            )?))
        }
        ("ego", Role::Social) => Err(err("it is an ego driver, not a social driver".into())),
        (kind, Role::Social) if SOCIAL_KINDS.contains(&kind) => Ok(Box::new(LearnedSocial::new(
            &manifest.name,
            social_net(manifest, bytes)?,
            Sampling::Greedy,
        ))),
        (kind, Role::Ego) if SOCIAL_KINDS.contains(&kind) => {
            Err(err("it is a social driver, not an ego driver".into()))
        }
        (kind, _) => Err(err(format!("unknown checkpoint kind `{kind}`"))),
    }
}

/// Loads a set of social checkpoints as one policy named `name` (greedy
/// actions), each car driven by the network whose β is nearest to its own:
/// the A2C sets of the cross-evaluation, one network per integer β. Every
/// checkpoint must be a social driver that serves one β.
pub fn load_social_set(name: &str, parts: &[(Manifest, &[u8])]) -> Result<Box<dyn Policy>, AgentError> {
    let nets = parts
        .iter()
        .map(|(manifest, bytes)| {
            if !SOCIAL_KINDS.contains(&manifest.kind.as_str()) {
                return Err(AgentError::Load {
                    name: manifest.name.clone(),
                    reason: format!("a `{}` is not a social driver", manifest.kind),
                });
            }
            social_net(manifest, bytes)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Box::new(LearnedSocial::from_set(name, nets, Sampling::Greedy)?))
}

/// The network of social checkpoint `manifest`, from its model description
/// and weight bytes (every tensor checked).
pub fn social_net(manifest: &Manifest, bytes: &[u8]) -> Result<SocialNet, AgentError> {
    let cfg: SocialModelConfig = serde_json::from_value(manifest.model.clone()).map_err(|e| AgentError::Load {
        name: manifest.name.clone(),
        reason: format!("bad model description in the manifest: {e}"),
    })?;
    SocialNet::from_bytes(&manifest.name, &cfg, bytes)
}
