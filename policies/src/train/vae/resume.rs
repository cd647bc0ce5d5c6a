//! The VAE pretraining's resume state, written after every epoch beside its
//! checkpoint: the weights, AdamW's moments, the epochs done and the wall
//! time, and what decides the next epochs (the shuffling generator and the
//! order it has shuffled so far). A run killed at any point and resumed with
//! `--resume` ends with the weights of one never stopped.

use crate::train::adamw::AdamW;
use crate::train::resume;
use anyhow::{Context, Result};
use std::path::Path;
use tjunction_core::nets::vae::VaeConfig;
use tjunction_core::rng::Rng;

/// The counters of a VAE's resume state.
#[derive(serde::Serialize, serde::Deserialize)]
struct VaeResumeMeta {
    epochs_done: usize,
    wall_time_s: f64,
    adam_t: u64,
    cfg: VaeConfig,
}

/// What the next epochs draw from.
#[derive(serde::Serialize, serde::Deserialize)]
struct VaeRunState {
    rng: Rng,
    order: Vec<usize>,
}

/// Writes the resume state after `epochs_done` epochs.
pub(super) fn save(
    dir: &Path,
    name: &str,
    cfg: &VaeConfig,
    opt: &AdamW,
    (epochs_done, wall_time_s): (usize, f64),
    rng: &Rng,
    order: &[usize],
) -> Result<()> {
    let meta = VaeResumeMeta {
        epochs_done,
        wall_time_s,
        adam_t: opt.t,
        cfg: cfg.clone(),
    };
    let run = resume::encode(&VaeRunState {
        rng: rng.clone(),
        order: order.to_vec(),
    })?;
    resume::save(dir, name, &opt.vars(), opt.state(), &meta, Some(&run))
}

/// Restores the weights, the moments, the generator and the order from the
/// resume state of `name`, if there is one of the config `cfg`: the epochs
/// done and the wall time so far. `None` if there is no state; an error for
/// a state that cannot be read or is of another config.
pub(super) fn restore(
    dir: &Path,
    name: &str,
    cfg: &VaeConfig,
    opt: &mut AdamW,
    rng: &mut Rng,
    order: &mut Vec<usize>,
) -> Result<Option<(usize, f64)>> {
    let Some(loaded) = resume::load::<VaeResumeMeta>(dir, name)? else {
        return Ok(None);
    };
    let meta = loaded.meta;
    anyhow::ensure!(
        &meta.cfg == cfg,
        "the resume state of `{name}` was written with another VAE config or data (delete it, or drop --resume)"
    );
    crate::train::selection::set_vars(&loaded.tensors, &opt.vars(), "resume state")
        .with_context(|| format!("the resume state of `{name}`"))?;
    opt.restore(&loaded.tensors, meta.adam_t)?;
    let run: VaeRunState = resume::decode(
        loaded
            .run
            .as_deref()
            .ok_or_else(|| anyhow::anyhow!("the resume state of `{name}` has no run state"))?,
        name,
    )?;
    anyhow::ensure!(
        run.order.len() == order.len(),
        "the resume state of `{name}` shuffled {} windows, this run has {}",
        run.order.len(),
        order.len()
    );
    (*rng, *order) = (run.rng, run.order);
    Ok(Some((meta.epochs_done, meta.wall_time_s)))
}
