//! The batched environment: `n` worlds, each reset automatically with its
//! own derived seed when its episode ends, so a batch of seed `S` replays
//! exactly. Per-step outputs are flat arrays over `[env × slot]`; the
//! observation writers fill caller-owned buffers (for example the rollout
//! storage of a trainer) without any per-agent copy or allocation.

use crate::error::{Result, SimError};
use crate::obs::{self, EGO_OBS_DIM, HIST_OBS_DIM, SOCIAL_OBS_DIM};
use crate::rng::derive_seed;
use crate::sim::{BetaDist, MAX_SOCIAL, N_SLOTS, Outcome, ScenarioConfig, World};

/// An episode that ended in the last step.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct EpisodeEnd {
    /// How it ended.
    pub outcome: Outcome,
    /// Its length in steps.
    pub steps: u32,
    /// The seed it was reset with.
    pub seed: u64,
    /// The ego's undiscounted return.
    pub ego_return: f64,
}

/// `n` independent worlds stepped together.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct BatchEnv {
    worlds: Vec<World>,
    base_seed: u64,
    episodes: Vec<u64>,
    ego_return: Vec<f64>,
    /// Final reward per `[env × slot]` of the last step (slot 0 = ego).
    pub reward: Vec<f32>,
    /// Base reward r^i per `[env × slot]` of the last step.
    pub base_reward: Vec<f32>,
    /// 1.0 where that slot's agent finished in the last step.
    pub done: Vec<f32>,
    /// 1.0 where the slot held an agent when the last step began.
    pub active: Vec<f32>,
    /// Episodes that ended in the last step, per env.
    pub ended: Vec<Option<EpisodeEnd>>,
}

impl BatchEnv {
    /// `n` worlds of `cfg`; env `e`'s `k`-th episode uses the seed
    /// `derive_seed(seed, k·n + e)`.
    pub fn new(cfg: ScenarioConfig, n: usize, seed: u64) -> Result<Self> {
        if n == 0 {
            return Err(SimError::BadLength {
                name: "number of envs",
                got: 0,
                expected: 1,
            });
        }
        let worlds = (0..n)
            .map(|e| World::new(cfg.clone(), derive_seed(seed, e as u64)))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            worlds,
            base_seed: seed,
            episodes: vec![0; n],
            ego_return: vec![0.0; n],
            reward: vec![0.0; n * N_SLOTS],
            base_reward: vec![0.0; n * N_SLOTS],
            done: vec![0.0; n * N_SLOTS],
            active: vec![0.0; n * N_SLOTS],
            ended: vec![None; n],
        })
    }

    /// Number of worlds.
    pub fn len(&self) -> usize {
        self.worlds.len()
    }

    /// Whether there are no worlds (never true for a constructed batch).
    pub fn is_empty(&self) -> bool {
        self.worlds.is_empty()
    }

    /// The worlds.
    pub fn worlds(&self) -> &[World] {
        &self.worlds
    }

    /// One world, mutably (for example to change a car's β).
    pub fn world_mut(&mut self, e: usize) -> Option<&mut World> {
        self.worlds.get_mut(e)
    }

    /// Draws the β of learned cars spawned from now on from `beta`, in every
    /// world ([`World::set_beta_dist`]); refused before any world changes.
    pub fn set_beta_dist(&mut self, beta: &BetaDist) -> Result<()> {
        beta.validate()?;
        for w in &mut self.worlds {
            w.set_beta_dist(beta.clone())?;
        }
        Ok(())
    }

    fn seed_for(&self, e: usize, k: u64) -> u64 {
        derive_seed(self.base_seed, k * self.worlds.len() as u64 + e as u64)
    }

    /// Steps every world: `ego_actions[e]` and `social_actions[e·12 + k]`
    /// (slot k + 1). Worlds whose episode ended are reset with their next
    /// seed, and [`ended`](Self::ended) says how it ended.
    pub fn step(&mut self, ego_actions: &[u8], social_actions: &[u8]) -> Result<()> {
        let n = self.worlds.len();
        if ego_actions.len() != n {
            return Err(SimError::BadLength {
                name: "ego_actions",
                got: ego_actions.len(),
                expected: n,
            });
        }
        if social_actions.len() != n * MAX_SOCIAL {
            return Err(SimError::BadLength {
                name: "social_actions",
                got: social_actions.len(),
                expected: n * MAX_SOCIAL,
            });
        }
        for e in 0..n {
            let acts = &social_actions[e * MAX_SOCIAL..(e + 1) * MAX_SOCIAL];
            let w = &mut self.worlds[e];
            let out = w.step(ego_actions[e], acts)?;
            let row = e * N_SLOTS;
            for i in 0..N_SLOTS {
                self.reward[row + i] = out.reward[i] as f32;
                self.base_reward[row + i] = out.base_reward[i] as f32;
                self.done[row + i] = out.done[i] as u8 as f32;
                self.active[row + i] = out.active[i] as u8 as f32;
            }
            self.ego_return[e] += out.reward[0];
            self.ended[e] = None;
            if let Some(outcome) = out.outcome {
                self.ended[e] = Some(EpisodeEnd {
                    outcome,
                    steps: w.step_count(),
                    seed: w.seed(),
                    ego_return: self.ego_return[e],
                });
                self.ego_return[e] = 0.0;
                self.episodes[e] += 1;
                let seed = self.seed_for(e, self.episodes[e]);
                self.worlds[e].reset(seed);
            }
        }
        Ok(())
    }

    /// Writes every world's ego row into `out` (`[n × EGO_OBS_DIM]`).
    pub fn write_ego_obs(&self, out: &mut [f32]) -> Result<()> {
        self.check_len("ego obs", out.len(), EGO_OBS_DIM)?;
        for (w, row) in self.worlds.iter().zip(out.chunks_exact_mut(EGO_OBS_DIM)) {
            obs::ego::write_ego_obs(w, row)?;
        }
        Ok(())
    }

    /// Writes every social slot's row into `out` (`[n × 12 × SOCIAL_OBS_DIM]`;
    /// empty slots are zero rows).
    pub fn write_social_obs(&self, out: &mut [f32]) -> Result<()> {
        self.check_len("social obs", out.len(), MAX_SOCIAL * SOCIAL_OBS_DIM)?;
        for (w, env_rows) in self
            .worlds
            .iter()
            .zip(out.chunks_exact_mut(MAX_SOCIAL * SOCIAL_OBS_DIM))
        {
            for (k, row) in env_rows.chunks_exact_mut(SOCIAL_OBS_DIM).enumerate() {
                obs::social::write_social_obs(w, k + 1, row)?;
            }
        }
        Ok(())
    }

    /// Writes every social slot's history window into `out`
    /// (`[n × 12 × HIST_OBS_DIM]`) and the infer mask into `infer`
    /// (`[n × 12]`, 1.0 where the ego should infer that car now).
    pub fn write_history(&self, out: &mut [f32], infer: &mut [f32]) -> Result<()> {
        self.check_len("history", out.len(), MAX_SOCIAL * HIST_OBS_DIM)?;
        self.check_len("infer mask", infer.len(), MAX_SOCIAL)?;
        for (e, w) in self.worlds.iter().enumerate() {
            let env_rows = &mut out[e * MAX_SOCIAL * HIST_OBS_DIM..(e + 1) * MAX_SOCIAL * HIST_OBS_DIM];
            for (k, row) in env_rows.chunks_exact_mut(HIST_OBS_DIM).enumerate() {
                obs::history::write_history(w, k + 1, row)?;
                infer[e * MAX_SOCIAL + k] = obs::history::infer_mask(w, k + 1) as u8 as f32;
            }
        }
        Ok(())
    }

    fn check_len(&self, name: &'static str, got: usize, per_env: usize) -> Result<()> {
        let expected = self.worlds.len() * per_env;
        if got == expected {
            Ok(())
        } else {
            Err(SimError::BadLength { name, got, expected })
        }
    }
}
