//! Simulator throughput: steps a batch of worlds with IDM social cars and
//! uniformly random ego actions on one thread, writing the ego observation
//! of every world after every step, and prints env steps per second.
//!
//! `cargo run --release -p tjunction-core --example bench_sim [-- --envs 64 --steps 20000]`

use anyhow::Result;
use clap::Parser;
use std::time::Instant;
use tjunction_core::env::BatchEnv;
use tjunction_core::obs::{EGO_OBS_DIM, HIST_OBS_DIM, SOCIAL_OBS_DIM};
use tjunction_core::rng::Rng;
use tjunction_core::sim::{MAX_SOCIAL, N_ACTIONS, ScenarioConfig};

#[derive(Parser, Debug)]
#[command(about = "Benchmark of the batched simulator (one thread)")]
struct Args {
    /// Worlds in the batch.
    #[arg(long, default_value_t = 64)]
    envs: usize,
    /// Batch steps to time (each steps every world once).
    #[arg(long, default_value_t = 20_000)]
    steps: usize,
    /// Seed of the batch and of the random actions.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn main() -> Result<()> {
    let args = Args::parse();
    anyhow::ensure!(args.envs > 0 && args.steps > 0, "--envs and --steps must be positive");
    let mut env = BatchEnv::new(ScenarioConfig::default(), args.envs, args.seed)?;
    let mut rng = Rng::new(args.seed ^ 0xA5A5);
    let mut ego_actions = vec![0u8; args.envs];
    let social_actions = vec![0u8; args.envs * MAX_SOCIAL];
    let mut ego_obs = vec![0f32; args.envs * EGO_OBS_DIM];
    let mut social_obs = vec![0f32; args.envs * MAX_SOCIAL * SOCIAL_OBS_DIM];
    let mut hist = vec![0f32; args.envs * MAX_SOCIAL * HIST_OBS_DIM];
    let mut infer = vec![0f32; args.envs * MAX_SOCIAL];

    let mut run = |steps: usize, extra: bool| -> Result<f64> {
        let t0 = Instant::now();
        for _ in 0..steps {
            for a in ego_actions.iter_mut() {
                *a = rng.below(N_ACTIONS as u64) as u8;
            }
            env.step(&ego_actions, &social_actions)?;
            env.write_ego_obs(&mut ego_obs)?;
            if extra {
                env.write_social_obs(&mut social_obs)?;
                env.write_history(&mut hist, &mut infer)?;
            }
        }
        Ok((steps * args.envs) as f64 / t0.elapsed().as_secs_f64())
    };
    run(args.steps / 10, false)?; // warm-up
    let with_all = run(args.steps / 4, true)?;
    let ego_only = run(args.steps, false)?;
    println!("envs: {}", args.envs);
    println!("with_social_obs_and_history_steps_per_s: {with_all:.0}");
    println!("us_per_env_step: {:.3}", 1e6 / ego_only);
    println!("env_steps_per_s: {ego_only:.0}");
    Ok(())
}
