//! The ego's binary trait labels per social slot for the Ma et al. 2020
//! baseline (`scenario.md` §9.6): every step, the supervised
//! [`StgInference`] classifier runs on the current ego observation of every
//! world at once and the argmax of its probabilities becomes a one-hot
//! `[p(aggressive), p(conservative)]` label (zeros for an empty slot) that
//! takes the place of the VAE latent in the ego network's node features.
//!
//! Also the world-side helpers shared with the trainer: the reset flags of
//! the classifier's node states and the true labels (what training rollouts
//! feed the policy).

use super::AgentError;
use crate::error::SimError;
use crate::nets::stg_infer::{CONSERVATIVE, KEEP_DIM, N_CLASSES, StgInference};
use crate::obs::EGO_OBS_DIM;
use crate::sim::{MAX_SOCIAL, N_ACTIONS, Trait, World};
use candle_core::{Device, Tensor};

// The labels stand in for the VAE latents in the ego network's node features.
const _: () = assert!(N_CLASSES == crate::nets::inputs::LATENT_DIM);

/// Width of the per-world label features (`12 × 2`, the ego network's latent width).
pub const LABEL_DIM: usize = MAX_SOCIAL * N_CLASSES;

/// Writes the classifier's reset flags of `world` (length 13): 0 for the
/// ego node at an episode start, 0 for a social node at an episode start,
/// when a new car entered its slot this step, or when its slot is empty;
/// 1 elsewhere.
pub fn write_reset_flags(world: &World, out: &mut [f32]) {
    let fresh = world.step_count() == 0;
    let spawned = world.last_step().spawned;
    out[0] = if fresh { 0.0 } else { 1.0 };
    for s in 1..KEEP_DIM {
        out[s] = if fresh || spawned[s] || !world.is_present(s) {
            0.0
        } else {
            1.0
        };
    }
}

/// Writes the true labels of `world`: the one-hot `[12 × 2]` features
/// (zeros for empty slots) and the class per slot `[12]` (1.0 conservative,
/// 0.0 aggressive or empty). A learned social car's label is the IDM trait
/// it was drawn with.
pub fn write_true_labels(world: &World, onehot: &mut [f32], classes: &mut [f32]) {
    for k in 0..MAX_SOCIAL {
        let slot = k + 1;
        let oh = &mut onehot[k * N_CLASSES..(k + 1) * N_CLASSES];
        oh.fill(0.0);
        classes[k] = 0.0;
        if world.is_present(slot) {
            let c = usize::from(world.trait_of(slot) == Trait::Conservative);
            oh[c] = 1.0;
            classes[k] = c as f32;
        }
    }
}

/// Writes the one-hot of the ego's previous action in this episode
/// (zeros at an episode start or when unknown).
pub fn write_prev_action(world: &World, last: Option<u8>, out: &mut [f32]) {
    out.fill(0.0);
    if let Some(a) = last.filter(|_| world.step_count() > 0)
        && let Some(v) = out.get_mut(a as usize)
    {
        *v = 1.0;
    }
}

/// Inferred labels `[envs × 12 × 2]` and the classifier's recurrent state.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct LabelTracker {
    envs: usize,
    state: Vec<f32>,
    last_action: Vec<Option<u8>>,
    prev: Vec<f32>,
    keep: Vec<f32>,
    probs: Vec<f32>,
    onehot: Vec<f32>,
}

impl LabelTracker {
    /// A tracker for `envs` worlds and a classifier with `state_dim` state per world.
    pub fn new(envs: usize, state_dim: usize) -> Self {
        Self {
            envs,
            state: vec![0.0; envs * state_dim],
            last_action: vec![None; envs],
            prev: vec![0.0; envs * N_ACTIONS],
            keep: vec![0.0; envs * KEEP_DIM],
            probs: vec![0.0; envs * LABEL_DIM],
            onehot: vec![0.0; envs * LABEL_DIM],
        }
    }

    /// The argmax one-hot labels, `[envs × 12 × 2]` (slot k + 1 at k).
    pub fn labels(&self) -> &[f32] {
        &self.onehot
    }

    /// The classifier's probabilities `[p(aggressive), p(conservative)]`
    /// per slot of world `env` (`[12 × 2]`, zeros for empty slots).
    pub fn probs_of(&self, env: usize) -> &[f32] {
        &self.probs[env * LABEL_DIM..(env + 1) * LABEL_DIM]
    }

    /// Notes the actions the ego took in every world (the next step's
    /// previous actions).
    pub fn record_actions(&mut self, actions: &[u8]) {
        for (l, a) in self.last_action.iter_mut().zip(actions) {
            *l = Some(*a);
        }
    }

    /// Runs the classifier one step on `rows` (`[envs × EGO_OBS_DIM]`, the
    /// worlds' current ego observations).
    pub fn update(
        &mut self,
        worlds: &[World],
        rows: &[f32],
        infer: &StgInference,
        device: &Device,
    ) -> Result<(), AgentError> {
        let n = self.envs;
        if worlds.len() != n || rows.len() != n * EGO_OBS_DIM || self.state.len() != n * infer.state_dim() {
            return Err(SimError::BadLength {
                name: "label tracker worlds",
                got: worlds.len(),
                expected: n,
            }
            .into());
        }
        for (e, w) in worlds.iter().enumerate() {
            write_reset_flags(w, &mut self.keep[e * KEEP_DIM..(e + 1) * KEEP_DIM]);
            write_prev_action(
                w,
                self.last_action[e],
                &mut self.prev[e * N_ACTIONS..(e + 1) * N_ACTIONS],
            );
        }
        let net = |e: candle_core::Error| AgentError::Net(format!("trait classifier: {e}"));
        let (logits, state) = infer
            .step(
                &Tensor::from_slice(rows, (n, EGO_OBS_DIM), device).map_err(net)?,
                &Tensor::from_slice(&self.prev, (n, N_ACTIONS), device).map_err(net)?,
                &Tensor::from_slice(&self.keep, (n, KEEP_DIM), device).map_err(net)?,
                &Tensor::from_slice(&self.state, (n, infer.state_dim()), device).map_err(net)?,
            )
            .map_err(net)?;
        self.state = state.flatten_all().and_then(|t| t.to_vec1::<f32>()).map_err(net)?;
        let p = candle_nn::ops::softmax_last_dim(&logits)
            .and_then(|t| t.flatten_all()?.to_vec1::<f32>())
            .map_err(net)?;
        if p.iter().any(|v| !v.is_finite()) {
            return Err(AgentError::Net(
                "trait classifier produced non-finite probabilities".into(),
            ));
        }
        for (e, w) in worlds.iter().enumerate() {
            for k in 0..MAX_SOCIAL {
                let at = (e * MAX_SOCIAL + k) * N_CLASSES;
                let (pr, oh) = (
                    &mut self.probs[at..at + N_CLASSES],
                    &mut self.onehot[at..at + N_CLASSES],
                );
                oh.fill(0.0);
                if w.is_present(k + 1) {
                    pr.copy_from_slice(&p[at..at + N_CLASSES]);
                    let c = if pr[CONSERVATIVE] > pr[1 - CONSERVATIVE] {
                        CONSERVATIVE
                    } else {
                        1 - CONSERVATIVE
                    };
                    oh[c] = 1.0;
                } else {
                    pr.fill(0.0);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::stg_infer::StgConfig;
    use crate::obs::ego::write_ego_obs;
    use crate::sim::ScenarioConfig;
    use candle_core::DType;
    use candle_nn::{VarBuilder, VarMap};

    #[test]
    fn flags_labels_and_inferred_one_hots_follow_the_world() {
        let mut w = World::new(ScenarioConfig::default(), 3).unwrap();
        let mut keep = [1f32; KEEP_DIM];
        write_reset_flags(&w, &mut keep);
        assert!(keep.iter().all(|k| *k == 0.0), "everything resets at an episode start");
        let (mut oh, mut cls) = ([0f32; LABEL_DIM], [0f32; MAX_SOCIAL]);
        let mut spawned_seen = false;
        for _ in 0..300 {
            w.step(0, &[0; MAX_SOCIAL]).unwrap();
            if w.is_done() {
                break;
            }
            write_reset_flags(&w, &mut keep);
            write_true_labels(&w, &mut oh, &mut cls);
            assert_eq!(keep[0], 1.0);
            for k in 0..MAX_SOCIAL {
                let s = k + 1;
                let new = w.last_step().spawned[s];
                spawned_seen |= new;
                assert_eq!(keep[s] == 1.0, w.is_present(s) && !new);
                let want = match (w.is_present(s), w.trait_of(s)) {
                    (false, _) => [0.0, 0.0],
                    (true, Trait::Conservative) => [0.0, 1.0],
                    (true, Trait::Aggressive) => [1.0, 0.0],
                };
                assert_eq!(oh[2 * k..2 * k + 2], want);
                assert_eq!(cls[k], want[1]);
            }
        }
        assert!(spawned_seen, "some car entered during the test");

        let vm = VarMap::new();
        let infer = StgInference::new(
            &StgConfig::default(),
            VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu),
        )
        .unwrap();
        let mut tr = LabelTracker::new(1, infer.state_dim());
        let mut rows = vec![0f32; EGO_OBS_DIM];
        write_ego_obs(&w, &mut rows).unwrap();
        tr.update(std::slice::from_ref(&w), &rows, &infer, &Device::Cpu)
            .unwrap();
        tr.record_actions(&[1]);
        for k in 0..MAX_SOCIAL {
            let (p, l) = (&tr.probs_of(0)[2 * k..2 * k + 2], &tr.labels()[2 * k..2 * k + 2]);
            if w.is_present(k + 1) {
                assert!((p[0] + p[1] - 1.0).abs() < 1e-5);
                assert_eq!(l[0] + l[1], 1.0);
                assert_eq!(l[1] == 1.0, p[1] > p[0]);
            } else {
                assert_eq!([p, l].concat(), vec![0.0; 4]);
            }
        }
    }
}
