//! The ceiling that the matrix kernel itself puts on `bench-train`'s
//! roofline share: every matrix product of one PPO iteration of the ego
//! loop (rollout inference, and the update's forward and backward passes),
//! at the shapes the loop runs them, timed alone on one thread. A loop that
//! did nothing but these products would reach this share of the roofline;
//! the real loop adds the simulation, the observations, the trait tracker,
//! the element-wise work and the autograd's bookkeeping on top.

use anyhow::Result;
use candle_core::{Device, Tensor};
use std::time::Instant;
use tjunction_core::rng::Rng;

/// One matrix product `[m, k] × [k, n]`, run `count` times per iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Product {
    /// Rows of the left operand and of the result.
    pub m: usize,
    /// The summed dimension.
    pub k: usize,
    /// Columns of the right operand and of the result.
    pub n: usize,
    /// How often one iteration runs it.
    pub count: usize,
}

impl Product {
    /// `[m, k] × [k, n]`, `count` times.
    pub const fn new(m: usize, k: usize, n: usize, count: usize) -> Self {
        Self { m, k, n, count }
    }

    /// FLOPs of all `count` products.
    pub fn flops(&self) -> f64 {
        2.0 * (self.m * self.k * self.n * self.count) as f64
    }
}

/// The shape of one iteration of the ego loop (as `bench-train` runs it).
#[derive(Clone, Copy, Debug)]
pub struct LoopShape {
    /// Parallel environments.
    pub envs: usize,
    /// Rollout length.
    pub steps: usize,
    /// PPO epochs.
    pub epochs: usize,
    /// PPO minibatches.
    pub minibatches: usize,
    /// Threads each minibatch is split between.
    pub update_threads: usize,
    /// Shards of the rollout's worlds (each steps its own batch).
    pub rollout_shards: usize,
    /// GRU and head width.
    pub hidden: usize,
    /// Per-node MLP width.
    pub node_hidden: usize,
    /// The agent's own features.
    pub self_dim: usize,
    /// Features per neighbour node.
    pub node_dim: usize,
    /// Mean present neighbours per row (the node path computes those only).
    pub present: f64,
    /// Discrete actions.
    pub actions: usize,
}

/// The products of one forward pass over `rows` rows whose recurrence runs
/// `steps` steps of `rows / steps` rows, each `count` times, with (when
/// `backward`) those of its backward pass: `dX = dY Wᵀ` and `dW = Xᵀ dY` for
/// every layer, except the input gradients of the layers that read the
/// observations. Products with an empty dimension are left out.
fn pass(s: &LoopShape, rows: usize, steps: usize, count: usize, backward: bool) -> Vec<Product> {
    let mut out = Vec::new();
    let (h, nh) = (s.hidden, s.node_hidden);
    let node_rows = (rows as f64 * s.present).round() as usize;
    // (m, k, n, whether its input gradient is needed). The node path's
    // biases ride in its gemms as one more input column.
    let layers = [
        (rows, s.self_dim, h, false),
        (node_rows, s.node_dim + 1, nh, false),
        (node_rows, nh + 1, h, true),
        (rows, h, h, true),
        (rows, 3 * h, 3 * h, true),
        (rows, h, h, true),
        (rows, h, s.actions, true),
        (rows, h, h, true),
        (rows, h, 1, true),
    ];
    for (m, k, n, dx) in layers {
        out.push(Product::new(m, k, n, count));
        if backward {
            out.push(Product::new(k, m, n, count));
            if dx {
                out.push(Product::new(m, n, k, count));
            }
        }
    }
    // The recurrence: one product per step, and in the backward one per step
    // for the state's gradient and one over all steps for the weights'.
    let b = rows / steps;
    out.push(Product::new(b, h, 3 * h, count * steps));
    if backward {
        out.push(Product::new(b, 3 * h, h, count * steps));
        out.push(Product::new(h, rows, 3 * h, count));
    }
    out.retain(|p| p.m > 0 && p.k > 0 && p.n > 0 && p.count > 0);
    out
}

/// The products of one rollout: the per-step inference on each shard.
pub fn rollout_products(s: &LoopShape) -> Vec<Product> {
    let shards = s.rollout_shards.max(1);
    pass(s, s.envs / shards, 1, s.steps * shards, false)
}

/// The products of one update: per epoch, minibatch and update thread, the
/// forward and backward pass over that thread's part.
pub fn update_products(s: &LoopShape) -> Vec<Product> {
    let part_envs = s.envs / (s.minibatches * s.update_threads).max(1);
    let parts = s.epochs * s.minibatches * s.update_threads;
    pass(s, part_envs * s.steps, s.steps, parts, true)
}

/// What [`measure`] found.
#[derive(Clone, Copy, Debug)]
pub struct Ceiling {
    /// FLOPs of one iteration's products.
    pub flops: f64,
    /// Best seconds of one iteration's products on one thread.
    pub seconds: f64,
}

impl Ceiling {
    /// Both sets of products, one after the other.
    pub fn plus(self, other: Ceiling) -> Ceiling {
        Ceiling {
            flops: self.flops + other.flops,
            seconds: self.seconds + other.seconds,
        }
    }

    /// The products' rate.
    pub fn gflops(&self) -> f64 {
        self.flops / self.seconds / 1e9
    }
}

/// Times every product of `products` (all `count` repetitions) on the
/// calling thread through candle's CPU matmul, the kernel the trainer's
/// layers and fused ops use; best of `reps` iterations.
pub fn measure(products: &[Product], reps: usize) -> Result<Ceiling> {
    let dev = Device::Cpu;
    let mut rng = Rng::new(13);
    let mut normals = |n: usize| (0..n).map(|_| rng.normal() as f32).collect::<Vec<f32>>();
    let operands = products
        .iter()
        .map(|p| {
            Ok((
                Tensor::from_vec(normals(p.m * p.k), (p.m, p.k), &dev)?,
                Tensor::from_vec(normals(p.k * p.n), (p.k, p.n), &dev)?,
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    let run = || -> Result<()> {
        for (p, (a, b)) in products.iter().zip(&operands) {
            for _ in 0..p.count {
                drop(a.matmul(b)?);
            }
        }
        Ok(())
    };
    run()?; // warm-up
    let mut best = f64::INFINITY;
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        run()?;
        best = best.min(t0.elapsed().as_secs_f64());
    }
    Ok(Ceiling {
        flops: products.iter().map(Product::flops).sum(),
        seconds: best,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape() -> LoopShape {
        LoopShape {
            envs: 64,
            steps: 32,
            epochs: 5,
            minibatches: 2,
            update_threads: 2,
            rollout_shards: 2,
            hidden: 64,
            node_hidden: 32,
            self_dim: 4,
            node_dim: 6,
            present: 5.0,
            actions: 3,
        }
    }

    #[test]
    fn the_products_add_up_to_the_networks_flop_count() {
        // Forward passes over every row once in the rollout and once per
        // epoch, the backward twice the forward: (1 + 3 epochs) forward
        // passes' worth, as bench-train counts them (up to the bias columns
        // of the node path and the gradients of the inputs, left out here).
        let s = shape();
        let total: f64 = rollout_products(&s)
            .iter()
            .chain(&update_products(&s))
            .map(Product::flops)
            .sum();
        let (h, nh, n) = (64.0, 32.0, 5.0);
        let per_row =
            2.0 * (4.0 * h + n * 6.0 * nh + n * nh * h + h * h + 9.0 * h * h + 3.0 * h * h + 2.0 * h * h + h * 3.0 + h);
        let counted = per_row * (64 * 32) as f64 * (1.0 + 3.0 * 5.0);
        let ratio = total / counted;
        assert!(
            (0.95..1.05).contains(&ratio),
            "products {total:.3e} vs counted {counted:.3e}"
        );
    }

    #[test]
    fn the_update_splits_its_rows_between_threads_and_the_recurrence_by_step() {
        let s = shape();
        let (rollout, v) = (rollout_products(&s), update_products(&s));
        // Each update part: 64 envs / (2 minibatches × 2 threads) = 16 rows a step.
        assert!(v.contains(&Product::new(16, 64, 192, 32 * 20)));
        assert!(v.contains(&Product::new(512, 192, 192, 20)));
        // The rollout: 32 rows a shard, every step of both shards.
        assert!(rollout.contains(&Product::new(32, 192, 192, 64)));
    }

    #[test]
    fn measuring_times_every_product() {
        let p = [Product::new(8, 4, 2, 3)];
        let c = measure(&p, 2).unwrap();
        assert_eq!(c.flops, 2.0 * 8.0 * 4.0 * 2.0 * 3.0);
        assert!(c.seconds > 0.0 && c.gflops().is_finite());
    }
}
