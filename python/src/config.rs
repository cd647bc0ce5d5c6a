//! The scenario options a Python caller passes (a dict built by the
//! `tjunction` package), checked and turned into a [`ScenarioConfig`].
//!
//! Keys: `con_prob`, `reset_con_prob`, `idm_noise`, `time_limit`,
//! `reward` (`"paper"`: `method.md` §2, or `"liu2022"`), `learned_prob`
//! (share of spawned cars with an external driver) and `beta`, the β
//! distribution of those cars: a number, a list of numbers (uniform over
//! the set) or `{"uniform": [lo, hi]}`. Unknown keys are an error.

use crate::errors::{bad, value_err};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use tjunction_core::sim::{BetaDist, RewardConfig, ScenarioConfig};

/// The keys [`parse`] accepts.
pub const KEYS: &[&str] = &[
    "con_prob",
    "reset_con_prob",
    "idm_noise",
    "time_limit",
    "reward",
    "learned_prob",
    "beta",
];

/// A β distribution from a number, a list of numbers or
/// `{"uniform": [lo, hi]}` (a 2-tuple `(lo, hi)` is read as uniform too).
pub fn beta_dist(v: &Bound<'_, PyAny>) -> PyResult<BetaDist> {
    // A range: {"uniform": [lo, hi]}, or the tuple (lo, hi).
    let range = |lohi: &Bound<'_, PyAny>, what: &str| -> PyResult<BetaDist> {
        let lohi: Vec<f64> = lohi
            .extract()
            .map_err(|_| bad(format!("{what} must be a pair of numbers (lo, hi)")))?;
        match lohi.as_slice() {
            [lo, hi] => Ok(BetaDist::Uniform { lo: *lo, hi: *hi }),
            _ => Err(bad(format!("{what} must be (lo, hi), got {} numbers", lohi.len()))),
        }
    };
    if let Ok(d) = v.cast::<PyDict>() {
        let u = d
            .get_item("uniform")?
            .ok_or_else(|| bad("a β distribution dict needs the key `uniform`: {\"uniform\": [lo, hi]}"))?;
        return range(&u, "`uniform`");
    }
    if v.cast::<PyTuple>().is_ok() {
        return range(v, "a β range");
    }
    if v.cast::<PyList>().is_ok() {
        let set: Vec<f64> = v.extract().map_err(|_| bad("a β set must be a list of numbers"))?;
        return Ok(BetaDist::Set(set));
    }
    let b: f64 = v
        .extract()
        .map_err(|_| bad("β must be a number, a list of numbers, a (lo, hi) tuple or {\"uniform\": [lo, hi]}"))?;
    Ok(BetaDist::Fixed(b))
}

/// The scenario of `opts` (the defaults where a key is absent), validated.
pub fn parse(opts: Option<&Bound<'_, PyDict>>) -> PyResult<ScenarioConfig> {
    let mut cfg = ScenarioConfig::default();
    let Some(opts) = opts else {
        return Ok(cfg);
    };
    for (k, v) in opts.iter() {
        let key: String = k.extract().map_err(|_| bad("scenario option names must be strings"))?;
        let num = |what: &str| -> PyResult<f64> {
            v.extract::<f64>()
                .map_err(|_| bad(format!("scenario option `{what}` must be a number")))
        };
        match key.as_str() {
            "con_prob" => cfg.con_prob = num("con_prob")?,
            "reset_con_prob" => cfg.reset_con_prob = num("reset_con_prob")?,
            "idm_noise" => cfg.idm_noise = num("idm_noise")?,
            "time_limit" => {
                cfg.time_limit = v
                    .extract::<u32>()
                    .map_err(|_| bad("scenario option `time_limit` must be a positive integer (steps)"))?
            }
            "learned_prob" => cfg.social.learned_prob = num("learned_prob")?,
            "beta" => cfg.social.beta = beta_dist(&v)?,
            "reward" => {
                let name: String = v.extract().map_err(|_| bad("`reward` must be a string"))?;
                cfg.reward = match name.as_str() {
                    "paper" => RewardConfig::default(),
                    "liu2022" => RewardConfig::liu2022(),
                    other => {
                        return Err(bad(format!(
                            "unknown reward preset `{other}` (available: paper, liu2022)"
                        )));
                    }
                };
            }
            other => {
                return Err(bad(format!(
                    "unknown scenario option `{other}` (available: {})",
                    KEYS.join(", ")
                )));
            }
        }
    }
    cfg.validate().map_err(value_err)?;
    Ok(cfg)
}
