//! The ego's latent trait estimate per social slot (Liu et al. 2022,
//! `scenario.md` §8.3, with its quirks fixed): every `refresh_every` steps
//! of an episode, the VAE encodes the history window of every car the infer
//! mask selects and its latent mean μ (not a sample) is stored; between
//! refreshes it is held. A slot's latent is zeroed when its car leaves or a
//! new car enters it, and at every episode start. Values are not rescaled.

use super::AgentError;
use crate::error::SimError;
use crate::nets::inputs::LATENT_DIM;
use crate::nets::vae::Vae;
use crate::obs::{HIST_OBS_DIM, history};
use crate::sim::{MAX_SOCIAL, World};
use candle_core::Device;

/// Latents `[envs × 12 × LATENT_DIM]`, refreshed from the worlds.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct TraitTracker {
    z: Vec<f32>,
    refresh_every: u32,
    rows: Vec<f32>,
    targets: Vec<usize>,
}

impl TraitTracker {
    /// A tracker for `envs` worlds refreshing every `refresh_every` steps
    /// (the original: 20).
    pub fn new(envs: usize, refresh_every: u32) -> Self {
        Self {
            z: vec![0.0; envs * MAX_SOCIAL * LATENT_DIM],
            refresh_every: refresh_every.max(1),
            rows: Vec::new(),
            targets: Vec::new(),
        }
    }

    /// The latents, `[envs × 12 × LATENT_DIM]` (slot k + 1 at k).
    pub fn latents(&self) -> &[f32] {
        &self.z
    }

    /// Latents of one world.
    pub fn latents_of(&self, env: usize) -> &[f32] {
        let n = MAX_SOCIAL * LATENT_DIM;
        &self.z[env * n..(env + 1) * n]
    }

    /// Brings the latents up to date with the worlds' current state; with
    /// no VAE the latents stay zero (the "no trait" ego).
    pub fn update(&mut self, worlds: &[World], vae: Option<&Vae>, device: &Device) -> Result<(), AgentError> {
        if worlds.len() * MAX_SOCIAL * LATENT_DIM != self.z.len() {
            return Err(SimError::BadLength {
                name: "trait tracker worlds",
                got: worlds.len(),
                expected: self.z.len() / (MAX_SOCIAL * LATENT_DIM),
            }
            .into());
        }
        self.rows.clear();
        self.targets.clear();
        for (e, w) in worlds.iter().enumerate() {
            let fresh_episode = w.step_count() == 0;
            let spawned = w.last_step().spawned;
            let refresh = vae.is_some() && w.step_count() % self.refresh_every == 0;
            for k in 0..MAX_SOCIAL {
                let slot = k + 1;
                let at = (e * MAX_SOCIAL + k) * LATENT_DIM;
                if fresh_episode || !w.is_present(slot) || spawned[slot] {
                    self.z[at..at + LATENT_DIM].fill(0.0);
                }
                if refresh && history::infer_mask(w, slot) {
                    let start = self.rows.len();
                    self.rows.resize(start + HIST_OBS_DIM, 0.0);
                    history::write_history(w, slot, &mut self.rows[start..])?;
                    self.targets.push(at);
                }
            }
        }
        if let (Some(vae), false) = (vae, self.targets.is_empty()) {
            let mu = vae
                .encode_rows(&self.rows, device)
                .and_then(|t| t.flatten_all()?.to_vec1::<f32>())
                .map_err(|e| AgentError::Net(format!("trait VAE: {e}")))?;
            for (i, at) in self.targets.iter().enumerate() {
                self.z[*at..*at + LATENT_DIM].copy_from_slice(&mu[i * LATENT_DIM..(i + 1) * LATENT_DIM]);
            }
        }
        Ok(())
    }
}
