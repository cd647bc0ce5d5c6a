//! The ego trainer's model and optimisers ([`EgoTrainer`]), and the trait
//! VAE it may carry ([`load_vae`]).

use super::ma2020::LabelLearner;
use crate::checkpoint;
use crate::train::adam::Adam;
use crate::train::vars::{detached_net, trainable};
use anyhow::{Context, Result};
use candle_core::{DType, Device, Var};
use candle_nn::{VarBuilder, VarMap};
use std::path::Path;
use tjunction_core::agents::{EgoModel, EgoModelConfig};
use tjunction_core::nets::checkpoint as ckpt;
use tjunction_core::nets::inputs::ego_config;
use tjunction_core::nets::policy_net::PolicyNet;
use tjunction_core::nets::stg_infer::StgConfig;
use tjunction_core::nets::vae::VaeConfig;
use tjunction_core::rng::derive_seed;

/// The ego trainer's model and optimiser.
pub struct EgoTrainer {
    /// Model description.
    pub cfg: EgoModelConfig,
    /// All variables (`policy.*` trained, `vae.*` frozen).
    pub varmap: VarMap,
    /// The model on `varmap`.
    pub model: EgoModel,
    /// Trained variables, sorted by name.
    pub vars: Vec<Var>,
    /// Optimiser.
    pub opt: Adam,
    /// The trait classifier's optimiser (`--traits labels`).
    pub labels: Option<LabelLearner>,
}

impl EgoTrainer {
    /// A fresh model; loads the VAE weights when `vae` is given.
    pub fn new(hidden: usize, vae: Option<(VaeConfig, Vec<u8>)>, lr: f64) -> Result<Self> {
        Self::new_seeded(hidden, vae, lr, 0)
    }

    /// A fresh model whose policy weights are drawn from `seed`.
    pub fn new_seeded(hidden: usize, vae: Option<(VaeConfig, Vec<u8>)>, lr: f64, seed: u64) -> Result<Self> {
        Self::with_traits(hidden, vae, None, lr, seed)
    }

    /// A fresh model whose trait features are VAE latents (`vae`), inferred
    /// labels (`labels`: the classifier's sizes, learning rate and steps per
    /// update) or neither.
    pub fn with_traits(
        hidden: usize,
        vae: Option<(VaeConfig, Vec<u8>)>,
        labels: Option<(StgConfig, f64, usize)>,
        lr: f64,
        seed: u64,
    ) -> Result<Self> {
        let cfg = EgoModelConfig {
            policy: ego_config(hidden),
            vae: vae.as_ref().map(|v| v.0.clone()),
            refresh_every: 20,
            labels: labels.as_ref().map(|l| l.0.clone()),
        };
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let mut model = EgoModel::new(&cfg, vb)?;
        tjunction_core::nets::init::seeded_init(&varmap, "policy.", seed)?;
        if let Some((_, bytes)) = &vae {
            ckpt::load_prefixed(&varmap, "vae.", bytes).context("loading the VAE weights")?;
            // The VAE is pretrained and never updated here: pack it once.
            if let Some(v) = &mut model.vae {
                v.freeze()?;
            }
        }
        let labels = match labels {
            Some((_, sup_lr, steps)) => {
                tjunction_core::nets::init::seeded_init(&varmap, "infer.", derive_seed(seed, 0x1ABE1))?;
                Some(LabelLearner::new(&varmap, sup_lr, steps)?)
            }
            None => None,
        };
        let vars = trainable(&varmap, "policy.")?;
        let opt = Adam::new(&vars, lr, 1e-5)?;
        Ok(Self {
            cfg,
            varmap,
            model,
            vars,
            opt,
            labels,
        })
    }

    /// A copy of the policy on detached tensors, for rollouts (no autograd graph).
    pub fn rollout_net(&self) -> Result<PolicyNet> {
        detached_net(&self.varmap, &self.cfg.policy, "policy")
    }
}

/// Reads the VAE checkpoint `name` (or none).
pub fn load_vae(dir: &Path, name: &str) -> Result<Option<(VaeConfig, Vec<u8>)>> {
    if name == "none" {
        return Ok(None);
    }
    let (manifest, bytes) = checkpoint::read(dir, name).with_context(|| {
        format!("the trait VAE `{name}` is needed: run `tjunction-policies pretrain-vae` first, or pass --vae none")
    })?;
    anyhow::ensure!(
        manifest.kind == "vae",
        "checkpoint `{name}` is a `{}`, not a VAE",
        manifest.kind
    );
    let cfg: VaeConfig = serde_json::from_value(manifest.model.clone()).context("VAE config in its manifest")?;
    Ok(Some((cfg, bytes)))
}
