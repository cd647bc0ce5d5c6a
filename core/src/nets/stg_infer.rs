//! Supervised trait inference of the Ma et al. 2020 baseline (`scenario.md`
//! §9.6, "separated inference + STGSage"): a spatio-temporal graph network
//! that classifies every social car as aggressive or conservative from the
//! ego's observation sequence.
//!
//! Per step and per node (node 0 = the ego, nodes 1..=12 = the social slots):
//! 1. a first GRU per node over its features from the ego observation row
//!    (the ego: its own absolute state and a one-hot of its previous action;
//!    a social car: its relative position and velocity as in the ego row);
//! 2. a node-type one-hot appended (ego `[0, 1]`, social `[1, 0]`, as \[M\]);
//! 3. `graph_layers` GraphSAGE layers with mean aggregation,
//!    `h_i' = ReLU(W_root h_i + W_neigh · mean_{j∈N(i)} h_j + b)`, over the
//!    ego-centred graph of the present cars: every present car ↔ the ego,
//!    and every present car ↔ its ring neighbours (slot ±1, wrapping) among
//!    the present cars of its own lane;
//! 4. absent nodes zeroed, a second GRU per social node, ReLU, and a linear
//!    layer to 2 logits per social slot (class 0 aggressive, 1 conservative).
//!
//! Differences from \[M\], on purpose:
//! - GRUs instead of LSTMs (the project's fused [`Gru`]; one state per node).
//! - The ego node has its own first GRU (7 inputs) and the social nodes share
//!   another (4 inputs), since the two kinds have different features (as the
//!   original's input sizes imply).
//! - Social node features are the ego row's (position relative to the ego,
//!   absolute velocity) rather than \[M\]'s absolute positions, and there is no
//!   observation noise.
//! - The lane ring of \[M\]'s IDs is meaningful here: the world hands slots of
//!   a lane out round-robin (`World::free_slot`), so ring neighbours are the
//!   cars ahead of and behind a car in its lane; edges join present cars only.
//!
//! Node states reset (are zeroed before the step) where `keep` is 0: the ego
//! at an episode start, a social node at an episode start, when a new car
//! entered its slot, or when the slot is empty. Everything runs batched over
//! `[T·B]` rows (`B` envs), with the GRUs' input projections hoisted out of
//! the time loop.

use super::gru::Gru;
use crate::obs::{EGO_MASK_OFFSET, EGO_NODE_DIM, EGO_NODES, EGO_NODES_OFFSET, EGO_SELF_DIM};
use crate::sim::slots::SLOTS_PER_LANE;
use crate::sim::{MAX_SOCIAL, N_ACTIONS, N_SLOTS};
use candle_core::{D, DType, Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear, linear_no_bias};
use serde::{Deserialize, Serialize};

/// Classes of the label: index 0 = aggressive, 1 = conservative (\[M\]'s
/// `yld` label, 1 = conservative).
pub const N_CLASSES: usize = 2;
/// Class index of an aggressive car.
pub const AGGRESSIVE: usize = 0;
/// Class index of a conservative car.
pub const CONSERVATIVE: usize = 1;
/// Width of the per-step reset flags: the ego node and the 12 social nodes.
pub const KEEP_DIM: usize = N_SLOTS;
/// Inputs of the ego node's first GRU: own state and previous action one-hot.
pub const EGO_NODE_IN: usize = EGO_SELF_DIM + N_ACTIONS;
/// Width of the node-type one-hot.
pub const TYPE_DIM: usize = 2;

/// Sizes of an [`StgInference`] (stored in ego manifests).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StgConfig {
    /// Hidden units of every GRU and graph layer (\[M\]: 18).
    pub hidden: usize,
    /// Number of GraphSAGE layers (\[M\]: 3).
    pub graph_layers: usize,
}

impl Default for StgConfig {
    fn default() -> Self {
        Self {
            hidden: 18,
            graph_layers: 3,
        }
    }
}

impl StgConfig {
    /// Checks the sizes.
    pub fn validate(&self) -> Result<()> {
        if !(1..=1024).contains(&self.hidden) || !(1..=8).contains(&self.graph_layers) {
            candle_core::bail!(
                "STG inference: hidden {} and graph layers {} must be in 1..=1024 and 1..=8",
                self.hidden,
                self.graph_layers
            );
        }
        Ok(())
    }

    /// Width of the recurrent state per env: the ego's first GRU, then the
    /// 12 social nodes' first and second GRUs.
    pub fn state_dim(&self) -> usize {
        (1 + 2 * MAX_SOCIAL) * self.hidden
    }
}

#[derive(Clone, Debug)]
struct SageLayer {
    root: Linear,
    neigh: Linear,
}

/// The spatio-temporal GraphSAGE trait classifier.
#[derive(Clone, Debug)]
pub struct StgInference {
    cfg: StgConfig,
    ego_first: Gru,
    node_first: Gru,
    sage: Vec<SageLayer>,
    second: Gru,
    head: Linear,
}

/// The ring neighbours (slot ∓1 and ±1 within the lane, wrapping) of social slot `s` (1..=12).
fn ring_neighbours(s: usize) -> [usize; 2] {
    let base = 1 + ((s - 1) / SLOTS_PER_LANE) * SLOTS_PER_LANE;
    let id = (s - 1) % SLOTS_PER_LANE;
    [
        base + (id + SLOTS_PER_LANE - 1) % SLOTS_PER_LANE,
        base + (id + 1) % SLOTS_PER_LANE,
    ]
}

/// Row-normalised adjacency `[R, 13, 13]` (row i averages over the
/// neighbours of node i) of the ego-centred graph, from presence masks
/// `[R × 12]`.
pub fn mean_adjacency(mask: &[f32], rows: usize) -> Vec<f32> {
    let n = N_SLOTS;
    let mut a = vec![0f32; rows * n * n];
    for r in 0..rows {
        let m = &mask[r * MAX_SOCIAL..(r + 1) * MAX_SOCIAL];
        let present = |s: usize| s == 0 || m[s - 1] > 0.5;
        let adj = &mut a[r * n * n..(r + 1) * n * n];
        for s in 1..n {
            if !present(s) {
                continue;
            }
            adj[s] = 1.0; // ego ← s
            adj[s * n] = 1.0; // s ← ego
            for j in ring_neighbours(s) {
                if j != s && present(j) {
                    adj[s * n + j] = 1.0;
                }
            }
        }
        for i in 0..n {
            let row = &mut adj[i * n..(i + 1) * n];
            let deg: f32 = row.iter().sum();
            if deg > 0.0 {
                row.iter_mut().for_each(|v| *v /= deg);
            }
        }
    }
    a
}

impl StgInference {
    /// Builds the network under `vb` (`ego_first.gru.*`, `node_first.gru.*`,
    /// `sage{k}.root.*`, `sage{k}.neigh.*`, `second.gru.*`, `head.*`).
    pub fn new(cfg: &StgConfig, vb: VarBuilder) -> Result<Self> {
        cfg.validate()?;
        let h = cfg.hidden;
        let sage = (0..cfg.graph_layers)
            .map(|k| {
                let input = if k == 0 { h + TYPE_DIM } else { h };
                let vk = vb.pp(format!("sage{k}"));
                Ok(SageLayer {
                    root: linear_no_bias(input, h, vk.pp("root"))?,
                    neigh: linear(input, h, vk.pp("neigh"))?,
                })
            })
            .collect::<Result<_>>()?;
        Ok(Self {
            cfg: cfg.clone(),
            ego_first: Gru::new(EGO_NODE_IN, h, vb.pp("ego_first").pp("gru"))?,
            node_first: Gru::new(EGO_NODE_DIM, h, vb.pp("node_first").pp("gru"))?,
            sage,
            second: Gru::new(h, h, vb.pp("second").pp("gru"))?,
            head: linear(h, N_CLASSES, vb.pp("head"))?,
        })
    }

    /// Packs the recurrent weights once ([`Gru::freeze`]), for a network
    /// whose weights no longer change (a loaded checkpoint).
    pub fn freeze(&mut self) -> Result<()> {
        self.ego_first.freeze()?;
        self.node_first.freeze()?;
        self.second.freeze()
    }

    /// The configuration.
    pub fn config(&self) -> &StgConfig {
        &self.cfg
    }

    /// Width of the recurrent state per env.
    pub fn state_dim(&self) -> usize {
        self.cfg.state_dim()
    }

    /// One step for `B` envs: ego rows `[B, EGO_OBS_DIM]`, previous ego
    /// action one-hot `[B, 3]`, reset flags `[B, 13]` and state
    /// `[B, state_dim]` → logits `[B, 12, 2]` and the new state.
    pub fn step(&self, rows: &Tensor, prev_action: &Tensor, keep: &Tensor, state: &Tensor) -> Result<(Tensor, Tensor)> {
        self.unroll(rows, prev_action, keep, state, 1)
    }

    /// A time-major sequence of `T` steps of `B` envs (row `t·B + b`):
    /// rows `[T·B, EGO_OBS_DIM]`, previous actions `[T·B, 3]`, reset flags
    /// `[T·B, 13]`, start state `[B, state_dim]` → logits `[T·B, 12, 2]`
    /// and the state after the last step.
    pub fn unroll(
        &self,
        rows: &Tensor,
        prev_action: &Tensor,
        keep: &Tensor,
        state: &Tensor,
        t_len: usize,
    ) -> Result<(Tensor, Tensor)> {
        let (h, n_soc) = (self.cfg.hidden, MAX_SOCIAL);
        let r = rows.dim(0)?;
        let b = state.dim(0)?;
        if t_len == 0 || r != t_len * b || state.dim(1)? != self.state_dim() || keep.dims() != [r, KEEP_DIM] {
            candle_core::bail!(
                "STG inference: rows {:?}, keep {:?}, state {:?} do not fit {t_len} steps",
                rows.dims(),
                keep.dims(),
                state.dims()
            );
        }
        let dev = rows.device();
        let mask = rows.narrow(D::Minus1, EGO_MASK_OFFSET, EGO_NODES)?.contiguous()?;
        // Absent slots always restart from zero.
        let keep_nodes = (keep.narrow(D::Minus1, 1, n_soc)? * &mask)?.reshape((r * n_soc, 1))?;
        let keep_ego = keep.narrow(D::Minus1, 0, 1)?.contiguous()?;
        let s_ego = state.narrow(D::Minus1, 0, h)?.contiguous()?;
        let s_first = state.narrow(D::Minus1, h, n_soc * h)?.reshape((b * n_soc, h))?;
        let s_second = state
            .narrow(D::Minus1, (1 + n_soc) * h, n_soc * h)?
            .reshape((b * n_soc, h))?;

        // 1. First GRUs.
        let ego_in = Tensor::cat(&[&rows.narrow(D::Minus1, 0, EGO_SELF_DIM)?, prev_action], D::Minus1)?;
        let (ego_h, ego_last) =
            self.ego_first
                .unroll(&self.ego_first.project_input(&ego_in)?, &keep_ego, &s_ego, t_len)?;
        let nodes = rows
            .narrow(D::Minus1, EGO_NODES_OFFSET, n_soc * EGO_NODE_DIM)?
            .reshape((r * n_soc, EGO_NODE_DIM))?;
        let (node_h, node_last) =
            self.node_first
                .unroll(&self.node_first.project_input(&nodes)?, &keep_nodes, &s_first, t_len)?;
        // 2. Node types.
        let mut types = vec![0f32; N_SLOTS * TYPE_DIM];
        types[1] = 1.0;
        for s in 1..N_SLOTS {
            types[s * TYPE_DIM] = 1.0;
        }
        let types = Tensor::from_vec(types, (1, N_SLOTS, TYPE_DIM), dev)?.broadcast_as((r, N_SLOTS, TYPE_DIM))?;
        let mut x = Tensor::cat(&[&ego_h.unsqueeze(1)?, &node_h.reshape((r, n_soc, h))?], 1)?;
        x = Tensor::cat(&[&x, &types.contiguous()?], D::Minus1)?;
        // 3. GraphSAGE layers over the masked graph.
        let adj = Tensor::from_vec(
            mean_adjacency(&mask.flatten_all()?.to_vec1::<f32>()?, r),
            (r, N_SLOTS, N_SLOTS),
            dev,
        )?;
        for layer in &self.sage {
            let width = x.dim(D::Minus1)?;
            let agg = adj.matmul(&x)?.reshape((r * N_SLOTS, width))?;
            let flat = x.reshape((r * N_SLOTS, width))?;
            x = (layer.root.forward(&flat)? + layer.neigh.forward(&agg)?)?
                .relu()?
                .reshape((r, N_SLOTS, h))?;
        }
        // 4. Zero absent social nodes, second GRU, head.
        let social = x
            .narrow(1, 1, n_soc)?
            .broadcast_mul(&mask.unsqueeze(2)?)?
            .reshape((r * n_soc, h))?;
        let (out_h, out_last) =
            self.second
                .unroll(&self.second.project_input(&social)?, &keep_nodes, &s_second, t_len)?;
        let logits = self.head.forward(&out_h.relu()?)?.reshape((r, n_soc, N_CLASSES))?;
        let new_state = Tensor::cat(
            &[
                &ego_last,
                &node_last.reshape((b, n_soc * h))?,
                &out_last.reshape((b, n_soc * h))?,
            ],
            D::Minus1,
        )?;
        Ok((logits, new_state))
    }

    /// A zero state for `b` envs.
    pub fn zero_state(&self, b: usize, dev: &candle_core::Device) -> Result<Tensor> {
        Tensor::zeros((b, self.state_dim()), DType::F32, dev)
    }
}

/// Masked negative log-likelihood of the labels over present slots, and the
/// number of correct argmax predictions: logits `[R, 12, 2]`, labels
/// `[R, 12]` (1.0 = conservative, 0.0 = aggressive; u32 class indices
/// after conversion) and presence mask `[R, 12]`. Returns (mean NLL,
/// correct, present).
pub fn label_nll(logits: &Tensor, labels: &Tensor, mask: &Tensor) -> Result<(Tensor, f64, f64)> {
    let logp = candle_nn::ops::log_softmax(logits, D::Minus1)?;
    let cls = labels.to_dtype(DType::U32)?.unsqueeze(2)?;
    let picked = logp.gather(&cls, 2)?.squeeze(2)?;
    let count = mask.sum_all()?.to_scalar::<f32>()? as f64;
    let loss = ((picked * mask)?.sum_all()?.neg()? / count.max(1.0))?;
    let pred = logits.argmax(D::Minus1)?.to_dtype(DType::F32)?;
    let correct = (pred.eq(labels)?.to_dtype(DType::F32)? * mask)?
        .sum_all()?
        .to_scalar::<f32>()? as f64;
    Ok((loss, correct, count))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::test_util::max_abs;
    use crate::obs::EGO_OBS_DIM;
    use candle_core::Device;
    use candle_nn::VarMap;

    fn net(vm: &VarMap) -> StgInference {
        let cfg = StgConfig {
            hidden: 6,
            graph_layers: 3,
        };
        StgInference::new(&cfg, VarBuilder::from_varmap(vm, DType::F32, &Device::Cpu)).unwrap()
    }

    /// Random rows with the given presence (absent slots zero, like the
    /// observation writer).
    fn rows(r: usize, present: &[usize], seed: u64) -> Vec<f32> {
        let mut rng = crate::rng::Rng::new(seed);
        let mut v = vec![0f32; r * EGO_OBS_DIM];
        for i in 0..r {
            let row = &mut v[i * EGO_OBS_DIM..(i + 1) * EGO_OBS_DIM];
            for x in row[..EGO_SELF_DIM].iter_mut() {
                *x = rng.uniform_range(-1.0, 1.0) as f32;
            }
            for &s in present {
                for k in 0..EGO_NODE_DIM {
                    row[EGO_NODES_OFFSET + (s - 1) * EGO_NODE_DIM + k] = rng.uniform_range(-1.0, 1.0) as f32;
                }
                row[EGO_MASK_OFFSET + s - 1] = 1.0;
            }
        }
        v
    }

    #[test]
    fn shapes_gradients_and_step_matches_unroll() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let inf = net(&vm);
        let (t_len, b) = (3, 2);
        let r = t_len * b;
        let x = Tensor::from_vec(rows(r, &[1, 2, 5, 8, 12], 1), (r, EGO_OBS_DIM), &dev).unwrap();
        let act = Tensor::zeros((r, N_ACTIONS), DType::F32, &dev).unwrap();
        let mut keep = vec![1f32; r * KEEP_DIM];
        keep[(2 * b + 1) * KEEP_DIM + 5] = 0.0; // env 1, slot 5 gets a new car at t = 2
        let keep = Tensor::from_vec(keep, (r, KEEP_DIM), &dev).unwrap();
        let s0 = Tensor::randn(0f32, 0.5, (b, inf.state_dim()), &dev).unwrap();
        let (logits, last) = inf.unroll(&x, &act, &keep, &s0, t_len).unwrap();
        assert_eq!(logits.dims(), &[r, MAX_SOCIAL, N_CLASSES]);
        assert_eq!(last.dims(), &[b, 25 * 6]);
        // Stepping gives the same logits.
        let mut s = s0.clone();
        for t in 0..t_len {
            let sl = |v: &Tensor| v.narrow(0, t * b, b).unwrap();
            let (l, s2) = inf.step(&sl(&x), &sl(&act), &sl(&keep), &s).unwrap();
            let d = max_abs(&(l - sl(&logits)).unwrap());
            assert!(d < 1e-5);
            s = s2;
        }
        let d = max_abs(&(s - &last).unwrap());
        assert!(d < 1e-5);
        // Every variable gets a gradient from the masked NLL.
        let labels = Tensor::ones((r, MAX_SOCIAL), DType::F32, &dev).unwrap();
        let mask = x.narrow(1, EGO_MASK_OFFSET, EGO_NODES).unwrap();
        let (loss, _, count) = label_nll(&logits, &labels, &mask).unwrap();
        assert_eq!(count, (5 * r) as f64);
        let grads = loss.backward().unwrap();
        let data = vm.data().lock().unwrap();
        assert_eq!(data.len(), 4 * 3 + 3 * 3 + 2);
        for (name, var) in data.iter() {
            let g = grads
                .get(var.as_tensor())
                .unwrap_or_else(|| panic!("no gradient for {name}"));
            assert_eq!(g.dims(), var.dims());
            let norm = g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap();
            assert!(norm.is_finite() && norm > 0.0, "{name}: {norm}");
        }
    }

    #[test]
    fn absent_slots_do_not_affect_present_slots() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let inf = net(&vm);
        let (t_len, b) = (2, 3);
        let r = t_len * b;
        let present = [1, 3, 7, 8];
        let clean = rows(r, &present, 4);
        let mut dirty = clean.clone();
        // Garbage in the features of absent slots 2, 4, 12 (mask stays 0) ...
        let mut rng = crate::rng::Rng::new(9);
        for i in 0..r {
            for s in [2, 4, 12] {
                for k in 0..EGO_NODE_DIM {
                    dirty[i * EGO_OBS_DIM + EGO_NODES_OFFSET + (s - 1) * EGO_NODE_DIM + k] =
                        rng.uniform_range(-50.0, 50.0) as f32;
                }
            }
        }
        let act = Tensor::zeros((r, N_ACTIONS), DType::F32, &dev).unwrap();
        let keep = Tensor::ones((r, KEEP_DIM), DType::F32, &dev).unwrap();
        // ... and in their recurrent state.
        let h = 6;
        let s0 = Tensor::randn(0f32, 0.5, (b, inf.state_dim()), &dev).unwrap();
        let mut s_dirty = s0.to_vec2::<f32>().unwrap();
        for row in s_dirty.iter_mut() {
            for s in [2usize, 4, 12] {
                for block in [h + (s - 1) * h, 13 * h + (s - 1) * h] {
                    row[block..block + h].iter_mut().for_each(|v| *v = 30.0);
                }
            }
        }
        let s_dirty = Tensor::new(s_dirty, &dev).unwrap();
        let run = |rows: Vec<f32>, s: &Tensor| {
            let x = Tensor::from_vec(rows, (r, EGO_OBS_DIM), &dev).unwrap();
            inf.unroll(&x, &act, &keep, s, t_len)
                .unwrap()
                .0
                .to_vec3::<f32>()
                .unwrap()
        };
        let (a, c) = (run(clean, &s0), run(dirty, &s_dirty));
        for i in 0..r {
            for s in present {
                for k in 0..N_CLASSES {
                    assert!((a[i][s - 1][k] - c[i][s - 1][k]).abs() < 1e-6, "row {i} slot {s}");
                }
            }
        }
    }

    #[test]
    fn the_graph_joins_present_cars_to_the_ego_and_their_lane_ring() {
        let mut mask = vec![0f32; MAX_SOCIAL];
        for s in [1, 2, 6, 9] {
            mask[s - 1] = 1.0;
        }
        let a = mean_adjacency(&mask, 1);
        let n = N_SLOTS;
        let nb = |i: usize| (0..n).filter(|&j| a[i * n + j] > 0.0).collect::<Vec<_>>();
        assert_eq!(nb(0), vec![1, 2, 6, 9]);
        assert_eq!(nb(1), vec![0, 2, 6]); // ring: 6 ↔ 1 wraps
        assert_eq!(nb(2), vec![0, 1]);
        assert_eq!(nb(9), vec![0]);
        assert!(nb(3).is_empty());
        assert!((a[n..2 * n].iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }
}
