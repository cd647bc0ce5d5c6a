//! The recurrent graph policy of `method.md` §4 (paper Fig. 3): graph
//! encoder → GRU over time → policy and value heads. One struct serves the
//! ego and the social agents; the meta-policy variant appends its own β to
//! the GRU output before the heads, and the guide variant has one pair of
//! heads per guide preference.

use super::fast_math::tanh_tensor;
use super::graph_encoder::{GraphEncoder, GraphShape};
use super::gru::Gru;
use candle_core::{D, Result, Tensor};
use candle_nn::{Init, Linear, VarBuilder, linear};

/// Which heads the network has.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum HeadKind {
    /// One policy head and one value head.
    Single,
    /// One pair of heads whose input also carries the agent's β.
    BetaConditioned,
    /// One pair of heads per guide preference, selected per row.
    PerBeta {
        /// The guide preferences, in head order.
        betas: Vec<f64>,
    },
}

/// Hyper-parameters of a [`PolicyNet`]; stored in checkpoint manifests.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PolicyNetConfig {
    /// Input shapes.
    pub graph: GraphShape,
    /// Hidden units of the encoder's messages, the GRU and the heads.
    pub hidden: usize,
    /// Hidden units of the per-node MLP (node-level tensors are the largest
    /// of the network, `[rows × nodes × node_hidden]`, so this is kept small).
    pub node_hidden: usize,
    /// Number of discrete actions.
    pub actions: usize,
    /// Head layout.
    pub heads: HeadKind,
}

#[derive(Clone, Debug)]
struct HeadPair {
    pi1: Linear,
    pi2: Linear,
    v1: Linear,
    v2: Linear,
}

impl HeadPair {
    fn new(input: usize, hidden: usize, actions: usize, vb: VarBuilder) -> Result<Self> {
        // A near-zero last policy layer starts PPO from a near-uniform policy.
        let pi2_w = vb
            .pp("pi2")
            .get_with_hints((actions, hidden), "weight", Init::Randn { mean: 0.0, stdev: 0.01 })?;
        let pi2_b = vb.pp("pi2").get_with_hints(actions, "bias", Init::Const(0.0))?;
        Ok(Self {
            pi1: linear(input, hidden, vb.pp("pi1"))?,
            pi2: Linear::new(pi2_w, Some(pi2_b)),
            v1: linear(input, hidden, vb.pp("v1"))?,
            v2: linear(hidden, 1, vb.pp("v2"))?,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<(Tensor, Tensor)> {
        let lin = super::fused_linear::forward;
        let value = lin(&self.v2, &tanh_tensor(&lin(&self.v1, x)?)?)?.squeeze(D::Minus1)?;
        Ok((self.logits(x)?, value))
    }

    fn logits(&self, x: &Tensor) -> Result<Tensor> {
        let lin = super::fused_linear::forward;
        lin(&self.pi2, &tanh_tensor(&lin(&self.pi1, x)?)?)
    }
}

/// The rows of each head when `onehot [R, heads]` is one-hot or zero per
/// row (the guides' selection), or None for other weights.
fn head_rows(onehot: &Tensor, heads: usize) -> Result<Option<Vec<Vec<u32>>>> {
    let (r, m) = onehot.dims2()?;
    if m != heads {
        candle_core::bail!("head selection has {m} columns for {heads} heads");
    }
    let w = onehot
        .to_dtype(candle_core::DType::F32)?
        .flatten_all()?
        .to_vec1::<f32>()?;
    let mut rows = vec![Vec::new(); heads];
    for (i, row) in w.chunks_exact(m).enumerate().take(r) {
        let mut chosen = None;
        for (k, &v) in row.iter().enumerate() {
            if v == 1.0 && chosen.is_none() {
                chosen = Some(k);
            } else if v != 0.0 {
                return Ok(None);
            }
        }
        if let Some(k) = chosen {
            rows[k].push(i as u32);
        }
    }
    Ok(Some(rows))
}

/// Graph encoder + GRU + heads.
#[derive(Clone, Debug)]
pub struct PolicyNet {
    cfg: PolicyNetConfig,
    encoder: GraphEncoder,
    gru: Gru,
    heads: Vec<HeadPair>,
}

/// One batch of agent inputs (`R` rows).
#[derive(Clone, Debug)]
pub struct NetInputs {
    /// `[R, self_dim]`.
    pub self_feats: Tensor,
    /// `[R, nodes, node_dim]`.
    pub nodes: Tensor,
    /// `[R, nodes]`, 1 where a neighbour is present.
    pub mask: Tensor,
    /// `[R, 1]`: the agent's β (for [`HeadKind::BetaConditioned`]), or a
    /// one-hot `[R, heads]` selecting the head (for [`HeadKind::PerBeta`]).
    pub cond: Option<Tensor>,
}

/// What the network outputs for `R` rows.
#[derive(Clone, Debug)]
pub struct NetOutputs {
    /// Action logits `[R, actions]`.
    pub logits: Tensor,
    /// State values `[R]`.
    pub values: Tensor,
    /// Recurrent state after the last step `[B, H]`.
    pub hidden: Tensor,
}

impl PolicyNet {
    /// Builds the network; every variable lives under `vb`.
    pub fn new(cfg: &PolicyNetConfig, vb: VarBuilder) -> Result<Self> {
        let h = cfg.hidden;
        let encoder = GraphEncoder::new(cfg.graph, cfg.node_hidden, h, vb.pp("encoder"))?;
        let gru = Gru::new(encoder.out_dim(), h, vb.pp("gru"))?;
        let heads = match &cfg.heads {
            HeadKind::Single => vec![HeadPair::new(h, h, cfg.actions, vb.pp("head"))?],
            HeadKind::BetaConditioned => vec![HeadPair::new(h + 1, h, cfg.actions, vb.pp("head"))?],
            HeadKind::PerBeta { betas } => (0..betas.len())
                .map(|k| HeadPair::new(h, h, cfg.actions, vb.pp(format!("head{k}"))))
                .collect::<Result<_>>()?,
        };
        Ok(Self {
            cfg: cfg.clone(),
            encoder,
            gru,
            heads,
        })
    }

    /// Packs the weights that the fused ops take packed once, for a network
    /// whose weights no longer change (a loaded checkpoint); its outputs are
    /// bit-identical, only cheaper. A network that still trains must not be
    /// frozen.
    pub fn freeze(&mut self) -> Result<()> {
        self.encoder.freeze()?;
        self.gru.freeze()
    }

    /// The configuration.
    pub fn config(&self) -> &PolicyNetConfig {
        &self.cfg
    }

    /// Hidden size of the recurrent state.
    pub fn hidden(&self) -> usize {
        self.cfg.hidden
    }

    fn heads(&self, out: &Tensor, cond: Option<&Tensor>) -> Result<(Tensor, Tensor)> {
        match (&self.cfg.heads, cond) {
            (HeadKind::Single, _) => self.heads[0].forward(out),
            (HeadKind::BetaConditioned, Some(beta)) => self.heads[0].forward(&Tensor::cat(&[out, beta], D::Minus1)?),
            (HeadKind::PerBeta { .. }, Some(onehot)) => {
                if let Some(rows) = head_rows(onehot, self.heads.len())? {
                    return self.heads_on_rows(out, &rows);
                }
                // Weights that are not one-hot: every head on every row, weighted.
                let mut logits = Vec::with_capacity(self.heads.len());
                let mut values = Vec::with_capacity(self.heads.len());
                for (k, head) in self.heads.iter().enumerate() {
                    let (l, v) = head.forward(out)?;
                    let w = onehot.narrow(D::Minus1, k, 1)?;
                    logits.push(l.broadcast_mul(&w)?);
                    values.push((v * w.squeeze(D::Minus1)?)?);
                }
                Ok((Tensor::stack(&logits, 0)?.sum(0)?, Tensor::stack(&values, 0)?.sum(0)?))
            }
            _ => candle_core::bail!("this policy's heads need a conditioning input (β or head one-hot)"),
        }
    }

    /// Each head on its own rows only (`rows[k]`: the rows of head k), the
    /// results scattered back into `[R, A]` logits and `[R]` values (zero for
    /// rows of no head): with one row per head, this is 1/heads of the work of
    /// running every head on every row.
    fn heads_on_rows(&self, out: &Tensor, rows: &[Vec<u32>]) -> Result<(Tensor, Tensor)> {
        let r = out.dim(0)?;
        let dev = out.device();
        let mut logits = Tensor::zeros((r, self.cfg.actions), out.dtype(), dev)?;
        let mut values = Tensor::zeros(r, out.dtype(), dev)?;
        for (head, idx) in self.heads.iter().zip(rows) {
            if idx.is_empty() {
                continue;
            }
            let idx = Tensor::from_slice(idx, idx.len(), dev)?;
            let (l, v) = head.forward(&out.index_select(&idx, 0)?)?;
            logits = logits.index_add(&idx, &l, 0)?;
            values = values.index_add(&idx, &v, 0)?;
        }
        Ok((logits, values))
    }

    /// Logits and values of every head for `[R, H]` GRU outputs (guides: used
    /// for the KL regulariser of the meta-policy).
    pub fn all_head_logits(&self, gru_out: &Tensor) -> Result<Vec<Tensor>> {
        self.heads.iter().map(|h| Ok(h.forward(gru_out)?.0)).collect()
    }

    /// One recurrent step for `B` agents with state `h` (`[B, H]`).
    pub fn step(&self, inp: &NetInputs, h: &Tensor) -> Result<NetOutputs> {
        let x = self.encoder.forward(&inp.self_feats, &inp.nodes, &inp.mask)?;
        let h = self.gru.step(&x, h)?;
        let (logits, values) = self.heads(&h, inp.cond.as_ref())?;
        Ok(NetOutputs {
            logits,
            values,
            hidden: h,
        })
    }

    /// One recurrent step for acting: the action logits `[B, A]` and the
    /// new state `[B, H]`, as [`step`](Self::step) gives them, without the
    /// value head (a driver that only acts never reads it).
    pub fn step_logits(&self, inp: &NetInputs, h: &Tensor) -> Result<(Tensor, Tensor)> {
        let x = self.encoder.forward(&inp.self_feats, &inp.nodes, &inp.mask)?;
        let h = self.gru.step(&x, h)?;
        let logits = match (&self.cfg.heads, inp.cond.as_ref()) {
            (HeadKind::Single, _) => self.heads[0].logits(&h)?,
            (HeadKind::BetaConditioned, Some(beta)) => self.heads[0].logits(&Tensor::cat(&[&h, beta], D::Minus1)?)?,
            _ => self.heads(&h, inp.cond.as_ref())?.0,
        };
        Ok((logits, h))
    }

    /// A time-major sequence of `T` steps of `B` agents (`R = T·B` rows,
    /// row `t·B + b`); `keep [R, 1]` is 0 where an agent's episode starts at
    /// that step. Returns outputs for every row and the last state.
    pub fn unroll(&self, inp: &NetInputs, keep: &Tensor, h0: &Tensor, t_len: usize) -> Result<NetOutputs> {
        let (out, _) = self.unroll_features(inp, keep, h0, t_len)?;
        let (all, last) = out;
        let (logits, values) = self.heads(&all, inp.cond.as_ref())?;
        Ok(NetOutputs {
            logits,
            values,
            hidden: last,
        })
    }

    /// Like [`unroll`](Self::unroll) but returns the raw GRU outputs
    /// `([R, H], last state)` and the encoder output.
    #[allow(clippy::type_complexity)]
    pub fn unroll_features(
        &self,
        inp: &NetInputs,
        keep: &Tensor,
        h0: &Tensor,
        t_len: usize,
    ) -> Result<((Tensor, Tensor), Tensor)> {
        let x = self.encoder.forward(&inp.self_feats, &inp.nodes, &inp.mask)?;
        let xi = self.gru.project_input(&x)?;
        Ok((self.gru.unroll(&xi, keep, h0, t_len)?, x))
    }

    /// Heads applied to GRU outputs (for callers of `unroll_features`).
    pub fn heads_on(&self, gru_out: &Tensor, cond: Option<&Tensor>) -> Result<(Tensor, Tensor)> {
        self.heads(gru_out, cond)
    }

    /// Multiply-accumulate FLOPs of one forward step per row (for roofline
    /// reports): 2 × the multiply-adds of every matmul, with every
    /// neighbour slot computed (the dense count).
    pub fn flops_per_row(&self) -> f64 {
        self.flops_per_row_with_nodes(self.cfg.graph.nodes as f64)
    }

    /// The same with `present` neighbour nodes per row on average: the
    /// graph encoder's fused node path computes present nodes only, so this
    /// is the work actually done.
    pub fn flops_per_row_with_nodes(&self, present: f64) -> f64 {
        let g = self.cfg.graph;
        let h = self.cfg.hidden as f64;
        let n = present;
        let nh = self.cfg.node_hidden as f64;
        let enc = g.self_dim as f64 * h + n * g.node_dim as f64 * nh + n * nh * h + h * h;
        let gru = 3.0 * h * 3.0 * h + h * 3.0 * h;
        let head_in = match self.cfg.heads {
            HeadKind::BetaConditioned => h + 1.0,
            _ => h,
        };
        let heads = self.heads.len() as f64 * (2.0 * head_in * h + h * self.cfg.actions as f64 + h);
        2.0 * (enc + gru + heads)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::test_util::max_abs;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    fn cfg(heads: HeadKind) -> PolicyNetConfig {
        PolicyNetConfig {
            graph: GraphShape {
                self_dim: 4,
                node_dim: 6,
                nodes: 12,
            },
            hidden: 16,
            node_hidden: 8,
            actions: 3,
            heads,
        }
    }

    fn inputs(r: usize, cond: Option<Tensor>) -> NetInputs {
        let dev = Device::Cpu;
        NetInputs {
            self_feats: Tensor::randn(0f32, 1.0, (r, 4), &dev).unwrap(),
            nodes: Tensor::randn(0f32, 1.0, (r, 12, 6), &dev).unwrap(),
            mask: Tensor::ones((r, 12), DType::F32, &dev).unwrap(),
            cond,
        }
    }

    #[test]
    fn unroll_and_step_agree() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let net = PolicyNet::new(&cfg(HeadKind::Single), VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let (t_len, b) = (3, 2);
        let inp = inputs(t_len * b, None);
        let keep = Tensor::ones((t_len * b, 1), DType::F32, &dev).unwrap();
        let h0 = Tensor::zeros((b, 16), DType::F32, &dev).unwrap();
        let all = net.unroll(&inp, &keep, &h0, t_len).unwrap();
        let mut h = h0;
        for t in 0..t_len {
            let rows = |x: &Tensor| x.narrow(0, t * b, b).unwrap();
            let step_inp = NetInputs {
                self_feats: rows(&inp.self_feats),
                nodes: rows(&inp.nodes),
                mask: rows(&inp.mask),
                cond: None,
            };
            let out = net.step(&step_inp, &h).unwrap();
            let d = max_abs(&(out.logits - rows(&all.logits)).unwrap());
            assert!(d < 1e-5);
            h = out.hidden;
        }
        assert_eq!(all.logits.dims(), &[6, 3]);
        assert_eq!(all.values.dims(), &[6]);
    }

    #[test]
    fn a_frozen_network_computes_the_same_bits() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let mut net = PolicyNet::new(&cfg(HeadKind::Single), VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let (t_len, b) = (3, 2);
        let inp = inputs(t_len * b, None);
        let keep = Tensor::ones((t_len * b, 1), DType::F32, &dev).unwrap();
        let h0 = Tensor::randn(0f32, 1.0, (b, 16), &dev).unwrap();
        let bits = |t: &Tensor| -> Vec<u32> {
            t.flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
                .iter()
                .map(|v| v.to_bits())
                .collect()
        };
        let step_inp = NetInputs {
            self_feats: inp.self_feats.narrow(0, 0, b).unwrap(),
            nodes: inp.nodes.narrow(0, 0, b).unwrap(),
            mask: inp.mask.narrow(0, 0, b).unwrap(),
            cond: None,
        };
        let before = (
            bits(&net.step(&step_inp, &h0).unwrap().logits),
            bits(&net.unroll(&inp, &keep, &h0, t_len).unwrap().logits),
        );
        net.freeze().unwrap();
        let after = (
            bits(&net.step(&step_inp, &h0).unwrap().logits),
            bits(&net.unroll(&inp, &keep, &h0, t_len).unwrap().logits),
        );
        assert_eq!(before, after);
    }

    #[test]
    fn a_loaded_network_acts_with_the_same_bits_and_records_no_graph() {
        let dev = Device::Cpu;
        let bits = |t: &Tensor| -> Vec<u32> {
            let v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            v.iter().map(|x| x.to_bits()).collect()
        };
        let r = 5;
        let guides = HeadKind::PerBeta {
            betas: vec![-1.0, 0.0, 1.0],
        };
        let conds = [
            (HeadKind::Single, None),
            (
                HeadKind::BetaConditioned,
                Some(Tensor::new(&[[1f32], [-1.], [0.5], [3.], [-3.]], &dev).unwrap()),
            ),
            (
                guides,
                Some(
                    Tensor::new(
                        &[[1f32, 0., 0.], [0., 0., 1.], [0., 1., 0.], [1., 0., 0.], [0., 0., 1.]],
                        &dev,
                    )
                    .unwrap(),
                ),
            ),
        ];
        for (heads, cond) in conds {
            let vm = VarMap::new();
            let mut trained =
                PolicyNet::new(&cfg(heads.clone()), VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
            trained.freeze().unwrap();
            let mut inp = inputs(r, cond);
            // Neighbours absent here and there, as in traffic.
            let mask: Vec<f32> = (0..r * 12).map(|i| f32::from(i % 3 != 1 && i % 7 != 0)).collect();
            inp.mask = Tensor::from_vec(mask, (r, 12), &dev).unwrap();
            let h0 = Tensor::randn(0f32, 1.0, (r, 16), &dev).unwrap();
            let want = trained.step(&inp, &h0).unwrap();
            assert!(
                want.logits.track_op(),
                "{heads:?}: a network of variables records its graph"
            );

            let loaded_vm = VarMap::new();
            PolicyNet::new(
                &cfg(heads.clone()),
                VarBuilder::from_varmap(&loaded_vm, DType::F32, &dev),
            )
            .unwrap();
            let bytes = crate::nets::checkpoint::to_bytes(&vm).unwrap();
            crate::nets::checkpoint::load_into(&loaded_vm, &bytes).unwrap();
            let frozen = crate::nets::checkpoint::frozen_builder(&loaded_vm).unwrap();
            let mut loaded = PolicyNet::new(&cfg(heads.clone()), frozen).unwrap();
            loaded.freeze().unwrap();
            let (logits, hidden) = loaded.step_logits(&inp, &h0).unwrap();
            assert!(!logits.track_op() && !hidden.track_op(), "{heads:?}");
            assert_eq!(bits(&logits), bits(&want.logits), "{heads:?}");
            assert_eq!(bits(&hidden), bits(&want.hidden), "{heads:?}");
            let (l2, h2) = trained.step_logits(&inp, &h0).unwrap();
            assert_eq!(
                (bits(&l2), bits(&h2)),
                (bits(&want.logits), bits(&want.hidden)),
                "{heads:?}"
            );
        }
    }

    #[test]
    fn conditioned_heads_need_and_use_their_input() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let net = PolicyNet::new(
            &cfg(HeadKind::BetaConditioned),
            VarBuilder::from_varmap(&vm, DType::F32, &dev),
        )
        .unwrap();
        let h0 = Tensor::zeros((2, 16), DType::F32, &dev).unwrap();
        assert!(net.step(&inputs(2, None), &h0).is_err());
        let beta = Tensor::new(&[[1f32], [-1.]], &dev).unwrap();
        let out = net.step(&inputs(2, Some(beta)), &h0).unwrap();
        assert_eq!(out.logits.dims(), &[2, 3]);

        let vm = VarMap::new();
        let guides = HeadKind::PerBeta {
            betas: vec![-1.0, 0.0, 1.0],
        };
        let net = PolicyNet::new(&cfg(guides), VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let onehot = Tensor::new(&[[1f32, 0., 0.], [0., 0., 1.]], &dev).unwrap();
        let inp = inputs(2, Some(onehot));
        let out = net.step(&inp, &h0).unwrap();
        let all = net.all_head_logits(&out.hidden).unwrap();
        let pick = |k: usize, row: usize| all[k].get(row).unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(out.logits.get(0).unwrap().to_vec1::<f32>().unwrap(), pick(0, 0));
        assert_eq!(out.logits.get(1).unwrap().to_vec1::<f32>().unwrap(), pick(2, 1));
    }

    #[test]
    fn guide_heads_on_their_rows_match_every_head_weighted() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let guides = HeadKind::PerBeta {
            betas: vec![-1.0, 0.0, 1.0],
        };
        let net = PolicyNet::new(&cfg(guides), VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        // Rows of heads 0, 2, 2, none, 1, 0 (the none row: an empty slot).
        let onehot = Tensor::new(
            &[
                [1f32, 0., 0.],
                [0., 0., 1.],
                [0., 0., 1.],
                [0., 0., 0.],
                [0., 1., 0.],
                [1., 0., 0.],
            ],
            &dev,
        )
        .unwrap();
        let x = Tensor::randn(0f32, 1.0, (6, 16), &dev).unwrap();
        let (l, v) = net.heads(&x, Some(&onehot)).unwrap();
        // The weighted sum of every head, which non-one-hot weights still take.
        let all = net.all_head_logits(&x).unwrap();
        let w = onehot.to_vec2::<f32>().unwrap();
        for (i, wi) in w.iter().enumerate() {
            let mut want = [0f32; 3];
            for (k, &wk) in wi.iter().enumerate() {
                for (a, got) in all[k].get(i).unwrap().to_vec1::<f32>().unwrap().into_iter().enumerate() {
                    want[a] += wk * got;
                }
            }
            let got = l.get(i).unwrap().to_vec1::<f32>().unwrap();
            for a in 0..3 {
                assert!((got[a] - want[a]).abs() < 1e-6, "row {i}: {got:?} vs {want:?}");
            }
        }
        assert_eq!(v.dims(), &[6]);
        assert_eq!(v.get(3).unwrap().to_scalar::<f32>().unwrap(), 0.0);
        // Fractional weights take the weighted path and still agree with it.
        let half = (onehot.clone() * 0.5).unwrap();
        let (lh, _) = net.heads(&x, Some(&half)).unwrap();
        assert!(max_abs(&((lh * 2.0).unwrap() - &l).unwrap()) < 1e-5);
        // Gradients reach each head through its own rows only.
        let vm2 = VarMap::new();
        let net2 = PolicyNet::new(
            &cfg(HeadKind::PerBeta {
                betas: vec![-1.0, 0.0, 1.0],
            }),
            VarBuilder::from_varmap(&vm2, DType::F32, &dev),
        )
        .unwrap();
        let only0 = Tensor::new(&[[1f32, 0., 0.], [1., 0., 0.]], &dev).unwrap();
        let (l0, v0) = net2.heads(&x.narrow(0, 0, 2).unwrap(), Some(&only0)).unwrap();
        let g = (l0.sum_all().unwrap() + v0.sum_all().unwrap())
            .unwrap()
            .backward()
            .unwrap();
        let vars = vm2.data().lock().unwrap();
        for (name, var) in vars.iter().filter(|(n, _)| n.starts_with("head")) {
            let has = g.get(var.as_tensor()).is_some_and(|t| max_abs(t) > 0.0);
            assert_eq!(has, name.starts_with("head0."), "{name}");
        }
    }
}
