//! From flat observation rows (see [`crate::obs::layout`]) to network inputs,
//! and the standard network configurations of the ego and the social agents.

use super::graph_encoder::GraphShape;
use super::policy_net::{HeadKind, NetInputs, PolicyNetConfig};
use crate::obs::*;
use crate::sim::N_ACTIONS;
use candle_core::{D, Result, Tensor};

/// Dimension of the latent trait per social vehicle (the VAE's).
pub const LATENT_DIM: usize = 2;

/// The ego network's configuration: node features are the relative state
/// of each social slot plus its latent trait.
pub fn ego_config(hidden: usize) -> PolicyNetConfig {
    PolicyNetConfig {
        graph: GraphShape {
            self_dim: EGO_SELF_DIM,
            node_dim: EGO_NODE_DIM + LATENT_DIM,
            nodes: EGO_NODES,
        },
        hidden,
        node_hidden: (hidden / 2).max(8),
        actions: N_ACTIONS,
        heads: HeadKind::Single,
    }
}

/// A social network's configuration with the given heads.
pub fn social_config(hidden: usize, heads: HeadKind) -> PolicyNetConfig {
    PolicyNetConfig {
        graph: GraphShape {
            self_dim: SOCIAL_SELF_DIM,
            node_dim: SOCIAL_NODE_DIM,
            nodes: SOCIAL_NODES,
        },
        hidden,
        node_hidden: (hidden / 2).max(8),
        actions: N_ACTIONS,
        heads,
    }
}

/// Ego inputs from rows `[R, EGO_OBS_DIM]` and latents `[R, 12 · LATENT_DIM]`.
pub fn ego_inputs(rows: &Tensor, latents: &Tensor) -> Result<NetInputs> {
    let r = rows.dim(0)?;
    let self_feats = rows.narrow(D::Minus1, 0, EGO_SELF_DIM)?;
    let nodes = rows
        .narrow(D::Minus1, EGO_NODES_OFFSET, EGO_NODES * EGO_NODE_DIM)?
        .reshape((r, EGO_NODES, EGO_NODE_DIM))?;
    let z = latents.reshape((r, EGO_NODES, LATENT_DIM))?;
    let nodes = Tensor::cat(&[nodes, z], D::Minus1)?;
    let mask = rows.narrow(D::Minus1, EGO_MASK_OFFSET, EGO_NODES)?;
    Ok(NetInputs {
        self_feats,
        nodes,
        mask,
        cond: None,
    })
}

/// Social inputs from rows `[R, SOCIAL_OBS_DIM]`; `cond` is the β column
/// (`[R, 1]`) or a head one-hot, as the network's heads need.
pub fn social_inputs(rows: &Tensor, cond: Option<Tensor>) -> Result<NetInputs> {
    let r = rows.dim(0)?;
    let self_feats = rows.narrow(D::Minus1, 0, SOCIAL_SELF_DIM)?;
    let nodes = rows
        .narrow(D::Minus1, SOCIAL_NODES_OFFSET, SOCIAL_NODES * SOCIAL_NODE_DIM)?
        .reshape((r, SOCIAL_NODES, SOCIAL_NODE_DIM))?;
    let mask = rows.narrow(D::Minus1, SOCIAL_MASK_OFFSET, SOCIAL_NODES)?;
    Ok(NetInputs {
        self_feats,
        nodes,
        mask,
        cond,
    })
}
