//! `VecEnv`: N worlds of one ego each, stepped in one call with the GIL
//! released, writing into numpy buffers allocated once at construction.
//!
//! Autoreset follows Gymnasium's `NEXT_STEP` mode: the step that ends an
//! episode returns its last observation with `terminated` or `truncated`
//! set; the next step resets that world instead of stepping it (its action
//! is ignored) and returns the first observation with reward 0. World `e`
//! seeded `s_e` plays the world seeded `s_e` first and then its `k`-th
//! episode with seed `derive_seed(s_e, k)` ([`episode_seed`]), so a world
//! of the batch replays exactly as a single environment seeded `s_e` does.

use crate::config;
use crate::drivers::{Traits, social_set};
use crate::errors::{agent_err, bad, value_err};
use crate::store::Store;
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Mutex;
use tjunction_core::agents::{Policy, Sampling};
use tjunction_core::nets::inputs::LATENT_DIM;
use tjunction_core::obs::{EGO_OBS_DIM, ego::write_ego_obs};
use tjunction_core::rng::Rng;
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{Driver, MAX_SOCIAL, N_ACTIONS, Outcome, World};

/// The outcome codes of the `outcome` buffer.
pub fn outcome_code(o: Option<Outcome>) -> i8 {
    match o {
        None => -1,
        Some(Outcome::Success) => 0,
        Some(Outcome::Collision) => 1,
        Some(Outcome::OffRoad) => 2,
        Some(Outcome::Timeout) => 3,
        Some(Outcome::Deadlock) => 4,
    }
}

/// Ego action `a` as the simulator takes it, or, out of 0, 1, 2, an error
/// naming it and where it was given (`what` `e`: "env 3").
pub fn ego_action(a: i64, what: &str, e: usize) -> PyResult<u8> {
    if (0..N_ACTIONS as i64).contains(&a) {
        Ok(a as u8)
    } else {
        Err(bad(format!(
            "action {a} of {what} {e} is not one of 0, 1, 2 (desired speed 0, 0.5, 3 m/s)"
        )))
    }
}

/// The world seed of episode `k` of the stream seeded `s`: `s` itself
/// first (so `reset(seed=s)` plays the world seeded `s`, as the evaluator's
/// episodes are), then `derive_seed(s, k)`.
pub fn episode_seed(s: u64, k: u64) -> u64 {
    if k == 0 { s } else { derive_seed(s, k) }
}

/// The sampler of the learned cars' actions in a world reset with `seed`.
fn sampler(seed: u64) -> Sampling {
    Sampling::Sample(Rng::new(derive_seed(seed, 0x50C1_A15E)))
}

/// The state that moves with every step (behind a mutex, so the class is
/// shareable across Python threads; the GIL is released while it steps).
struct Inner {
    worlds: Vec<World>,
    social: Option<Box<dyn Policy>>,
    traits: Option<Traits>,
    seeds: Vec<u64>,
    episode: Vec<u64>,
    needs_reset: Vec<bool>,
    ego_actions: Vec<u8>,
    social_actions: Vec<u8>,
    stepped: Vec<bool>,
    // Each world's own sampler of the learned cars' actions, reseeded with
    // the world, so a world's episode does not depend on its neighbours.
    samplers: Vec<Sampling>,
}

/// The numpy buffers, allocated once.
struct Buffers {
    obs: Py<PyArray1<f32>>,
    latents: Py<PyArray1<f32>>,
    reward: Py<PyArray1<f32>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    outcome: Py<PyArray1<i8>>,
    episode_step: Py<PyArray1<i32>>,
    betas: Py<PyArray1<f32>>,
}

/// N worlds with one ego each (see the module docs).
#[pyclass(module = "tjunction._core")]
pub struct VecEnv {
    inner: Mutex<Inner>,
    bufs: Buffers,
    n: usize,
    has_latents: bool,
}

/// The mutable slices of the buffers for one step.
struct Out<'a> {
    obs: &'a mut [f32],
    latents: &'a mut [f32],
    reward: &'a mut [f32],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    outcome: &'a mut [i8],
    episode_step: &'a mut [i32],
    betas: &'a mut [f32],
}

impl Inner {
    fn reset_world(&mut self, e: usize) {
        let seed = episode_seed(self.seeds[e], self.episode[e]);
        self.worlds[e].reset(seed);
        self.samplers[e] = sampler(seed);
        self.needs_reset[e] = false;
    }

    /// Writes world `e`'s observation and info.
    fn observe_one(w: &World, e: usize, out: &mut Out<'_>) -> PyResult<()> {
        write_ego_obs(w, &mut out.obs[e * EGO_OBS_DIM..(e + 1) * EGO_OBS_DIM]).map_err(value_err)?;
        out.episode_step[e] = w.step_count() as i32;
        for k in 0..MAX_SOCIAL {
            let slot = k + 1;
            out.betas[e * MAX_SOCIAL + k] = if w.is_present(slot) && w.driver(slot) == Driver::External {
                w.beta(slot) as f32
            } else {
                f32::NAN
            };
        }
        Ok(())
    }

    /// Writes the latents of every world (one batched encoder call).
    fn observe_traits(&mut self, out: &mut Out<'_>) -> PyResult<()> {
        if let Some(t) = &mut self.traits {
            t.update(&self.worlds, out.obs, out.latents)?;
        }
        Ok(())
    }

    fn reset(&mut self, seeds: Option<Vec<u64>>, out: &mut Out<'_>) -> PyResult<()> {
        let n = self.worlds.len();
        match seeds {
            Some(s) => {
                self.seeds = s;
                self.episode.fill(0);
            }
            None => self.episode.iter_mut().for_each(|k| *k += 1),
        }
        for e in 0..n {
            self.reset_world(e);
        }
        out.reward.fill(0.0);
        out.terminated.fill(false);
        out.truncated.fill(false);
        out.outcome.fill(-1);
        for (e, w) in self.worlds.iter().enumerate() {
            Self::observe_one(w, e, out)?;
        }
        self.observe_traits(out)
    }

    fn step(&mut self, actions: &[i64], out: &mut Out<'_>) -> PyResult<()> {
        let n = self.worlds.len();
        for (e, a) in actions.iter().enumerate() {
            self.ego_actions[e] = ego_action(*a, "env", e)?;
        }
        for e in 0..n {
            self.stepped[e] = !self.needs_reset[e];
            if self.needs_reset[e] {
                self.episode[e] += 1;
                self.reset_world(e);
            }
        }
        if let Some(t) = &mut self.traits {
            t.record_actions(&self.ego_actions);
        }
        if let Some(s) = &mut self.social {
            s.act(&self.worlds, &mut self.social_actions).map_err(agent_err)?;
            // The policy's own draws come from one generator shared by the
            // batch; draw again from each world's.
            // (`probs` is there exactly for the cars it drove in this call.)
            for e in (0..n).filter(|&e| self.stepped[e]) {
                for k in 0..MAX_SOCIAL {
                    if let Some(p) = s.probs(e, k + 1) {
                        self.social_actions[e * MAX_SOCIAL + k] = self.samplers[e].pick(&p);
                    }
                }
            }
        }
        // Step and observe each world in one pass (the worlds of a large
        // batch do not stay in cache between two passes).
        for e in 0..n {
            out.reward[e] = 0.0;
            out.terminated[e] = false;
            out.truncated[e] = false;
            out.outcome[e] = -1;
            if self.stepped[e] {
                let acts = &self.social_actions[e * MAX_SOCIAL..(e + 1) * MAX_SOCIAL];
                let step = self.worlds[e].step(self.ego_actions[e], acts).map_err(value_err)?;
                out.reward[e] = step.reward[0] as f32;
                if let Some(o) = step.outcome {
                    out.outcome[e] = outcome_code(Some(o));
                    out.truncated[e] = o == Outcome::Timeout;
                    out.terminated[e] = o != Outcome::Timeout;
                    self.needs_reset[e] = true;
                }
            }
            Self::observe_one(&self.worlds[e], e, out)?;
        }
        self.observe_traits(out)
    }
}

impl VecEnv {
    fn with_out<R>(&self, py: Python<'_>, f: impl FnOnce(&mut Inner, &mut Out<'_>) -> PyResult<R> + Send) -> PyResult<R>
    where
        R: Send,
    {
        let b = &self.bufs;
        let mut obs = b.obs.bind(py).readwrite();
        let mut latents = b.latents.bind(py).readwrite();
        let mut reward = b.reward.bind(py).readwrite();
        let mut terminated = b.terminated.bind(py).readwrite();
        let mut truncated = b.truncated.bind(py).readwrite();
        let mut outcome = b.outcome.bind(py).readwrite();
        let mut episode_step = b.episode_step.bind(py).readwrite();
        let mut betas = b.betas.bind(py).readwrite();
        let slice = |e: numpy::AsSliceError| bad(format!("a buffer is not contiguous: {e}"));
        let mut out = Out {
            obs: obs.as_slice_mut().map_err(slice)?,
            latents: latents.as_slice_mut().map_err(slice)?,
            reward: reward.as_slice_mut().map_err(slice)?,
            terminated: terminated.as_slice_mut().map_err(slice)?,
            truncated: truncated.as_slice_mut().map_err(slice)?,
            outcome: outcome.as_slice_mut().map_err(slice)?,
            episode_step: episode_step.as_slice_mut().map_err(slice)?,
            betas: betas.as_slice_mut().map_err(slice)?,
        };
        let inner = &self.inner;
        py.detach(move || {
            let mut guard = inner
                .lock()
                .map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("the environment's lock is poisoned"))?;
            f(&mut guard, &mut out)
        })
    }
}

#[pymethods]
impl VecEnv {
    /// `num_envs` worlds seeded `seed + e`, their social cars from the
    /// social set `social` (`idm` or a learned set), the scenario options
    /// `config` (see `tjunction._core.SCENARIO_KEYS`), checkpoints from
    /// `checkpoints` (default: the shipped ones), and the ego's `latents`
    /// from the trait inference of checkpoint `latents` (default: none).
    #[new]
    #[pyo3(signature = (num_envs, seed=0, social="idm", config=None, checkpoints=None, latents=None))]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        seed: u64,
        social: &str,
        config: Option<&Bound<'_, PyDict>>,
        checkpoints: Option<PathBuf>,
        latents: Option<&str>,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(bad("num_envs must be at least 1"));
        }
        let keep_beta = config.is_some_and(|c| c.contains("beta").unwrap_or(false));
        let mut cfg = config::parse(config)?;
        let store = Store::new(checkpoints);
        let social = social_set(social, &store, derive_seed(seed, 0x50C1), &mut cfg, keep_beta)?;
        let traits = latents.map(|name| Traits::load(name, &store, num_envs)).transpose()?;
        let seeds: Vec<u64> = (0..num_envs as u64).map(|e| seed.wrapping_add(e)).collect();
        let mut worlds = seeds
            .iter()
            .map(|s| World::new(cfg.clone(), *s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(value_err)?;
        // Only the trait inference reads the history: without latents
        // nothing does, so the worlds skip recording it.
        if traits.is_none() {
            worlds.iter_mut().for_each(|w| w.set_history(false));
        }
        let n = num_envs;
        let samplers = seeds.iter().map(|s| sampler(*s)).collect();
        let has_latents = traits.is_some();
        let bufs = Buffers {
            obs: PyArray1::zeros(py, n * EGO_OBS_DIM, false).unbind(),
            latents: PyArray1::zeros(py, if has_latents { n * MAX_SOCIAL * LATENT_DIM } else { 0 }, false).unbind(),
            reward: PyArray1::zeros(py, n, false).unbind(),
            terminated: PyArray1::from_vec(py, vec![false; n]).unbind(),
            truncated: PyArray1::from_vec(py, vec![false; n]).unbind(),
            outcome: PyArray1::from_vec(py, vec![-1i8; n]).unbind(),
            episode_step: PyArray1::zeros(py, n, false).unbind(),
            betas: PyArray1::from_vec(py, vec![f32::NAN; n * MAX_SOCIAL]).unbind(),
        };
        Ok(Self {
            inner: Mutex::new(Inner {
                worlds,
                social,
                traits,
                seeds,
                episode: vec![0; n],
                needs_reset: vec![false; n],
                ego_actions: vec![0; n],
                social_actions: vec![0; n * MAX_SOCIAL],
                stepped: vec![false; n],
                samplers,
            }),
            bufs,
            n,
            has_latents,
        })
    }

    /// Number of worlds.
    #[getter]
    fn num_envs(&self) -> usize {
        self.n
    }

    /// Whether the observation has latents.
    #[getter]
    fn has_latents(&self) -> bool {
        self.has_latents
    }

    /// The buffers every call writes (flat; the Python layer shapes views):
    /// `obs` `[N·64]`, `latents` `[N·24]` (empty without latents),
    /// `reward`, `terminated`, `truncated`, `outcome` (−1 running, 0
    /// success, 1 collision, 2 off-road, 3 timeout, 4 deadlock),
    /// `episode_step` `[N]`, `betas` `[N·12]` (NaN where no car has an
    /// external driver).
    fn buffers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let b = &self.bufs;
        d.set_item("obs", b.obs.bind(py))?;
        d.set_item("latents", b.latents.bind(py))?;
        d.set_item("reward", b.reward.bind(py))?;
        d.set_item("terminated", b.terminated.bind(py))?;
        d.set_item("truncated", b.truncated.bind(py))?;
        d.set_item("outcome", b.outcome.bind(py))?;
        d.set_item("episode_step", b.episode_step.bind(py))?;
        d.set_item("betas", b.betas.bind(py))?;
        Ok(d)
    }

    /// Starts a new episode in every world: with `seeds` (one per world),
    /// each world's stream restarts from its seed; without, each world
    /// plays the next episode of its stream.
    #[pyo3(signature = (seeds=None))]
    fn reset(&self, py: Python<'_>, seeds: Option<Vec<u64>>) -> PyResult<()> {
        if let Some(s) = &seeds
            && s.len() != self.n
        {
            return Err(bad(format!("{} seeds for {} environments", s.len(), self.n)));
        }
        self.with_out(py, move |inner, out| inner.reset(seeds, out))
    }

    /// Steps every world with the ego actions `actions` (`[N]`, each 0, 1
    /// or 2); worlds whose episode ended in the last step are reset instead.
    fn step(&self, py: Python<'_>, actions: PyArrayLike1<'_, i64, AllowTypeChange>) -> PyResult<()> {
        let acts = actions
            .as_slice()
            .map_err(|e| bad(format!("actions must be a 1-d array: {e}")))?;
        if acts.len() != self.n {
            return Err(bad(format!("{} actions for {} environments", acts.len(), self.n)));
        }
        self.with_out(py, move |inner, out| inner.step(acts, out))
    }

    /// Steps every world once per row of `actions` (`[T, N]`), all inside
    /// one call, and returns the seconds the steps took, timed in Rust: the
    /// Rust step alone, which `python -m tjunction.bench` sets against the
    /// same steps taken one call at a time from Python.
    fn step_block(&self, py: Python<'_>, actions: PyReadonlyArray2<'_, i64>) -> PyResult<f64> {
        let shape = actions.shape().to_vec();
        if shape.len() != 2 || shape[1] != self.n {
            return Err(bad(format!(
                "actions of shape {shape:?} for {} environments: expected [T, {}]",
                self.n, self.n
            )));
        }
        let acts = actions
            .as_slice()
            .map_err(|e| bad(format!("actions must be a contiguous array: {e}")))?;
        self.with_out(py, move |inner, out| {
            let t0 = std::time::Instant::now();
            for row in acts.chunks_exact(shape[1]) {
                inner.step(row, out)?;
            }
            Ok(t0.elapsed().as_secs_f64())
        })
    }

    /// World `e` drawn as an `height × width × 3` RGB frame in the viewer's
    /// colours (mirrored in x, as the viewer shows it, unless `mirror` is
    /// false), on the CPU.
    #[pyo3(signature = (e, width=600, height=252, mirror=true))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        e: usize,
        width: usize,
        height: usize,
        mirror: bool,
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        if width == 0 || height == 0 || width > 8192 || height > 8192 {
            return Err(bad(format!(
                "a frame of {width} × {height} pixels: each side must be 1 to 8192"
            )));
        }
        let inner = self
            .inner
            .lock()
            .map_err(|_| bad("the environment's lock is poisoned"))?;
        let w = inner
            .worlds
            .get(e)
            .ok_or_else(|| bad(format!("no environment {e} (there are {})", self.n)))?;
        let mut px = vec![0u8; width * height * 3];
        tjunction_core::frame::draw(w, width, height, mirror, &mut px).map_err(value_err)?;
        let arr = PyArray1::from_vec(py, px);
        arr.reshape([height, width, 3])
    }

    /// The pinned state hash of world `e` (for determinism checks).
    fn state_hash(&self, e: usize) -> PyResult<u64> {
        let inner = self
            .inner
            .lock()
            .map_err(|_| bad("the environment's lock is poisoned"))?;
        inner
            .worlds
            .get(e)
            .map(World::state_hash)
            .ok_or_else(|| bad(format!("no environment {e} (there are {})", self.n)))
    }
}
