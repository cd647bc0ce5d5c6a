//! [`BetaFilter`]: what an ego can learn of each car's preference β from
//! how it drives, with the meta-policy π(a | o, β) as its model of drivers.
//!
//! A Bayesian filter per social car over a grid of β. Each step, the
//! likelihood of what the car did is read at every grid point: the
//! meta-policy's probability of each action at that β (run on the
//! observation the car had, with its own β set to the grid point and its
//! neighbours' to their posterior means), times how well that action
//! explains the speed the car then showed ([`World::external_next_speeds`]:
//! a Gaussian of width [`BetaFilterConfig::speed_noise`] on the speed
//! error). Only positions and velocities enter; no car's β, trait, driver or
//! random draws are read.
//!
//! Cars that drive like no β (IDM cars, A2C drivers) get a posterior anyway.
//! To keep it from collapsing on one wrong point, each step's likelihood is
//! mixed with a uniform action model: `(1 − ε) · Σₐ π(a | β) N(a) + ε · Σₐ
//! N(a) / 3`. One step can then shift the odds of two grid points by at most
//! a factor of about `3 / ε`, however badly the model fits, while a car that
//! keeps acting as one β does keeps pulling the posterior there. The mixture
//! does not bound the other way a posterior goes wrong: the model's small
//! differences between nearby β (0.95 against 0.90 for `go`), summed over
//! many steps of ordinary driving in which every β acts alike, make it surer
//! than it is right. So each step's likelihood is also tempered, raised to
//! [`BetaFilterConfig::temperature`] (½ by default: on 10 episodes of
//! meta-policy cars the true β lay within one standard deviation of the
//! mean after 5 s for 77% of the cars, 63% untempered).
//!
//! Each grid point keeps its own recurrent state per car, so a planner can
//! hand a copy of a car the state that goes with the β it drew for it.
//!
//! An optional second family of hypotheses ([`BetaFilterConfig::blind_prior`],
//! off by default) is the meta-policy on the same grid with the ego left
//! out of the car's observation: a car that will not stop for the ego. On
//! 20 episodes its posterior mass came out alike for A2C and meta-policy
//! cars (0.16–0.19): most steps of driving do not depend on the ego.
//!
//! Another option, off by default ([`BetaFilterConfig::episode_types`]),
//! takes an episode's cars to be all IDM drivers or all meta-policy
//! drivers, as the robust ego's training mix has them: the odds of an IDM
//! driver then pool every car seen in the episode. Over 500 episodes of
//! Meta-RL it found the episode's kind within a second and drove no
//! better (the record `ego-plan-priors-2026-12-25`).

use super::AgentError;
use super::learned_social::{SocialNet, step_rows};
use crate::obs::{SOCIAL_MASK_OFFSET, SOCIAL_NODE_DIM, SOCIAL_NODES_OFFSET, SOCIAL_OBS_DIM, social::write_social_obs};
use crate::sim::config::BETA_LIMIT;
use crate::sim::{Believed, EGO, MAX_SOCIAL, N_ACTIONS, N_SLOTS, Trait, World};
use candle_core::Device;
use serde::Serialize;

/// How the filter reads β.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BetaFilterConfig {
    /// The grid of β (ascending); the prior is uniform over it.
    pub grid: Vec<f64>,
    /// ε: the weight of the uniform action model in each step's likelihood.
    pub uniform_mix: f64,
    /// How far (m/s) a car's speed may stray from what its action predicts.
    pub speed_noise: f64,
    /// τ: each step's likelihood is raised to this power (1: the full
    /// likelihood), since the model's small differences between nearby β,
    /// summed over many steps of ordinary driving, would otherwise make a
    /// posterior surer of its β than it is right.
    pub temperature: f64,
    /// The prior probability that a car is an IDM driver (either trait,
    /// half each) rather than a meta-policy driver; 0 takes every car for
    /// a meta-policy driver.
    pub idm_prior: f64,
    /// The prior probability that a car is a meta-policy driver that does
    /// not see the ego (its observation has no ego): a second family of
    /// hypotheses on the same grid, for cars that will not stop for the ego
    /// however it drives. 0 leaves the family out.
    pub blind_prior: f64,
    /// Whether the cars of an episode are taken to be all IDM drivers or
    /// all meta-policy drivers, as in the robust ego's training mix
    /// (method §6: each episode's cars are IDM or meta-policy, half each),
    /// rather than each car one or the other on its own: then the odds
    /// that a car is an IDM driver pool the evidence of every car seen in
    /// the episode so far, and cars still to come spawn with those odds
    /// ([`BetaFilterConfig::idm_prior`] is then the episode's prior).
    pub episode_types: bool,
}

impl Default for BetaFilterConfig {
    fn default() -> Self {
        Self {
            // 13 points on [−3, 3]: the whole dial of the sandbox and of the
            // widest social set.
            grid: (0..13).map(|i| -3.0 + 0.5 * i as f64).collect(),
            uniform_mix: 0.1,
            speed_noise: 0.1,
            // See the module's documentation.
            temperature: 0.5,
            idm_prior: 0.5,
            blind_prior: 0.0,
            episode_types: false,
        }
    }
}

impl BetaFilterConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), AgentError> {
        let bad = |what: &str| Err(AgentError::Net(format!("β filter settings: {what}")));
        if self.grid.is_empty() {
            return bad("the β grid is empty");
        }
        if self.grid.iter().any(|b| !b.is_finite() || b.abs() > BETA_LIMIT) {
            return bad("every β of the grid must be finite and within ±10");
        }
        if self.grid.windows(2).any(|w| w[0] >= w[1]) {
            return bad("the β grid must be ascending");
        }
        if !(self.uniform_mix > 0.0 && self.uniform_mix <= 1.0) {
            return bad("the uniform mixture must be in (0, 1]");
        }
        if !(self.speed_noise.is_finite() && self.speed_noise > 0.0) {
            return bad("the speed noise must be positive");
        }
        if !(self.temperature > 0.0 && self.temperature <= 1.0) {
            return bad("the temperature must be in (0, 1]");
        }
        if !(0.0..1.0).contains(&self.idm_prior) {
            return bad("the IDM prior must be in [0, 1)");
        }
        if !(0.0..1.0).contains(&self.blind_prior) || self.idm_prior + self.blind_prior >= 1.0 {
            return bad("the prior of drivers that ignore the ego must be in [0, 1), and with the IDM prior below 1");
        }
        if self.episode_types && self.idm_prior <= 0.0 {
            return bad("episodes of IDM or learned cars need an IDM prior above 0");
        }
        Ok(())
    }
}

/// A β filter for every social car of a batch of worlds (see the module's
/// documentation). Call [`BetaFilter::update`] on each new state before
/// reading the posteriors, then [`BetaFilter::advance`].
#[derive(Clone, Debug)]
pub struct BetaFilter {
    cfg: BetaFilterConfig,
    nets: Vec<SocialNet>,
    device: Device,
    hidden_size: usize,
    n: usize,
    /// `[n × 12 × (M + 2)]` posteriors: the M meta-policy hypotheses (the
    /// grid's β seeing the ego, then, with a blind prior, the grid's β not
    /// seeing it), then IDM conservative and IDM aggressive.
    post: Vec<f64>,
    /// The prior over those hypotheses.
    prior: Vec<f64>,
    /// With [`BetaFilterConfig::episode_types`]: `[n × 12 × (M + 2)]` the
    /// posteriors with each car's odds of being an IDM driver replaced by
    /// the episode's.
    pooled: Vec<f64>,
    /// With [`BetaFilterConfig::episode_types`], per world: the log-odds of
    /// a learned episode that the cars gone from it gave, and the episode's
    /// log-odds now.
    gone: Vec<f64>,
    odds: Vec<f64>,
    /// `[n × 12]` the gap in front of each car when it was first seen
    /// (infinite: none), the IDM hypotheses' minimum gap comes from it.
    s_des0: Vec<f64>,
    /// `[n × 12 × M × H]` recurrent states, after the last advance.
    hidden: Vec<f32>,
    /// `[n × 12 × M]` action probabilities at the last advance.
    probs: Vec<[f32; N_ACTIONS]>,
    /// `[n × 12]` the speeds each action would give the car, then each
    /// IDM trait (last advance).
    next: Vec<[f64; N_ACTIONS + 2]>,
    /// `[n × 12]` whether the car was advanced at the last advance and is
    /// the same car now.
    tracked: Vec<bool>,
    /// Per world: the step of its last advance.
    at: Vec<Option<u32>>,
    /// Per world: the step of its last update.
    updated: Vec<Option<u32>>,
    rows: Vec<f32>,
    betas: Vec<f32>,
    idx: Vec<usize>,
}

impl BetaFilter {
    /// A filter reading β with the meta-policy `net`. Fails on bad settings
    /// or on a network that is not conditioned on β.
    pub fn new(cfg: BetaFilterConfig, net: SocialNet) -> Result<Self, AgentError> {
        cfg.validate()?;
        if !matches!(
            net.net.config().heads,
            crate::nets::policy_net::HeadKind::BetaConditioned
        ) {
            return Err(AgentError::Net(
                "the β filter needs a meta-policy (a network conditioned on β)".into(),
            ));
        }
        let hidden_size = net.net.hidden();
        let g = cfg.grid.len();
        let mut prior = vec![(1.0 - cfg.idm_prior - cfg.blind_prior) / g as f64; g];
        if cfg.blind_prior > 0.0 {
            prior.extend(std::iter::repeat_n(cfg.blind_prior / g as f64, g));
        }
        prior.extend([cfg.idm_prior / 2.0; 2]);
        Ok(Self {
            cfg,
            prior,
            pooled: Vec::new(),
            gone: Vec::new(),
            odds: Vec::new(),
            s_des0: Vec::new(),
            nets: vec![net],
            device: Device::Cpu,
            hidden_size,
            n: 0,
            post: Vec::new(),
            hidden: Vec::new(),
            probs: Vec::new(),
            next: Vec::new(),
            tracked: Vec::new(),
            at: Vec::new(),
            updated: Vec::new(),
            rows: Vec::new(),
            betas: Vec::new(),
            idx: Vec::new(),
        })
    }

    /// Its settings.
    pub fn config(&self) -> &BetaFilterConfig {
        &self.cfg
    }

    /// The grid of β.
    pub fn grid(&self) -> &[f64] {
        &self.cfg.grid
    }

    /// The meta-policy it reads β with.
    pub fn net(&self) -> &SocialNet {
        &self.nets[0]
    }

    fn g(&self) -> usize {
        self.cfg.grid.len()
    }

    /// Meta-policy hypotheses per car: the grid, twice with a blind prior.
    fn m(&self) -> usize {
        self.prior.len() - 2
    }

    /// Hypotheses per car: the meta-policy's, then the two IDM traits.
    fn hyp(&self) -> usize {
        self.prior.len()
    }

    fn resize(&mut self, n: usize) {
        if self.n == n {
            return;
        }
        let (m, h) = (self.m(), self.hidden_size);
        let cars = n * MAX_SOCIAL;
        self.n = n;
        self.post = self.prior.repeat(cars);
        self.pooled = if self.cfg.episode_types {
            self.post.clone()
        } else {
            Vec::new()
        };
        self.gone = vec![0.0; n];
        self.odds = vec![self.prior_log_odds(); n];
        self.s_des0 = vec![f64::INFINITY; cars];
        self.hidden = vec![0.0; cars * m * h];
        self.probs = vec![[1.0 / N_ACTIONS as f32; N_ACTIONS]; cars * m];
        self.next = vec![[0.0; N_ACTIONS + 2]; cars];
        self.tracked = vec![false; cars];
        self.at = vec![None; n];
        self.updated = vec![None; n];
        self.rows = vec![0.0; cars * m * SOCIAL_OBS_DIM];
        self.betas = vec![0.0; cars * m];
    }

    /// The prior log-odds that a car (with [`BetaFilterConfig::episode_types`],
    /// an episode) is learned rather than IDM.
    fn prior_log_odds(&self) -> f64 {
        ((1.0 - self.cfg.idm_prior) / self.cfg.idm_prior).ln()
    }

    /// The masses of car `i`'s own posterior on the learned drivers'
    /// hypotheses and on the IDM drivers'.
    fn families(&self, i: usize) -> (f64, f64) {
        let (m, k) = (self.m(), self.hyp());
        let p = &self.post[i * k..(i + 1) * k];
        (p[..m].iter().sum(), p[m..].iter().sum())
    }

    /// The log-odds of a learned driver against an IDM driver that a car's
    /// driving alone gave, over those of the prior, from its [`Self::families`]
    /// (bounded: a family's mass may underflow where the other fits far better).
    fn evidence(&self, (learned, idm): (f64, f64)) -> f64 {
        ((learned.max(1e-300) / idm.max(1e-300)).ln() - self.prior_log_odds()).clamp(-EVIDENCE_LIMIT, EVIDENCE_LIMIT)
    }

    /// With [`BetaFilterConfig::episode_types`]: the episode's log-odds of
    /// learned cars from every car seen in world `e`, and each present car's
    /// posterior with those odds.
    fn pool(&mut self, e: usize) {
        let (m, k) = (self.m(), self.hyp());
        let masses: [(f64, f64); MAX_SOCIAL] = std::array::from_fn(|j| self.families(e * MAX_SOCIAL + j));
        self.odds[e] = self.prior_log_odds() + self.gone[e] + masses.iter().map(|&f| self.evidence(f)).sum::<f64>();
        let learned = self.learned_probability(e);
        for (j, (l, d)) in masses.into_iter().enumerate() {
            let i = e * MAX_SOCIAL + j;
            let (src, dst) = (&self.post[i * k..(i + 1) * k], &mut self.pooled[i * k..(i + 1) * k]);
            if l > 0.0 && d > 0.0 {
                src[..m]
                    .iter()
                    .zip(&mut dst[..m])
                    .for_each(|(s, t)| *t = s / l * learned);
                src[m..]
                    .iter()
                    .zip(&mut dst[m..])
                    .for_each(|(s, t)| *t = s / d * (1.0 - learned));
            } else {
                dst.copy_from_slice(src);
            }
        }
    }

    /// With [`BetaFilterConfig::episode_types`], the probability that world
    /// `env`'s episode is one of learned cars (the prior's before any car
    /// was seen); without, the prior's probability that a car is learned.
    pub fn learned_probability(&self, env: usize) -> f64 {
        match self.odds.get(env) {
            Some(&o) if self.cfg.episode_types => 1.0 / (1.0 + (-o).exp()),
            _ => 1.0 - self.cfg.idm_prior,
        }
    }

    fn reset_car(&mut self, i: usize) {
        let k = self.hyp();
        self.post[i * k..(i + 1) * k].copy_from_slice(&self.prior);
        self.tracked[i] = false;
    }

    /// Takes in what every car did since the last [`BetaFilter::advance`]
    /// (the speed it shows now): each posterior is updated, and a car new
    /// to its slot starts from the prior. Calling it again on the same
    /// state changes nothing.
    pub fn update(&mut self, worlds: &[World]) {
        self.resize(worlds.len());
        let (m, nh) = (self.m(), self.hyp());
        let (eps, sigma, tau) = (self.cfg.uniform_mix, self.cfg.speed_noise, self.cfg.temperature);
        for (e, w) in worlds.iter().enumerate() {
            let step = w.step_count();
            if self.updated[e] == Some(step) {
                continue;
            }
            self.updated[e] = Some(step);
            let follows = self.at[e].is_some_and(|a| a + 1 == step);
            if !follows {
                // A new episode (or a gap in the watching): nothing seen yet.
                self.gone[e] = 0.0;
            }
            for k in 0..MAX_SOCIAL {
                let (slot, i) = (k + 1, e * MAX_SOCIAL + k);
                if !(follows && self.tracked[i] && w.is_present(slot) && !w.last_step().spawned[slot]) {
                    if follows && self.cfg.episode_types {
                        // A car gone from the episode still says what kind it was.
                        self.gone[e] += self.evidence(self.families(i));
                    }
                    self.reset_car(i);
                    continue;
                }
                let v = w.velocity(slot).x * w.direction(slot);
                // Gaussians of the speed error (the three actions, then the
                // two IDM traits), scaled so that the best one's is 1.
                let z: [f64; N_ACTIONS + 2] = std::array::from_fn(|a| ((v - self.next[i][a]) / sigma).powi(2));
                let z_min = z.iter().copied().fold(f64::INFINITY, f64::min);
                let lik: [f64; N_ACTIONS + 2] = std::array::from_fn(|a| (-0.5 * (z[a] - z_min)).exp());
                let uniform = lik[..N_ACTIONS].iter().sum::<f64>() / N_ACTIONS as f64;
                let post = &mut self.post[i * nh..(i + 1) * nh];
                let mut total = 0.0;
                for (h, q) in post.iter_mut().enumerate() {
                    let model = if h < m {
                        let p = &self.probs[i * m + h];
                        (0..N_ACTIONS).map(|a| p[a] as f64 * lik[a]).sum()
                    } else {
                        lik[N_ACTIONS + h - m]
                    };
                    *q *= ((1.0 - eps) * model + eps * uniform).powf(tau);
                    total += *q;
                }
                if total.is_finite() && total > 0.0 {
                    post.iter_mut().for_each(|q| *q /= total);
                } else {
                    post.copy_from_slice(&self.prior);
                }
            }
            if self.cfg.episode_types {
                self.pool(e);
            }
        }
    }

    /// Runs the meta-policy at every grid point on the present state of
    /// every car, for the next [`BetaFilter::update`]: its action
    /// probabilities, its recurrent states, and the speeds each action would
    /// give the car. Calling it again on the same state changes nothing.
    pub fn advance(&mut self, worlds: &[World]) -> Result<(), AgentError> {
        self.resize(worlds.len());
        let (g, m, h) = (self.g(), self.m(), self.hidden_size);
        self.idx.clear();
        let mut row = [0f32; SOCIAL_OBS_DIM];
        for (e, w) in worlds.iter().enumerate() {
            let step = w.step_count();
            if w.is_done() || self.at[e] == Some(step) {
                continue;
            }
            if self.updated[e] != Some(step) {
                return Err(AgentError::Net(
                    "the β filter advanced a state it was not updated on".into(),
                ));
            }
            let means: [f64; N_SLOTS] = std::array::from_fn(|slot| match slot {
                0 => 0.0,
                s => self.mean_std(e, s).map_or(0.0, |m| m.0),
            });
            for k in 0..MAX_SOCIAL {
                let (slot, i) = (k + 1, e * MAX_SOCIAL + k);
                if !w.is_present(slot) {
                    self.tracked[i] = false;
                    continue;
                }
                if !self.tracked[i] {
                    self.hidden[i * m * h..(i + 1) * m * h].fill(0.0);
                    // The gap an IDM driver keeps a fraction of: the one it first saw.
                    self.s_des0[i] = w.front_gap(slot);
                }
                self.tracked[i] = true;
                let ext = w.external_next_speeds(slot)?;
                self.next[i][..N_ACTIONS].copy_from_slice(&ext);
                for (t, tr) in [Trait::Conservative, Trait::Aggressive].into_iter().enumerate() {
                    self.next[i][N_ACTIONS + t] = w.idm_next_speed(slot, tr, self.s_des0[i] * mid_s0(tr))?;
                }
                write_social_obs(w, slot, &mut row)?;
                // Its neighbours as the ego believes them, never as they are.
                for (j, mean) in means.iter().enumerate().skip(1) {
                    if j != slot && w.is_present(j) {
                        row[SOCIAL_NODES_OFFSET + j * SOCIAL_NODE_DIM + 4] = *mean as f32;
                    }
                }
                for q in 0..m {
                    if q == g {
                        // The blind family: the same row without the ego.
                        row[SOCIAL_NODES_OFFSET + EGO * SOCIAL_NODE_DIM..][..SOCIAL_NODE_DIM].fill(0.0);
                        row[SOCIAL_MASK_OFFSET + EGO] = 0.0;
                    }
                    let (r, b) = (i * m + q, self.cfg.grid[q % g]);
                    row[2] = b as f32;
                    self.rows[r * SOCIAL_OBS_DIM..(r + 1) * SOCIAL_OBS_DIM].copy_from_slice(&row);
                    self.betas[r] = b as f32;
                    self.idx.push(r);
                }
            }
            self.at[e] = Some(step);
        }
        if self.idx.is_empty() {
            return Ok(());
        }
        let out = step_rows(
            &self.nets,
            &self.rows,
            &self.hidden,
            &self.betas,
            &self.idx,
            &self.device,
        )?;
        for (j, &r) in self.idx.iter().enumerate() {
            self.probs[r] = out.probs[j];
            self.hidden[r * h..(r + 1) * h].copy_from_slice(&out.hidden[j * h..(j + 1) * h]);
        }
        Ok(())
    }

    /// The posterior of the car in `slot` (1..=12) of world `env` (the
    /// prior for a car not yet seen): over the grid's β, then (with a blind
    /// prior) the grid's β of drivers that do not see the ego, then IDM
    /// conservative, then IDM aggressive ([`BetaFilter::hypothesis`]).
    pub fn posterior(&self, env: usize, slot: usize) -> Option<&[f64]> {
        let k = self.hyp();
        if env >= self.n || slot == 0 || slot > MAX_SOCIAL {
            return None;
        }
        let i = env * MAX_SOCIAL + slot - 1;
        let post = if self.cfg.episode_types {
            &self.pooled
        } else {
            &self.post
        };
        Some(&post[i * k..(i + 1) * k])
    }

    /// What hypothesis `h` of a posterior takes the car in `slot` of world
    /// `env` to be.
    pub fn hypothesis(&self, env: usize, slot: usize, h: usize) -> Believed {
        let (g, m) = (self.g(), self.m());
        match h.checked_sub(m) {
            None if h < g => Believed::Meta(self.cfg.grid[h]),
            None => Believed::Blind(self.cfg.grid[h - g]),
            Some(t) => Believed::Idm {
                tr: if t == 0 { Trait::Conservative } else { Trait::Aggressive },
                s_des0: self
                    .s_des0
                    .get(env * MAX_SOCIAL + slot.max(1) - 1)
                    .copied()
                    .unwrap_or(f64::INFINITY),
            },
        }
    }

    /// The posterior mean of β and its standard deviation for the car in
    /// `slot` of world `env`, given that it is a meta-policy driver (seeing
    /// the ego or not).
    pub fn mean_std(&self, env: usize, slot: usize) -> Option<(f64, f64)> {
        let p = &self.posterior(env, slot)?[..self.m()];
        let mass: f64 = p.iter().sum();
        if mass <= 0.0 {
            return None;
        }
        let grid = self.cfg.grid.iter().cycle();
        let mean: f64 = p.iter().zip(grid.clone()).map(|(q, b)| q * b).sum::<f64>() / mass;
        let var: f64 = p.iter().zip(grid).map(|(q, b)| q * (b - mean).powi(2)).sum::<f64>() / mass;
        Some((mean, var.max(0.0).sqrt()))
    }

    /// The posterior probability that the car in `slot` of world `env` is
    /// a meta-policy driver that does not see the ego (0 without a blind
    /// prior).
    pub fn blind_probability(&self, env: usize, slot: usize) -> Option<f64> {
        let p = self.posterior(env, slot)?;
        Some(p[self.g()..self.m()].iter().sum())
    }

    /// The posterior probability that the car in `slot` of world `env` is
    /// an IDM driver (either trait).
    pub fn idm_probability(&self, env: usize, slot: usize) -> Option<f64> {
        let p = self.posterior(env, slot)?;
        Some(p[self.m()..].iter().sum())
    }

    /// Whether the car in `slot` of world `env` has been watched for a step
    /// at least (its recurrent states belong to it).
    pub fn tracks(&self, env: usize, slot: usize) -> bool {
        env < self.n && (1..=MAX_SOCIAL).contains(&slot) && self.tracked[env * MAX_SOCIAL + slot - 1]
    }

    /// The hypothesis at quantile `u` ∈ [0, 1) of the posterior of the car
    /// in `slot` of world `env`.
    pub fn quantile(&self, env: usize, slot: usize, u: f64) -> usize {
        let Some(p) = self.posterior(env, slot) else { return 0 };
        let mut acc = 0.0;
        for (q, w) in p.iter().enumerate() {
            acc += w;
            if u < acc {
                return q;
            }
        }
        p.len() - 1
    }

    /// The recurrent state of the car in `slot` of world `env` under
    /// meta-policy hypothesis `q` (one of [`BetaFilter::hypothesis`]'s
    /// `Meta` or `Blind`).
    pub fn hidden_at(&self, env: usize, slot: usize, q: usize) -> &[f32] {
        let (m, h) = (self.m(), self.hidden_size);
        let r = (env * MAX_SOCIAL + slot - 1) * m + q;
        &self.hidden[r * h..(r + 1) * h]
    }
}

/// The most log-odds of a learned driver against an IDM one that one car's
/// driving gives (its families' masses may underflow).
const EVIDENCE_LIMIT: f64 = 50.0;

/// The middle of the fraction of its first gap an IDM driver of trait `tr`
/// keeps as its minimum gap (it draws a fresh one every step).
fn mid_s0(tr: Trait) -> f64 {
    match tr {
        Trait::Conservative => 0.6,
        Trait::Aggressive => 0.4,
    }
}
