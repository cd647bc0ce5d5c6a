//! How a rollout's worlds are cut into shards collected in parallel: how
//! many, their sizes and their seeds (the ego's and the social trainers'
//! collectors share it).

use anyhow::Result;
use tjunction_core::rng::derive_seed;

/// Default number of rollout shards: two, one per core of the 2-core machine.
pub const DEFAULT_ROLLOUT_SHARDS: usize = 2;

/// The shards a rollout of `envs` worlds really has when `shards` are asked
/// for: at most one per world (what the manifests record).
pub fn effective_shards(shards: usize, envs: usize) -> usize {
    shards.clamp(1, envs.max(1))
}

/// The worlds and the seed of each shard of a rollout of `envs` worlds
/// seeded `seed` in `shards` contiguous shards (sizes differing by at most
/// one, none empty), after checking the shard and thread counts.
pub(crate) fn shard_layout(envs: usize, seed: u64, shards: usize, threads: usize) -> Result<Vec<(usize, u64)>> {
    anyhow::ensure!(shards >= 1, "rollout shards must be at least 1");
    anyhow::ensure!(threads >= 1, "rollout threads must be at least 1");
    let shards = effective_shards(shards, envs);
    Ok((0..shards)
        .map(|s| ((s + 1) * envs / shards - s * envs / shards, shard_seed(seed, s, shards)))
        .collect())
}

/// Checks that a saved collector state of `saved` shards fits a collector
/// of `ours` (a resume with another `--rollout-shards` cannot restore it).
pub(crate) fn check_saved_shards(saved: usize, ours: usize) -> Result<()> {
    anyhow::ensure!(
        saved == ours,
        "the saved run had {saved} rollout shards, this one has {ours} (resume with the same --rollout-shards)"
    );
    Ok(())
}

/// The seed of shard `s` of `shards`: a single shard keeps the collector's
/// own seed, so it replays the unsharded collector.
fn shard_seed(seed: u64, s: usize, shards: usize) -> u64 {
    if shards == 1 {
        seed
    } else {
        derive_seed(seed, 0x5_4A2D_0000 + s as u64)
    }
}
