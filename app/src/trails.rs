//! Fading trails: the last few seconds of every vehicle's positions, kept
//! per slot and cleared when a slot gets a new car.

use glam::DVec2;
use std::collections::VecDeque;
use tjunction_core::sim::{N_SLOTS, World};

/// Positions kept per vehicle (4 s at dt = 0.1 s).
pub const TRAIL_LEN: usize = 40;

/// Recent positions of every slot, oldest first.
#[derive(Clone, Debug, Default)]
pub struct Trails {
    points: [VecDeque<DVec2>; N_SLOTS],
}

impl Trails {
    /// Trails holding only the current positions of `world`.
    pub fn new(world: &World) -> Self {
        let mut t = Self::default();
        t.record(world, &[false; N_SLOTS]);
        t
    }

    /// Appends the current positions; slots that are empty or got a new
    /// car (`spawned`) start over.
    pub fn record(&mut self, world: &World, spawned: &[bool; N_SLOTS]) {
        for (slot, trail) in self.points.iter_mut().enumerate() {
            if !world.is_present(slot) || spawned[slot] {
                trail.clear();
            }
            if world.is_present(slot) {
                if trail.len() == TRAIL_LEN {
                    trail.pop_front();
                }
                trail.push_back(world.position(slot));
            }
        }
    }

    /// The trail of `slot`, oldest first.
    pub fn get(&self, slot: usize) -> &VecDeque<DVec2> {
        &self.points[slot]
    }
}
