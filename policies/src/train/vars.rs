//! The trained variables of a model: those under a prefix ([`trainable`])
//! and a rollout's copy of a network on detached tensors ([`detached_net`]).

use anyhow::Result;
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use std::collections::HashMap;
use tjunction_core::nets::policy_net::PolicyNet;

/// The variables under `prefix`, sorted by name.
pub fn trainable(varmap: &VarMap, prefix: &str) -> Result<Vec<Var>> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| anyhow::anyhow!("variable map lock poisoned"))?;
    let mut named: Vec<(&String, &Var)> = data.iter().filter(|(k, _)| k.starts_with(prefix)).collect();
    named.sort_by(|a, b| a.0.cmp(b.0));
    Ok(named.into_iter().map(|(_, v)| v.clone()).collect())
}

/// A network on detached copies of the variables under `prefix`, for one
/// rollout: its fused ops' weights are packed once, from the variables'
/// values now, so build a new one after every update.
pub fn detached_net(
    varmap: &VarMap,
    cfg: &tjunction_core::nets::policy_net::PolicyNetConfig,
    prefix: &str,
) -> Result<PolicyNet> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| anyhow::anyhow!("variable map lock poisoned"))?;
    let map: HashMap<String, Tensor> = data.iter().map(|(k, v)| (k.clone(), v.as_tensor().detach())).collect();
    drop(data);
    let vb = VarBuilder::from_tensors(map, DType::F32, &Device::Cpu);
    let mut net = PolicyNet::new(cfg, vb.pp(prefix))?;
    net.freeze()?;
    Ok(net)
}
