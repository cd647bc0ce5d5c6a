//! The ego's observation: its own absolute state and, per social slot, the
//! relative position and velocity of the car there, with a presence mask.
//! β is never visible to the ego.

use super::layout::*;
use crate::error::{Result, SimError};
use crate::sim::{EGO, N_SLOTS, World};

/// Writes the ego row of `world` into `out` (length [`EGO_OBS_DIM`]).
pub fn write_ego_obs(world: &World, out: &mut [f32]) -> Result<()> {
    if out.len() != EGO_OBS_DIM {
        return Err(SimError::BadLength {
            name: "ego obs",
            got: out.len(),
            expected: EGO_OBS_DIM,
        });
    }
    let p0 = world.position(EGO);
    let v0 = world.velocity(EGO);
    out[0] = p0.x as f32 / POS_SCALE;
    out[1] = p0.y as f32 / POS_SCALE;
    out[2] = v0.x as f32 / VEL_SCALE;
    out[3] = v0.y as f32 / VEL_SCALE;
    let (nodes, mask) = out[EGO_NODES_OFFSET..].split_at_mut(EGO_NODES * EGO_NODE_DIM);
    for j in 1..N_SLOTS {
        let node = &mut nodes[(j - 1) * EGO_NODE_DIM..j * EGO_NODE_DIM];
        if world.is_present(j) {
            let p = world.position(j);
            let v = world.velocity(j);
            node[0] = (p.x - p0.x) as f32 / POS_SCALE;
            node[1] = (p.y - p0.y) as f32 / POS_SCALE;
            node[2] = v.x as f32 / VEL_SCALE;
            node[3] = v.y as f32 / VEL_SCALE;
            mask[j - 1] = 1.0;
        } else {
            node.fill(0.0);
            mask[j - 1] = 0.0;
        }
    }
    Ok(())
}
