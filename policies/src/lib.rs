//! `tjunction-policies`: the native offline trainer and evaluator of
//! tjunction's drivers, and the library behind its binary.
//!
//! Read from the top: what every part shares ([`checkpoint`], [`drivers`],
//! [`plot`], [`progress`], [`threads`]), then the four roles, one folder
//! each. Data flows one way: `train` writes checkpoints, `eval` and `bench`
//! read them, `cli` wires the commands to both.

// Checkpoint files: safetensors weights and JSON manifests, written atomically.
pub mod checkpoint;
// The drivers a social set or an ego name stands for, loaded from checkpoints.
pub mod drivers;
// CSV logs and PNG plots.
pub mod plot;
// Progress bars that also work in log files.
pub mod progress;
// The process's thread layout and allocator.
pub mod threads;

// Training: the shared PPO loop, then the ego, the social drivers and the trait VAE.
pub mod train;

// Evaluation: episodes, the cross-evaluation, the dial, the ceilings and the reports.
pub mod eval;

// Throughput benchmarks of the trainer.
pub mod bench;

// The command line and the end-to-end pipeline.
pub mod cli;
