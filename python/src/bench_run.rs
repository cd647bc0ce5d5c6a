//! `BenchRun`: the evaluator's seeded episodes of one social set
//! (`tjunction_policies::eval::episode_run::EpisodeRun`, the code every
//! `eval` and `cross-eval` cell runs), stepped by an ego in Python, with
//! numpy buffers allocated once and filled in place. `tjunction.benchmark`
//! drives any callable through it, so a driver that acts as a shipped ego
//! gets that ego's cells of `cross_eval.csv` to the last digit.

use crate::drivers::Traits;
use crate::errors::{bad, value_err};
use crate::store::Store;
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Mutex;
use tjunction_core::agents::Policy;
use tjunction_core::nets::inputs::LATENT_DIM;
use tjunction_core::obs::{EGO_OBS_DIM, ego::write_ego_obs};
use tjunction_core::sim::MAX_SOCIAL;
use tjunction_policies::eval::episode_run::EpisodeRun;
use tjunction_policies::eval::episodes::EpisodeSet;

/// Worlds the evaluator runs at a time (its `EpisodeSet::evaluate`).
pub const PARALLEL: usize = 50;

struct Inner {
    run: EpisodeRun,
    social: Option<Box<dyn Policy>>,
    traits: Option<Traits>,
    actions: Vec<u8>,
}

/// One social set's evaluation episodes, stepped from Python (see the module docs).
#[pyclass(module = "tjunction._core")]
pub struct BenchRun {
    inner: Mutex<Inner>,
    obs: Py<PyArray1<f32>>,
    latents: Py<PyArray1<f32>>,
    first: Py<PyArray1<bool>>,
    running: Py<PyArray1<bool>>,
    n: usize,
}

#[pymethods]
impl BenchRun {
    /// The `episodes` episodes from base seed `seed` among the social set
    /// `social` (`idm` or a learned set), as `tjunction-policies eval` runs
    /// them, with the ego's latents from the trait inference of checkpoint
    /// `latents` (default: none).
    #[new]
    #[pyo3(signature = (social, episodes, seed, con_prob=0.75, latents=None, checkpoints=None, beta=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        social: &str,
        episodes: usize,
        seed: u64,
        con_prob: f64,
        latents: Option<&str>,
        checkpoints: Option<PathBuf>,
        beta: Option<f64>,
    ) -> PyResult<Self> {
        if episodes == 0 {
            return Err(bad("episodes must be at least 1"));
        }
        let store = Store::new(checkpoints);
        let set = EpisodeSet {
            episodes,
            seed,
            con_prob,
        };
        let (cfg, social_policy) = match beta {
            None => crate::eval::evaluation_scenario(&set, social, &store)?,
            Some(b) => dial_scenario(&set, social, b, &store)?,
        };
        let run = EpisodeRun::new(&cfg, episodes, seed, PARALLEL).map_err(value_err)?;
        let n = run.worlds().len();
        let traits = latents.map(|name| Traits::load(name, &store, n)).transpose()?;
        let lat = if traits.is_some() {
            n * MAX_SOCIAL * LATENT_DIM
        } else {
            0
        };
        Ok(Self {
            inner: Mutex::new(Inner {
                run,
                social: social_policy,
                traits,
                actions: vec![0; n],
            }),
            obs: PyArray1::zeros(py, n * EGO_OBS_DIM, false).unbind(),
            latents: PyArray1::zeros(py, lat, false).unbind(),
            first: PyArray1::from_vec(py, vec![false; n]).unbind(),
            running: PyArray1::from_vec(py, vec![true; n]).unbind(),
            n,
        })
    }

    /// Worlds stepped at once.
    #[getter]
    fn num_worlds(&self) -> usize {
        self.n
    }

    /// The buffers `observe` writes (flat): `obs` `[N·64]`, `latents`
    /// `[N·24]` (empty without latents), `first` `[N]` (an episode starts
    /// in that world: a recurrent driver resets its state there) and
    /// `running` `[N]` (the world still plays an episode; the others' actions are ignored).
    fn buffers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("obs", self.obs.bind(py))?;
        d.set_item("latents", self.latents.bind(py))?;
        d.set_item("first", self.first.bind(py))?;
        d.set_item("running", self.running.bind(py))?;
        Ok(d)
    }

    /// Writes every world's ego observation (and latents) into the buffers.
    fn observe(&self, py: Python<'_>) -> PyResult<()> {
        let mut inner = self.inner.lock().map_err(|_| bad("the benchmark's lock is poisoned"))?;
        let obs = self.obs.bind(py);
        let lat = self.latents.bind(py);
        let first = self.first.bind(py);
        let running = self.running.bind(py);
        let mut obs = obs.readwrite();
        let mut lat = lat.readwrite();
        let mut first = first.readwrite();
        let mut running = running.readwrite();
        let (obs, lat) = (obs.as_slice_mut()?, lat.as_slice_mut()?);
        let (first, running) = (first.as_slice_mut()?, running.as_slice_mut()?);
        let Inner { run, traits, .. } = &mut *inner;
        for (e, w) in run.worlds().iter().enumerate() {
            write_ego_obs(w, &mut obs[e * EGO_OBS_DIM..(e + 1) * EGO_OBS_DIM]).map_err(value_err)?;
            first[e] = w.step_count() == 0;
            running[e] = run.running(e);
        }
        if let Some(t) = traits {
            t.update(run.worlds(), obs, lat)?;
        }
        Ok(())
    }

    /// Steps every running world with `actions` (`[N]`, each 0, 1 or 2;
    /// ignored where a world has finished), the GIL released.
    fn step(&self, py: Python<'_>, actions: PyArrayLike1<'_, i64, AllowTypeChange>) -> PyResult<()> {
        let acts = actions
            .as_slice()
            .map_err(|e| bad(format!("actions must be a 1-d array: {e}")))?;
        if acts.len() != self.n {
            return Err(bad(format!("{} actions for {} worlds", acts.len(), self.n)));
        }
        let mut inner = self.inner.lock().map_err(|_| bad("the benchmark's lock is poisoned"))?;
        for (e, a) in acts.iter().enumerate() {
            // A finished world's action is ignored, whatever it is.
            inner.actions[e] = match crate::vec_env::ego_action(*a, "world", e) {
                Err(err) if inner.run.running(e) => return Err(err),
                r => r.unwrap_or(0),
            };
        }
        let Inner {
            run,
            social,
            traits,
            actions,
        } = &mut *inner;
        if let Some(t) = traits {
            t.record_actions(actions);
        }
        py.detach(|| run.step(actions, social.as_deref_mut()))
            .map_err(value_err)
    }

    /// Whether every episode has finished.
    fn done(&self) -> PyResult<bool> {
        Ok(self
            .inner
            .lock()
            .map_err(|_| bad("the benchmark's lock is poisoned"))?
            .run
            .is_done())
    }

    /// Episodes finished so far.
    fn finished(&self) -> PyResult<usize> {
        Ok(self
            .inner
            .lock()
            .map_err(|_| bad("the benchmark's lock is poisoned"))?
            .run
            .finished())
    }

    /// The episodes finished so far as `evaluate` reports them.
    fn result<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = self
            .inner
            .lock()
            .map_err(|_| bad("the benchmark's lock is poisoned"))?
            .run
            .result();
        crate::eval::result_dict(py, &r)
    }
}

/// The social sets an ego checkpoint trained among, from its manifest
/// (JSON): `idm` always, its learned set and the sets inside it; the
/// benchmark marks every other set out of distribution.
#[pyfunction]
pub fn trained_sets(manifest: &str) -> PyResult<Vec<String>> {
    let m = tjunction_core::nets::manifest::Manifest::from_json(manifest).map_err(value_err)?;
    Ok(tjunction_policies::eval::cross_eval::trained_sets(&m))
}

/// Draws `rows` (`(ego, social, success, collision, timeout, ood)`) as the
/// stacked bars of `cross_eval.png` into `path`, with each set's
/// clairvoyant ceiling and causal planner's success (`(set, success)`) as
/// lines.
#[pyfunction]
pub fn plot_cross_eval(
    rows: Vec<(String, String, f64, f64, f64, bool)>,
    ceilings: Vec<(String, f64)>,
    causal: Vec<(String, f64)>,
    title: &str,
    path: PathBuf,
) -> PyResult<()> {
    use tjunction_policies::eval::cross_eval::{Bar, plot_bars};
    let bars: Vec<Bar> = rows
        .iter()
        .map(|(ego, social, s, c, t, ood)| Bar {
            ego,
            social,
            ood: *ood,
            rates: [*s, *c, *t],
            sd: None,
        })
        .collect();
    plot_bars(&bars, &ceilings, &causal, title, &path).map_err(value_err)
}

/// A cell of the dial (`tjunction-policies dial`): every social car driven
/// by the learned driver `policy` (meta, meta_wo_guides, a2c, guides) at the
/// fixed β `beta`, sampling as `dial` does.
fn dial_scenario(
    set: &EpisodeSet,
    policy: &str,
    beta: f64,
    store: &Store,
) -> PyResult<(tjunction_core::sim::ScenarioConfig, Option<Box<dyn Policy>>)> {
    let mut cfg = set.scenario();
    let read = |n: &str| store.read(n);
    let sampling = tjunction_policies::eval::dial::dial_sampling(set.seed, false);
    let (mix, p) = tjunction_policies::eval::dial::fixed_beta_driver_from(policy, beta, &read, sampling)
        .map_err(value_err)?
        .ok_or_else(|| bad(format!("the dial's `{policy}` has no driver at β = {beta}")))?;
    cfg.social = mix;
    cfg.validate().map_err(value_err)?;
    Ok((cfg, Some(p)))
}

/// The shipped report `name` (`cross_eval.csv`, `cross_eval_seeds_summary.csv`,
/// `oracle.csv` or `dial.csv`) as it was when the extension was built: the
/// shipped egos' rows and the ceilings a benchmark shows beside a new driver.
#[pyfunction]
pub fn shipped_report(name: &str) -> PyResult<&'static str> {
    match name {
        "cross_eval.csv" => Ok(include_str!("../../policies/reports/cross_eval.csv")),
        "cross_eval_seeds_summary.csv" => Ok(include_str!("../../policies/reports/cross_eval_seeds_summary.csv")),
        "oracle.csv" => Ok(include_str!("../../policies/reports/oracle.csv")),
        "dial.csv" => Ok(include_str!("../../policies/reports/dial.csv")),
        other => Err(bad(format!(
            "no shipped report `{other}` (shipped: cross_eval.csv, cross_eval_seeds_summary.csv, oracle.csv, dial.csv)"
        ))),
    }
}
