//! Rollout storage for recurrent PPO/A2C: time-major `[T, B]` buffers of
//! observation rows, extra inputs (latents or β), actions, log-probs,
//! values, rewards, done flags, episode-start flags and validity, plus the
//! recurrent state at the start of the rollout, and GAE.

/// One rollout of `T` steps of `B` agents (the default: an empty one).
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, Default)]
pub struct Rollout {
    /// Steps.
    pub t_len: usize,
    /// Agents (columns).
    pub b: usize,
    /// Observation row width.
    pub obs_dim: usize,
    /// Extra input width.
    pub extra_dim: usize,
    /// `[T·B·obs_dim]`.
    pub obs: Vec<f32>,
    /// `[T·B·extra_dim]`.
    pub extra: Vec<f32>,
    /// `[T·B]`.
    pub actions: Vec<u32>,
    /// Log-probability of the action under the behaviour policy.
    pub logp: Vec<f32>,
    /// Value estimates.
    pub values: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// 1 where the agent's episode ended at this step.
    pub dones: Vec<f32>,
    /// 0 where the agent's episode started at this step (its recurrent state is zeroed first).
    pub keep: Vec<f32>,
    /// 1 where the sample belongs to a live agent (always 1 for the ego).
    pub valid: Vec<f32>,
    /// Recurrent state at the start of the rollout `[B·H]`.
    pub h0: Vec<f32>,
    /// Values of the states after the last step `[B]` (0 where done).
    pub last_values: Vec<f32>,
    /// Advantages (after [`Rollout::compute_gae`]).
    pub adv: Vec<f32>,
    /// Returns (after [`Rollout::compute_gae`]).
    pub ret: Vec<f32>,
}

impl Rollout {
    /// Zeroed storage.
    pub fn new(t_len: usize, b: usize, obs_dim: usize, extra_dim: usize, hidden: usize) -> Self {
        let n = t_len * b;
        Self {
            t_len,
            b,
            obs_dim,
            extra_dim,
            obs: vec![0.0; n * obs_dim],
            extra: vec![0.0; n * extra_dim],
            actions: vec![0; n],
            logp: vec![0.0; n],
            values: vec![0.0; n],
            rewards: vec![0.0; n],
            dones: vec![0.0; n],
            keep: vec![1.0; n],
            valid: vec![1.0; n],
            h0: vec![0.0; b * hidden],
            last_values: vec![0.0; b],
            adv: vec![0.0; n],
            ret: vec![0.0; n],
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_len * self.b
    }

    /// Whether the rollout holds no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Observation rows of step `t`.
    pub fn obs_at(&mut self, t: usize) -> &mut [f32] {
        let w = self.b * self.obs_dim;
        &mut self.obs[t * w..(t + 1) * w]
    }

    /// Extra inputs of step `t`.
    pub fn extra_at(&mut self, t: usize) -> &mut [f32] {
        let w = self.b * self.extra_dim;
        &mut self.extra[t * w..(t + 1) * w]
    }

    /// Copies the rollout of a shard of the columns into columns
    /// `col0..col0 + shard.b` of this one (same `T` and widths): every
    /// per-sample buffer, the start state and the bootstrap values.
    pub fn scatter_shard(&mut self, shard: &Rollout, col0: usize) {
        let (t_len, b, sb) = (self.t_len, self.b, shard.b);
        debug_assert!(shard.t_len == t_len && col0 + sb <= b);
        debug_assert!(shard.obs_dim == self.obs_dim && shard.extra_dim == self.extra_dim);
        scatter_columns(&mut self.obs, &shard.obs, t_len, b, col0, sb, self.obs_dim);
        scatter_columns(&mut self.extra, &shard.extra, t_len, b, col0, sb, self.extra_dim);
        scatter_columns(&mut self.actions, &shard.actions, t_len, b, col0, sb, 1);
        for (d, s) in [
            (&mut self.logp, &shard.logp),
            (&mut self.values, &shard.values),
            (&mut self.rewards, &shard.rewards),
            (&mut self.dones, &shard.dones),
            (&mut self.keep, &shard.keep),
            (&mut self.valid, &shard.valid),
        ] {
            scatter_columns(d, s, t_len, b, col0, sb, 1);
        }
        let h = shard.h0.len() / sb.max(1);
        self.h0[col0 * h..(col0 + sb) * h].copy_from_slice(&shard.h0);
        self.last_values[col0..col0 + sb].copy_from_slice(&shard.last_values);
    }

    /// Generalised advantage estimation. An agent that is done at `t` does
    /// not bootstrap from `t + 1`; invalid samples get zero advantage.
    pub fn compute_gae(&mut self, gamma: f32, lambda: f32) {
        let b = self.b;
        for j in 0..b {
            let mut next_value = self.last_values[j];
            let mut next_adv = 0.0;
            for t in (0..self.t_len).rev() {
                let i = t * b + j;
                let nonterminal = 1.0 - self.dones[i];
                let delta = self.rewards[i] + gamma * next_value * nonterminal - self.values[i];
                let a = delta + gamma * lambda * nonterminal * next_adv;
                self.adv[i] = a * self.valid[i];
                self.ret[i] = a + self.values[i];
                next_value = self.values[i];
                next_adv = a;
            }
        }
    }
}

/// Copies the `[T, sb]` time-major buffer `src` (`w` values per sample)
/// into columns `col0..col0 + sb` of the `[T, b]` buffer `dst`.
pub fn scatter_columns<T: Copy>(dst: &mut [T], src: &[T], t_len: usize, b: usize, col0: usize, sb: usize, w: usize) {
    for t in 0..t_len {
        let d = (t * b + col0) * w;
        dst[d..d + sb * w].copy_from_slice(&src[t * sb * w..(t + 1) * sb * w]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_scatter_into_their_columns() {
        // Two shards of 2 and 1 columns, 3 steps, 2 observation values each.
        let mut whole = Rollout::new(3, 3, 2, 1, 2);
        let mut shards = [Rollout::new(3, 2, 2, 1, 2), Rollout::new(3, 1, 2, 1, 2)];
        for (s, r) in shards.iter_mut().enumerate() {
            for (i, v) in r.obs.iter_mut().enumerate() {
                *v = (100 * s + i) as f32;
            }
            for (i, a) in r.actions.iter_mut().enumerate() {
                *a = (10 * s + i) as u32;
            }
            r.h0.fill(s as f32 + 1.0);
            r.last_values.fill(-(s as f32));
        }
        whole.scatter_shard(&shards[0], 0);
        whole.scatter_shard(&shards[1], 2);
        for t in 0..3 {
            for (c, (s, sc)) in [(0, 0), (0, 1), (1, 0)].into_iter().enumerate() {
                let sb = shards[s].b;
                assert_eq!(whole.actions[t * 3 + c], shards[s].actions[t * sb + sc]);
                for k in 0..2 {
                    assert_eq!(whole.obs[(t * 3 + c) * 2 + k], shards[s].obs[(t * sb + sc) * 2 + k]);
                }
            }
        }
        assert_eq!(whole.h0, vec![1.0, 1.0, 1.0, 1.0, 2.0, 2.0]);
        assert_eq!(whole.last_values, vec![0.0, 0.0, -1.0]);
    }

    #[test]
    fn gae_matches_hand_computation() {
        // One agent, three steps, done at t = 1.
        let mut r = Rollout::new(3, 1, 1, 0, 1);
        r.rewards = vec![1.0, 2.0, 3.0];
        r.values = vec![0.5, 0.25, 1.0];
        r.dones = vec![0.0, 1.0, 0.0];
        r.last_values = vec![2.0];
        let (g, l) = (0.9f32, 0.8f32);
        r.compute_gae(g, l);
        let d2 = 3.0 + g * 2.0 - 1.0;
        let d1 = 2.0 - 0.25; // terminal: no bootstrap
        let d0 = 1.0 + g * 0.25 - 0.5;
        let a1 = d1;
        let a0 = d0 + g * l * a1;
        for (got, want) in r.adv.iter().zip([a0, a1, d2]) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
        assert!((r.ret[0] - (a0 + 0.5)).abs() < 1e-6);
    }
}
