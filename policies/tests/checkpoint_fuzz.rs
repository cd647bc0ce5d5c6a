//! Corrupt checkpoints, fuzzed: random byte flips (many in the safetensors
//! header, where the layout lives) and truncations of a shipped ego's and
//! the meta-policy's weights and manifests. Loading each either fails with
//! an error that names the checkpoint, or gives a policy that acts or
//! refuses to act with an error: never a panic.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use proptest::prelude::*;
use std::path::{Path, PathBuf};
use tjunction_core::agents::{Policy, Role};
use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig, World};
use tjunction_policies::drivers::load_social_net;
use tjunction_policies::eval::ego::ego_policy;

fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("checkpoints")
}

/// What to do to a file.
#[derive(Clone, Debug)]
enum Damage {
    /// XOR these bytes at these positions (modulo the length).
    Flips(Vec<(usize, u8)>),
    /// Keep this share (per mille) of the file.
    Truncate(u16),
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        // Flips in the first 2 KiB: the header's length and its JSON.
        proptest::collection::vec((0usize..2048, 1u8..=255), 1..6).prop_map(Damage::Flips),
        // Flips anywhere.
        proptest::collection::vec((any::<usize>(), 1u8..=255), 1..6).prop_map(Damage::Flips),
        (0u16..1000).prop_map(Damage::Truncate),
    ]
}

fn apply(bytes: &[u8], d: &Damage) -> Vec<u8> {
    let mut b = bytes.to_vec();
    match d {
        Damage::Flips(flips) => {
            for &(at, x) in flips {
                let n = b.len();
                b[at % n] ^= x;
            }
        }
        Damage::Truncate(per_mille) => b.truncate(bytes.len() * *per_mille as usize / 1000),
    }
    b
}

/// A copy of checkpoint `name` in `dir`, its `file` ("json" or
/// "safetensors") damaged by `d`.
fn damaged_copy(dir: &Path, name: &str, file: &str, d: &Damage) {
    for ext in ["json", "safetensors"] {
        let bytes = std::fs::read(shipped().join(format!("{name}.{ext}"))).unwrap();
        let out = if ext == file { apply(&bytes, d) } else { bytes };
        std::fs::write(dir.join(format!("{name}.{ext}")), out).unwrap();
    }
}

fn act_once(p: &mut dyn Policy) {
    let cfg = ScenarioConfig {
        social: tjunction_core::sim::SocialMix {
            learned_prob: 1.0,
            beta: tjunction_core::sim::BetaDist::Fixed(1.0),
        },
        ..ScenarioConfig::default()
    };
    let w = World::new(cfg, 1).unwrap();
    let mut out = vec![0u8; p.role().actions_per_world()];
    // Damaged weights may act, or refuse (non-finite probabilities): either is fine.
    let _ = p.act(std::slice::from_ref(&w), &mut out);
    assert!(out.iter().all(|&a| (a as usize) < 3));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    #[test]
    fn a_damaged_ego_checkpoint_is_an_error_naming_it_or_a_policy(d in damage(), weights in any::<bool>()) {
        let dir = tempfile::tempdir().unwrap();
        let file = if weights { "safetensors" } else { "json" };
        damaged_copy(dir.path(), "ego_ours", file, &d);
        match ego_policy("ego_ours", dir.path(), 0) {
            Err(e) => prop_assert!(format!("{e:#}").contains("ego_ours"), "{e:#}"),
            Ok(mut p) => act_once(p.as_mut()),
        }
    }

    #[test]
    fn a_damaged_meta_policy_is_an_error_naming_it_or_a_driver(d in damage(), weights in any::<bool>()) {
        let dir = tempfile::tempdir().unwrap();
        let file = if weights { "safetensors" } else { "json" };
        damaged_copy(dir.path(), "social_meta", file, &d);
        match load_social_net(dir.path(), "social_meta", "social_meta") {
            Err(e) => prop_assert!(format!("{e:#}").contains("social_meta"), "{e:#}"),
            Ok(net) => {
                let mut p = tjunction_core::agents::LearnedSocial::new(
                    "social_meta",
                    net,
                    tjunction_core::agents::Sampling::Greedy,
                );
                prop_assert_eq!(p.role(), Role::Social);
                prop_assert_eq!(p.role().actions_per_world(), MAX_SOCIAL);
                act_once(&mut p);
            }
        }
    }
}
