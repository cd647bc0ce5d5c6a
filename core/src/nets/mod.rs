//! Neural networks in candle: the models of `method.md` §4–5, built from a
//! `VarBuilder`, and checkpoint loading from bytes with checks.
//!
//! - [`graph_encoder`]: per-node encoder and masked aggregation to the observer.
//! - [`fast_math`]: vectorisable tanh and sigmoid, and a differentiable tanh op on them.
//! - `cpu_gemm`: the matrix products of the fused ops' CPU kernels.
//! - [`fused_agg`]: the fused masked max/mean aggregation op (custom forward and backward).
//! - [`fused_linear`]: a linear layer with its bias as one fused op (custom backward).
//! - [`fused_nodes`]: the encoder's whole per-node path (node MLP, messages, aggregation) as one fused op.
//! - [`init`]: seeded weight initialisation (candle's own is unseeded).
//! - [`gru`]: the recurrent core, with the input projection hoisted out of time.
//! - [`policy_net`]: encoder + GRU + policy/value heads (single, β-conditioned, per-guide).
//! - [`vae`]: the trait-inference VAE over 20-step histories.
//! - [`stg_infer`]: the supervised spatio-temporal graph trait classifier of the Ma et al. 2020 baseline.
//! - [`checkpoint`], [`manifest`]: safetensors bytes with checks, and their JSON manifests.

pub mod checkpoint;
mod cpu_gemm;
pub mod fast_math;
pub mod fused_agg;
pub mod fused_linear;
pub mod fused_nodes;
pub mod graph_encoder;
pub mod gru;
pub mod init;
pub mod inputs;
pub mod manifest;
pub mod policy_net;
pub mod stg_infer;
#[cfg(test)]
mod test_util;
pub mod vae;
