//! Matrix products of the fused ops' CPU kernels (the GRU's, the fused
//! linear layer's and the node path's), on raw candle storages.
//!
//! Its own module so that every fused op shares one set of helpers instead
//! of importing them from one another.

use candle_core::backend::BackendStorage;
use candle_core::{CpuStorage, Layout, Result};

/// `[m, k] × [k, n]` of contiguous row-major f32 storages through candle's
/// CPU gemm: it picks its SIMD kernels at run time, which plain loops here
/// cannot (the crate is built for baseline x86-64 and forbids unsafe); with
/// loops the GRU sequence op was only 1.15× faster than the stepwise unroll.
pub(crate) fn gemm(lhs: &CpuStorage, rhs: &CpuStorage, m: usize, k: usize, n: usize) -> Result<Vec<f32>> {
    gemm_t(lhs, false, rhs, false, m, k, n)
}

/// `[m, k] × [k, n]` where an operand flagged transposed is stored as its
/// contiguous transpose (`[k, m]`, `[n, k]`): gemm reads it through strides,
/// no copy.
pub(crate) fn gemm_t(
    lhs: &CpuStorage,
    lhs_t: bool,
    rhs: &CpuStorage,
    rhs_t: bool,
    m: usize,
    k: usize,
    n: usize,
) -> Result<Vec<f32>> {
    let layout = |rows: usize, cols: usize, t: bool| -> Result<Layout> {
        if t {
            Layout::contiguous((cols, rows)).transpose(0, 1)
        } else {
            Ok(Layout::contiguous((rows, cols)))
        }
    };
    gemm_layouts(lhs, &layout(m, k, lhs_t)?, rhs, &layout(k, n, rhs_t)?, m, k, n)
}

/// `[m, k] × [k, n]` with each operand read through its own layout (offsets
/// and strides, a transposed view included): storages borrowed from
/// tensors, no copy.
pub(crate) fn gemm_layouts(
    lhs: &CpuStorage,
    lhs_layout: &Layout,
    rhs: &CpuStorage,
    rhs_layout: &Layout,
    m: usize,
    k: usize,
    n: usize,
) -> Result<Vec<f32>> {
    match lhs.matmul(rhs, (1, m, n, k), lhs_layout, rhs_layout)? {
        CpuStorage::F32(v) => Ok(v),
        other => candle_core::bail!("fused op: gemm returned {:?}", other.dtype()),
    }
}
