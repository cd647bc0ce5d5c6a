//! The learned ego driver: a [`PolicyNet`] over the ego's graph observation
//! whose social nodes carry a 2-wide trait feature per car: the latent of a
//! frozen [`Vae`] (Liu et al. 2022), the argmax one-hot label of the
//! supervised [`StgInference`] classifier (Ma et al. 2020, `labels` in the
//! config), or zeros for an ego trained without trait inference. The
//! policy's weights travel in the checkpoint under `policy.`, the VAE's
//! under `vae.`, the classifier's under `infer.`.

use super::label_tracker::LabelTracker;
use super::policy_state::{EgoState, PolicyState};
use super::trait_tracker::TraitTracker;
use super::{AgentError, Policy, Role, check_out};
use crate::nets::checkpoint;
use crate::nets::inputs::{LATENT_DIM, ego_inputs};
use crate::nets::policy_net::{PolicyNet, PolicyNetConfig};
use crate::nets::stg_infer::{StgConfig, StgInference};
use crate::nets::vae::{Vae, VaeConfig};
use crate::obs::{EGO_OBS_DIM, ego::write_ego_obs};
use crate::rng::Rng;
use crate::sim::{MAX_SOCIAL, N_ACTIONS, World};
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use serde::{Deserialize, Serialize};

/// Everything needed to rebuild an ego model (stored in its manifest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EgoModelConfig {
    /// The policy network.
    pub policy: PolicyNetConfig,
    /// The trait VAE, if the ego infers traits.
    pub vae: Option<VaeConfig>,
    /// Steps between trait refreshes (the original: 20).
    pub refresh_every: u32,
    /// The supervised trait classifier, if the ego's trait features are
    /// inferred binary labels (Ma et al. 2020) instead of VAE latents.
    /// Absent from older manifests (no classifier).
    #[serde(default)]
    pub labels: Option<StgConfig>,
}

/// The ego's networks.
#[derive(Clone, Debug)]
pub struct EgoModel {
    /// Policy and value.
    pub policy: PolicyNet,
    /// Trait inference by the VAE.
    pub vae: Option<Vae>,
    /// Trait inference by the supervised label classifier.
    pub infer: Option<StgInference>,
}

impl EgoModel {
    /// Builds the model under `vb` (`policy.*`, `vae.*`, `infer.*`).
    pub fn new(cfg: &EgoModelConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        if cfg.vae.is_some() && cfg.labels.is_some() {
            candle_core::bail!("an ego infers traits with a VAE or with labels, not both");
        }
        let infer = cfg
            .labels
            .as_ref()
            .map(|c| StgInference::new(c, vb.pp("infer")))
            .transpose()?;
        let policy = PolicyNet::new(&cfg.policy, vb.pp("policy"))?;
        let vae = cfg
            .vae
            .as_ref()
            .map(|c| Vae::new(c.clone(), vb.pp("vae")))
            .transpose()?;
        Ok(Self { policy, vae, infer })
    }

    /// Packs every fused op's weights once, for a model whose weights no
    /// longer change (a loaded checkpoint): bit-identical outputs, cheaper
    /// steps. A model that still trains must not be frozen.
    pub fn freeze(&mut self) -> candle_core::Result<()> {
        self.policy.freeze()?;
        if let Some(vae) = &mut self.vae {
            vae.freeze()?;
        }
        if let Some(infer) = &mut self.infer {
            infer.freeze()?;
        }
        Ok(())
    }
}

/// How a learned policy turns probabilities into actions.
#[derive(Clone, Debug)]
pub enum Sampling {
    /// The most likely action (evaluation, the app).
    Greedy,
    /// A draw from the policy, with its own seeded generator.
    Sample(Rng),
}

impl Sampling {
    /// Its generator (none when greedy): what a saved state keeps of it.
    pub fn generator(&self) -> Option<Rng> {
        match self {
            Sampling::Greedy => None,
            Sampling::Sample(r) => Some(r.clone()),
        }
    }

    /// A sampling from a saved generator ([`Sampling::generator`]).
    pub fn from_generator(g: Option<Rng>) -> Self {
        g.map_or(Sampling::Greedy, Sampling::Sample)
    }

    /// Picks an action from probabilities.
    pub fn pick(&mut self, p: &[f32]) -> u8 {
        match self {
            Sampling::Greedy => {
                let mut best = 0;
                for (i, v) in p.iter().enumerate() {
                    if *v > p[best] {
                        best = i;
                    }
                }
                best as u8
            }
            Sampling::Sample(rng) => Self::pick_with(rng, p),
        }
    }

    /// A draw from probabilities `p` with generator `rng`.
    pub fn pick_with(rng: &mut Rng, p: &[f32]) -> u8 {
        let u = rng.uniform() as f32;
        let mut acc = 0.0;
        for (i, v) in p.iter().enumerate() {
            acc += v;
            if u < acc {
                return i as u8;
            }
        }
        (p.len() - 1) as u8
    }
}

/// A learned ego acting in a batch of worlds.
#[derive(Debug)]
pub struct LearnedEgo {
    name: String,
    cfg: EgoModelConfig,
    model: EgoModel,
    device: Device,
    sampling: Sampling,
    tracker: TraitTracker,
    labels: LabelTracker,
    hidden: Vec<f32>,
    probs: Vec<[f32; N_ACTIONS]>,
    /// The critic's value of each world's last acted state.
    values: Vec<f32>,
    obs: Vec<f32>,
}

fn net_err(e: candle_core::Error) -> AgentError {
    AgentError::Net(e.to_string())
}

impl LearnedEgo {
    /// Loads an ego from checkpoint bytes, checking every tensor.
    pub fn from_bytes(name: &str, cfg: EgoModelConfig, bytes: &[u8], sampling: Sampling) -> Result<Self, AgentError> {
        let device = Device::Cpu;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &device);
        let load = |e: String| AgentError::Load {
            name: name.into(),
            reason: e,
        };
        EgoModel::new(&cfg, vb).map_err(|e| load(e.to_string()))?;
        checkpoint::load_into(&varmap, bytes).map_err(|e| load(e.to_string()))?;
        // The weights are loaded for good: the model is built again on their
        // values, detached (no graph to record), and packed once.
        let frozen = checkpoint::frozen_builder(&varmap).map_err(|e| load(e.to_string()))?;
        let mut model = EgoModel::new(&cfg, frozen).map_err(|e| load(e.to_string()))?;
        model.freeze().map_err(|e| load(e.to_string()))?;
        Ok(Self::from_model(name, cfg, model, sampling))
    }

    /// Wraps an already built model (for example the trainer's, for evaluation).
    pub fn from_model(name: &str, cfg: EgoModelConfig, model: EgoModel, sampling: Sampling) -> Self {
        let refresh = cfg.refresh_every;
        Self {
            name: name.into(),
            cfg,
            model,
            device: Device::Cpu,
            sampling,
            tracker: TraitTracker::new(0, refresh),
            labels: LabelTracker::new(0, 0),
            hidden: Vec::new(),
            probs: Vec::new(),
            values: Vec::new(),
            obs: Vec::new(),
        }
    }

    /// The model's configuration.
    pub fn config(&self) -> &EgoModelConfig {
        &self.cfg
    }

    /// The inferred latent traits of world `env` (`[12 × LATENT_DIM]`);
    /// for a label-inferring ego, the classifier's probabilities
    /// `[p(aggressive), p(conservative)]` per slot.
    pub fn latents(&self, env: usize) -> Option<&[f32]> {
        (env < self.probs.len()).then(|| {
            if self.model.infer.is_some() {
                self.labels.probs_of(env)
            } else {
                self.tracker.latents_of(env)
            }
        })
    }

    /// Whether this ego infers traits.
    pub fn infers_traits(&self) -> bool {
        self.model.vae.is_some() || self.model.infer.is_some()
    }

    fn resize(&mut self, n: usize) {
        if self.probs.len() != n {
            let h = self.model.policy.hidden();
            self.tracker = TraitTracker::new(n, self.cfg.refresh_every);
            let state = self.model.infer.as_ref().map_or(0, StgInference::state_dim);
            self.labels = LabelTracker::new(n, state);
            self.hidden = vec![0.0; n * h];
            self.probs = vec![[1.0 / N_ACTIONS as f32; N_ACTIONS]; n];
            self.obs = vec![0.0; n * EGO_OBS_DIM];
        }
    }
}

impl Policy for LearnedEgo {
    fn name(&self) -> &str {
        &self.name
    }

    fn state(&self) -> Option<PolicyState> {
        Some(PolicyState::LearnedEgo(EgoState {
            sampler: self.sampling.generator(),
            tracker: self.tracker.clone(),
            labels: self.labels.clone(),
            hidden: self.hidden.clone(),
            probs: self.probs.clone(),
            values: self.values.clone(),
            obs: self.obs.clone(),
        }))
    }

    fn set_state(&mut self, state: PolicyState) -> Result<(), AgentError> {
        let PolicyState::LearnedEgo(s) = state else {
            return Err(AgentError::State {
                name: self.name.clone(),
                reason: state.wrong_kind(),
            });
        };
        let n = s.probs.len();
        let h = self.model.policy.hidden();
        if s.hidden.len() != n * h || s.values.len() != n || s.obs.len() != n * EGO_OBS_DIM {
            return Err(AgentError::State {
                name: self.name.clone(),
                reason: format!(
                    "its buffers do not fit {n} worlds of a policy with {h} recurrent units (hidden {}, values {}, observations {})",
                    s.hidden.len(),
                    s.values.len(),
                    s.obs.len()
                ),
            });
        }
        self.sampling = Sampling::from_generator(s.sampler);
        self.tracker = s.tracker;
        self.labels = s.labels;
        self.hidden = s.hidden;
        self.probs = s.probs;
        self.values = s.values;
        self.obs = s.obs;
        Ok(())
    }

    fn role(&self) -> Role {
        Role::Ego
    }

    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError> {
        check_out(Role::Ego, worlds.len(), out)?;
        let n = worlds.len();
        if n == 0 {
            return Ok(());
        }
        self.resize(n);
        let h = self.model.policy.hidden();
        for (e, w) in worlds.iter().enumerate() {
            if w.step_count() == 0 {
                self.hidden[e * h..(e + 1) * h].fill(0.0);
            }
            write_ego_obs(w, &mut self.obs[e * EGO_OBS_DIM..(e + 1) * EGO_OBS_DIM])?;
        }
        let z = if let Some(infer) = &self.model.infer {
            // Evaluation and the app feed the argmax of the inferred labels.
            self.labels.update(worlds, &self.obs, infer, &self.device)?;
            self.labels.labels()
        } else {
            self.tracker.update(worlds, self.model.vae.as_ref(), &self.device)?;
            self.tracker.latents()
        };
        let dev = &self.device;
        let rows = Tensor::from_slice(&self.obs, (n, EGO_OBS_DIM), dev).map_err(net_err)?;
        let z = Tensor::from_slice(z, (n, MAX_SOCIAL * LATENT_DIM), dev).map_err(net_err)?;
        let h0 = Tensor::from_slice(&self.hidden, (n, h), dev).map_err(net_err)?;
        let inp = ego_inputs(&rows, &z).map_err(net_err)?;
        let o = self.model.policy.step(&inp, &h0).map_err(net_err)?;
        let probs = candle_nn::ops::softmax_last_dim(&o.logits).map_err(net_err)?;
        let probs = probs.to_vec2::<f32>().map_err(net_err)?;
        self.values = o
            .values
            .flatten_all()
            .and_then(|t| t.to_vec1::<f32>())
            .map_err(net_err)?;
        self.hidden = o
            .hidden
            .flatten_all()
            .and_then(|t| t.to_vec1::<f32>())
            .map_err(net_err)?;
        for (e, p) in probs.iter().enumerate() {
            if p.len() != N_ACTIONS || p.iter().any(|v| !v.is_finite()) {
                return Err(AgentError::Net("policy produced non-finite probabilities".into()));
            }
            self.probs[e] = [p[0], p[1], p[2]];
            out[e] = self.sampling.pick(p);
        }
        self.labels.record_actions(out);
        Ok(())
    }

    fn probs(&self, env: usize, slot: usize) -> Option<[f32; N_ACTIONS]> {
        (slot == 0).then(|| self.probs.get(env).copied()).flatten()
    }

    fn value(&self, env: usize) -> Option<f32> {
        self.values.get(env).copied()
    }

    fn latents(&self, env: usize) -> Option<&[f32]> {
        if self.infers_traits() {
            LearnedEgo::latents(self, env)
        } else {
            None
        }
    }
}
