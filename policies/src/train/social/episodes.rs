//! Whole-episode returns for social training. A rollout of `T` steps cuts
//! episodes at arbitrary points; the social trainers train on finished
//! episodes only: each collected rollout is cut into pieces, one per world
//! and episode; a piece waits until its episode has ended; then returns and
//! GAE run over the whole episode (no value bootstrap at the cut), and,
//! when the ego's reward is shared, every car that left early gets the rest
//! of the episode's β·r⁰, discounted, on its last step (the return of
//! R^i = r^i + β·r⁰ over the whole episode it shared). Without sharing, a
//! car that leaves the window or crashes never learns how the ego's episode
//! ended, and among egos that mostly fail a cooperative car (β > 0) does
//! best by driving away from the ego's failure. Finished pieces go to a
//! pool; the trainer takes its batches of `[T, B]` columns from it.
//!
//! A third reading ([`Credit::Expected`]) gives a departed car, in place of
//! the rest of the episode's β·r⁰ as it happened, β·γ times the ego's own
//! estimate of it: the value the driving ego's critic gives the step after
//! the car left. It keeps sharing's point (a cooperative car loses nothing
//! by leaving) without carrying the noise of an outcome the later cars
//! decide.
//!
//! The samples of an episode's early pieces wait for its end, so they can
//! be a few updates old when trained on; PPO's ratio to the behaviour
//! policy (recorded at collection) accounts for that.

use crate::train::rollout::Rollout;
use tjunction_core::sim::MAX_SOCIAL;

/// The steps of one world's episode inside one rollout: its 12 social
/// columns over `len ≤ T` steps (rows past `len` are invalid padding).
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
struct Piece {
    r: Rollout,
    len: usize,
    /// β of every sample `[T·12]`.
    beta: Vec<f32>,
    /// The ego's reward r⁰ of every step `[T]`.
    r0: Vec<f32>,
    /// The driving ego's value estimate of every step `[T]` (0 without one).
    v0: Vec<f32>,
    /// Columns already taken into a batch.
    taken: [bool; MAX_SOCIAL],
}

impl Piece {
    fn has_samples(&self, j: usize) -> bool {
        (0..self.len).any(|t| self.r.valid[t * MAX_SOCIAL + j] > 0.0)
    }
}

/// What one collected step of a shard's worlds carries besides the rollout.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, Default)]
pub struct StepInfo {
    /// r⁰ per `[T·envs]`.
    pub ego_reward: Vec<f32>,
    /// The driving ego's value estimate V⁰ of the step's state, per
    /// `[T·envs]` (0 where the ego has no critic).
    pub ego_value: Vec<f32>,
    /// Whether the world's episode ended at that step, per `[T·envs]`.
    pub ended: Vec<bool>,
    /// β of every sample `[T·envs·12]`.
    pub beta: Vec<f32>,
}

impl StepInfo {
    /// Zeroed storage for `t_len` steps of `envs` worlds.
    pub fn resize(&mut self, t_len: usize, envs: usize) {
        self.ego_reward.clear();
        self.ego_reward.resize(t_len * envs, 0.0);
        self.ego_value.clear();
        self.ego_value.resize(t_len * envs, 0.0);
        self.ended.clear();
        self.ended.resize(t_len * envs, false);
        self.beta.clear();
        self.beta.resize(t_len * envs * MAX_SOCIAL, 0.0);
    }
}

/// Which cars the ego's reward reaches, and how (see the module docs;
/// `train-social-*`'s `--ego-reward`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Credit {
    /// Only the cars present at each step get that step's β·r⁰.
    Present,
    /// A car that left before the episode ended also gets the rest of the
    /// episode's β·r⁰, discounted, on its last step.
    Shared,
    /// A car that left before the episode ended gets β·γ·V⁰ of the next
    /// step on its last step: the ego's own estimate of the rest.
    Expected,
}

/// Assembles a shard's rollouts into finished episodes.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct EpisodeAssembler {
    gamma: f32,
    lambda: f32,
    credit: Credit,
    /// Pieces of each world's running episode.
    open: Vec<Vec<Piece>>,
    /// Pieces of finished episodes, with advantages and returns.
    ready: std::collections::VecDeque<Piece>,
    /// Columns with samples among the ready pieces, not yet taken.
    ready_cols: usize,
    /// Departed car lives given the rest of their episode's β·r⁰.
    pub credited: u64,
}

impl EpisodeAssembler {
    /// An assembler for `envs` worlds; `credit`: what departed cars get of
    /// the rest of the episode's β·r⁰.
    pub fn new(envs: usize, gamma: f32, lambda: f32, credit: Credit) -> Self {
        Self {
            gamma,
            lambda,
            credit,
            open: vec![Vec::new(); envs],
            ready: Default::default(),
            ready_cols: 0,
            credited: 0,
        }
    }

    /// Columns with samples ready to be taken.
    pub fn ready_columns(&self) -> usize {
        self.ready_cols
    }

    /// Cuts the shard rollout `part` (`[T, envs·12]`, with `info`) into
    /// pieces and finishes the episodes that ended in it.
    pub fn absorb(&mut self, part: &Rollout, info: &StepInfo) {
        let envs = self.open.len();
        let t_len = part.t_len;
        let h = part.h0.len() / part.b.max(1);
        for e in 0..envs {
            let mut t0 = 0;
            for t in 0..t_len {
                let ended = info.ended[t * envs + e];
                if !(ended || t + 1 == t_len) {
                    continue;
                }
                let mut p = Piece {
                    r: Rollout::new(t_len, MAX_SOCIAL, part.obs_dim, part.extra_dim, h),
                    len: t + 1 - t0,
                    beta: vec![0.0; t_len * MAX_SOCIAL],
                    r0: vec![0.0; t_len],
                    v0: vec![0.0; t_len],
                    taken: [false; MAX_SOCIAL],
                };
                p.r.valid.fill(0.0);
                let col0 = e * MAX_SOCIAL;
                for (k, s) in (t0..=t).enumerate() {
                    let src = s * part.b + col0;
                    let dst = k * MAX_SOCIAL;
                    let (od, xd) = (part.obs_dim, part.extra_dim);
                    p.r.obs[dst * od..(dst + MAX_SOCIAL) * od]
                        .copy_from_slice(&part.obs[src * od..(src + MAX_SOCIAL) * od]);
                    p.r.extra[dst * xd..(dst + MAX_SOCIAL) * xd]
                        .copy_from_slice(&part.extra[src * xd..(src + MAX_SOCIAL) * xd]);
                    let n = MAX_SOCIAL;
                    p.r.actions[dst..dst + n].copy_from_slice(&part.actions[src..src + n]);
                    p.r.logp[dst..dst + n].copy_from_slice(&part.logp[src..src + n]);
                    p.r.values[dst..dst + n].copy_from_slice(&part.values[src..src + n]);
                    p.r.rewards[dst..dst + n].copy_from_slice(&part.rewards[src..src + n]);
                    p.r.dones[dst..dst + n].copy_from_slice(&part.dones[src..src + n]);
                    p.r.keep[dst..dst + n].copy_from_slice(&part.keep[src..src + n]);
                    p.r.valid[dst..dst + n].copy_from_slice(&part.valid[src..src + n]);
                    let sb = s * envs * MAX_SOCIAL + col0;
                    p.beta[dst..dst + n].copy_from_slice(&info.beta[sb..sb + n]);
                    p.r0[k] = info.ego_reward[s * envs + e];
                    p.v0[k] = info.ego_value[s * envs + e];
                }
                // A piece that starts the rollout carries the state in; one
                // that starts an episode starts from zeros (and keep = 0).
                if t0 == 0 {
                    p.r.h0.copy_from_slice(&part.h0[col0 * h..(col0 + MAX_SOCIAL) * h]);
                }
                self.open[e].push(p);
                if ended {
                    self.finish(e);
                }
                t0 = t + 1;
            }
        }
    }

    /// Returns and GAE over world `e`'s finished episode; its pieces go to the pool.
    fn finish(&mut self, e: usize) {
        let mut pieces = std::mem::take(&mut self.open[e]);
        let (gamma, lambda) = (self.gamma, self.lambda);
        let mut next_value = [0f32; MAX_SOCIAL];
        let mut next_adv = [0f32; MAX_SOCIAL];
        // The ego's discounted return from the step after the current one,
        // and its value estimate of that step (none after the episode's last).
        let (mut g0, mut v0_next) = (0f32, None);
        for p in pieces.iter_mut().rev() {
            for t in (0..p.len).rev() {
                let owed = match self.credit {
                    Credit::Present => None,
                    Credit::Shared => (g0 != 0.0).then_some(g0),
                    Credit::Expected => v0_next,
                };
                for j in 0..MAX_SOCIAL {
                    let i = t * MAX_SOCIAL + j;
                    if let Some(g) = owed
                        && p.r.dones[i] > 0.0
                        && p.r.valid[i] > 0.0
                    {
                        // A car whose life ended before the episode did.
                        p.r.rewards[i] += p.beta[i] * gamma * g;
                        self.credited += 1;
                    }
                    let nonterminal = 1.0 - p.r.dones[i];
                    let delta = p.r.rewards[i] + gamma * next_value[j] * nonterminal - p.r.values[i];
                    let a = delta + gamma * lambda * nonterminal * next_adv[j];
                    p.r.adv[i] = a * p.r.valid[i];
                    p.r.ret[i] = a + p.r.values[i];
                    next_value[j] = p.r.values[i];
                    next_adv[j] = a;
                }
                g0 = p.r0[t] + gamma * g0;
                v0_next = Some(p.v0[t]);
            }
        }
        for p in pieces {
            self.ready_cols += (0..MAX_SOCIAL).filter(|&j| p.has_samples(j)).count();
            self.ready.push_back(p);
        }
    }

    /// Moves ready columns with samples into columns `col..end` of `dst`
    /// (`[T, B]`, the same `T` and widths, `end ≤ B`) until they are full
    /// or the pool is empty; returns the next free column.
    pub fn take_into(&mut self, dst: &mut Rollout, mut col: usize, end: usize) -> usize {
        while col < end {
            let Some(p) = self.ready.front_mut() else {
                break;
            };
            for j in 0..MAX_SOCIAL {
                if col == end {
                    break;
                }
                if p.taken[j] {
                    continue;
                }
                p.taken[j] = true;
                if !p.has_samples(j) {
                    continue;
                }
                copy_column(&p.r, j, dst, col);
                self.ready_cols -= 1;
                col += 1;
            }
            if p.taken.iter().all(|t| *t) {
                self.ready.pop_front();
            }
        }
        col
    }
}

/// Copies column `j` of `src` into column `k` of `dst` (same `T` and widths).
fn copy_column(src: &Rollout, j: usize, dst: &mut Rollout, k: usize) {
    let (od, xd) = (src.obs_dim, src.extra_dim);
    for t in 0..src.t_len {
        let (s, d) = (t * src.b + j, t * dst.b + k);
        dst.obs[d * od..(d + 1) * od].copy_from_slice(&src.obs[s * od..(s + 1) * od]);
        dst.extra[d * xd..(d + 1) * xd].copy_from_slice(&src.extra[s * xd..(s + 1) * xd]);
        dst.actions[d] = src.actions[s];
        dst.logp[d] = src.logp[s];
        dst.values[d] = src.values[s];
        dst.rewards[d] = src.rewards[s];
        dst.dones[d] = src.dones[s];
        dst.keep[d] = src.keep[s];
        dst.valid[d] = src.valid[s];
        dst.adv[d] = src.adv[s];
        dst.ret[d] = src.ret[s];
    }
    let h = src.h0.len() / src.b.max(1);
    dst.h0[k * h..(k + 1) * h].copy_from_slice(&src.h0[j * h..(j + 1) * h]);
    dst.last_values[k] = 0.0;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One world, 3-step rollouts, a 1-wide observation holding the step.
    fn part(t_len: usize, f: impl Fn(usize, usize, &mut Rollout)) -> Rollout {
        let mut r = Rollout::new(t_len, MAX_SOCIAL, 1, 0, 2);
        r.valid.fill(0.0);
        for t in 0..t_len {
            for j in 0..MAX_SOCIAL {
                f(t, j, &mut r);
            }
        }
        r
    }

    #[test]
    fn a_departed_car_gets_the_rest_of_its_episodes_ego_reward_across_rollouts() {
        let (gamma, t_len) = (0.5f32, 3);
        // Episode: steps 0..5 over two rollouts, ends at step 4 (second
        // rollout, t = 1). Car in column 0 (β = 2) leaves at step 1; car in
        // column 1 (β = 1) stays to the end. r⁰ = 0.1 per step, +3 at the end.
        let r0 = [0.1f32, 0.1, 0.1, 0.1, 3.0];
        let mut asm = EpisodeAssembler::new(1, gamma, 1.0, Credit::Shared);
        for (k, range) in [(0usize, 0..3usize), (1, 3..6)] {
            let p = part(t_len, |t, j, r| {
                let step = k * t_len + t;
                let i = t * MAX_SOCIAL + j;
                r.obs[i] = step as f32;
                let alive = match j {
                    0 => step <= 1,
                    1 => step <= 4,
                    _ => false,
                };
                if alive {
                    r.valid[i] = 1.0;
                    r.rewards[i] = 1.0;
                    r.dones[i] = ((j == 0 && step == 1) || step == 4) as u8 as f32;
                }
            });
            let mut info = StepInfo::default();
            info.resize(t_len, 1);
            for (t, s) in range.enumerate() {
                info.ego_reward[t] = r0.get(s).copied().unwrap_or(0.0);
                info.ended[t] = s == 4;
                info.beta[t * MAX_SOCIAL] = 2.0;
                info.beta[t * MAX_SOCIAL + 1] = 1.0;
            }
            asm.absorb(&p, &info);
            if k == 0 {
                assert_eq!(asm.ready_columns(), 0, "nothing is ready before the episode ends");
            }
        }
        // The episode's two pieces are ready: columns 0 and 1 of each that
        // have samples (column 0 only in the first piece).
        assert_eq!(asm.ready_columns(), 3);
        assert_eq!(asm.credited, 1);
        let mut dst = Rollout::new(t_len, 4, 1, 0, 2);
        assert_eq!(asm.take_into(&mut dst, 0, 4), 3);
        // Column 0 of the batch: the departed car; its last step (t = 1)
        // took 2 · γ · (0.1 + γ·0.1 + γ²·3).
        let owed = 2.0 * gamma * (0.1 + gamma * 0.1 + gamma * gamma * 3.0);
        let b = dst.b;
        assert!((dst.rewards[4] - (1.0 + owed)).abs() < 1e-6, "{}", dst.rewards[4]);
        assert_eq!(dst.rewards[0], 1.0);
        // With zero values and λ = 1 the returns are the discounted rewards.
        assert!((dst.ret[0] - (1.0 + gamma * (1.0 + owed))).abs() < 1e-6);
        // The staying car's return runs across the rollout boundary.
        let stay = 1.0 + gamma + gamma.powi(2) + gamma.powi(3) + gamma.powi(4);
        assert!((dst.ret[1] - stay).abs() < 1e-6, "{}", dst.ret[1]);
        // Column 2 of the batch: its second piece, steps 3 and 4, then padding.
        assert_eq!((dst.obs[2], dst.obs[b + 2], dst.valid[2 * b + 2]), (3.0, 4.0, 0.0));
        assert_eq!(asm.ready_columns(), 0);
        // Without sharing, nobody is credited and the rewards stay as collected.
        let mut plain = EpisodeAssembler::new(1, gamma, 1.0, Credit::Present);
        let p = part(t_len, |t, j, r| {
            if j == 0 {
                r.valid[t * MAX_SOCIAL] = 1.0;
                r.dones[t * MAX_SOCIAL] = (t == 0) as u8 as f32;
            }
        });
        let mut info = StepInfo::default();
        info.resize(t_len, 1);
        info.ego_reward.fill(1.0);
        info.ended[2] = true;
        plain.absorb(&p, &info);
        assert_eq!(plain.credited, 0);
    }

    #[test]
    fn expected_credit_is_the_egos_value_of_the_step_after_a_car_left() {
        let (gamma, t_len) = (0.5f32, 4);
        // One rollout, the episode ends at its last step (t = 3). Car 0
        // (β = 2) leaves at t = 1; car 1 (β = 1) leaves with the episode.
        let p = part(t_len, |t, j, r| {
            let i = t * MAX_SOCIAL + j;
            if (j == 0 && t <= 1) || j == 1 {
                r.valid[i] = 1.0;
                r.dones[i] = ((j == 0 && t == 1) || t == 3) as u8 as f32;
            }
        });
        let mut info = StepInfo::default();
        info.resize(t_len, 1);
        info.ego_reward.copy_from_slice(&[0.1, 0.1, 0.1, 3.0]);
        info.ego_value.copy_from_slice(&[0.5, 0.6, 0.7, 0.8]);
        info.ended[3] = true;
        for t in 0..t_len {
            info.beta[t * MAX_SOCIAL] = 2.0;
            info.beta[t * MAX_SOCIAL + 1] = 1.0;
        }
        let mut asm = EpisodeAssembler::new(1, gamma, 1.0, Credit::Expected);
        asm.absorb(&p, &info);
        assert_eq!(asm.credited, 1, "only the car that left before the end");
        let mut dst = Rollout::new(t_len, 2, 1, 0, 2);
        assert_eq!(asm.take_into(&mut dst, 0, 2), 2);
        // Car 0's last step took β·γ·V⁰(t = 2), not the realised return.
        assert!(
            (dst.rewards[dst.b] - 2.0 * gamma * 0.7).abs() < 1e-6,
            "{}",
            dst.rewards[dst.b]
        );
        assert_eq!(dst.rewards[0], 0.0);
        // Car 1, present to the end, keeps its collected rewards.
        assert!((0..t_len).all(|t| dst.rewards[t * dst.b + 1] == 0.0));
    }
}
