//! Social rollouts: every (env, social slot) pair is one column of a
//! `[T, B·12]` [`Rollout`]. A sample is valid when its slot holds a car with
//! an external driver as the step begins; `keep` is 0 when the slot's car
//! is new (it spawned in the last step, or the episode just started), so the
//! GRU starts each car from a zero state. The ego is a fixed policy (the
//! baseline ego of `method.md` §6 step 2).
//!
//! Training takes whole episodes ([`SocialCollector::collect_episodes`],
//! see [`super::episodes`]), where the ego's reward can reach every car
//! that shared the episode; the reports take plain rollouts
//! ([`SocialCollector::collect`]).
//!
//! A frozen guide network can run alongside ([`Teacher`]), recurrent with
//! its own state per column, recording the guide's action probabilities for
//! the meta-policy's KL regulariser (`method.md` §6 step 3).

use super::episodes::{Credit, EpisodeAssembler, StepInfo};
use crate::train::rollout::Rollout;
use crate::train::shards::shard_layout;
use anyhow::Result;
use candle_core::{Device, Tensor};
use tjunction_core::agents::learned_social::{nearest, social_cond};
use tjunction_core::agents::{Policy, PolicyState};
use tjunction_core::env::BatchEnv;
use tjunction_core::nets::inputs::social_inputs;
use tjunction_core::nets::policy_net::{HeadKind, PolicyNet};
use tjunction_core::obs::SOCIAL_OBS_DIM;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{Driver, MAX_SOCIAL, N_ACTIONS, N_SLOTS, Outcome, ScenarioConfig};

/// Columns recorded per extra input of a teacher: weight, then the guide's
/// three action probabilities.
pub const TEACHER_COLS: usize = 1 + N_ACTIONS;

/// Width of the conditioning input a head layout needs.
pub fn cond_width(heads: &HeadKind) -> usize {
    match heads {
        HeadKind::Single => 0,
        HeadKind::BetaConditioned => 1,
        HeadKind::PerBeta { betas } => betas.len(),
    }
}

/// Which guide head a teacher compares a car with.
#[derive(Clone, Debug)]
pub enum GuideMatch {
    /// The guide β̄ with |β̄ − β| ≤ d, if any (the regulariser's indicator).
    Within(f64),
    /// Always this head (evaluation at a fixed β).
    Head(usize),
}

/// A frozen guide network run alongside the policy being trained or
/// evaluated. Its input is the car's observation with the car's own β
/// replaced by the guide's β̄ (the guide's own training distribution).
#[derive(Clone, Debug)]
pub struct Teacher {
    net: PolicyNet,
    betas: Vec<f64>,
    rule: GuideMatch,
    hidden: Vec<f32>,
}

impl Teacher {
    /// A teacher over the guide network `net` (heads [`HeadKind::PerBeta`]).
    pub fn new(net: PolicyNet, rule: GuideMatch) -> Result<Self> {
        let HeadKind::PerBeta { betas } = net.config().heads.clone() else {
            anyhow::bail!("a teacher needs a guide network (one head per β)");
        };
        if let GuideMatch::Head(m) = rule {
            anyhow::ensure!(m < betas.len(), "guide head {m} out of range");
        }
        Ok(Self {
            net,
            betas,
            rule,
            hidden: Vec::new(),
        })
    }

    /// The guide head matched to a car of preference `beta`, if any.
    pub fn head_for(&self, beta: f64) -> Option<usize> {
        match self.rule {
            GuideMatch::Head(m) => Some(m),
            GuideMatch::Within(d) => {
                let m = nearest(&self.betas, beta);
                ((self.betas[m] - beta).abs() <= d).then_some(m)
            }
        }
    }
}

/// Collects social rollouts from a batch of worlds, split into shards of
/// worlds collected in parallel, one thread each, as
/// [`EgoCollector`](crate::train::ego::EgoCollector) does: the rollout
/// depends on the shard count, not on the thread count, and one shard
/// replays the unsharded collector.
pub struct SocialCollector {
    shards: Vec<SocialShard>,
    threads: usize,
    /// Policy probabilities of every sample of the last rollout `[T·C·3]`
    /// (zeros for invalid samples).
    pub probs: Vec<f32>,
    /// Finished car lives since the last drain: (β, undiscounted return R^i), shard by shard.
    pub lives: Vec<(f64, f64)>,
    /// Ego episodes ended since the last drain.
    pub ego_outcomes: Vec<Outcome>,
    /// Departed car lives since the last drain that received the rest of
    /// their episode's β·r⁰.
    pub shared_credit: u64,
}

impl SocialCollector {
    /// `envs` worlds of `cfg` seeded from `seed`, with `ego` driving, in one
    /// shard on one thread; `hidden` is the trained network's recurrent size.
    pub fn new(
        cfg: ScenarioConfig,
        envs: usize,
        hidden: usize,
        seed: u64,
        ego: Box<dyn Policy>,
        teacher: Option<Teacher>,
    ) -> Result<Self> {
        let mut ego = Some(ego);
        Self::sharded(
            cfg,
            envs,
            hidden,
            seed,
            1,
            1,
            |_| ego.take().ok_or_else(|| anyhow::anyhow!("one ego per shard")),
            teacher,
        )
    }

    /// `envs` worlds split into `shards` contiguous shards (sizes differing
    /// by at most one) collected on `threads` threads; `ego(s)` makes shard
    /// `s`'s ego driver, and each shard runs its own copy of the teacher.
    #[allow(clippy::too_many_arguments)]
    pub fn sharded(
        cfg: ScenarioConfig,
        envs: usize,
        hidden: usize,
        seed: u64,
        shards: usize,
        threads: usize,
        mut ego: impl FnMut(usize) -> Result<Box<dyn Policy>>,
        teacher: Option<Teacher>,
    ) -> Result<Self> {
        let shards = shard_layout(envs, seed, shards, threads)?
            .into_iter()
            .enumerate()
            .map(|(s, (n, seed))| SocialShard::new(cfg.clone(), n, hidden, seed, ego(s)?, teacher.clone()))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            shards,
            threads,
            probs: Vec::new(),
            lives: Vec::new(),
            ego_outcomes: Vec::new(),
            shared_credit: 0,
        })
    }

    /// Fills `r` (`[T, B]`, extra width [`extra_dim`](Self::extra_dim),
    /// any `B`) with columns of finished episodes, advantages and returns
    /// included (discount `gamma`, GAE `lambda`; `credit`: what cars that
    /// left early get of the ego's reward, see [`super::episodes`]),
    /// collecting `r.t_len`-step rollouts of every world until enough
    /// episodes have ended; returns the number of valid samples. Columns
    /// left over wait for the next call; `gamma`, `lambda` and `credit` must
    /// stay the same across calls.
    pub fn collect_episodes(
        &mut self,
        net: &PolicyNet,
        r: &mut Rollout,
        gamma: f32,
        lambda: f32,
        credit: Credit,
    ) -> Result<u64> {
        anyhow::ensure!(
            r.obs_dim == SOCIAL_OBS_DIM && r.extra_dim == self.extra_dim(&net.config().heads),
            "rollout shape does not match the collector"
        );
        let like = Rollout {
            t_len: r.t_len,
            obs_dim: r.obs_dim,
            extra_dim: r.extra_dim,
            ..Rollout::default()
        };
        for s in &mut self.shards {
            if s.asm.is_none() {
                s.asm = Some(EpisodeAssembler::new(s.env.len(), gamma, lambda, credit));
            }
        }
        let ready = |shards: &[SocialShard]| -> usize {
            shards
                .iter()
                .map(|s| s.asm.as_ref().map_or(0, |a| a.ready_columns()))
                .sum()
        };
        while ready(&self.shards) < r.b {
            crate::threads::for_each_shard(&mut self.shards, self.threads, |s| {
                s.collect(net, &like)?;
                if let Some(a) = s.asm.as_mut() {
                    a.absorb(&s.part, &s.info);
                }
                Ok(())
            })?;
            self.drain_shard_stats();
        }
        // Round-robin over the shards, a world's worth of columns at a
        // time, so no shard's episodes wait long.
        let mut col = 0;
        while col < r.b {
            let before = col;
            for s in &mut self.shards {
                if let Some(a) = s.asm.as_mut() {
                    col = a.take_into(r, col, (col + MAX_SOCIAL).min(r.b));
                }
            }
            if col == before {
                break;
            }
        }
        anyhow::ensure!(col == r.b, "the episode pool ran dry");
        for s in &mut self.shards {
            if let Some(a) = s.asm.as_mut() {
                self.shared_credit += std::mem::take(&mut a.credited);
            }
        }
        Ok(r.valid.iter().filter(|v| **v > 0.0).count() as u64)
    }

    /// Moves the shards' finished car lives and ego outcomes into the
    /// collector's, shard by shard.
    fn drain_shard_stats(&mut self) {
        for s in &mut self.shards {
            self.lives.append(&mut s.lives);
            self.ego_outcomes.append(&mut s.ego_outcomes);
        }
    }

    /// Columns of a rollout (`envs × 12`).
    pub fn columns(&self) -> usize {
        self.shards.iter().map(SocialShard::columns).sum()
    }

    /// Extra input width of rollouts for `net`: its conditioning input, then
    /// the teacher's columns when there is a teacher.
    pub fn extra_dim(&self, net_heads: &HeadKind) -> usize {
        self.shards.first().map_or(0, |s| s.extra_dim(net_heads))
    }

    /// Fills `r` (`[T, envs·12]`, extra width [`extra_dim`](Self::extra_dim))
    /// with `r.t_len` steps of every world; returns the number of valid samples.
    pub fn collect(&mut self, net: &PolicyNet, r: &mut Rollout) -> Result<u64> {
        let c = self.columns();
        anyhow::ensure!(
            r.b == c && r.obs_dim == SOCIAL_OBS_DIM && r.extra_dim == self.extra_dim(&net.config().heads),
            "rollout shape does not match the collector"
        );
        let like: &Rollout = r;
        crate::threads::for_each_shard(&mut self.shards, self.threads, |s| s.collect(net, like))?;
        self.probs.clear();
        self.probs.resize(r.t_len * c * N_ACTIONS, 0.0);
        let (mut col0, mut valid) = (0, 0);
        for s in &mut self.shards {
            let sc = s.columns();
            r.scatter_shard(&s.part, col0);
            crate::train::rollout::scatter_columns(&mut self.probs, &s.probs, r.t_len, c, col0, sc, N_ACTIONS);
            valid += s.valid;
            col0 += sc;
        }
        self.drain_shard_stats();
        Ok(valid)
    }
}

/// What decides a [`SocialCollector`]'s rollouts from here on: every
/// shard's worlds, the ego's and the trained drivers' recurrent states, the
/// teacher's, the action sampler, the car lives' running returns and the
/// episode pieces waiting for a batch. Saved at an update boundary, it makes
/// a resumed stage collect exactly what the stage never stopped would.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct SocialCollectorState {
    shards: Vec<SocialShardState>,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct SocialShardState {
    env: BatchEnv,
    ego: PolicyState,
    hidden: Vec<f32>,
    teacher_hidden: Option<Vec<f32>>,
    rng: Rng,
    life_return: Vec<f64>,
    asm: Option<EpisodeAssembler>,
}

impl SocialCollector {
    /// Its state now, between two batches; `Err` with the ego's name if the
    /// ego keeps a state it cannot save (a planner).
    pub fn state(&self) -> Result<SocialCollectorState, String> {
        let shards = self
            .shards
            .iter()
            .map(|s| {
                Ok(SocialShardState {
                    env: s.env.clone(),
                    ego: s.ego.state().ok_or_else(|| s.ego.name().to_string())?,
                    hidden: s.hidden.clone(),
                    teacher_hidden: s.teacher.as_ref().map(|t| t.hidden.clone()),
                    rng: s.rng.clone(),
                    life_return: s.life_return.clone(),
                    asm: s.asm.clone(),
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(SocialCollectorState { shards })
    }

    /// Puts back a state [`SocialCollector::state`] returned, into a
    /// collector built with the same options.
    pub fn set_state(&mut self, state: SocialCollectorState) -> Result<()> {
        crate::train::shards::check_saved_shards(state.shards.len(), self.shards.len())?;
        for (i, (s, saved)) in self.shards.iter_mut().zip(state.shards).enumerate() {
            let teacher_fits = match (&s.teacher, &saved.teacher_hidden) {
                (Some(t), Some(h)) => t.hidden.len() == h.len(),
                (None, None) => true,
                _ => false,
            };
            anyhow::ensure!(
                saved.env.len() == s.env.len() && saved.hidden.len() == s.hidden.len() && teacher_fits,
                "rollout shard {i} of the saved run does not fit this run (its worlds, recurrent size or teacher differ)"
            );
            s.ego.set_state(saved.ego)?;
            if let (Some(t), Some(h)) = (s.teacher.as_mut(), saved.teacher_hidden) {
                t.hidden = h;
            }
            s.env = saved.env;
            s.hidden = saved.hidden;
            s.rng = saved.rng;
            s.life_return = saved.life_return;
            s.asm = saved.asm;
        }
        Ok(())
    }
}

/// One shard of the collector's worlds, collected on one thread.
struct SocialShard {
    env: BatchEnv,
    ego: Box<dyn Policy>,
    hidden: Vec<f32>,
    teacher: Option<Teacher>,
    rng: Rng,
    ego_actions: Vec<u8>,
    social_actions: Vec<u8>,
    life_return: Vec<f64>,
    probs: Vec<f32>,
    lives: Vec<(f64, f64)>,
    ego_outcomes: Vec<Outcome>,
    /// This shard's part of the rollout.
    part: Rollout,
    /// Valid samples of the last rollout.
    valid: u64,
    /// What the last rollout's steps carry besides it.
    info: StepInfo,
    /// Whole episodes, when training takes them.
    asm: Option<EpisodeAssembler>,
}

impl SocialShard {
    fn new(
        cfg: ScenarioConfig,
        envs: usize,
        hidden: usize,
        seed: u64,
        ego: Box<dyn Policy>,
        teacher: Option<Teacher>,
    ) -> Result<Self> {
        let cols = envs * MAX_SOCIAL;
        let teacher = teacher.map(|mut t| {
            t.hidden = vec![0.0; cols * t.net.hidden()];
            t
        });
        Ok(Self {
            env: BatchEnv::new(cfg, envs, seed)?,
            ego,
            hidden: vec![0.0; cols * hidden],
            teacher,
            rng: Rng::new(derive_seed(seed, 0x50C1A1)),
            ego_actions: vec![0; envs],
            social_actions: vec![0; cols],
            life_return: vec![0.0; cols],
            probs: Vec::new(),
            lives: Vec::new(),
            ego_outcomes: Vec::new(),
            part: Rollout::default(),
            valid: 0,
            info: StepInfo::default(),
            asm: None,
        })
    }

    fn columns(&self) -> usize {
        self.env.len() * MAX_SOCIAL
    }

    fn extra_dim(&self, net_heads: &HeadKind) -> usize {
        cond_width(net_heads) + if self.teacher.is_some() { TEACHER_COLS } else { 0 }
    }

    /// Fills its part of the rollout (shaped like `like`, with this shard's columns).
    fn collect(&mut self, net: &PolicyNet, like: &Rollout) -> Result<()> {
        let c = self.columns();
        if (self.part.t_len, self.part.b, self.part.extra_dim) != (like.t_len, c, like.extra_dim) {
            self.part = Rollout::new(like.t_len, c, like.obs_dim, like.extra_dim, net.hidden());
        }
        let mut part = std::mem::take(&mut self.part);
        let res = self.collect_into(net, &mut part);
        self.part = part;
        self.valid = res?;
        Ok(())
    }

    fn collect_into(&mut self, net: &PolicyNet, r: &mut Rollout) -> Result<u64> {
        let c = self.columns();
        let h = net.hidden();
        let heads = net.config().heads.clone();
        let cw = cond_width(&heads);
        let xd = r.extra_dim;
        anyhow::ensure!(
            r.b == c && r.obs_dim == SOCIAL_OBS_DIM && xd == self.extra_dim(&heads),
            "rollout shape does not match the collector"
        );
        r.h0.copy_from_slice(&self.hidden);
        self.probs.clear();
        self.probs.resize(r.t_len * c * N_ACTIONS, 0.0);
        r.extra.fill(0.0);
        let mut valid_total = 0u64;
        let envs = self.env.len();
        self.info.resize(r.t_len, envs);
        let mut betas = vec![0f64; c];
        for t in 0..r.t_len {
            self.env.write_social_obs(r.obs_at(t))?;
            let rows = self.mark_rows(r, t, h, &mut betas);
            valid_total += rows.len() as u64;
            // Conditioning inputs of every valid row.
            let row_betas: Vec<f32> = rows.iter().map(|&i| betas[i] as f32).collect();
            for (j, &i) in rows.iter().enumerate() {
                let x = &mut r.extra[(t * c + i) * xd..(t * c + i + 1) * xd];
                match &heads {
                    HeadKind::Single => {}
                    HeadKind::BetaConditioned => x[0] = row_betas[j],
                    HeadKind::PerBeta { betas: g } => x[nearest(g, betas[i])] = 1.0,
                }
            }
            for s in 0..c {
                r.actions[t * c + s] = 0;
                r.logp[t * c + s] = 0.0;
                r.values[t * c + s] = 0.0;
            }
            self.social_actions.fill(0);
            if !rows.is_empty() {
                self.sample_actions(net, r, t, &rows, &row_betas)?;
                self.teach(r, t, &rows, &betas, cw)?;
            }
            self.step_worlds(r, t, &rows, &betas)?;
        }
        self.bootstrap_values(net, r, &heads)?;
        Ok(valid_total)
    }

    /// Marks step `t` of every column: valid (an externally driven car) or
    /// not, new (its recurrent state and life restart) or not, its β in
    /// `betas`; returns the valid columns.
    fn mark_rows(&mut self, r: &mut Rollout, t: usize, h: usize, betas: &mut [f64]) -> Vec<usize> {
        let c = self.columns();
        let mut rows: Vec<usize> = Vec::new();
        for (e, w) in self.env.worlds().iter().enumerate() {
            for k in 0..MAX_SOCIAL {
                let slot = k + 1;
                let i = e * MAX_SOCIAL + k;
                let s = t * c + i;
                let ext = w.is_present(slot) && w.driver(slot) == Driver::External;
                r.valid[s] = ext as u8 as f32;
                let fresh = w.step_count() == 0 || w.last_step().spawned[slot];
                r.keep[s] = if fresh { 0.0 } else { 1.0 };
                if fresh {
                    self.hidden[i * h..(i + 1) * h].fill(0.0);
                    self.life_return[i] = 0.0;
                    if let Some(tch) = self.teacher.as_mut() {
                        let th = tch.net.hidden();
                        tch.hidden[i * th..(i + 1) * th].fill(0.0);
                    }
                }
                betas[i] = w.beta(slot);
                if ext {
                    rows.push(i);
                }
            }
        }
        rows
    }

    /// Samples the actions of the valid `rows` at step `t` and records them
    /// with their log-probabilities, values and probabilities.
    fn sample_actions(
        &mut self,
        net: &PolicyNet,
        r: &mut Rollout,
        t: usize,
        rows: &[usize],
        row_betas: &[f32],
    ) -> Result<()> {
        let c = self.columns();
        let (probs, values) = self.forward(net, r, t, rows, row_betas)?;
        for (j, &i) in rows.iter().enumerate() {
            let p = &probs[j * N_ACTIONS..(j + 1) * N_ACTIONS];
            let u = self.rng.uniform() as f32;
            let a = if u < p[0] {
                0
            } else if u < p[0] + p[1] {
                1
            } else {
                2
            };
            let s = t * c + i;
            self.social_actions[i] = a as u8;
            r.actions[s] = a;
            r.logp[s] = p[a as usize].max(1e-12).ln();
            r.values[s] = values[j];
            self.probs[s * N_ACTIONS..(s + 1) * N_ACTIONS].copy_from_slice(p);
        }
        Ok(())
    }

    /// The ego acts, the worlds step, and step `t`'s rewards, ends, car lives
    /// and ego outcomes are recorded.
    fn step_worlds(&mut self, r: &mut Rollout, t: usize, rows: &[usize], betas: &[f64]) -> Result<()> {
        let c = self.columns();
        let envs = self.env.len();
        self.ego.act(self.env.worlds(), &mut self.ego_actions)?;
        // The ego's critic of the state it acted in (before the step).
        for e in 0..envs {
            self.info.ego_value[t * envs + e] = self.ego.value(e).unwrap_or(0.0);
        }
        self.env.step(&self.ego_actions, &self.social_actions)?;
        for s in 0..c {
            r.rewards[t * c + s] = 0.0;
            r.dones[t * c + s] = 0.0;
        }
        for e in 0..envs {
            self.info.ego_reward[t * envs + e] = self.env.reward[e * N_SLOTS];
            self.info.ended[t * envs + e] = self.env.ended[e].is_some();
        }
        for i in 0..c {
            self.info.beta[t * c + i] = betas[i] as f32;
        }
        for &i in rows {
            let (e, k) = (i / MAX_SOCIAL, i % MAX_SOCIAL);
            let s = t * c + i;
            let rew = self.env.reward[e * N_SLOTS + k + 1];
            let done = self.env.done[e * N_SLOTS + k + 1];
            r.rewards[s] = rew;
            r.dones[s] = done;
            self.life_return[i] += rew as f64;
            if done > 0.0 {
                self.lives.push((betas[i], self.life_return[i]));
                self.life_return[i] = 0.0;
            }
        }
        for end in self.env.ended.iter().flatten() {
            self.ego_outcomes.push(end.outcome);
        }
        Ok(())
    }

    /// Bootstrap values of the states after the rollout.
    fn bootstrap_values(&mut self, net: &PolicyNet, r: &mut Rollout, heads: &HeadKind) -> Result<()> {
        let dev = Device::Cpu;
        let c = self.columns();
        let h = net.hidden();
        let mut obs = vec![0f32; c * SOCIAL_OBS_DIM];
        self.env.write_social_obs(&mut obs)?;
        r.last_values.fill(0.0);
        let mut rows = Vec::new();
        let mut hid = Vec::new();
        let mut x = Vec::new();
        let mut row_betas = Vec::new();
        for (e, w) in self.env.worlds().iter().enumerate() {
            for k in 0..MAX_SOCIAL {
                let slot = k + 1;
                let i = e * MAX_SOCIAL + k;
                if !(w.is_present(slot) && w.driver(slot) == Driver::External) {
                    continue;
                }
                rows.push(i);
                x.extend_from_slice(&obs[i * SOCIAL_OBS_DIM..(i + 1) * SOCIAL_OBS_DIM]);
                if w.step_count() == 0 || w.last_step().spawned[slot] {
                    hid.extend(std::iter::repeat_n(0f32, h));
                } else {
                    hid.extend_from_slice(&self.hidden[i * h..(i + 1) * h]);
                }
                row_betas.push(w.beta(slot) as f32);
            }
        }
        if !rows.is_empty() {
            let n = rows.len();
            let inp = social_inputs(
                &Tensor::from_vec(x, (n, SOCIAL_OBS_DIM), &dev)?,
                social_cond(heads, &row_betas, &dev)?,
            )?;
            let out = net.step(&inp, &Tensor::from_vec(hid, (n, h), &dev)?)?;
            for (j, v) in out.values.to_vec1::<f32>()?.into_iter().enumerate() {
                r.last_values[rows[j]] = v;
            }
        }
        Ok(())
    }

    fn forward(
        &mut self,
        net: &PolicyNet,
        r: &Rollout,
        t: usize,
        rows: &[usize],
        row_betas: &[f32],
    ) -> Result<(Vec<f32>, Vec<f32>)> {
        let dev = Device::Cpu;
        let c = self.columns();
        let h = net.hidden();
        let n = rows.len();
        let mut x = Vec::with_capacity(n * SOCIAL_OBS_DIM);
        let mut h0 = Vec::with_capacity(n * h);
        for &i in rows {
            let s = t * c + i;
            x.extend_from_slice(&r.obs[s * SOCIAL_OBS_DIM..(s + 1) * SOCIAL_OBS_DIM]);
            h0.extend_from_slice(&self.hidden[i * h..(i + 1) * h]);
        }
        let inp = social_inputs(
            &Tensor::from_vec(x, (n, SOCIAL_OBS_DIM), &dev)?,
            social_cond(&net.config().heads, row_betas, &dev)?,
        )?;
        let out = net.step(&inp, &Tensor::from_vec(h0, (n, h), &dev)?)?;
        let probs = candle_nn::ops::softmax_last_dim(&out.logits)?
            .flatten_all()?
            .to_vec1::<f32>()?;
        anyhow::ensure!(
            probs.iter().all(|p| p.is_finite()),
            "the social policy produced non-finite probabilities"
        );
        let hid = out.hidden.flatten_all()?.to_vec1::<f32>()?;
        for (j, &i) in rows.iter().enumerate() {
            self.hidden[i * h..(i + 1) * h].copy_from_slice(&hid[j * h..(j + 1) * h]);
        }
        Ok((probs, out.values.to_vec1::<f32>()?))
    }

    /// Runs the teacher on the rows it has a guide for, recording weight 1
    /// and the guide's probabilities after the conditioning columns.
    fn teach(&mut self, r: &mut Rollout, t: usize, rows: &[usize], betas: &[f64], cw: usize) -> Result<()> {
        let Some(tch) = self.teacher.as_mut() else {
            return Ok(());
        };
        let dev = Device::Cpu;
        let c = self.env.len() * MAX_SOCIAL;
        let th = tch.net.hidden();
        let m = tch.betas.len();
        let mut sel = Vec::new();
        let mut x = Vec::new();
        let mut h0 = Vec::new();
        let mut onehot = Vec::new();
        for &i in rows {
            let Some(head) = tch.head_for(betas[i]) else {
                continue;
            };
            let s = t * c + i;
            let start = x.len();
            x.extend_from_slice(&r.obs[s * SOCIAL_OBS_DIM..(s + 1) * SOCIAL_OBS_DIM]);
            // The guide sees the car as one of its own preference.
            x[start + 2] = tch.betas[head] as f32;
            h0.extend_from_slice(&tch.hidden[i * th..(i + 1) * th]);
            let mut oh = vec![0f32; m];
            oh[head] = 1.0;
            onehot.extend(oh);
            sel.push(i);
        }
        if sel.is_empty() {
            return Ok(());
        }
        let n = sel.len();
        let inp = social_inputs(
            &Tensor::from_vec(x, (n, SOCIAL_OBS_DIM), &dev)?,
            Some(Tensor::from_vec(onehot, (n, m), &dev)?),
        )?;
        let out = tch.net.step(&inp, &Tensor::from_vec(h0, (n, th), &dev)?)?;
        let probs = candle_nn::ops::softmax_last_dim(&out.logits)?
            .flatten_all()?
            .to_vec1::<f32>()?;
        let hid = out.hidden.flatten_all()?.to_vec1::<f32>()?;
        let xd = r.extra_dim;
        for (j, &i) in sel.iter().enumerate() {
            tch.hidden[i * th..(i + 1) * th].copy_from_slice(&hid[j * th..(j + 1) * th]);
            let s = t * c + i;
            let x = &mut r.extra[s * xd + cw..s * xd + cw + TEACHER_COLS];
            x[0] = 1.0;
            x[1..].copy_from_slice(&probs[j * N_ACTIONS..(j + 1) * N_ACTIONS]);
        }
        Ok(())
    }
}
