//! The binary sets its own process up (`threads::own_the_threads`): run
//! without any environment variable, `bench-train` reports candle's
//! intra-op threads off, and a variable the user set keeps its value. Both
//! benchmark modes end with their figure.

use std::process::Command;

fn bench(args: &[&str], env: &[(&str, &str)]) -> String {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tjunction-policies"));
    cmd.arg("bench-train")
        .args(["--envs", "4", "--steps", "4", "--updates", "1", "--hidden", "16"])
        .args(["--gru-reps", "0", "--thread-reps", "0", "--sgemm-reps", "0"])
        .args(args)
        .env_remove("RAYON_NUM_THREADS")
        .env_remove("CANDLE_NUM_THREADS")
        .env_remove("GLIBC_TUNABLES");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("running tjunction-policies: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "bench-train failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn last_line(s: &str) -> &str {
    s.lines().last().unwrap_or("")
}

#[test]
fn the_binary_turns_candles_threads_off_by_itself() {
    let out = bench(&[], &[]);
    assert!(
        out.contains("candle intra-op 1 (RAYON_NUM_THREADS=1)"),
        "threads not set up: {out}"
    );
    let last = last_line(&out);
    let n: f64 = last
        .strip_prefix("train_samples_per_s: ")
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("last line {last:?}"));
    assert!(n > 0.0);
    // The user's own setting wins.
    let out = bench(&[], &[("RAYON_NUM_THREADS", "2")]);
    assert!(out.contains("candle intra-op 2 (RAYON_NUM_THREADS=2)"), "{out}");
}

#[test]
fn the_social_benchmark_ends_with_agent_samples_per_second() {
    let out = bench(&["--social", "--social-samples", "100"], &[]);
    for stage in ["social_guides:", "social_meta:", "social_a2c_b1:"] {
        assert!(out.contains(stage), "{stage} missing: {out}");
    }
    let last = last_line(&out);
    let n: f64 = last
        .strip_prefix("train_agent_samples_per_s: ")
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("last line {last:?}"));
    assert!(n > 0.0);
}
