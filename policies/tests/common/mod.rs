//! What the planner tests share: the shipped checkpoints and a small
//! planner, so the debug-built tests stay quick.

use std::path::PathBuf;
use tjunction_core::agents::{PlanLibrary, PlannerConfig};

/// The shipped checkpoints.
pub fn checkpoints() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("checkpoints")
}

/// A small planner: 2 futures, `horizon` steps ahead, go, wait 10 then go,
/// go 5 then wait, creep, wait; not holding short (within a horizon this
/// short no plan crosses the lanes, and holding short would only ever wait).
pub fn small(horizon: u32) -> PlannerConfig {
    PlannerConfig {
        futures: 2,
        horizon,
        hold_short: false,
        library: PlanLibrary {
            wait_then_go: vec![10],
            creep_then_go: vec![],
            go_then_wait: vec![5],
            creep_then_wait: vec![],
            gap_go: vec![],
        },
        ..PlannerConfig::default()
    }
}
