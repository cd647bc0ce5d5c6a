//! `tjunction._core`: the Rust side of the `tjunction` Python package.
//!
//! - [`vec_env`]: N worlds stepped in one call into numpy buffers
//!   (behind `TJunctionEnv` and `TJunctionVectorEnv`);
//! - [`agent_world`]: one world whose every agent the caller may drive
//!   (behind the PettingZoo `parallel_env`);
//! - [`policy`]: checkpoints acting on observation batches (`load_policy`);
//! - [`eval`]: the evaluator of `tjunction-policies eval` (`evaluate`);
//! - [`run`]: any `tjunction-policies` subcommand in-process (`tjunction.run`);
//! - [`store`]: the shipped checkpoints, embedded, or a directory;
//! - [`config`], [`drivers`], [`errors`]: scenario options, the social
//!   sets and trait inference, and how errors become exceptions.

pub mod agent_world;
pub mod bench_run;
pub mod config;
pub mod drivers;
pub mod errors;
pub mod eval;
pub mod policy;
pub mod run;
pub mod store;
pub mod vec_env;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use tjunction_core::nets::inputs::LATENT_DIM;
use tjunction_core::obs;
use tjunction_core::sim::{ACTION_SPEEDS, MAX_SOCIAL, N_SLOTS};

/// `derive_seed(base, index)`: the seed of stream `index` of a base seed
/// (after `reset(seed=s)`, episode `k ≥ 1` uses `derive_seed(s, k)`).
#[pyfunction]
fn derive_seed(base: u64, index: u64) -> u64 {
    tjunction_core::rng::derive_seed(base, index)
}

/// The world seed of episode `k` after `reset(seed=s)`: `s` for `k = 0`,
/// then `derive_seed(s, k)`.
#[pyfunction]
fn episode_seed(s: u64, k: u64) -> u64 {
    vec_env::episode_seed(s, k)
}

/// The pinned trajectory hash of `tjunction_core::determinism` for `seed`,
/// computed in Rust (tests compare it with the one computed from Python).
#[pyfunction]
fn trajectory_hash(seed: u64) -> PyResult<u64> {
    tjunction_core::determinism::trajectory_hash(seed).map_err(errors::value_err)
}

/// Names of the shipped checkpoints.
#[pyfunction]
fn shipped_checkpoints() -> Vec<&'static str> {
    store::shipped_names()
}

/// The manifest (JSON text) of a shipped checkpoint.
#[pyfunction]
fn manifest(name: &str) -> PyResult<&'static str> {
    store::shipped_manifest(name).ok_or_else(|| {
        errors::bad(format!(
            "no shipped checkpoint `{name}` (shipped: {})",
            store::shipped_names().join(", ")
        ))
    })
}

/// Writes shipped checkpoint `name` (`NAME.safetensors`, then `NAME.json`,
/// each atomically) into directory `dir`, which it creates.
#[pyfunction]
fn export_checkpoint(name: &str, dir: std::path::PathBuf) -> PyResult<()> {
    let (_, bytes) = store::Store::Shipped.read(name).map_err(errors::value_err)?;
    let json = store::shipped_manifest(name).unwrap_or_default();
    std::fs::create_dir_all(&dir).map_err(|e| errors::bad(format!("creating {}: {e}", dir.display())))?;
    let (w, m) = tjunction_policies::checkpoint::paths(&dir, name);
    tjunction_policies::checkpoint::write_atomic(&w, &bytes).map_err(errors::value_err)?;
    tjunction_policies::checkpoint::write_atomic(&m, json.as_bytes()).map_err(errors::value_err)?;
    Ok(())
}

/// The observation layout: dimensions and offsets of the flat rows.
fn layout(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("EGO_OBS_DIM", obs::EGO_OBS_DIM)?;
    d.set_item("EGO_SELF_DIM", obs::EGO_SELF_DIM)?;
    d.set_item("EGO_NODE_DIM", obs::EGO_NODE_DIM)?;
    d.set_item("EGO_NODES", obs::EGO_NODES)?;
    d.set_item("EGO_NODES_OFFSET", obs::EGO_NODES_OFFSET)?;
    d.set_item("EGO_MASK_OFFSET", obs::EGO_MASK_OFFSET)?;
    d.set_item("SOCIAL_OBS_DIM", obs::SOCIAL_OBS_DIM)?;
    d.set_item("SOCIAL_SELF_DIM", obs::SOCIAL_SELF_DIM)?;
    d.set_item("SOCIAL_NODE_DIM", obs::SOCIAL_NODE_DIM)?;
    d.set_item("SOCIAL_NODES", obs::SOCIAL_NODES)?;
    d.set_item("SOCIAL_NODES_OFFSET", obs::SOCIAL_NODES_OFFSET)?;
    d.set_item("SOCIAL_MASK_OFFSET", obs::SOCIAL_MASK_OFFSET)?;
    d.set_item("LATENT_DIM", LATENT_DIM)?;
    d.set_item("MAX_SOCIAL", MAX_SOCIAL)?;
    d.set_item("N_SLOTS", N_SLOTS)?;
    d.set_item("POS_SCALE", obs::POS_SCALE)?;
    d.set_item("VEL_SCALE", obs::VEL_SCALE)?;
    d.set_item("ACTION_SPEEDS", ACTION_SPEEDS.to_vec())?;
    d.set_item("BETA_LIMIT", tjunction_core::sim::config::BETA_LIMIT)?;
    d.set_item("EVAL_SEED_BASE", tjunction_policies::eval::episodes::EVAL_SEED_BASE)?;
    // The bases of the validation episodes model selection runs on (the
    // egos', the social drivers'): an evaluation must not use them.
    d.set_item(
        "VALIDATION_SEED_BASES",
        vec![
            tjunction_policies::train::selection::VALIDATION_SEED_BASE,
            tjunction_policies::train::social::seeds::VALIDATION_SEED_BASE,
        ],
    )?;
    Ok(d)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<vec_env::VecEnv>()?;
    m.add_class::<bench_run::BenchRun>()?;
    m.add_class::<agent_world::AgentWorld>()?;
    m.add_class::<policy::ObsPolicy>()?;
    m.add_function(wrap_pyfunction!(eval::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(bench_run::trained_sets, m)?)?;
    m.add_function(wrap_pyfunction!(bench_run::plot_cross_eval, m)?)?;
    m.add_function(wrap_pyfunction!(bench_run::shipped_report, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(derive_seed, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory_hash, m)?)?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(shipped_checkpoints, m)?)?;
    m.add_function(wrap_pyfunction!(manifest, m)?)?;
    m.add_function(wrap_pyfunction!(export_checkpoint, m)?)?;
    m.add("MALLOC_TUNABLES", tjunction_policies::threads::MALLOC_TUNABLES)?;
    m.add("LAYOUT", layout(m.py())?)?;
    m.add("SCENARIO_KEYS", config::KEYS.to_vec())?;
    m.add("SOCIAL_SETS", drivers::social_set_names())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
