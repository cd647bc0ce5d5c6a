//! `evaluate`: an ego against a social set over seeded episodes, by the
//! same code as `tjunction-policies eval` (so the same seed gives the same
//! numbers), with the GIL released while it runs.

use crate::errors::{agent_err, bad, value_err};
use crate::store::Store;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use tjunction_core::agents::{
    BetaFilterConfig, ConstantPolicy, Policy, RandomPolicy, Role, ego_plan, load_policy, loader,
};
use tjunction_core::sim::ScenarioConfig;
use tjunction_policies::eval::episodes::{EpisodeSet, EvalResult, Rate};

fn ego(name: &str, store: &Store, seed: u64) -> PyResult<Box<dyn Policy>> {
    Ok(match name {
        "wait" => Box::new(ConstantPolicy::new(Role::Ego, 0).map_err(agent_err)?),
        "fast" => Box::new(ConstantPolicy::new(Role::Ego, 2).map_err(agent_err)?),
        "random" => Box::new(RandomPolicy::new(Role::Ego, seed)),
        ego_plan::NAME => {
            // It models every car with the meta-policy.
            let (m, bytes) = store.read("social_meta").map_err(value_err)?;
            let meta = loader::social_net(&m, &bytes).map_err(agent_err)?;
            Box::new(
                ego_plan::ego_plan(ego_plan::planner_config(), BetaFilterConfig::default(), meta).map_err(agent_err)?,
            )
        }
        _ => {
            let (m, bytes) = store.read(name).map_err(value_err)?;
            load_policy(&m, &bytes, Role::Ego).map_err(agent_err)?
        }
    })
}

fn rate<'py>(py: Python<'py>, r: &Rate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("p", r.p)?;
    d.set_item("lo", r.lo)?;
    d.set_item("hi", r.hi)?;
    Ok(d)
}

/// Evaluates ego `ego` (a checkpoint name, or `wait`, `fast`, `random`,
/// or `ego_plan`, which reads each car's β with `social_meta` and plans)
/// among the social set `social` over `episodes` episodes from base seed
/// `seed` (default: the evaluation base of `tjunction-policies eval`).
/// Returns `success`, `collision`, `timeout` (each `{p, lo, hi}`, 95%
/// Wilson intervals), `mean_time_to_goal_s` and `outcomes` (per episode).
#[pyfunction]
#[pyo3(signature = (ego, social="idm", episodes=500, seed=tjunction_policies::eval::episodes::EVAL_SEED_BASE, con_prob=0.75, checkpoints=None))]
pub fn evaluate<'py>(
    py: Python<'py>,
    ego: &str,
    social: &str,
    episodes: usize,
    seed: u64,
    con_prob: f64,
    checkpoints: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    if episodes == 0 {
        return Err(bad("episodes must be at least 1"));
    }
    let store = Store::new(checkpoints);
    let set = EpisodeSet {
        episodes,
        seed,
        con_prob,
    };
    let (cfg, mut social_policy) = evaluation_scenario(&set, social, &store)?;
    let mut ego = self::ego(ego, &store, seed)?;
    let r = py
        .detach(|| set.evaluate(&cfg, ego.as_mut(), &mut social_policy, |_| {}))
        .map_err(value_err)?;
    result_dict(py, &r)
}

/// The scenario of the episodes `set` among the social set `social` and
/// the policy of its learned cars, seeded as `tjunction-policies eval`
/// seeds them (none for `idm`); an unknown set is refused with the list.
pub fn evaluation_scenario(
    set: &EpisodeSet,
    social: &str,
    store: &Store,
) -> PyResult<(ScenarioConfig, Option<Box<dyn Policy>>)> {
    let mut cfg = set.scenario();
    let mut social_policy: Option<Box<dyn Policy>> = None;
    if social != "idm" {
        if !tjunction_policies::drivers::SOCIAL_SETS.contains(&social) {
            return Err(bad(format!(
                "unknown social set `{social}` (available: {})",
                crate::drivers::social_set_names().join(", ")
            )));
        }
        let read = |n: &str| store.read(n);
        let (mix, p) = tjunction_policies::drivers::social_set_from(social, &read, set.seed).map_err(value_err)?;
        cfg.social = mix;
        social_policy = Some(p);
    }
    cfg.validate().map_err(value_err)?;
    Ok((cfg, social_policy))
}

/// An evaluation as Python reads it: `episodes`, `seed`, `success`,
/// `collision`, `timeout` (each `{p, lo, hi}`), `mean_time_to_goal_s`,
/// `outcomes` (per episode).
pub fn result_dict<'py>(py: Python<'py>, r: &EvalResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("episodes", r.episodes)?;
    d.set_item("seed", r.seed)?;
    d.set_item("success", rate(py, &r.success)?)?;
    d.set_item("collision", rate(py, &r.collision)?)?;
    d.set_item("timeout", rate(py, &r.timeout)?)?;
    d.set_item("mean_time_to_goal_s", r.mean_time_to_goal_s)?;
    let outcomes: Vec<String> = r
        .records
        .iter()
        .map(|rec| rec.csv_row().split(',').nth(2).unwrap_or("").to_string())
        .collect();
    d.set_item("outcomes", outcomes)?;
    Ok(d)
}
