//! `bench-train`: end-to-end throughput of the PPO loop (rollout + update)
//! for the default ego network, with a breakdown by stage and the achieved
//! GFLOP/s against the ~100 GFLOP/s-per-core fp32 roofline of this machine.

use crate::ppo::{self, PpoConfig};
use crate::rollout::Rollout;
use crate::train_ego::{EgoCollector, EgoTrainer};
use anyhow::Result;
use std::time::Instant;
use tjunction_core::nets::inputs::{LATENT_DIM, ego_inputs};
use tjunction_core::nets::vae::VaeConfig;
use tjunction_core::obs::EGO_OBS_DIM;
use tjunction_core::rng::Rng;
use tjunction_core::sim::{MAX_SOCIAL, ScenarioConfig};

/// Roofline of one core used for the share (GFLOP/s, sgemm).
pub const ROOFLINE_GFLOPS_PER_CORE: f64 = 100.0;

/// Options of `bench-train`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchTrainArgs {
    /// Parallel environments.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Rollout length.
    #[arg(long, default_value_t = 32)]
    pub steps: usize,
    /// Hidden units.
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// Timed updates (after 2 warm-up updates).
    #[arg(long, default_value_t = 10)]
    pub updates: usize,
    /// PPO epochs.
    #[arg(long, default_value_t = 5)]
    pub epochs: usize,
    /// PPO minibatches.
    #[arg(long, default_value_t = 2)]
    pub minibatches: usize,
    /// Benchmark without the trait VAE in the loop.
    #[arg(long)]
    pub no_vae: bool,
}

/// Runs the benchmark and prints its figures; the last line is
/// `train_samples_per_s: N`.
pub fn bench_train(args: &BenchTrainArgs) -> Result<()> {
    // The VAE's cost does not depend on its weights, so random ones do.
    let vae = (!args.no_vae).then(|| {
        let cfg = VaeConfig::default();
        let vm = candle_nn::VarMap::new();
        let vb = candle_nn::VarBuilder::from_varmap(&vm, candle_core::DType::F32, &candle_core::Device::Cpu);
        let _ = tjunction_core::nets::vae::Vae::new(cfg.clone(), vb);
        tjunction_core::nets::checkpoint::to_bytes(&vm).map(|b| (cfg, b))
    });
    let vae = vae.transpose()?;
    let mut tr = EgoTrainer::new(args.hidden, vae, 3e-4)?;
    let ppo_cfg = PpoConfig {
        epochs: args.epochs,
        minibatches: args.minibatches,
        ..PpoConfig::default()
    };
    let mut col = EgoCollector::new(ScenarioConfig::default(), args.envs, args.hidden, 1)?;
    let mut rollout = Rollout::new(args.steps, args.envs, EGO_OBS_DIM, MAX_SOCIAL * LATENT_DIM, args.hidden);
    let mut rng = Rng::new(2);
    let (mut t_rollout, mut t_update) = (0.0, 0.0);
    let (mut sim0, mut inf0) = (0.0, 0.0);
    for u in 0..args.updates + 2 {
        if u == 2 {
            (t_rollout, t_update) = (0.0, 0.0);
            (sim0, inf0) = (col.sim_s, col.infer_s);
        }
        let t0 = Instant::now();
        let net = tr.rollout_net()?;
        col.collect(&net, &tr.model, &mut rollout)?;
        rollout.compute_gae(0.99, 0.95);
        let t1 = Instant::now();
        ppo::update(
            &tr.model.policy,
            &tr.vars,
            &mut tr.opt,
            &rollout,
            &ppo_cfg,
            &|o, e| ego_inputs(o, e),
            None,
            &mut rng,
        )?;
        t_rollout += (t1 - t0).as_secs_f64();
        t_update += t1.elapsed().as_secs_f64();
    }
    let samples = (args.updates * args.envs * args.steps) as f64;
    let total = t_rollout + t_update;
    let sps = samples / total;
    let f = tr.model.policy.flops_per_row();
    let flops = samples * f * (1.0 + 3.0 * args.epochs as f64);
    let gflops = flops / total / 1e9;
    let (sim, inf) = (col.sim_s - sim0, col.infer_s - inf0);
    println!(
        "network: ego graph encoder + GRU-{} + heads, {:.0} kFLOP per forward row",
        args.hidden,
        f / 1e3
    );
    println!(
        "batch: {} envs x {} steps, {} epochs x {} minibatches",
        args.envs, args.steps, args.epochs, args.minibatches
    );
    println!(
        "rollout: {:.3} s ({:.3} s simulation + observations + traits, {:.3} s policy inference)",
        t_rollout, sim, inf
    );
    println!("update: {t_update:.3} s");
    println!("rollout_samples_per_s: {:.0}", samples / t_rollout);
    println!("update_samples_per_s: {:.0}", samples / t_update);
    println!(
        "achieved: {gflops:.2} GFLOP/s = {:.1}% of one core's {ROOFLINE_GFLOPS_PER_CORE} GFLOP/s roofline ({:.1}% of two cores)",
        100.0 * gflops / ROOFLINE_GFLOPS_PER_CORE,
        50.0 * gflops / ROOFLINE_GFLOPS_PER_CORE
    );
    println!(
        "threads: RAYON_NUM_THREADS={}",
        std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "unset".into())
    );
    println!("train_samples_per_s: {sps:.0}");
    Ok(())
}
