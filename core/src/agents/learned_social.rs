//! Learned social drivers (`method.md` §4, §6 steps 2–4): one recurrent
//! graph network drives every social car with an external driver, each car
//! with its own recurrent state, zeroed when the car is new (it spawned into
//! its slot in the last step, the episode just started, or the slot was not
//! driven by this policy at the previous call).
//!
//! Three kinds of checkpoint are served:
//! - `social_meta`: a [`HeadKind::BetaConditioned`] network π(a | o, β),
//!   fed each car's own β;
//! - `social_guides`: a [`HeadKind::PerBeta`] network, the head picked by
//!   the guide preference nearest to the car's β;
//! - `social_a2c`: one [`HeadKind::Single`] network per β; a set of them
//!   (see [`LearnedSocial::from_set`]) drives each car with the network
//!   whose β is nearest to the car's.
//!
//! Weights live under `policy.` in the checkpoint.

use super::learned_ego::Sampling;
use super::policy_state::{PolicyState, SocialState};
use super::{AgentError, Policy, Role, check_out};
use crate::nets::checkpoint;
use crate::nets::inputs::social_inputs;
use crate::nets::policy_net::{HeadKind, PolicyNet, PolicyNetConfig};
use crate::obs::{SOCIAL_OBS_DIM, social::write_social_obs};
use crate::rng::Rng;
use crate::sim::{Driver, MAX_SOCIAL, N_ACTIONS, World};
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use serde::{Deserialize, Serialize};

/// Checkpoint kinds of social drivers.
pub const SOCIAL_KINDS: &[&str] = &["social_meta", "social_guides", "social_a2c"];

/// Everything needed to rebuild a social model (stored in its manifest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SocialModelConfig {
    /// The policy network.
    pub policy: PolicyNetConfig,
    /// The preference the network was trained for (A2C drivers), if one.
    #[serde(default)]
    pub beta: Option<f64>,
}

/// The index of the entry of `betas` nearest to `beta` (the first on ties).
pub fn nearest(betas: &[f64], beta: f64) -> usize {
    let mut best = 0;
    for (i, b) in betas.iter().enumerate() {
        if (b - beta).abs() < (betas[best] - beta).abs() {
            best = i;
        }
    }
    best
}

/// The conditioning input of `heads` for rows whose own preferences are
/// `betas`: the β column `[R, 1]` for a meta-policy, the one-hot `[R, m]` of
/// the nearest guide for guides, none for a single head.
pub fn social_cond(heads: &HeadKind, betas: &[f32], dev: &Device) -> candle_core::Result<Option<Tensor>> {
    let r = betas.len();
    match heads {
        HeadKind::Single => Ok(None),
        HeadKind::BetaConditioned => Ok(Some(Tensor::from_slice(betas, (r, 1), dev)?)),
        HeadKind::PerBeta { betas: guides } => {
            let m = guides.len();
            let mut onehot = vec![0f32; r * m];
            for (i, b) in betas.iter().enumerate() {
                onehot[i * m + nearest(guides, *b as f64)] = 1.0;
            }
            Ok(Some(Tensor::from_vec(onehot, (r, m), dev)?))
        }
    }
}

/// One recurrent step of the rows `idx` of `rows` (`[· × SOCIAL_OBS_DIM]`),
/// with their states in `hidden` (`[· × H]`, same row indices) and their own
/// preferences `betas[i]`: each row through the network of `nets` whose β is
/// nearest to its own (the only one, for a single network), the rows of one
/// network batched together in the order of `idx`. Returns, in the order of
/// `idx`, each row's action probabilities and its new state (`[len × H]`).
/// Fails on non-finite probabilities.
pub fn step_rows(
    nets: &[SocialNet],
    rows: &[f32],
    hidden: &[f32],
    betas: &[f32],
    idx: &[usize],
    dev: &Device,
) -> Result<RowsStep, AgentError> {
    let Some(first) = nets.first() else {
        return Ok(RowsStep::default());
    };
    let h = first.net.hidden();
    let net_betas: Vec<f64> = nets.iter().map(|n| n.beta.unwrap_or(f64::NAN)).collect();
    let net_of = |i: usize| {
        if nets.len() == 1 {
            0
        } else {
            nearest(&net_betas, betas[i] as f64)
        }
    };
    let mut out = RowsStep {
        probs: vec![[0f32; N_ACTIONS]; idx.len()],
        hidden: vec![0f32; idx.len() * h],
        order: Vec::with_capacity(idx.len()),
    };
    for (g, sn) in nets.iter().enumerate() {
        // Positions in `idx` of this network's rows.
        let mine: Vec<usize> = (0..idx.len()).filter(|&j| net_of(idx[j]) == g).collect();
        if mine.is_empty() {
            continue;
        }
        out.order.extend_from_slice(&mine);
        let r = mine.len();
        let mut x = Vec::with_capacity(r * SOCIAL_OBS_DIM);
        let mut h0 = Vec::with_capacity(r * h);
        let mut bs = Vec::with_capacity(r);
        for &j in &mine {
            let i = idx[j];
            x.extend_from_slice(&rows[i * SOCIAL_OBS_DIM..(i + 1) * SOCIAL_OBS_DIM]);
            h0.extend_from_slice(&hidden[i * h..(i + 1) * h]);
            bs.push(betas[i]);
        }
        let net = &sn.net;
        let cond = social_cond(&net.config().heads, &bs, dev).map_err(net_err)?;
        let rows_t = Tensor::from_vec(x, (r, SOCIAL_OBS_DIM), dev).map_err(net_err)?;
        let inp = social_inputs(&rows_t, cond).map_err(net_err)?;
        let h0 = Tensor::from_vec(h0, (r, h), dev).map_err(net_err)?;
        let (logits, hidden) = net.step_logits(&inp, &h0).map_err(net_err)?;
        let p = candle_nn::ops::softmax_last_dim(&logits)
            .and_then(|p| p.to_vec2::<f32>())
            .map_err(net_err)?;
        let hid = hidden.flatten_all().and_then(|t| t.to_vec1::<f32>()).map_err(net_err)?;
        for (k, &j) in mine.iter().enumerate() {
            let pk = &p[k];
            if pk.len() != N_ACTIONS || pk.iter().any(|v| !v.is_finite()) {
                return Err(AgentError::Net("policy produced non-finite probabilities".into()));
            }
            out.probs[j] = [pk[0], pk[1], pk[2]];
            out.hidden[j * h..(j + 1) * h].copy_from_slice(&hid[k * h..(k + 1) * h]);
        }
    }
    Ok(out)
}

/// What [`step_rows`] returns, row by row in the order of its `idx`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RowsStep {
    /// Action probabilities.
    pub probs: Vec<[f32; N_ACTIONS]>,
    /// New states, `[len × H]`.
    pub hidden: Vec<f32>,
    /// Positions in `idx` in the order the networks ran them (network by
    /// network): a sampler drawing in this order draws as the grouped
    /// forward passes always have.
    pub order: Vec<usize>,
}

/// One network of a social driver and the β it serves (A2C), if one.
#[derive(Clone, Debug)]
pub struct SocialNet {
    /// The preference this network was trained for, if it serves one.
    pub beta: Option<f64>,
    /// The network.
    pub net: PolicyNet,
}

impl SocialNet {
    /// Builds a network from checkpoint bytes (weights under `policy.`),
    /// checking every tensor.
    pub fn from_bytes(name: &str, cfg: &SocialModelConfig, bytes: &[u8]) -> Result<Self, AgentError> {
        let load = |e: String| AgentError::Load {
            name: name.into(),
            reason: e,
        };
        let device = Device::Cpu;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &device);
        PolicyNet::new(&cfg.policy, vb.pp("policy")).map_err(|e| load(e.to_string()))?;
        checkpoint::load_into(&varmap, bytes).map_err(|e| load(e.to_string()))?;
        // The weights are loaded for good: the network is built again on
        // their values, detached (no graph to record), and packed once.
        let frozen = checkpoint::frozen_builder(&varmap).map_err(|e| load(e.to_string()))?;
        let mut net = PolicyNet::new(&cfg.policy, frozen.pp("policy")).map_err(|e| load(e.to_string()))?;
        net.freeze().map_err(|e| load(e.to_string()))?;
        Ok(Self { beta: cfg.beta, net })
    }
}

/// Learned social drivers acting in a batch of worlds.
#[derive(Clone, Debug)]
pub struct LearnedSocial {
    name: String,
    nets: Vec<SocialNet>,
    device: Device,
    sampling: Sampling,
    /// One sampler per world, when set (a planner's copies: see
    /// [`LearnedSocial::sync_copies`]); `sampling` otherwise.
    per_world: Vec<Rng>,
    hidden: Vec<f32>,
    live: Vec<bool>,
    probs: Vec<[f32; N_ACTIONS]>,
    /// Every slot's observation and β at the last call, reused between
    /// calls (only the rows driven are written and read).
    obs: Vec<f32>,
    betas: Vec<f32>,
    n: usize,
}

fn net_err(e: candle_core::Error) -> AgentError {
    AgentError::Net(e.to_string())
}

impl LearnedSocial {
    /// One network driving every external car.
    pub fn new(name: &str, net: SocialNet, sampling: Sampling) -> Self {
        Self::build(name, vec![net], sampling)
    }

    /// A set of networks, each car driven by the one whose β is nearest to
    /// the car's (the A2C sets). Fails on an empty set, on a network
    /// without a β, or on networks of different hidden sizes.
    pub fn from_set(name: &str, nets: Vec<SocialNet>, sampling: Sampling) -> Result<Self, AgentError> {
        let bad = |reason: &str| AgentError::Load {
            name: name.into(),
            reason: reason.into(),
        };
        let first = nets.first().ok_or_else(|| bad("an empty set of networks"))?;
        if nets.iter().any(|n| n.beta.is_none()) {
            return Err(bad("every network of a set needs the β it serves"));
        }
        let h = first.net.hidden();
        if nets.iter().any(|n| n.net.hidden() != h) {
            return Err(bad("the networks of a set differ in hidden size"));
        }
        Ok(Self::build(name, nets, sampling))
    }

    fn build(name: &str, nets: Vec<SocialNet>, sampling: Sampling) -> Self {
        Self {
            name: name.into(),
            nets,
            device: Device::Cpu,
            sampling,
            per_world: Vec::new(),
            hidden: Vec::new(),
            live: Vec::new(),
            probs: Vec::new(),
            obs: Vec::new(),
            betas: Vec::new(),
            n: 0,
        }
    }

    /// The networks.
    pub fn nets(&self) -> &[SocialNet] {
        &self.nets
    }

    /// The recurrent state of `slot` (1..=12) in world `env`, if tracked.
    pub fn hidden_of(&self, env: usize, slot: usize) -> Option<&[f32]> {
        let h = self.nets.first()?.net.hidden();
        if env >= self.n || slot == 0 || slot > MAX_SOCIAL {
            return None;
        }
        let i = env * MAX_SOCIAL + slot - 1;
        Some(&self.hidden[i * h..(i + 1) * h])
    }

    /// Makes this driver (a copy of `parent`'s networks, for example its
    /// `clone()`) drive `sources.len()` copies of worlds: copy `i` starts
    /// with the recurrent states world `sources[i]` of `parent` has now, and
    /// draws its actions from its own sampler seeded with `seeds[i]` (a
    /// world `parent` has not driven yet starts with none tracked). A
    /// planner simulates futures on copies of the world this way without
    /// the real drivers' random draws. Buffers are reused between calls.
    pub fn sync_copies(&mut self, parent: &LearnedSocial, sources: &[usize], seeds: &[u64]) -> Result<(), AgentError> {
        if sources.len() != seeds.len() {
            return Err(AgentError::BadLength {
                got: seeds.len(),
                expected: sources.len(),
            });
        }
        let h = parent.nets.first().map_or(0, |s| s.net.hidden());
        self.resize(sources.len());
        for (i, &e) in sources.iter().enumerate() {
            let (dst, src) = (i * MAX_SOCIAL, e * MAX_SOCIAL);
            if e >= parent.n {
                // A world `parent` has not driven yet: every car starts afresh.
                self.live[dst..dst + MAX_SOCIAL].fill(false);
                continue;
            }
            self.hidden[dst * h..(dst + MAX_SOCIAL) * h]
                .copy_from_slice(&parent.hidden[src * h..(src + MAX_SOCIAL) * h]);
            self.live[dst..dst + MAX_SOCIAL].copy_from_slice(&parent.live[src..src + MAX_SOCIAL]);
            self.probs[dst..dst + MAX_SOCIAL].copy_from_slice(&parent.probs[src..src + MAX_SOCIAL]);
        }
        self.per_world.clear();
        self.per_world.extend(seeds.iter().map(|&s| Rng::new(s)));
        Ok(())
    }

    /// Makes this driver drive `seeds.len()` copies of worlds whose cars
    /// start with the recurrent states `hidden` (`[copies × 12 × H]`), those
    /// whose `live` entry (`[copies × 12]`) is unset afresh, each copy
    /// drawing its actions from its own sampler seeded with `seeds[i]`: a
    /// planner that gives each copy's cars states of its own choosing (the
    /// `ego_plan`'s, one per β it drew).
    pub fn set_copies(&mut self, hidden: &[f32], live: &[bool], seeds: &[u64]) -> Result<(), AgentError> {
        let h = self.nets.first().map_or(0, |s| s.net.hidden());
        let n = seeds.len();
        for (got, expected) in [(hidden.len(), n * MAX_SOCIAL * h), (live.len(), n * MAX_SOCIAL)] {
            if got != expected {
                return Err(AgentError::BadLength { got, expected });
            }
        }
        self.resize(n);
        self.hidden.copy_from_slice(hidden);
        self.live.copy_from_slice(live);
        self.per_world.clear();
        self.per_world.extend(seeds.iter().map(|&s| Rng::new(s)));
        Ok(())
    }

    /// Makes copy `to` (of those [`LearnedSocial::sync_copies`] set up)
    /// continue from where copy `from` is now: its cars' recurrent states
    /// and its sampler, so that both draw alike from here on. A planner
    /// whose copies begin alike simulates one and copies it where they part.
    pub fn copy_copy(&mut self, from: usize, to: usize) -> Result<(), AgentError> {
        if from.max(to) >= self.n {
            return Err(AgentError::BadLength {
                got: from.max(to),
                expected: self.n,
            });
        }
        let h = self.nets.first().map_or(0, |s| s.net.hidden());
        let (src, dst) = (from * MAX_SOCIAL, to * MAX_SOCIAL);
        self.hidden.copy_within(src * h..(src + MAX_SOCIAL) * h, dst * h);
        self.live.copy_within(src..src + MAX_SOCIAL, dst);
        self.probs.copy_within(src..src + MAX_SOCIAL, dst);
        if let Some(rng) = self.per_world.get(from).cloned()
            && let Some(slot) = self.per_world.get_mut(to)
        {
            *slot = rng;
        }
        Ok(())
    }

    /// [`Policy::act`] for the worlds whose `active` entry is set only: the
    /// others get no forward pass, actions 0, and their cars start afresh
    /// when they are driven again (a planner's copies that have ended).
    pub fn act_active(&mut self, worlds: &[World], active: &[bool], out: &mut [u8]) -> Result<(), AgentError> {
        if active.len() != worlds.len() {
            return Err(AgentError::BadLength {
                got: active.len(),
                expected: worlds.len(),
            });
        }
        self.act_where(worlds, Some(active), out)
    }

    fn act_where(&mut self, worlds: &[World], active: Option<&[bool]>, out: &mut [u8]) -> Result<(), AgentError> {
        check_out(Role::Social, worlds.len(), out)?;
        let n = worlds.len();
        if n == 0 || self.nets.is_empty() {
            out.fill(0);
            return Ok(());
        }
        self.resize(n);
        let h = self.nets[0].net.hidden();
        // The rows to run, in world and slot order.
        let mut live = Vec::new();
        for (e, w) in worlds.iter().enumerate() {
            let on = active.is_none_or(|a| a[e]);
            for k in 0..MAX_SOCIAL {
                let slot = k + 1;
                let i = e * MAX_SOCIAL + k;
                out[i] = 0;
                if !(on && w.is_present(slot) && w.driver(slot) == Driver::External) {
                    self.live[i] = false;
                    continue;
                }
                let fresh = w.step_count() == 0 || w.last_step().spawned[slot] || !self.live[i];
                if fresh {
                    self.hidden[i * h..(i + 1) * h].fill(0.0);
                }
                self.live[i] = true;
                write_social_obs(w, slot, &mut self.obs[i * SOCIAL_OBS_DIM..(i + 1) * SOCIAL_OBS_DIM])?;
                self.betas[i] = w.beta(slot) as f32;
                live.push(i);
            }
        }
        let step = step_rows(&self.nets, &self.obs, &self.hidden, &self.betas, &live, &self.device)?;
        for &j in &step.order {
            let i = live[j];
            self.hidden[i * h..(i + 1) * h].copy_from_slice(&step.hidden[j * h..(j + 1) * h]);
            self.probs[i] = step.probs[j];
            out[i] = match self.per_world.get_mut(i / MAX_SOCIAL) {
                Some(rng) => Sampling::pick_with(rng, &step.probs[j]),
                None => self.sampling.pick(&step.probs[j]),
            };
        }
        Ok(())
    }

    fn resize(&mut self, n: usize) {
        if self.n != n {
            let h = self.nets.first().map_or(0, |s| s.net.hidden());
            self.n = n;
            self.hidden = vec![0.0; n * MAX_SOCIAL * h];
            self.live = vec![false; n * MAX_SOCIAL];
            self.probs = vec![[1.0 / N_ACTIONS as f32; N_ACTIONS]; n * MAX_SOCIAL];
            self.obs = vec![0.0; n * MAX_SOCIAL * SOCIAL_OBS_DIM];
            self.betas = vec![0.0; n * MAX_SOCIAL];
        }
    }
}

impl Policy for LearnedSocial {
    fn name(&self) -> &str {
        &self.name
    }

    fn role(&self) -> Role {
        Role::Social
    }

    fn act(&mut self, worlds: &[World], out: &mut [u8]) -> Result<(), AgentError> {
        self.act_where(worlds, None, out)
    }

    fn probs(&self, env: usize, slot: usize) -> Option<[f32; N_ACTIONS]> {
        if slot == 0 || slot > MAX_SOCIAL || env >= self.n {
            return None;
        }
        let i = env * MAX_SOCIAL + slot - 1;
        self.live[i].then(|| self.probs[i])
    }

    fn try_clone(&self) -> Option<Box<dyn Policy>> {
        Some(Box::new(self.clone()))
    }

    fn state(&self) -> Option<PolicyState> {
        Some(PolicyState::LearnedSocial(SocialState {
            sampler: self.sampling.generator(),
            per_world: self.per_world.clone(),
            hidden: self.hidden.clone(),
            live: self.live.clone(),
            probs: self.probs.clone(),
            obs: self.obs.clone(),
            betas: self.betas.clone(),
            n: self.n,
        }))
    }

    fn set_state(&mut self, state: PolicyState) -> Result<(), AgentError> {
        let PolicyState::LearnedSocial(s) = state else {
            return Err(AgentError::State {
                name: self.name.clone(),
                reason: state.wrong_kind(),
            });
        };
        let h = self.nets.first().map_or(0, |s| s.net.hidden());
        let cars = s.n * MAX_SOCIAL;
        let fits = s.hidden.len() == cars * h
            && s.live.len() == cars
            && s.probs.len() == cars
            && s.obs.len() == cars * SOCIAL_OBS_DIM
            && s.betas.len() == cars
            && (s.per_world.is_empty() || s.per_world.len() == s.n);
        if !fits {
            return Err(AgentError::State {
                name: self.name.clone(),
                reason: format!(
                    "its buffers do not fit {} worlds of drivers with {h} recurrent units",
                    s.n
                ),
            });
        }
        self.sampling = Sampling::from_generator(s.sampler);
        self.per_world = s.per_world;
        self.hidden = s.hidden;
        self.live = s.live;
        self.probs = s.probs;
        self.obs = s.obs;
        self.betas = s.betas;
        self.n = s.n;
        Ok(())
    }
}
