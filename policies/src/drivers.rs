//! The drivers that names stand for, loaded from checkpoints: the learned
//! social drivers (guides for B̄ = {−1, 0, 1, 2, 3}, the meta-policy
//! π(a | o, β) and its ablation, A2C drivers for every integer β in −3..3),
//! the social sets of the cross-evaluation ([`social_set`]) that training,
//! evaluation and the Python package drive cars with, and the ego that
//! drives during social training ([`load_ego`]). Trained in
//! [`crate::train::social`].

use crate::checkpoint;
use anyhow::{Context, Result};
use std::path::Path;
use tjunction_core::agents::learned_social::{LearnedSocial, SocialModelConfig, SocialNet};
use tjunction_core::agents::{Policy, Role, Sampling, load_policy};
use tjunction_core::nets::policy_net::PolicyNet;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{BetaDist, SocialMix};

/// The guide preferences B̄.
pub const GUIDE_BETAS: [f64; 5] = [-1.0, 0.0, 1.0, 2.0, 3.0];
/// The integer preferences of the A2C drivers.
pub const A2C_BETAS: [i32; 7] = [-3, -2, -1, 0, 1, 2, 3];

/// The checkpoint name of the A2C driver for `beta` (`social_a2c_b-2`).
pub fn a2c_name(beta: i32) -> String {
    format!("social_a2c_b{beta}")
}

/// Loads the ego checkpoint `name` (greedy), for social training.
pub fn load_ego(dir: &Path, name: &str) -> Result<Box<dyn Policy>> {
    let (manifest, bytes) = checkpoint::read(dir, name).with_context(|| {
        format!(
            "the ego `{name}` drives during social training: train it first (`tjunction-policies train-ego --name {name}`)"
        )
    })?;
    Ok(load_policy(&manifest, &bytes, Role::Ego)?)
}

/// Reads a social checkpoint of `kind` and builds its network.
pub fn load_social_net(dir: &Path, name: &str, kind: &str) -> Result<SocialNet> {
    social_net_from(&|n| checkpoint::read(dir, n), name, kind)
}

/// Reads checkpoints by name (a directory's, or copies held in memory, as
/// the Python package's are): its manifest and weight bytes.
pub type ReadCheckpoint<'a> = dyn Fn(&str) -> Result<(tjunction_core::nets::manifest::Manifest, Vec<u8>)> + 'a;

/// [`load_social_net`] from any checkpoint source.
pub fn social_net_from(read: &ReadCheckpoint, name: &str, kind: &str) -> Result<SocialNet> {
    let (manifest, bytes) =
        read(name).with_context(|| format!("social checkpoint `{name}` (run the social training first)"))?;
    anyhow::ensure!(
        manifest.kind == kind,
        "checkpoint `{name}` is a `{}`, not a `{kind}`",
        manifest.kind
    );
    let cfg: SocialModelConfig =
        serde_json::from_value(manifest.model.clone()).with_context(|| format!("model description of `{name}`"))?;
    Ok(SocialNet::from_bytes(name, &cfg, &bytes)?)
}

/// Loads the guide network `name` (for the regulariser and the reports).
pub fn load_guides(dir: &Path, name: &str) -> Result<PolicyNet> {
    Ok(load_social_net(dir, name, "social_guides")?.net)
}

/// The names of the learned social sets of the cross-evaluation.
pub const SOCIAL_SETS: &[&str] = &["meta", "meta_wo_guides", "a2c_u-1_3", "meta_u-3_3", "a2c_u-3_3"];

/// The sets whose cars an ego trained among `set`'s cars has met: the set
/// itself and every set of the same drivers whose β range lies inside its
/// range (the meta-policy with β ~ U[−1, 3] inside U(−3, 3), the A2C
/// drivers of −1..3 inside −3..3). A cross-evaluation cell of any other set
/// is out of that ego's training distribution.
pub fn sets_within(set: &str) -> Vec<&str> {
    match set {
        "meta_u-3_3" => vec!["meta_u-3_3", "meta"],
        "a2c_u-3_3" => vec!["a2c_u-3_3", "a2c_u-1_3"],
        other => vec![other],
    }
}

/// Every set of the cross-evaluation, IDM first, as the default of a
/// comma-separated `--socials` flag (`cross-eval`, `oracle`).
pub const ALL_SETS_ARG: &str = "idm,meta,meta_wo_guides,a2c_u-1_3,meta_u-3_3,a2c_u-3_3";

/// Makes `cfg`'s social cars the learned set `name` in a share `episode_prob`
/// of the episodes (a no-op for `idm`), and returns the policy that drives
/// them; `what` names the run in the error (the collection, the training).
pub fn use_social_set(
    cfg: &mut tjunction_core::sim::ScenarioConfig,
    name: &str,
    dir: &Path,
    seed: u64,
    episode_prob: f64,
    what: &str,
) -> Result<Option<Box<dyn Policy>>> {
    // Checked for IDM traffic too, where it is unused: a typo should not pass.
    anyhow::ensure!(
        (0.0..=1.0).contains(&episode_prob),
        "social_episode_prob {episode_prob} of {what} must be in [0, 1]"
    );
    let Some((mix, policy)) = social_driver(name, dir, seed, what)? else {
        return Ok(None);
    };
    cfg.social = mix;
    cfg.social_episode_prob = episode_prob;
    Ok(Some(policy))
}

/// The learned social set `name` (none for `idm`) of a run seeded `seed`:
/// its mix of cars and the policy that drives them, with the action sampler
/// [`use_social_set`] gives that run; `what` names the run in the error.
/// For a run that keeps a scenario's mix and wants a driver of its own.
pub fn social_driver(name: &str, dir: &Path, seed: u64, what: &str) -> Result<Option<(SocialMix, Box<dyn Policy>)>> {
    if name == "idm" {
        return Ok(None);
    }
    let set = social_set(name, dir, derive_seed(seed, 0x50C1))
        .with_context(|| format!("the social set `{name}` of {what}"))?;
    Ok(Some(set))
}

/// The policy of the learned social set `name` for rollout shard `s` ≥ 1
/// of a trainer seeded `seed` (shard 0's comes from [`use_social_set`]),
/// with an action sampler of its own.
pub fn shard_social_policy(name: &str, dir: &Path, seed: u64, s: usize) -> Result<Box<dyn Policy>> {
    let (_, policy) = social_set(name, dir, derive_seed(derive_seed(seed, 0x50C1), s as u64))
        .with_context(|| format!("the social set `{name}` of rollout shard {s}"))?;
    Ok(policy)
}

/// A learned social set of the cross-evaluation (paper §V-C): how cars are
/// drawn at spawn and the policy driving them, sampling its actions from a
/// generator seeded with `seed`. Every social car is learned.
/// - `meta`, `meta_wo_guides`: the meta-policy (or its ablation), β ~ U[−1, 3];
/// - `meta_u-3_3`: the meta-policy with β ~ U(−3, 3);
/// - `a2c_u-1_3`, `a2c_u-3_3`: β uniform over the integers −1..3 (−3..3),
///   each car driven by the A2C driver of its β.
pub fn social_set(name: &str, dir: &Path, seed: u64) -> Result<(SocialMix, Box<dyn Policy>)> {
    social_set_from(name, &|n| checkpoint::read(dir, n), seed)
}

/// [`social_set`] with its checkpoints from any source.
pub fn social_set_from(name: &str, read: &ReadCheckpoint, seed: u64) -> Result<(SocialMix, Box<dyn Policy>)> {
    let (mix, policy) = learned_social_set_from(name, read, Sampling::Sample(Rng::new(seed ^ 0x50C1_A15E)))?;
    Ok((mix, Box::new(policy)))
}

/// The learned social set `name` (see [`social_set`]) as its concrete
/// driver, acting with `sampling`: a planner keeps one as its model of the
/// drivers.
pub fn learned_social_set(name: &str, dir: &Path, sampling: Sampling) -> Result<(SocialMix, LearnedSocial)> {
    learned_social_set_from(name, &|n| checkpoint::read(dir, n), sampling)
}

/// [`learned_social_set`] with its checkpoints from any source.
pub fn learned_social_set_from(
    name: &str,
    read: &ReadCheckpoint,
    sampling: Sampling,
) -> Result<(SocialMix, LearnedSocial)> {
    let uniform = |lo: f64, hi: f64| BetaDist::Uniform { lo, hi };
    let ints = |lo: i32, hi: i32| BetaDist::Set((lo..=hi).map(f64::from).collect());
    let meta = |ckpt: &str| -> Result<LearnedSocial> {
        let net = social_net_from(read, ckpt, "social_meta")?;
        Ok(LearnedSocial::new(ckpt, net, sampling.clone()))
    };
    let a2c = |lo: i32, hi: i32| -> Result<LearnedSocial> {
        let nets = (lo..=hi)
            .map(|b| social_net_from(read, &a2c_name(b), "social_a2c"))
            .collect::<Result<Vec<_>>>()?;
        Ok(LearnedSocial::from_set(name, nets, sampling.clone())?)
    };
    let (beta, policy) = match name {
        "meta" => (uniform(-1.0, 3.0), meta("social_meta")?),
        "meta_wo_guides" => (uniform(-1.0, 3.0), meta("social_meta_wo_guides")?),
        "meta_u-3_3" => (uniform(-3.0, 3.0), meta("social_meta")?),
        "a2c_u-1_3" => (ints(-1, 3), a2c(-1, 3)?),
        "a2c_u-3_3" => (ints(-3, 3), a2c(-3, 3)?),
        _ => anyhow::bail!(
            "unknown social set `{name}` (available: idm, {})",
            SOCIAL_SETS.join(", ")
        ),
    };
    Ok((
        SocialMix {
            learned_prob: 1.0,
            beta,
        },
        policy,
    ))
}
