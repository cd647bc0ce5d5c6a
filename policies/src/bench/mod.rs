//! Throughput benchmarks of the trainer: `bench-train` ([`train`]), the
//! PPO loop end to end with its breakdown and roofline share, and the
//! ceiling its matrix products set at their own shapes ([`gemm_ceiling`]).

pub mod gemm_ceiling;
pub mod train;

pub use train::{BenchTrainArgs, bench_train};
