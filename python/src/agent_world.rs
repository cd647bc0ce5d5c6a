//! `AgentWorld`: one world in which the caller may act for every agent
//! (the ego and each social car with an external driver), the engine of
//! the PettingZoo environment. Per-slot buffers, allocated once, say who
//! is present, who just entered, each agent's observation, β, reward and
//! whether its episode ended; the Python layer maps slots to agent names.

use crate::config;
use crate::errors::{bad, value_err};
use crate::vec_env::outcome_code;
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;
use tjunction_core::obs::{EGO_OBS_DIM, SOCIAL_OBS_DIM, ego::write_ego_obs, social::write_social_obs};
use tjunction_core::sim::{AgentEvent, Driver, MAX_SOCIAL, N_ACTIONS, N_SLOTS, World};

struct Buffers {
    ego_obs: Py<PyArray1<f32>>,
    social_obs: Py<PyArray1<f32>>,
    present: Py<PyArray1<bool>>,
    external: Py<PyArray1<bool>>,
    spawned: Py<PyArray1<bool>>,
    active: Py<PyArray1<bool>>,
    done: Py<PyArray1<bool>>,
    event: Py<PyArray1<i8>>,
    reward: Py<PyArray1<f32>>,
    beta: Py<PyArray1<f32>>,
}

/// One world whose every agent the caller may drive (see the module docs).
#[pyclass(module = "tjunction._core")]
pub struct AgentWorld {
    world: Mutex<World>,
    bufs: Buffers,
    outcome: Mutex<i8>,
}

impl AgentWorld {
    fn write(&self, py: Python<'_>, w: &World, stepped: bool) -> PyResult<()> {
        let b = &self.bufs;
        let nc = |e: numpy::AsSliceError| bad(format!("a buffer is not contiguous: {e}"));
        let mut ego_obs = b.ego_obs.bind(py).readwrite();
        let mut social_obs = b.social_obs.bind(py).readwrite();
        let mut present = b.present.bind(py).readwrite();
        let mut external = b.external.bind(py).readwrite();
        let mut spawned = b.spawned.bind(py).readwrite();
        let mut active = b.active.bind(py).readwrite();
        let mut done = b.done.bind(py).readwrite();
        let mut event = b.event.bind(py).readwrite();
        let mut reward = b.reward.bind(py).readwrite();
        let mut beta = b.beta.bind(py).readwrite();
        let (ego_obs, social_obs) = (
            ego_obs.as_slice_mut().map_err(nc)?,
            social_obs.as_slice_mut().map_err(nc)?,
        );
        let (present, external, spawned) = (
            present.as_slice_mut().map_err(nc)?,
            external.as_slice_mut().map_err(nc)?,
            spawned.as_slice_mut().map_err(nc)?,
        );
        let (active, done, event) = (
            active.as_slice_mut().map_err(nc)?,
            done.as_slice_mut().map_err(nc)?,
            event.as_slice_mut().map_err(nc)?,
        );
        let (reward, beta) = (reward.as_slice_mut().map_err(nc)?, beta.as_slice_mut().map_err(nc)?);
        write_ego_obs(w, ego_obs).map_err(value_err)?;
        let out = w.last_step();
        for slot in 0..N_SLOTS {
            present[slot] = w.is_present(slot);
            external[slot] = slot > 0 && w.is_present(slot) && w.driver(slot) == Driver::External;
            beta[slot] = if external[slot] { w.beta(slot) as f32 } else { f32::NAN };
            // At reset every present car is new.
            spawned[slot] = if stepped { out.spawned[slot] } else { present[slot] };
            active[slot] = stepped && out.active[slot];
            done[slot] = stepped && out.done[slot];
            reward[slot] = if stepped { out.reward[slot] as f32 } else { 0.0 };
            event[slot] = match (stepped, out.event[slot]) {
                (false, _) | (_, AgentEvent::None) => 0,
                (_, AgentEvent::Goal) => 1,
                (_, AgentEvent::Failed) => 2,
            };
        }
        for k in 0..MAX_SOCIAL {
            let row = &mut social_obs[k * SOCIAL_OBS_DIM..(k + 1) * SOCIAL_OBS_DIM];
            write_social_obs(w, k + 1, row).map_err(value_err)?;
        }
        Ok(())
    }
}

#[pymethods]
impl AgentWorld {
    /// A world of the scenario options `config` (its `learned_prob` is the
    /// share of spawned cars the caller drives; the rest follow their IDM
    /// traits), reset with `seed`.
    #[new]
    #[pyo3(signature = (seed=0, config=None))]
    fn new(py: Python<'_>, seed: u64, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let cfg = config::parse(config)?;
        let world = World::new(cfg, seed).map_err(value_err)?;
        let f = |n: usize| PyArray1::<f32>::zeros(py, n, false).unbind();
        let b = |n: usize| PyArray1::from_vec(py, vec![false; n]).unbind();
        let bufs = Buffers {
            ego_obs: f(EGO_OBS_DIM),
            social_obs: f(MAX_SOCIAL * SOCIAL_OBS_DIM),
            present: b(N_SLOTS),
            external: b(N_SLOTS),
            spawned: b(N_SLOTS),
            active: b(N_SLOTS),
            done: b(N_SLOTS),
            event: PyArray1::from_vec(py, vec![0i8; N_SLOTS]).unbind(),
            reward: f(N_SLOTS),
            beta: f(N_SLOTS),
        };
        let me = Self {
            world: Mutex::new(world),
            bufs,
            outcome: Mutex::new(-1),
        };
        {
            let w = me.world.lock().map_err(|_| bad("lock poisoned"))?;
            me.write(py, &w, false)?;
        }
        Ok(me)
    }

    /// The per-slot buffers (slot 0 the ego, 1..=12 the social slots):
    /// `ego_obs` `[64]`, `social_obs` `[12·95]` (slot k + 1 at row k),
    /// `present`, `external` (driven by the caller), `spawned` (a new car
    /// entered), `active` (held an agent when the last step began), `done`,
    /// `event` (0 none, 1 goal, 2 failed), `reward` (r⁰ for the ego,
    /// r^i + β·r⁰ for a social car), `beta` (NaN for IDM cars), all `[13]`.
    fn buffers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let b = &self.bufs;
        d.set_item("ego_obs", b.ego_obs.bind(py))?;
        d.set_item("social_obs", b.social_obs.bind(py))?;
        d.set_item("present", b.present.bind(py))?;
        d.set_item("external", b.external.bind(py))?;
        d.set_item("spawned", b.spawned.bind(py))?;
        d.set_item("active", b.active.bind(py))?;
        d.set_item("done", b.done.bind(py))?;
        d.set_item("event", b.event.bind(py))?;
        d.set_item("reward", b.reward.bind(py))?;
        d.set_item("beta", b.beta.bind(py))?;
        Ok(d)
    }

    /// Resets the world with `seed`.
    fn reset(&self, py: Python<'_>, seed: u64) -> PyResult<()> {
        let mut w = self.world.lock().map_err(|_| bad("lock poisoned"))?;
        w.reset(seed);
        *self.outcome.lock().map_err(|_| bad("lock poisoned"))? = -1;
        self.write(py, &w, false)
    }

    /// Steps with the ego's action and one action per social slot
    /// (`[12]`; entries of slots the caller does not drive are ignored).
    /// Returns whether the episode ended.
    fn step(
        &self,
        py: Python<'_>,
        ego_action: i64,
        social_actions: PyArrayLike1<'_, i64, AllowTypeChange>,
    ) -> PyResult<bool> {
        let acts = social_actions
            .as_slice()
            .map_err(|e| bad(format!("social actions must be a 1-d array: {e}")))?;
        if acts.len() != MAX_SOCIAL {
            return Err(bad(format!(
                "{} social actions, expected {MAX_SOCIAL} (one per slot)",
                acts.len()
            )));
        }
        let check = |a: i64, who: &str| -> PyResult<u8> {
            if (0..N_ACTIONS as i64).contains(&a) {
                Ok(a as u8)
            } else {
                Err(bad(format!(
                    "action {a} of {who} is not one of 0, 1, 2 (desired speed 0, 0.5, 3 m/s)"
                )))
            }
        };
        let ego = check(ego_action, "the ego")?;
        let mut social = [0u8; MAX_SOCIAL];
        for (k, a) in acts.iter().enumerate() {
            social[k] = check(*a, &format!("slot {}", k + 1))?;
        }
        let mut w = self.world.lock().map_err(|_| bad("lock poisoned"))?;
        if w.is_done() {
            return Err(bad("the episode has ended: call reset() first"));
        }
        let out = w.step(ego, &social).map_err(value_err)?;
        let ended = out.episode_done;
        *self.outcome.lock().map_err(|_| bad("lock poisoned"))? = outcome_code(out.outcome);
        self.write(py, &w, true)?;
        Ok(ended)
    }

    /// How the episode ended (−1 running, 0 success, 1 collision, 2
    /// off-road, 3 timeout, 4 deadlock).
    #[getter]
    fn outcome(&self) -> PyResult<i8> {
        Ok(*self.outcome.lock().map_err(|_| bad("lock poisoned"))?)
    }

    /// Steps simulated in this episode.
    #[getter]
    fn step_count(&self) -> PyResult<u32> {
        Ok(self.world.lock().map_err(|_| bad("lock poisoned"))?.step_count())
    }

    /// The world's pinned state hash (for determinism checks).
    fn state_hash(&self) -> PyResult<u64> {
        Ok(self.world.lock().map_err(|_| bad("lock poisoned"))?.state_hash())
    }
}
