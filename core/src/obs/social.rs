//! A social agent's observation, in its own driving frame (rotated by π for
//! lower-lane cars, so one shared policy serves both lanes): its own
//! progress, speed, β and lane, and per vehicle slot the relative position,
//! velocity, β and an is-ego flag, with its own slot masked out.

use super::layout::*;
use crate::error::{Result, SimError};
use crate::sim::slots::check_social_slot;
use crate::sim::{EGO, N_SLOTS, World};

/// Writes the row of the social agent in `slot` into `out` (length
/// [`SOCIAL_OBS_DIM`]). An empty slot writes all zeros (mask included).
pub fn write_social_obs(world: &World, slot: usize, out: &mut [f32]) -> Result<()> {
    if out.len() != SOCIAL_OBS_DIM {
        return Err(SimError::BadLength {
            name: "social obs",
            got: out.len(),
            expected: SOCIAL_OBS_DIM,
        });
    }
    check_social_slot(slot)?;
    if !world.is_present(slot) {
        out.fill(0.0);
        return Ok(());
    }
    let d = world.direction(slot);
    let pi = world.position(slot);
    let vi = world.velocity(slot);
    out[0] = (pi.x * d) as f32 / POS_SCALE;
    out[1] = (vi.x * d) as f32 / VEL_SCALE;
    out[2] = world.beta(slot) as f32;
    out[3] = if d > 0.0 { 1.0 } else { 0.0 };
    let (nodes, mask) = out[SOCIAL_NODES_OFFSET..].split_at_mut(SOCIAL_NODES * SOCIAL_NODE_DIM);
    // A driver that ignores the ego (drawn with `blind_prob`, or believed so
    // in a believing ego's copies) sees every car but it.
    let blind = world.ignores_ego(slot);
    for j in 0..N_SLOTS {
        let node = &mut nodes[j * SOCIAL_NODE_DIM..(j + 1) * SOCIAL_NODE_DIM];
        if j != slot && world.is_present(j) && !(blind && j == EGO) {
            let p = world.position(j);
            let v = world.velocity(j);
            node[0] = ((p.x - pi.x) * d) as f32 / POS_SCALE;
            node[1] = ((p.y - pi.y) * d) as f32 / POS_SCALE;
            node[2] = (v.x * d) as f32 / VEL_SCALE;
            node[3] = (v.y * d) as f32 / VEL_SCALE;
            node[4] = if j == EGO { 0.0 } else { world.beta(j) as f32 };
            node[5] = if j == EGO { 1.0 } else { 0.0 };
            mask[j] = 1.0;
        } else {
            node.fill(0.0);
            mask[j] = 0.0;
        }
    }
    Ok(())
}
