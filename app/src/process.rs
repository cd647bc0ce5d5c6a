//! The viewer's process setting: candle's intra-op threads off.
//!
//! The viewer runs small networks on a few cars per step, where candle's
//! own thread pool only costs: with `RAYON_NUM_THREADS` unset, candle 0.11
//! asks for its default thread count on every matrix product, and on Linux
//! that reads `/proc/cpuinfo` each time. Measured with every car learned
//! (`examples/fast_forward.rs`, compare mode, the simulation alone, idle):
//! 280–325 lockstep steps/s with the variable unset against 1,384–1,585 with
//! it set to 1. Setting a variable in a running process is `unsafe` (other threads
//! may read the environment), so [`own_the_threads`] re-executes the binary
//! once, first thing, with the variable added; a value the user set wins.

/// The variable candle's CPU backend reads its thread count from.
pub const CANDLE_THREADS_VAR: &str = "RAYON_NUM_THREADS";

/// Re-executes this binary with `RAYON_NUM_THREADS=1` unless it is set
/// (Unix; elsewhere, and if that fails, a warning says to set it). Call it
/// first in `main`, before any thread starts.
pub fn own_the_threads() {
    if std::env::var_os(CANDLE_THREADS_VAR).is_some() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        let err = match std::env::current_exe() {
            Ok(exe) => std::process::Command::new(exe)
                .args(std::env::args_os().skip(1))
                .env(CANDLE_THREADS_VAR, "1")
                .exec(),
            Err(e) => e,
        };
        eprintln!("warning: could not re-execute with {CANDLE_THREADS_VAR}=1 ({err}); set it for full speed");
    }
    #[cfg(not(unix))]
    eprintln!("warning: set {CANDLE_THREADS_VAR}=1 for full speed (candle's own threads slow the viewer's inference)");
}
