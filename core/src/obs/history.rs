//! History windows for trait inference (Liu et al. 2022; `scenario.md`
//! §8.2–8.3): per social car, its last 20 steps as odometry, distance and
//! relative speed to the vehicle in front (the ego included) and its speed,
//! right-aligned (newest last) with a validity mask.
//!
//! Two of the original's quirks are fixed here: without a front vehicle the
//! distance is [`NO_FRONT_DISTANCE`] for every trait (the original leaked
//! the trait through it), and odometry is measured from the first step of
//! the window.

use super::layout::*;
use crate::error::{Result, SimError};
use crate::sim::slots::check_social_slot;
use crate::sim::{EGO, World};

/// Ego y below which every present car is inferred.
pub const INFER_ALL_BELOW_Y: f64 = -1.77;
/// Ego y below which upper-lane cars are still inferred (above: none).
pub const INFER_UPPER_BELOW_Y: f64 = 2.0;
/// Minimum history length for inference.
pub const MIN_INFER_STEPS: usize = 2;

/// Writes the history window of `slot` into `out` (length [`HIST_OBS_DIM`]).
/// Returns the number of valid steps.
pub fn write_history(world: &World, slot: usize, out: &mut [f32]) -> Result<usize> {
    if out.len() != HIST_OBS_DIM {
        return Err(SimError::BadLength {
            name: "history",
            got: out.len(),
            expected: HIST_OBS_DIM,
        });
    }
    check_social_slot(slot)?;
    let h = world.history();
    let n = if world.is_present(slot) { h.len(slot) } else { 0 };
    out.fill(0.0);
    if n == 0 {
        return Ok(0);
    }
    let origin = h.get(slot, n - 1).x_dir;
    let (steps, mask) = out.split_at_mut(HIST_MASK_OFFSET);
    for k in 0..n {
        // Row HIST_STEPS - 1 is the newest entry (back = 0).
        let e = h.get(slot, k);
        let row = HIST_STEPS - 1 - k;
        let f = &mut steps[row * HIST_FEAT_DIM..(row + 1) * HIST_FEAT_DIM];
        f[0] = (e.x_dir - origin) / POS_SCALE;
        if e.has_front {
            f[1] = e.front_dx / POS_SCALE;
            f[2] = e.front_dv / VEL_SCALE;
        } else {
            f[1] = NO_FRONT_DISTANCE / POS_SCALE;
            f[2] = 0.0;
        }
        f[3] = e.v_dir / VEL_SCALE;
        mask[row] = 1.0;
    }
    Ok(n)
}

/// Whether the ego should (re)infer the trait of the car in `slot` now:
/// every car while the ego waits, only upper-lane cars while it crosses the
/// lower lane, none once it is past it; and only with enough history.
pub fn infer_mask(world: &World, slot: usize) -> bool {
    if slot == EGO || !world.is_present(slot) || world.history().len(slot) < MIN_INFER_STEPS {
        return false;
    }
    let ego_y = world.position(EGO).y;
    if ego_y < INFER_ALL_BELOW_Y {
        true
    } else if ego_y < INFER_UPPER_BELOW_Y {
        world.direction(slot) > 0.0
    } else {
        false
    }
}
