//! `ObsPolicy`: a shipped (or the caller's) checkpoint acting on batches of
//! observations, as a Python user feeds them, with its recurrent state
//! passed in and returned (one row per agent; zeros start an episode).
//!
//! An ego reads its observation rows `[B, 64]` and, where it infers
//! traits, the `latents` `[B, 24]` an environment made with that ego's
//! trait inference provides; a social driver reads its rows `[B, 95]` and
//! each agent's own β `[B]` (an A2C set picks, per row, the network whose
//! β is nearest).

use crate::errors::{agent_err, bad, value_err};
use crate::store::Store;
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::path::PathBuf;
use tjunction_core::agents::learned_social::{SOCIAL_KINDS, SocialModelConfig, SocialNet, step_rows};
use tjunction_core::agents::{EgoModel, EgoModelConfig, Sampling};
use tjunction_core::nets::inputs::{LATENT_DIM, ego_inputs};
use tjunction_core::nets::policy_net::PolicyNet;
use tjunction_core::obs::{EGO_OBS_DIM, SOCIAL_OBS_DIM};
use tjunction_core::sim::{MAX_SOCIAL, N_ACTIONS};

enum Model {
    Ego {
        policy: Box<PolicyNet>,
        infers_traits: bool,
    },
    Social {
        nets: Vec<SocialNet>,
    },
}

/// A checkpoint acting on observation batches (see the module docs).
#[pyclass(module = "tjunction._core")]
pub struct ObsPolicy {
    name: String,
    kind: String,
    model: Model,
    hidden: usize,
}

type StepOut<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
);

fn net(e: candle_core::Error) -> PyErr {
    pyo3::exceptions::PyRuntimeError::new_err(format!("network error: {e}"))
}

fn load_social(store: &Store, name: &str) -> PyResult<SocialNet> {
    let (m, bytes) = store.read(name).map_err(value_err)?;
    if !SOCIAL_KINDS.contains(&m.kind.as_str()) {
        return Err(bad(format!(
            "checkpoint `{name}` is a `{}`, not a social driver",
            m.kind
        )));
    }
    let cfg: SocialModelConfig = serde_json::from_value(m.model.clone()).map_err(|e| {
        bad(format!(
            "checkpoint `{name}`: bad model description in the manifest: {e}"
        ))
    })?;
    SocialNet::from_bytes(name, &cfg, &bytes).map_err(value_err)
}

#[pymethods]
impl ObsPolicy {
    /// Loads checkpoint `name` (an ego, a social driver, or `a2c_u-3_3` /
    /// `a2c_u-1_3` for the set of A2C drivers of those β) from
    /// `checkpoints` (default: the shipped ones).
    #[new]
    #[pyo3(signature = (name, checkpoints=None))]
    fn new(name: &str, checkpoints: Option<PathBuf>) -> PyResult<Self> {
        let store = Store::new(checkpoints);
        let a2c_set = |lo: i32, hi: i32| -> PyResult<Model> {
            let nets = (lo..=hi)
                .map(|b| load_social(&store, &tjunction_policies::drivers::a2c_name(b)))
                .collect::<PyResult<Vec<_>>>()?;
            Ok(Model::Social { nets })
        };
        let (kind, model) = match name {
            "a2c_u-3_3" => ("social_a2c".to_string(), a2c_set(-3, 3)?),
            "a2c_u-1_3" => ("social_a2c".to_string(), a2c_set(-1, 3)?),
            _ => {
                let (m, bytes) = store.read(name).map_err(value_err)?;
                if m.kind == "ego" {
                    let cfg: EgoModelConfig = serde_json::from_value(m.model.clone()).map_err(|e| {
                        bad(format!(
                            "checkpoint `{name}`: bad model description in the manifest: {e}"
                        ))
                    })?;
                    let varmap = VarMap::new();
                    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
                    let model = EgoModel::new(&cfg, vb).map_err(|e| bad(format!("checkpoint `{name}`: {e}")))?;
                    tjunction_core::nets::checkpoint::load_into(&varmap, &bytes)
                        .map_err(|e| bad(format!("checkpoint `{name}`: {e}")))?;
                    let infers_traits = model.vae.is_some() || model.infer.is_some();
                    (
                        "ego".to_string(),
                        Model::Ego {
                            policy: Box::new(model.policy),
                            infers_traits,
                        },
                    )
                } else {
                    let kind = m.kind.clone();
                    (
                        kind,
                        Model::Social {
                            nets: vec![load_social(&store, name)?],
                        },
                    )
                }
            }
        };
        let hidden = match &model {
            Model::Ego { policy, .. } => policy.hidden(),
            Model::Social { nets } => nets.first().map_or(0, |n| n.net.hidden()),
        };
        Ok(Self {
            name: name.to_string(),
            kind,
            model,
            hidden,
        })
    }

    /// The checkpoint's name.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// `ego` or the social kind (`social_meta`, `social_guides`, `social_a2c`).
    #[getter]
    fn kind(&self) -> &str {
        &self.kind
    }

    /// Width of the recurrent state per agent.
    #[getter]
    fn hidden_size(&self) -> usize {
        self.hidden
    }

    /// Whether an ego reads `latents` (it infers traits).
    #[getter]
    fn needs_latents(&self) -> bool {
        matches!(
            self.model,
            Model::Ego {
                infers_traits: true,
                ..
            }
        )
    }

    /// One step for `B` agents: observation rows, the ego's `latents`
    /// `[B, 24]` or the social agents' `beta` `[B]`, and the state `[B, H]`.
    /// Returns the greedy actions `[B]`, the action probabilities `[B, 3]`
    /// and the new state.
    #[pyo3(signature = (rows, state, latents=None, beta=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        rows: PyReadonlyArray2<'py, f32>,
        state: PyReadonlyArray2<'py, f32>,
        latents: Option<PyReadonlyArray2<'py, f32>>,
        beta: Option<PyReadonlyArray1<'py, f32>>,
    ) -> PyResult<StepOut<'py>> {
        let [b, d] = [rows.shape()[0], rows.shape()[1]];
        if state.shape() != [b, self.hidden] {
            return Err(bad(format!(
                "state has shape {:?}, expected [{b}, {}] (zeros start an episode)",
                state.shape(),
                self.hidden
            )));
        }
        let dev = Device::Cpu;
        let rows_v: Vec<f32> = rows.as_array().iter().copied().collect();
        let state_v: Vec<f32> = state.as_array().iter().copied().collect();
        let (probs, hidden): (Vec<[f32; N_ACTIONS]>, Vec<f32>) = match &self.model {
            Model::Ego { policy, infers_traits } => {
                if d != EGO_OBS_DIM {
                    return Err(bad(format!("an ego reads rows of {EGO_OBS_DIM}, got {d}")));
                }
                let z: Vec<f32> = match (&latents, infers_traits) {
                    (Some(l), _) => {
                        if l.shape() != [b, MAX_SOCIAL * LATENT_DIM] {
                            return Err(bad(format!(
                                "latents have shape {:?}, expected [{b}, {}]",
                                l.shape(),
                                MAX_SOCIAL * LATENT_DIM
                            )));
                        }
                        l.as_array().iter().copied().collect()
                    }
                    (None, true) => {
                        return Err(bad(format!(
                            "`{}` infers traits: give it the observation's `latents` (make the environment with latents=\"{}\")",
                            self.name, self.name
                        )));
                    }
                    (None, false) => vec![0.0; b * MAX_SOCIAL * LATENT_DIM],
                };
                let out = py.detach(|| -> candle_core::Result<(Vec<Vec<f32>>, Vec<f32>)> {
                    let r = Tensor::from_vec(rows_v, (b, EGO_OBS_DIM), &dev)?;
                    let z = Tensor::from_vec(z, (b, MAX_SOCIAL * LATENT_DIM), &dev)?;
                    let h0 = Tensor::from_vec(state_v, (b, self.hidden), &dev)?;
                    let o = policy.step(&ego_inputs(&r, &z)?, &h0)?;
                    let p = candle_nn::ops::softmax_last_dim(&o.logits)?;
                    Ok((p.to_vec2()?, o.hidden.flatten_all()?.to_vec1()?))
                });
                let (p, hidden) = out.map_err(net)?;
                if p.iter()
                    .any(|r| r.len() != N_ACTIONS || r.iter().any(|v| !v.is_finite()))
                {
                    return Err(pyo3::exceptions::PyRuntimeError::new_err(
                        "network error: the policy produced non-finite probabilities",
                    ));
                }
                (p.into_iter().map(|r| [r[0], r[1], r[2]]).collect::<Vec<_>>(), hidden)
            }
            Model::Social { nets } => {
                if d != SOCIAL_OBS_DIM {
                    return Err(bad(format!("a social driver reads rows of {SOCIAL_OBS_DIM}, got {d}")));
                }
                let beta = beta.ok_or_else(|| bad("a social driver needs each agent's `beta`"))?;
                let betas: Vec<f32> = beta.as_array().iter().copied().collect();
                if betas.len() != b {
                    return Err(bad(format!("{} β values for {b} rows", betas.len())));
                }
                if let Some(x) = betas
                    .iter()
                    .find(|x| !x.is_finite() || x.abs() as f64 > tjunction_core::sim::config::BETA_LIMIT)
                {
                    return Err(bad(format!(
                        "β = {x} is out of range (|β| ≤ {})",
                        tjunction_core::sim::config::BETA_LIMIT
                    )));
                }
                let idx: Vec<usize> = (0..b).collect();
                let step = py
                    .detach(|| step_rows(nets, &rows_v, &state_v, &betas, &idx, &dev))
                    .map_err(agent_err)?;
                (step.probs, step.hidden)
            }
        };
        // Greedy, as every shipped driver acts in evaluation.
        let actions: Vec<i64> = probs.iter().map(|p| i64::from(Sampling::Greedy.pick(p))).collect();
        let probs: Vec<f32> = probs.into_iter().flatten().collect();
        let probs = PyArray1::from_vec(py, probs).reshape([b, N_ACTIONS])?;
        let hidden = PyArray1::from_vec(py, hidden).reshape([b, self.hidden])?;
        Ok((PyArray1::from_vec(py, actions), probs, hidden))
    }
}
