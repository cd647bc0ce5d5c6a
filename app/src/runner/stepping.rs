//! Stepping the runner's worlds in lockstep: one step of every world whose
//! episode runs (the egos' and social cars' actions, then the bookkeeping:
//! β for new cars, locks and each ego's record), a run of steps by a clock
//! for the benchmarks, and a frame's worth of steps by accumulated real
//! time × speed.

use super::{MAX_FRAME_DT, RESTART_HOLD_S, Runner};
use crate::drivers::EgoDriver;
use tjunction_core::sim::{Driver, MAX_SOCIAL, N_SLOTS, StepOutput, World};

impl Runner {
    /// Whether every world's episode has ended.
    pub fn all_done(&self) -> bool {
        self.worlds.iter().all(World::is_done)
    }

    /// Takes one lockstep simulation step in every world whose episode
    /// runs; false when all had already ended or a driver failed (the
    /// message is in [`Self::errors`]).
    pub fn step_once(&mut self) -> bool {
        if self.all_done() {
            return false;
        }
        match self.actions() {
            Ok((ego, social)) => self.apply_actions(&ego, &social),
            Err(e) => {
                self.fail(e);
                false
            }
        }
    }

    /// Steps in lockstep for `seconds` by the clock `now` (seconds), each
    /// finished episode reset with the next seed, and returns the lockstep
    /// steps made and the seconds they took by that clock: the simulation
    /// alone, without the UI, as the viewer's benchmarks measure it
    /// (`fast_forward` on the desktop, the page's `tjunction_bench_simulation`
    /// in a browser). Stops early if a driver fails (its message is in
    /// [`Self::errors`]).
    pub fn step_for(&mut self, seconds: f64, now: &dyn Fn() -> f64) -> (u64, f64) {
        let t0 = now();
        let mut steps = 0u64;
        loop {
            let elapsed = now() - t0;
            if elapsed >= seconds {
                return (steps, elapsed);
            }
            if self.step_once() {
                steps += 1;
            } else if self.step_error.is_some() {
                return (steps, now() - t0);
            } else {
                // Every episode finished: the reset is not a step.
                self.reset(self.seed() + 1);
            }
        }
    }

    /// Every world's ego action and social actions (`MAX_SOCIAL` per world).
    fn actions(&mut self) -> Result<(Vec<u8>, Vec<u8>), String> {
        let n = self.worlds.len();
        let mut ego = vec![0u8; n];
        for (i, seat) in self.seats.iter_mut().enumerate() {
            if self.worlds[i].is_done() {
                continue;
            }
            ego[i] = match seat.driver_mut() {
                EgoDriver::Manual => self.manual_action,
                EgoDriver::Policy(p) => {
                    let mut a = [0u8; 1];
                    p.act(&self.worlds[i..=i], &mut a)
                        .map_err(|e| format!("ego policy failed: {e}"))?;
                    a[0]
                }
            };
        }
        let mut social = vec![0u8; n * MAX_SOCIAL];
        self.social.act(&self.worlds, &mut social)?;
        Ok((ego, social))
    }

    fn apply_actions(&mut self, ego: &[u8], social: &[u8]) -> bool {
        let mut outs: Vec<Option<StepOutput>> = Vec::with_capacity(self.worlds.len());
        for (i, w) in self.worlds.iter_mut().enumerate() {
            if w.is_done() {
                outs.push(None);
                continue;
            }
            match w.step(ego[i], &social[i * MAX_SOCIAL..(i + 1) * MAX_SOCIAL]) {
                Ok(out) => outs.push(Some(out.clone())),
                Err(e) => {
                    self.fail(format!("step failed: {e}"));
                    return false;
                }
            }
        }
        self.total_steps += 1;
        self.after_step(ego, &outs);
        true
    }

    fn fail(&mut self, msg: String) {
        self.step_error = Some(msg);
        self.playing = false;
    }

    fn after_step(&mut self, ego: &[u8], outs: &[Option<StepOutput>]) {
        let world_dist_differs = self.worlds[0].config().social.beta != self.beta_dist;
        for slot in 1..N_SLOTS {
            let spawned: Vec<usize> = (0..outs.len())
                .filter(|i| outs[*i].as_ref().is_some_and(|o| o.spawned[slot]))
                .collect();
            if spawned.is_empty() {
                continue;
            }
            self.locked[slot] = false;
            self.generation[slot] = self.generation[slot].wrapping_add(1);
            let external: Vec<usize> = spawned
                .into_iter()
                .filter(|i| self.worlds[*i].driver(slot) == Driver::External)
                .collect();
            if world_dist_differs && !external.is_empty() {
                // One draw for the car, whichever worlds it entered.
                let b = self.beta_dist.sample(&mut self.beta_rng);
                for i in external {
                    if let Err(e) = self.worlds[i].set_beta(slot, b) {
                        self.step_error = Some(e.to_string());
                    }
                }
            }
        }
        for slot in 1..N_SLOTS {
            if !self.is_present_anywhere(slot) {
                self.locked[slot] = false;
            }
        }
        for (i, out) in outs.iter().enumerate() {
            if let Some(out) = out {
                self.seats[i].record(&self.worlds[i], out, ego[i]);
            }
        }
    }

    /// Advances by one frame of `frame_dt` real seconds (see
    /// [`Self::advance_within`]), with no time budget.
    pub fn advance(&mut self, frame_dt: f64) -> usize {
        self.advance_within(frame_dt, &mut || false)
    }

    /// Advances by one frame of `frame_dt` real seconds: while playing,
    /// takes the whole lockstep steps that fit into the accumulated time ×
    /// speed (at most [`Self::max_steps_per_frame`], and none once
    /// `out_of_time` says the frame's budget is spent: the time left is then
    /// dropped, so a slow machine plays slower but smoothly), and after
    /// every world's episode has ended restarts them all with the next seed
    /// (if set to) or pauses. Returns the steps taken.
    pub fn advance_within(&mut self, frame_dt: f64, out_of_time: &mut dyn FnMut() -> bool) -> usize {
        if !self.playing {
            return 0;
        }
        let sim_dt = frame_dt.clamp(0.0, MAX_FRAME_DT) * self.speed;
        if self.all_done() {
            if self.auto_restart {
                self.done_hold += sim_dt;
                if self.done_hold >= RESTART_HOLD_S {
                    self.reset(self.seed.wrapping_add(1));
                }
            } else {
                self.playing = false;
            }
            return 0;
        }
        let dt = self.worlds[0].config().dt;
        self.accumulator += sim_dt;
        let mut n = 0;
        let mut capped = false;
        while self.accumulator + 1e-9 >= dt {
            if n >= self.max_steps_per_frame || (n > 0 && out_of_time()) {
                capped = true;
                break;
            }
            self.accumulator -= dt;
            if !self.step_once() {
                break;
            }
            n += 1;
            if self.all_done() {
                self.accumulator = 0.0;
                break;
            }
        }
        if capped {
            self.accumulator = self.accumulator.min(dt);
        }
        n
    }
}
