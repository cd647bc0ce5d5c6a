//! Branch-free `tanh` and the logistic sigmoid for the networks' hot loops,
//! and a candle `tanh` op built on them (with its backward).
//!
//! `f32::tanh` calls the platform's `tanhf` (glibc's goes through `expm1f`),
//! one element at a time: in a PPO update it was ~18% of the CPU time,
//! in the social trainers ~25%. The rational approximation here (the
//! minimax form Eigen uses for `float`) is a few multiplies and one divide,
//! which the compiler vectorises, and it is the same on every platform,
//! wasm included. Its error against the exact `tanh` is below
//! [`TANH_MAX_ABS_ERROR`] everywhere (tested over a dense grid).

use candle_core::{CpuStorage, CustomOp1, Layout, Result, Shape, Tensor};

/// Bound on `|tanh(x) − tanh_exact(x)|` for every finite `x` (the test
/// measures it over a dense grid).
pub const TANH_MAX_ABS_ERROR: f32 = 1e-6;

/// Beyond this `|x|`, `tanh` rounds to ±1 in f32.
const TANH_CLAMP: f32 = 7.905_311;

/// `tanh(x)` by a [13/6] rational approximation (NaN stays NaN).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let x = x.clamp(-TANH_CLAMP, TANH_CLAMP);
    let x2 = x * x;
    let mut p = -2.760_768_5e-16_f32;
    p = p * x2 + 2.000_188e-13;
    p = p * x2 + -8.604_672e-11;
    p = p * x2 + 5.122_297e-8;
    p = p * x2 + 1.485_722_4e-5;
    p = p * x2 + 6.372_619_3e-4;
    p = p * x2 + 4.893_524_6e-3;
    let mut q = 1.198_258_4e-6_f32;
    q = q * x2 + 1.185_347e-4;
    q = q * x2 + 2.268_434_6e-3;
    q = q * x2 + 4.893_525e-3;
    x * p / q
}

/// The logistic function `1 / (1 + e^−x)`, as `(1 + tanh(x / 2)) / 2`.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    0.5 + 0.5 * tanh(0.5 * x)
}

/// [`tanh`] over a slice, in place.
pub fn tanh_in_place(xs: &mut [f32]) {
    for x in xs {
        *x = tanh(*x);
    }
}

/// `tanh` as a candle op (f32, CPU), differentiable: the backward is
/// `grad · (1 − y²)` from the output `y`.
struct FastTanh;

impl CustomOp1 for FastTanh {
    fn name(&self) -> &'static str {
        "fast-tanh"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let mut out = super::fused_agg::contiguous(s, l, "tanh input")?.to_vec();
        tanh_in_place(&mut out);
        Ok((CpuStorage::F32(out), l.shape().clone()))
    }

    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let y = res.flatten_all()?.to_vec1::<f32>()?;
        let g = grad.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let d: Vec<f32> = y.iter().zip(&g).map(|(y, g)| g * (1.0 - y * y)).collect();
        Ok(Some(Tensor::from_vec(d, res.shape(), res.device())?))
    }
}

/// `tanh` of an f32 tensor through [`tanh`] (other dtypes: candle's own).
pub fn tanh_tensor(x: &Tensor) -> Result<Tensor> {
    if x.dtype() == candle_core::DType::F32 && x.device().is_cpu() {
        x.contiguous()?.apply_op1(FastTanh)
    } else {
        x.tanh()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::test_util::max_abs;
    use candle_core::{Device, Var};

    /// Every f32 in [−10, 10] on a grid of 2·10⁶ points, plus the tails.
    fn grid() -> impl Iterator<Item = f32> {
        let n = 2_000_000;
        (0..=n).map(move |i| -10.0 + 20.0 * i as f32 / n as f32).chain([
            1e-8,
            -1e-8,
            0.0,
            30.0,
            -30.0,
            1e30,
            -1e30,
            f32::MAX,
            f32::MIN,
        ])
    }

    #[test]
    fn tanh_is_within_its_bound_of_the_exact_one() {
        let mut worst = 0f64;
        for x in grid() {
            let e = (tanh(x) as f64 - (x as f64).tanh()).abs();
            worst = worst.max(e);
        }
        assert!(worst <= TANH_MAX_ABS_ERROR as f64, "max |error| {worst}");
        // Small arguments keep their relative accuracy, and the sign.
        for x in [1e-3f32, 1e-5, 1e-8, -1e-6] {
            let rel = ((tanh(x) as f64 - (x as f64).tanh()) / (x as f64).tanh()).abs();
            assert!(rel < 1e-6, "relative error {rel} at {x}");
        }
        assert!(tanh(f32::NAN).is_nan());
        assert_eq!(tanh(100.0), tanh(TANH_CLAMP));
        assert!(tanh(TANH_CLAMP) <= 1.0 && tanh(-TANH_CLAMP) >= -1.0);
    }

    #[test]
    fn sigmoid_is_within_bound_and_in_range() {
        let mut worst = 0f64;
        for x in grid() {
            let s = sigmoid(x);
            assert!((0.0..=1.0).contains(&s), "sigmoid({x}) = {s}");
            let e = (s as f64 - 1.0 / (1.0 + (-(x as f64)).exp())).abs();
            worst = worst.max(e);
        }
        assert!(worst <= TANH_MAX_ABS_ERROR as f64, "max |error| {worst}");
    }

    #[test]
    fn tensor_op_matches_candle_tanh_and_its_gradient() {
        let dev = Device::Cpu;
        let x = Var::from_tensor(&(Tensor::randn(0f32, 2.0, (7, 5), &dev).unwrap())).unwrap();
        let w = Tensor::randn(0f32, 1.0, (7, 5), &dev).unwrap();
        let y = tanh_tensor(x.as_tensor()).unwrap();
        let y_ref = x.as_tensor().tanh().unwrap();
        let d = max_abs(&(&y - &y_ref).unwrap());
        assert!(d <= TANH_MAX_ABS_ERROR, "forward {d}");
        let g = (y * &w).unwrap().sum_all().unwrap().backward().unwrap();
        let g_ref = (y_ref * &w).unwrap().sum_all().unwrap().backward().unwrap();
        let (a, b) = (g.get(x.as_tensor()).unwrap(), g_ref.get(x.as_tensor()).unwrap());
        let d = max_abs(&(a - b).unwrap());
        assert!(d <= 4.0 * TANH_MAX_ABS_ERROR, "gradient {d}");
        // A strided (transposed) input is made contiguous first.
        let t = tanh_tensor(&x.as_tensor().t().unwrap()).unwrap();
        let t_ref = x.as_tensor().t().unwrap().tanh().unwrap();
        let d = max_abs(&(t - t_ref).unwrap());
        assert!(d <= TANH_MAX_ABS_ERROR);
    }
}
