//! [`EpisodeRun`]: the evaluator's seeded episodes, one step at a time, for
//! an ego that acts from outside (the Python package's `benchmark`, whose
//! driver may be any callable on observations). Every evaluation runs
//! through it ([`super::episodes::evaluate`]), so an outside ego that acts
//! as a shipped one gets its numbers to the last digit.
//!
//! `parallel` worlds run at a time, episode `k` seeded `derive_seed(seed,
//! k)`; a world whose episode ends takes the next episode, and the social
//! drivers act on every world in one batch each step.

use super::episodes::{EpisodeRecord, EvalResult};
use anyhow::{Context, Result};
use tjunction_core::agents::Policy;
use tjunction_core::rng::derive_seed;
use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig, World};

/// Seeded episodes stepped by a caller's ego actions (see the module's
/// documentation).
pub struct EpisodeRun {
    dt: f64,
    seed: u64,
    episodes: usize,
    worlds: Vec<World>,
    /// Which episode each world is running.
    episode_of: Vec<usize>,
    running: Vec<bool>,
    next: usize,
    records: Vec<EpisodeRecord>,
    social_actions: Vec<u8>,
}

impl EpisodeRun {
    /// The first `parallel` (at most `episodes`) episodes of `cfg` from
    /// base seed `seed`. Fails on no episodes or a bad config.
    pub fn new(cfg: &ScenarioConfig, episodes: usize, seed: u64, parallel: usize) -> Result<Self> {
        anyhow::ensure!(episodes > 0, "need at least one episode");
        let n = parallel.clamp(1, episodes);
        let worlds: Vec<World> = (0..n)
            .map(|k| World::new(cfg.clone(), derive_seed(seed, k as u64)))
            .collect::<tjunction_core::Result<_>>()
            .context("building the evaluation worlds")?;
        Ok(Self {
            dt: cfg.dt,
            seed,
            episodes,
            episode_of: (0..n).collect(),
            running: vec![true; n],
            next: n,
            records: Vec::with_capacity(episodes),
            social_actions: vec![0u8; n * MAX_SOCIAL],
            worlds,
        })
    }

    /// The worlds, one ego action each per step (a world whose last
    /// episode has ended stays, done, and its action is ignored).
    pub fn worlds(&self) -> &[World] {
        &self.worlds
    }

    /// Whether world `e` still runs an episode.
    pub fn running(&self, e: usize) -> bool {
        self.running.get(e).copied().unwrap_or(false)
    }

    /// Episodes finished so far.
    pub fn finished(&self) -> usize {
        self.records.len()
    }

    /// Whether every episode has finished.
    pub fn is_done(&self) -> bool {
        !self.running.iter().any(|r| *r)
    }

    /// One step of every running world with `ego_actions` (one per world),
    /// the social cars driven by `social`; a world whose episode ends is
    /// recorded and takes the next episode, if one is left. Fails on a
    /// wrong number of actions or an action out of range.
    pub fn step<'s>(&mut self, ego_actions: &[u8], social: Option<&mut (dyn Policy + 's)>) -> Result<()> {
        let n = self.worlds.len();
        anyhow::ensure!(
            ego_actions.len() == n,
            "{} ego actions for {n} worlds",
            ego_actions.len()
        );
        if let Some(s) = social {
            s.act(&self.worlds, &mut self.social_actions)?;
        }
        for e in 0..n {
            if !self.running[e] {
                continue;
            }
            let acts = &self.social_actions[e * MAX_SOCIAL..(e + 1) * MAX_SOCIAL];
            let outcome = self.worlds[e].step(ego_actions[e], acts)?.outcome;
            if let Some(outcome) = outcome {
                let w = &self.worlds[e];
                let path = w.ego_path_state();
                self.records.push(EpisodeRecord {
                    episode: self.episode_of[e],
                    seed: w.seed(),
                    outcome,
                    steps: w.step_count(),
                    ego_s: path.s,
                    ego_v: path.v_s,
                    social_cars: w.social_count(),
                    contact: w.ego_contact(),
                });
                if self.next < self.episodes {
                    self.worlds[e].reset(derive_seed(self.seed, self.next as u64));
                    self.episode_of[e] = self.next;
                    self.next += 1;
                } else {
                    self.running[e] = false;
                }
            }
        }
        Ok(())
    }

    /// The rates of the episodes finished so far.
    pub fn result(&self) -> EvalResult {
        EvalResult::from_records(self.records.clone(), self.seed, self.dt)
    }
}
