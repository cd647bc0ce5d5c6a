//! The ego's rollout collector ([`EgoCollector`]): a batch of worlds in
//! shards, each stepped on a thread of its own, filling a [`Rollout`] with
//! observations, trait features, actions, log-probabilities, values and
//! rewards.

use super::ma2020::LabelRecorder;
use crate::train::rollout::Rollout;
use crate::train::shards::shard_layout;
use anyhow::Result;
use candle_core::{Device, Tensor};
use std::time::Instant;
use tjunction_core::agents::{EgoModel, Policy, PolicyState, TraitTracker};
use tjunction_core::env::BatchEnv;
use tjunction_core::nets::inputs::{LATENT_DIM, ego_inputs};
use tjunction_core::nets::policy_net::PolicyNet;
use tjunction_core::obs::EGO_OBS_DIM;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{BetaDist, MAX_SOCIAL, N_SLOTS, Outcome, ScenarioConfig};

/// Collects ego rollouts from a batch of worlds, split into shards that
/// are collected in parallel, one thread each (`threads` of them; fewer
/// threads take several shards in turn). A rollout depends on the number of
/// shards (each has its own worlds, seeds and action sampler), never on the
/// number of threads: one thread gives the same rollout bit for bit. One
/// shard reproduces the unsharded collector exactly.
pub struct EgoCollector {
    shards: Vec<EgoShard>,
    threads: usize,
    /// With `--traits labels`: what the classifier trains on, gathered from
    /// the shards (see [`EgoCollector::record_labels`]).
    pub labels: Option<LabelRecorder>,
    /// Episodes ended since the last drain: (outcome, steps, return), shard by shard.
    pub finished: Vec<(Outcome, u32, f64)>,
    /// Time spent stepping worlds, writing observations and inferring
    /// traits, summed over the shards' threads (s).
    pub sim_s: f64,
    /// Time spent in policy inference, summed over the shards' threads (s).
    pub infer_s: f64,
}

impl EgoCollector {
    /// `envs` worlds of `cfg` seeded from `seed`, in one shard on one thread.
    pub fn new(cfg: ScenarioConfig, envs: usize, hidden: usize, seed: u64) -> Result<Self> {
        Self::sharded(cfg, envs, hidden, seed, 1, 1, 0)
    }

    /// `envs` worlds of `cfg` seeded from `seed`, split into `shards`
    /// contiguous shards (sizes differing by at most one) collected on
    /// `threads` threads; `t_len` is the rollout length (0: sized on the
    /// first collect).
    pub fn sharded(
        cfg: ScenarioConfig,
        envs: usize,
        hidden: usize,
        seed: u64,
        shards: usize,
        threads: usize,
        t_len: usize,
    ) -> Result<Self> {
        let shards = shard_layout(envs, seed, shards, threads)?
            .into_iter()
            .map(|(n, seed)| EgoShard::new(cfg.clone(), n, hidden, seed, t_len))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            shards,
            threads,
            labels: None,
            finished: Vec::new(),
            sim_s: 0.0,
            infer_s: 0.0,
        })
    }

    /// Number of shards.
    pub fn shards(&self) -> usize {
        self.shards.len()
    }

    /// Drives the worlds' externally driven social cars with a policy per
    /// shard, `make(s)` for shard `s` (the config's social mix decides which
    /// cars those are).
    pub fn with_social(mut self, mut make: impl FnMut(usize) -> Result<Box<dyn Policy>>) -> Result<Self> {
        for (s, shard) in self.shards.iter_mut().enumerate() {
            shard.social_policy = Some(make(s)?);
        }
        Ok(self)
    }

    /// Records what the label baseline's classifier trains on (true labels
    /// as the policy's trait features), for a classifier with `state_dim`
    /// state per world.
    pub fn record_labels(&mut self, t_len: usize, state_dim: usize) {
        let b = self.shards.iter().map(|s| s.env.len()).sum();
        for s in &mut self.shards {
            s.labels = Some(LabelRecorder::new(t_len, s.env.len(), state_dim));
        }
        self.labels = Some(LabelRecorder::new(t_len, b, state_dim));
    }

    /// Draws the β of learned cars spawned from now on from `beta`, in every
    /// shard's worlds (the curriculum over the dial).
    pub fn set_beta_dist(&mut self, beta: &BetaDist) -> Result<()> {
        for s in &mut self.shards {
            s.env.set_beta_dist(beta)?;
        }
        Ok(())
    }

    /// Fills `r` with `r.t_len` steps of every world.
    pub fn collect(&mut self, net: &PolicyNet, model: &EgoModel, r: &mut Rollout) -> Result<()> {
        let b: usize = self.shards.iter().map(|s| s.env.len()).sum();
        anyhow::ensure!(r.b == b, "the rollout has {} columns for {b} worlds", r.b);
        for s in &mut self.shards {
            if (s.part.t_len, s.part.obs_dim, s.part.extra_dim) != (r.t_len, r.obs_dim, r.extra_dim) {
                s.part = Rollout::new(r.t_len, s.env.len(), r.obs_dim, r.extra_dim, net.hidden());
            }
        }
        if let Some(l) = self.labels.as_mut() {
            l.begin();
        }
        crate::threads::for_each_shard(&mut self.shards, self.threads, |s| s.collect(net, model))?;
        let mut col0 = 0;
        for s in &mut self.shards {
            r.scatter_shard(&s.part, col0);
            if let (Some(all), Some(part)) = (self.labels.as_mut(), s.labels.as_ref()) {
                all.scatter_shard(part, col0);
            }
            col0 += s.env.len();
            self.finished.append(&mut s.finished);
            self.sim_s += std::mem::take(&mut s.sim_s);
            self.infer_s += std::mem::take(&mut s.infer_s);
        }
        Ok(())
    }
}

/// What decides an [`EgoCollector`]'s rollouts from here on: every
/// shard's worlds, trait tracker, recurrent states, action sampler, social
/// drivers' state and the label recorders. Saved at an update boundary, it
/// makes a resumed run collect exactly what the run never stopped would.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct CollectorState {
    shards: Vec<ShardState>,
    labels: Option<LabelRecorder>,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct ShardState {
    env: BatchEnv,
    tracker: TraitTracker,
    hidden: Vec<f32>,
    rng: Rng,
    social_policy: Option<PolicyState>,
    labels: Option<LabelRecorder>,
}

impl EgoCollector {
    /// Its state now, between two rollouts; `Err` with the social drivers'
    /// name if they keep a state they cannot save.
    pub fn state(&self) -> Result<CollectorState, String> {
        let mut shards = Vec::with_capacity(self.shards.len());
        for s in &self.shards {
            let social_policy = match &s.social_policy {
                Some(p) => Some(p.state().ok_or_else(|| p.name().to_string())?),
                None => None,
            };
            shards.push(ShardState {
                env: s.env.clone(),
                tracker: s.tracker.clone(),
                hidden: s.hidden.clone(),
                rng: s.rng.clone(),
                social_policy,
                labels: s.labels.clone(),
            });
        }
        Ok(CollectorState {
            shards,
            labels: self.labels.clone(),
        })
    }

    /// Puts back a state [`EgoCollector::state`] returned, into a collector
    /// built with the same options (shards, worlds, drivers).
    pub fn set_state(&mut self, state: CollectorState) -> Result<()> {
        crate::train::shards::check_saved_shards(state.shards.len(), self.shards.len())?;
        for (s, (i, saved)) in self.shards.iter_mut().zip(state.shards.into_iter().enumerate()) {
            anyhow::ensure!(
                saved.env.len() == s.env.len()
                    && saved.hidden.len() == s.hidden.len()
                    && saved.social_policy.is_some() == s.social_policy.is_some()
                    && saved.labels.is_some() == s.labels.is_some(),
                "rollout shard {i} of the saved run does not fit this run (its worlds, recurrent size or drivers differ)"
            );
            if let (Some(p), Some(st)) = (s.social_policy.as_mut(), saved.social_policy) {
                p.set_state(st)?;
            }
            s.env = saved.env;
            s.tracker = saved.tracker;
            s.hidden = saved.hidden;
            s.rng = saved.rng;
            s.labels = saved.labels;
        }
        anyhow::ensure!(
            state.labels.is_some() == self.labels.is_some(),
            "the saved run and this one differ in --traits"
        );
        self.labels = state.labels;
        Ok(())
    }
}

/// One shard of the collector's worlds, collected on one thread.
struct EgoShard {
    env: BatchEnv,
    tracker: TraitTracker,
    hidden: Vec<f32>,
    rng: Rng,
    social: Vec<u8>,
    social_policy: Option<Box<dyn Policy>>,
    labels: Option<LabelRecorder>,
    /// This shard's part of the rollout.
    part: Rollout,
    finished: Vec<(Outcome, u32, f64)>,
    sim_s: f64,
    infer_s: f64,
}

impl EgoShard {
    /// `envs` worlds of `cfg` seeded from `seed`, rollouts of `t_len` steps.
    fn new(cfg: ScenarioConfig, envs: usize, hidden: usize, seed: u64, t_len: usize) -> Result<Self> {
        Ok(Self {
            env: BatchEnv::new(cfg, envs, seed)?,
            tracker: TraitTracker::new(envs, 20),
            hidden: vec![0.0; envs * hidden],
            rng: Rng::new(derive_seed(seed, 0xAC710)),
            social: vec![0; envs * MAX_SOCIAL],
            social_policy: None,
            labels: None,
            part: Rollout::new(t_len, envs, EGO_OBS_DIM, MAX_SOCIAL * LATENT_DIM, hidden),
            finished: Vec::new(),
            sim_s: 0.0,
            infer_s: 0.0,
        })
    }

    /// Fills its part of the rollout with `T` steps of every world.
    fn collect(&mut self, net: &PolicyNet, model: &EgoModel) -> Result<()> {
        let mut part = std::mem::take(&mut self.part);
        let res = self.collect_into(net, model, &mut part);
        self.part = part;
        res
    }

    fn collect_into(&mut self, net: &PolicyNet, model: &EgoModel, r: &mut Rollout) -> Result<()> {
        let dev = Device::Cpu;
        let b = self.env.len();
        let h = net.hidden();
        r.h0.copy_from_slice(&self.hidden);
        if let Some(l) = self.labels.as_mut() {
            l.begin();
        }
        let mut actions = vec![0u8; b];
        for t in 0..r.t_len {
            let t0 = Instant::now();
            self.env.write_ego_obs(r.obs_at(t))?;
            if let Some(l) = self.labels.as_mut() {
                l.record(t, self.env.worlds(), r.extra_at(t))?;
            } else {
                self.tracker.update(self.env.worlds(), model.vae.as_ref(), &dev)?;
                r.extra_at(t).copy_from_slice(self.tracker.latents());
            }
            for (e, w) in self.env.worlds().iter().enumerate() {
                let keep = if w.step_count() == 0 { 0.0 } else { 1.0 };
                r.keep[t * b + e] = keep;
                if keep == 0.0 {
                    self.hidden[e * h..(e + 1) * h].fill(0.0);
                }
            }
            let t1 = Instant::now();
            let (probs, values) = self.forward(net, r, t)?;
            let t2 = Instant::now();
            for e in 0..b {
                let p = &probs[e * 3..e * 3 + 3];
                let u = self.rng.uniform() as f32;
                let a = if u < p[0] {
                    0
                } else if u < p[0] + p[1] {
                    1
                } else {
                    2
                };
                actions[e] = a as u8;
                let i = t * b + e;
                r.actions[i] = a;
                r.logp[i] = p[a as usize].max(1e-12).ln();
                r.values[i] = values[e];
            }
            if let Some(p) = self.social_policy.as_mut() {
                p.act(self.env.worlds(), &mut self.social)?;
            }
            self.env.step(&actions, &self.social)?;
            if let Some(l) = self.labels.as_mut() {
                l.record_actions(&actions);
            }
            for e in 0..b {
                let i = t * b + e;
                r.rewards[i] = self.env.reward[e * N_SLOTS];
                r.dones[i] = self.env.done[e * N_SLOTS];
                if let Some(end) = self.env.ended[e] {
                    self.finished.push((end.outcome, end.steps, end.ego_return));
                }
            }
            self.sim_s += (t1 - t0).as_secs_f64() + t2.elapsed().as_secs_f64();
            self.infer_s += (t2 - t1).as_secs_f64();
        }
        // Bootstrap values of the states after the rollout.
        let t0 = Instant::now();
        let mut obs = vec![0f32; b * EGO_OBS_DIM];
        self.env.write_ego_obs(&mut obs)?;
        let mut extra = vec![0f32; b * MAX_SOCIAL * LATENT_DIM];
        if let Some(l) = self.labels.as_mut() {
            l.true_labels(self.env.worlds(), &mut extra);
        } else {
            self.tracker.update(self.env.worlds(), model.vae.as_ref(), &dev)?;
            extra.copy_from_slice(self.tracker.latents());
        }
        let mut hid = self.hidden.clone();
        for (e, w) in self.env.worlds().iter().enumerate() {
            if w.step_count() == 0 {
                hid[e * h..(e + 1) * h].fill(0.0);
            }
        }
        let inp = ego_inputs(
            &Tensor::from_slice(&obs, (b, EGO_OBS_DIM), &dev)?,
            &Tensor::from_slice(&extra, (b, MAX_SOCIAL * LATENT_DIM), &dev)?,
        )?;
        let out = net.step(&inp, &Tensor::from_slice(&hid, (b, h), &dev)?)?;
        r.last_values.copy_from_slice(&out.values.to_vec1::<f32>()?);
        self.infer_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    fn forward(&mut self, net: &PolicyNet, r: &Rollout, t: usize) -> Result<(Vec<f32>, Vec<f32>)> {
        let dev = Device::Cpu;
        let b = self.env.len();
        let h = net.hidden();
        let w = b * EGO_OBS_DIM;
        let xw = b * MAX_SOCIAL * LATENT_DIM;
        let inp = ego_inputs(
            &Tensor::from_slice(&r.obs[t * w..(t + 1) * w], (b, EGO_OBS_DIM), &dev)?,
            &Tensor::from_slice(&r.extra[t * xw..(t + 1) * xw], (b, MAX_SOCIAL * LATENT_DIM), &dev)?,
        )?;
        let out = net.step(&inp, &Tensor::from_slice(&self.hidden, (b, h), &dev)?)?;
        let probs = candle_nn::ops::softmax_last_dim(&out.logits)?
            .flatten_all()?
            .to_vec1::<f32>()?;
        self.hidden = out.hidden.flatten_all()?.to_vec1::<f32>()?;
        Ok((probs, out.values.to_vec1::<f32>()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::ego::trainer::EgoTrainer;

    fn rollout_of(shards: usize, threads: usize) -> (Rollout, Vec<(Outcome, u32, f64)>) {
        let tr = EgoTrainer::new_seeded(16, None, 1e-3, 3).unwrap();
        let mut col = EgoCollector::sharded(ScenarioConfig::default(), 5, 16, 9, shards, threads, 40).unwrap();
        let mut r = Rollout::new(40, 5, EGO_OBS_DIM, MAX_SOCIAL * LATENT_DIM, 16);
        let net = tr.rollout_net().unwrap();
        // Two rollouts, so the second starts from carried-over states.
        col.collect(&net, &tr.model, &mut r).unwrap();
        col.collect(&net, &tr.model, &mut r).unwrap();
        (r, std::mem::take(&mut col.finished))
    }

    fn same(a: &Rollout, b: &Rollout) -> bool {
        a.obs == b.obs
            && a.extra == b.extra
            && a.actions == b.actions
            && a.logp == b.logp
            && a.values == b.values
            && a.rewards == b.rewards
            && a.dones == b.dones
            && a.keep == b.keep
            && a.h0 == b.h0
            && a.last_values == b.last_values
    }

    #[test]
    fn a_sharded_rollout_is_the_same_on_one_thread_and_on_two() {
        let (one, f1) = rollout_of(2, 1);
        let (two, f2) = rollout_of(2, 2);
        assert!(same(&one, &two), "two threads changed the rollout");
        assert_eq!(f1.len(), f2.len());
        // Shards are collected as separate batches of worlds: the shard
        // layout, unlike the thread count, is part of the result.
        let (single, _) = rollout_of(1, 2);
        assert!(!same(&single, &one));
        // Uneven shards (5 worlds in 3) and more threads than shards work too.
        let (three, _) = rollout_of(3, 4);
        assert!(three.rewards.iter().all(|r| r.is_finite()));
        // More shards than worlds: one world each.
        let col = EgoCollector::sharded(ScenarioConfig::default(), 2, 16, 9, 3, 1, 4).unwrap();
        assert_eq!(col.shards(), 2);
        assert!(EgoCollector::sharded(ScenarioConfig::default(), 2, 16, 9, 0, 1, 4).is_err());
    }
}
