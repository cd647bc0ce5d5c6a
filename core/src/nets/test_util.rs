//! Helpers of the networks' tests: seeded inputs (candle's `randn` is not
//! seeded, and a finite difference across a relu kink fails at random) and
//! the largest absolute entry, the measure the comparisons assert on.

#![allow(clippy::unwrap_used)] // tests fail loudly by design

use crate::rng::Rng;
use candle_core::{Device, Tensor};

/// A CPU tensor of `shape` with entries `scale · N(0, 1)` drawn from `rng`.
pub fn seeded_normal(rng: &mut Rng, shape: &[usize], scale: f64) -> Tensor {
    let n: usize = shape.iter().product();
    let v: Vec<f32> = (0..n).map(|_| (scale * rng.normal()) as f32).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

/// The largest absolute entry of `t`.
pub fn max_abs(t: &Tensor) -> f32 {
    t.abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap()
}
