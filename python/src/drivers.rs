//! The drivers a Python environment runs inside Rust: the learned social
//! set that drives the cars with external drivers, and the trait inference
//! that fills the ego's optional `latents` observation.

use crate::errors::{agent_err, bad, value_err};
use crate::store::Store;
use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use pyo3::prelude::*;
use tjunction_core::agents::{EgoModel, EgoModelConfig, LabelTracker, Policy, TraitTracker};
use tjunction_core::nets::inputs::LATENT_DIM;
use tjunction_core::nets::stg_infer::StgInference;
use tjunction_core::nets::vae::{Vae, VaeConfig};
use tjunction_core::obs::EGO_OBS_DIM;
use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig, World};

/// The social sets an environment accepts.
pub fn social_set_names() -> Vec<&'static str> {
    let mut v = vec!["idm"];
    v.extend_from_slice(tjunction_policies::drivers::SOCIAL_SETS);
    v
}

/// Makes `cfg`'s cars the social set `name` and returns its policy (none
/// for `idm`). A learned set's β distribution replaces `cfg`'s unless
/// `keep_beta` (the caller gave one).
pub fn social_set(
    name: &str,
    store: &Store,
    seed: u64,
    cfg: &mut ScenarioConfig,
    keep_beta: bool,
) -> PyResult<Option<Box<dyn Policy>>> {
    if name == "idm" {
        if cfg.social.learned_prob > 0.0 {
            return Err(bad(
                "learned_prob > 0 needs a learned social set to drive those cars (social='meta', ...); the IDM set has none",
            ));
        }
        return Ok(None);
    }
    if !tjunction_policies::drivers::SOCIAL_SETS.contains(&name) {
        return Err(bad(format!(
            "unknown social set `{name}` (available: {})",
            social_set_names().join(", ")
        )));
    }
    let read = |n: &str| store.read(n);
    let (mix, policy) = tjunction_policies::drivers::social_set_from(name, &read, seed).map_err(value_err)?;
    let beta = cfg.social.beta.clone();
    cfg.social = mix;
    if keep_beta {
        cfg.social.beta = beta;
    }
    cfg.validate().map_err(value_err)?;
    Ok(Some(policy))
}

/// Trait inference for the ego's `latents` observation.
pub enum Traits {
    /// A trait VAE: the latent mean of each car's history window,
    /// refreshed every `refresh_every` steps (Liu et al. 2022).
    Vae {
        /// The encoder.
        vae: Box<Vae>,
        /// The latents per world and slot.
        tracker: TraitTracker,
        /// Steps between refreshes.
        refresh_every: u32,
    },
    /// The supervised trait classifier of Ma et al. 2020: argmax one-hot labels.
    Labels {
        /// The classifier.
        infer: Box<StgInference>,
        /// Its recurrent state per world.
        tracker: LabelTracker,
        /// The ego observations it reads.
        rows: Vec<f32>,
    },
}

impl Traits {
    /// The trait inference of checkpoint `name`: an ego checkpoint (its
    /// VAE or classifier) or a `vae` checkpoint, for `n` worlds.
    pub fn load(name: &str, store: &Store, n: usize) -> PyResult<Self> {
        let (manifest, bytes) = store.read(name).map_err(value_err)?;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let load = |what: &str, e: String| bad(format!("checkpoint `{name}`: {what}: {e}"));
        match manifest.kind.as_str() {
            "vae" => {
                let cfg: VaeConfig = serde_json::from_value(manifest.model.clone())
                    .map_err(|e| load("bad VAE description in the manifest", e.to_string()))?;
                let mut vae = Vae::new(cfg, vb).map_err(|e| load("building the VAE", e.to_string()))?;
                tjunction_core::nets::checkpoint::load_into(&varmap, &bytes)
                    .map_err(|e| load("loading the weights", e.to_string()))?;
                // Loaded for good: pack the encoder's weights once.
                vae.freeze().map_err(|e| load("packing the weights", e.to_string()))?;
                Ok(Traits::Vae {
                    vae: Box::new(vae),
                    tracker: TraitTracker::new(n, 20),
                    refresh_every: 20,
                })
            }
            "ego" => {
                let cfg: EgoModelConfig = serde_json::from_value(manifest.model.clone())
                    .map_err(|e| load("bad model description in the manifest", e.to_string()))?;
                let mut model = EgoModel::new(&cfg, vb).map_err(|e| load("building the model", e.to_string()))?;
                tjunction_core::nets::checkpoint::load_into(&varmap, &bytes)
                    .map_err(|e| load("loading the weights", e.to_string()))?;
                model.freeze().map_err(|e| load("packing the weights", e.to_string()))?;
                if let Some(vae) = model.vae {
                    Ok(Traits::Vae {
                        vae: Box::new(vae),
                        tracker: TraitTracker::new(n, cfg.refresh_every),
                        refresh_every: cfg.refresh_every,
                    })
                } else if let Some(infer) = model.infer {
                    let state = infer.state_dim();
                    Ok(Traits::Labels {
                        infer: Box::new(infer),
                        tracker: LabelTracker::new(n, state),
                        rows: vec![0.0; n * EGO_OBS_DIM],
                    })
                } else {
                    Err(bad(format!(
                        "ego `{name}` infers no traits: leave `latents` unset for it"
                    )))
                }
            }
            other => Err(bad(format!(
                "checkpoint `{name}` is a `{other}`: latents come from an ego checkpoint or a `vae`"
            ))),
        }
    }

    /// Brings the latents up to date with `worlds` (whose ego observation
    /// rows are `ego_rows`) and writes them to `out` (`[n × 12 × 2]`).
    pub fn update(&mut self, worlds: &[World], ego_rows: &[f32], out: &mut [f32]) -> PyResult<()> {
        let dev = Device::Cpu;
        let z: &[f32] = match self {
            Traits::Vae { vae, tracker, .. } => {
                tracker.update(worlds, Some(vae), &dev).map_err(agent_err)?;
                tracker.latents()
            }
            Traits::Labels {
                infer, tracker, rows, ..
            } => {
                rows.copy_from_slice(ego_rows);
                tracker.update(worlds, rows, infer, &dev).map_err(agent_err)?;
                tracker.labels()
            }
        };
        if z.len() != out.len() || out.len() != worlds.len() * MAX_SOCIAL * LATENT_DIM {
            return Err(bad("latents buffer has the wrong length"));
        }
        out.copy_from_slice(z);
        Ok(())
    }

    /// Notes the ego's actions (the classifier reads the previous action).
    pub fn record_actions(&mut self, actions: &[u8]) {
        if let Traits::Labels { tracker, .. } = self {
            tracker.record_actions(actions);
        }
    }
}
