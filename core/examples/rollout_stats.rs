//! Quick sanity view of the dynamics: runs seeded episodes of the default
//! scenario ([L] defaults, con_prob 0.75, IDM social cars) with a built-in
//! ego policy and prints `key: value` statistics.
//!
//! `cargo run --release -p tjunction-core --example rollout_stats -- --ego fast --episodes 500 --seed 0`

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{MAX_SOCIAL, N_ACTIONS, Outcome, ScenarioConfig, World};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum EgoPolicy {
    /// Always desired speed 0.
    Wait,
    /// Always desired speed 3 m/s.
    Fast,
    /// A uniformly random action each step.
    Random,
}

#[derive(Parser, Debug)]
#[command(about = "Statistics of seeded episodes with a built-in ego policy")]
struct Args {
    /// The ego's policy.
    #[arg(long, value_enum, default_value = "random")]
    ego: EgoPolicy,
    /// Number of episodes.
    #[arg(long, default_value_t = 500)]
    episodes: u32,
    /// Base seed; episode k uses a seed derived from it.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// P(conservative) of spawned cars.
    #[arg(long, default_value_t = 0.75)]
    con_prob: f64,
}

fn main() -> Result<()> {
    let args = Args::parse();
    anyhow::ensure!(args.episodes > 0, "--episodes must be at least 1");
    let cfg = ScenarioConfig {
        con_prob: args.con_prob,
        ..ScenarioConfig::default()
    };
    let mut world = World::new(cfg, 0).context("building the world")?;
    let mut action_rng = Rng::new(derive_seed(args.seed, u64::MAX));
    let social = [0u8; MAX_SOCIAL];
    let (mut success, mut collision, mut timeout) = (0u32, 0u32, 0u32);
    let (mut steps, mut car_steps) = (0u64, 0u64);
    for k in 0..args.episodes {
        world.reset(derive_seed(args.seed, k as u64));
        loop {
            let a = match args.ego {
                EgoPolicy::Wait => 0,
                EgoPolicy::Fast => 2,
                EgoPolicy::Random => action_rng.below(N_ACTIONS as u64) as u8,
            };
            let out = world.step(a, &social)?;
            let outcome = out.outcome;
            steps += 1;
            car_steps += world.social_count() as u64;
            if let Some(o) = outcome {
                match o {
                    Outcome::Success => success += 1,
                    Outcome::Collision | Outcome::OffRoad | Outcome::Deadlock => collision += 1,
                    Outcome::Timeout => timeout += 1,
                }
                break;
            }
        }
    }
    let n = args.episodes as f64;
    println!("episodes: {}", args.episodes);
    println!("success: {:.4}", success as f64 / n);
    println!("collision: {:.4}", collision as f64 / n);
    println!("timeout: {:.4}", timeout as f64 / n);
    println!("mean_episode_steps: {:.2}", steps as f64 / n);
    println!("mean_social_cars: {:.3}", car_steps as f64 / steps as f64);
    Ok(())
}
