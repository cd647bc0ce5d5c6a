//! The graph encoder of `method.md` §4: each node (vehicle slot) is encoded
//! by a shared MLP, a message from every other vehicle to the observing
//! agent is formed as `relu(W_src h_j + W_dst h_self)` (factored, so each
//! node is projected once instead of once per edge), and messages are
//! aggregated over the present neighbours only (masked max and masked mean),
//! so absent slots never leak into the result.

use super::fused_agg::masked_max_mean;
use super::fused_nodes::{node_path, pack_weights};
use candle_core::{D, DType, Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear, linear_no_bias};

/// Shapes of the encoder's input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct GraphShape {
    /// Features of the observing agent itself.
    pub self_dim: usize,
    /// Features per neighbour node.
    pub node_dim: usize,
    /// Number of neighbour slots.
    pub nodes: usize,
}

/// Node encoder, message function and masked aggregation.
#[derive(Clone, Debug)]
pub struct GraphEncoder {
    shape: GraphShape,
    hidden: usize,
    node_hidden: usize,
    self_enc: Linear,
    node_enc: Linear,
    msg_src: Linear,
    msg_dst: Linear,
    /// The node path's weights as its op takes them, packed once by
    /// [`GraphEncoder::freeze`] for weights that no longer change.
    frozen_packed: Option<Tensor>,
}

impl GraphEncoder {
    /// An encoder whose per-node MLP has `node_hidden` units and whose
    /// messages and own encoding have `hidden` units.
    pub fn new(shape: GraphShape, node_hidden: usize, hidden: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            shape,
            hidden,
            node_hidden,
            self_enc: linear(shape.self_dim, hidden, vb.pp("self_enc"))?,
            node_enc: linear(shape.node_dim, node_hidden, vb.pp("node_enc"))?,
            msg_src: linear(node_hidden, hidden, vb.pp("msg_src"))?,
            msg_dst: linear_no_bias(hidden, hidden, vb.pp("msg_dst"))?,
            frozen_packed: None,
        })
    }

    /// Packs the node path's weights once, for a network whose weights no
    /// longer change (a loaded checkpoint), instead of on every forward
    /// pass: at inference batch sizes packing was about a fifth of an ego's
    /// step. A network that still trains must not be frozen: it would keep
    /// the weights it had here.
    pub fn freeze(&mut self) -> Result<()> {
        self.frozen_packed = Some(self.packed_weights()?.detach());
        Ok(())
    }

    fn packed_weights(&self) -> Result<Tensor> {
        let bias = |l: &Linear| {
            l.bias()
                .cloned()
                .ok_or_else(|| candle_core::Error::Msg("graph encoder layer without a bias".into()))
        };
        pack_weights(
            self.node_enc.weight(),
            &bias(&self.node_enc)?,
            self.msg_src.weight(),
            &bias(&self.msg_src)?,
        )
    }

    /// Width of the output: the agent's own encoding, the max and the mean
    /// of the messages.
    pub fn out_dim(&self) -> usize {
        3 * self.hidden
    }

    /// The input shapes.
    pub fn shape(&self) -> GraphShape {
        self.shape
    }

    /// Encodes `R` agents: `self_feats [R, S]`, `nodes [R, N, F]`,
    /// `mask [R, N]` (1 = present) → `[R, 3H]`.
    pub fn forward(&self, self_feats: &Tensor, nodes: &Tensor, mask: &Tensor) -> Result<Tensor> {
        let r = self_feats.dim(0)?;
        let n = self.shape.nodes;
        let hs = super::fused_linear::forward(&self.self_enc, self_feats)?.relu()?;
        let dst = self.msg_dst.forward(&hs)?;
        // Messages are ≥ 0 after the ReLU, so leaving absent slots out keeps
        // the max over present ones (0 when there are none).
        let agg = if self_feats.dtype() == DType::F32 {
            let packed = match &self.frozen_packed {
                Some(p) => p.clone(),
                None => self.packed_weights()?,
            };
            node_path(
                &nodes.reshape((r, n, self.shape.node_dim))?,
                &dst,
                mask,
                &packed,
                self.node_hidden,
            )?
        } else {
            self.composed_aggregation(nodes, &dst, mask)?
        };
        Tensor::cat(&[hs, agg], D::Minus1)
    }

    /// The node path from candle's generic ops (the fused op's reference,
    /// and the path for dtypes other than f32).
    pub fn composed_aggregation(&self, nodes: &Tensor, dst: &Tensor, mask: &Tensor) -> Result<Tensor> {
        let r = dst.dim(0)?;
        let (n, h) = (self.shape.nodes, self.hidden);
        let hn = self
            .node_enc
            .forward(&nodes.reshape((r * n, self.shape.node_dim))?)?
            .relu()?;
        let src = self.msg_src.forward(&hn)?.reshape((r, n, h))?;
        masked_max_mean(&src, dst, mask)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::test_util::max_abs;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    #[test]
    fn absent_slots_do_not_change_the_encoding() {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let shape = GraphShape {
            self_dim: 4,
            node_dim: 3,
            nodes: 5,
        };
        let enc = GraphEncoder::new(shape, 6, 8, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
        let s = Tensor::randn(0f32, 1.0, (2, 4), &dev).unwrap();
        let nodes = Tensor::randn(0f32, 1.0, (2, 5, 3), &dev).unwrap();
        let mask = Tensor::new(&[[1f32, 0., 1., 0., 0.], [0., 0., 0., 0., 1.]], &dev).unwrap();
        let a = enc.forward(&s, &nodes, &mask).unwrap();
        // Garbage in the masked slots must not matter.
        let noise = Tensor::randn(0f32, 100.0, (2, 5, 3), &dev).unwrap();
        let keep = mask.unsqueeze(2).unwrap().broadcast_as((2, 5, 3)).unwrap();
        let nodes2 = ((&nodes * &keep).unwrap() + (noise * (1.0 - keep).unwrap()).unwrap()).unwrap();
        let b = enc.forward(&s, &nodes2, &mask).unwrap();
        let diff = max_abs(&(a - b).unwrap());
        assert!(diff < 1e-5, "{diff}");
        assert_eq!(enc.out_dim(), 24);
    }
}
