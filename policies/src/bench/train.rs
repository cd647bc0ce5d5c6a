//! `bench-train`: end-to-end throughput of the PPO loop (rollout + update)
//! for the default ego network, with a breakdown by stage and the achieved
//! GFLOP/s against the ~100 GFLOP/s-per-core fp32 roofline of this machine,
//! and a same-run comparison of the fused and the stepwise GRU unroll on one
//! minibatch's shape, and of the update on one and on `--update-threads`
//! threads (the machine is shared, so only ratios within a run are
//! trustworthy), and the ceiling the matrix kernel sets at the loop's own
//! shapes ([`crate::bench::gemm_ceiling`]).

use super::gemm_ceiling::{self, LoopShape};
use crate::train::ego::{EgoCollector, EgoTrainer};
use crate::train::ppo::{self, PpoConfig};
use crate::train::rollout::Rollout;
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
    #[arg(long, default_value_t = crate::train::ego::args::DEFAULT_ENVS)]
    pub envs: usize,
    /// Rollout length.
    #[arg(long, default_value_t = crate::train::ego::args::DEFAULT_STEPS)]
    pub steps: usize,
    /// Hidden units.
    #[arg(long, default_value_t = crate::train::ego::args::DEFAULT_HIDDEN)]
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
    /// Repetitions of the GRU comparison (0 skips it).
    #[arg(long, default_value_t = 20)]
    pub gru_reps: usize,
    /// Threads of the PPO update in the end-to-end loop.
    #[arg(long, default_value_t = crate::threads::default_threads())]
    pub update_threads: usize,
    /// Threads of the rollout in the end-to-end loop.
    #[arg(long, default_value_t = crate::threads::default_threads())]
    pub rollout_threads: usize,
    /// Shards of the rollout's worlds (as `train-ego --rollout-shards`).
    #[arg(long, default_value_t = crate::train::shards::DEFAULT_ROLLOUT_SHARDS)]
    pub rollout_shards: usize,
    /// Repetitions of the comparison of the update on 1 and on
    /// `--update-threads` threads (at least 2; 0 skips it).
    #[arg(long, default_value_t = 5)]
    pub thread_reps: usize,
    /// Repetitions of the sgemm measurement of this machine's roofline
    /// (0 skips it).
    #[arg(long, default_value_t = 5)]
    pub sgemm_reps: usize,
    /// Benchmark the social trainers instead: `train-social-guides`,
    /// `train-social-meta` (with its KL regulariser towards the guides just
    /// trained) and `train-social-a2c` at β = 1, each for `--social-samples`
    /// agent-samples, the real trainers on random-weight networks in a
    /// temporary directory (the ego drives with the default VAE ego network).
    #[arg(long)]
    pub social: bool,
    /// Agent-samples of each social stage with `--social`.
    #[arg(long, default_value_t = 60_000)]
    pub social_samples: u64,
}

/// `n` standard normal draws from `rng`, for benchmark inputs.
fn normals(rng: &mut Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.normal() as f32).collect()
}

/// Side of the square sgemm that measures the roofline.
const SGEMM_N: usize = 1024;

/// GFLOP/s of the best of `reps` `SGEMM_N`³ f32 matrix products through
/// candle (the `gemm` crate the trainer's layers use), on candle's thread
/// count (1 with `RAYON_NUM_THREADS=1`). Machines of one kind differ from day to day;
/// this says how far this one is from the ~100 GFLOP/s-per-core reference.
fn measure_sgemm(reps: usize) -> Result<f64> {
    use candle_core::{Device, Tensor};
    let dev = Device::Cpu;
    let mut rng = Rng::new(11);
    let a = Tensor::from_vec(normals(&mut rng, SGEMM_N * SGEMM_N), (SGEMM_N, SGEMM_N), &dev)?;
    let b = Tensor::from_vec(normals(&mut rng, SGEMM_N * SGEMM_N), (SGEMM_N, SGEMM_N), &dev)?;
    a.matmul(&b)?; // warm-up
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t0 = Instant::now();
        let c = a.matmul(&b)?;
        best = best.min(t0.elapsed().as_secs_f64());
        drop(c);
    }
    Ok(2.0 * (SGEMM_N as f64).powi(3) / best / 1e9)
}

/// Seconds per forward + backward of one minibatch's GRU unroll
/// (`[steps × envs/minibatches]` rows), `(stepwise, fused)`, timed
/// alternately so that load from other jobs hits both alike.
fn time_gru(args: &BenchTrainArgs) -> Result<(f64, f64)> {
    use candle_core::{DType, Device, Tensor, Var};
    let dev = Device::Cpu;
    let (t_len, b, h) = (args.steps, (args.envs / args.minibatches.max(1)).max(1), args.hidden);
    let vm = candle_nn::VarMap::new();
    let gru = tjunction_core::nets::gru::Gru::new(h, h, candle_nn::VarBuilder::from_varmap(&vm, DType::F32, &dev))?;
    let mut rng = Rng::new(3);
    let mut randn = |n: usize| normals(&mut rng, n);
    let x = Var::from_tensor(&Tensor::from_vec(randn(t_len * b * h), (t_len * b, h), &dev)?)?;
    let h0 = Var::from_tensor(&Tensor::from_vec(randn(b * h), (b, h), &dev)?)?;
    let w = Tensor::from_vec(randn(t_len * b * h), (t_len * b, h), &dev)?;
    // About one episode start per 100 steps, as in training.
    let keep: Vec<f32> = randn(t_len * b)
        .iter()
        .map(|&v| if v > 2.33 { 0.0 } else { 1.0 })
        .collect();
    let keep = Tensor::from_vec(keep, (t_len * b, 1), &dev)?;
    let run = |fused: bool| -> Result<f64> {
        let t0 = Instant::now();
        let xi = gru.project_input(x.as_tensor())?;
        let (all, _) = if fused {
            gru.unroll(&xi, &keep, h0.as_tensor(), t_len)?
        } else {
            gru.unroll_stepwise(&xi, &keep, h0.as_tensor(), t_len)?
        };
        let _ = (all * &w)?.sum_all()?.backward()?;
        Ok(t0.elapsed().as_secs_f64())
    };
    run(false)?;
    run(true)?;
    let (mut step_s, mut fused_s) = (0.0, 0.0);
    for _ in 0..args.gru_reps {
        step_s += run(false)?;
        fused_s += run(true)?;
    }
    let n = args.gru_reps as f64;
    Ok((step_s / n, fused_s / n))
}

/// CPU time of this process, all threads, in clock ticks (`/proc/self/stat`
/// utime + stime; None where unreadable). Unlike wall time it barely depends
/// on other jobs, so the CPU time of the threaded update against the
/// single-threaded one measures the threading's extra work on a shared machine.
fn cpu_ticks() -> Option<u64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which may hold spaces), from field 3 on.
    let rest = &stat[stat.rfind(')')? + 2..];
    let mut f = rest.split_whitespace().skip(11);
    Some(f.next()?.parse::<u64>().ok()? + f.next()?.parse::<u64>().ok()?)
}

/// A random-weight ego of the default architecture (GRU-64 with the trait
/// VAE), saved as `name` in `dir`: the social trainers' driving ego.
fn save_bench_ego(dir: &std::path::Path, name: &str, hidden: usize) -> Result<()> {
    let vae = random_vae()?;
    let tr = EgoTrainer::new(hidden, Some(vae), 3e-4)?;
    let m = tjunction_core::nets::manifest::Manifest {
        name: name.into(),
        kind: "ego".into(),
        model: serde_json::to_value(&tr.cfg)?,
        command: "bench-train --social (random weights)".into(),
        git_rev: crate::checkpoint::git_rev(),
        seed: 0,
        samples: 0,
        wall_time_s: 0.0,
        evaluation: serde_json::Value::Null,
        notes: serde_json::Value::Null,
    };
    crate::checkpoint::save(dir, &tr.varmap, &m)
}

/// The default trait VAE with random weights (its cost does not depend on them).
fn random_vae() -> Result<(VaeConfig, Vec<u8>)> {
    let cfg = VaeConfig::default();
    let vm = candle_nn::VarMap::new();
    let vb = candle_nn::VarBuilder::from_varmap(&vm, candle_core::DType::F32, &candle_core::Device::Cpu);
    let _ = tjunction_core::nets::vae::Vae::new(cfg.clone(), vb)?;
    Ok((cfg, tjunction_core::nets::checkpoint::to_bytes(&vm)?))
}

/// `bench-train --social`: the three social trainers end to end; the last
/// line is `train_agent_samples_per_s: N` over all three.
fn bench_social(args: &BenchTrainArgs) -> Result<()> {
    use crate::train::social::{self as st, SocialCommon};
    let dir = std::env::temp_dir().join(format!("tjunction-bench-social-{}", std::process::id()));
    let result = (|| -> Result<Vec<st::StageSummary>> {
        let common = SocialCommon {
            checkpoints: dir.join("checkpoints"),
            reports: dir.join("reports"),
            ego: "ego_bench".into(),
            envs: 16,
            steps: args.steps,
            hidden: args.hidden,
            seed: 60,
            checkpoint_every: 25,
            update_threads: args.update_threads,
            rollout_threads: args.rollout_threads,
            rollout_shards: args.rollout_shards,
            ego_reward: crate::train::social::episodes::Credit::Present,
            shared_beta_prob: 0.0,
            anti_stall: false,
            fresh: false,
            quiet: true,
        };
        save_bench_ego(&common.checkpoints, "ego_bench", args.hidden)?;
        let ppo = crate::train::ppo_args::SocialPpoArgs::default();
        let guides = st::train_guides(&st::TrainGuidesArgs {
            common: common.clone(),
            name: "social_guides".into(),
            samples: args.social_samples,
            ppo: ppo.clone(),
        })?;
        let meta = st::train_meta(&st::TrainMetaArgs {
            common: common.clone(),
            name: "social_meta".into(),
            samples: args.social_samples,
            ppo,
            guides: "social_guides".into(),
            w_reg: crate::train::social::meta::W_REG,
            guide_distance: crate::train::social::meta::GUIDE_DISTANCE,
            beta_lo: -1.0,
            beta_hi: 3.0,
        })?;
        let mut a2c = st::train_a2c(&st::TrainA2cArgs::new(common, vec![1], args.social_samples))?;
        let mut out = vec![guides, meta];
        out.append(&mut a2c);
        Ok(out)
    })();
    // The temporary directory goes whatever happened.
    let _ = std::fs::remove_dir_all(&dir);
    let stages = result?;
    println!(
        "social trainers: 16 envs x {} steps, {} rollout shard(s) on {} thread(s), update on {} thread(s)",
        args.steps, args.rollout_shards, args.rollout_threads, args.update_threads
    );
    for s in &stages {
        println!(
            "{}: {} agent-samples in {:.2} s = {:.0} agent-samples/s (rollout {:.2} s, update {:.2} s)",
            s.name,
            s.samples,
            s.wall_time_s,
            s.samples as f64 / s.wall_time_s.max(1e-9),
            s.rollout_s,
            s.update_s
        );
    }
    let samples: u64 = stages.iter().map(|s| s.samples).sum();
    let wall: f64 = stages.iter().map(|s| s.wall_time_s).sum();
    print_threads(args);
    println!("train_agent_samples_per_s: {:.0}", samples as f64 / wall.max(1e-9));
    Ok(())
}

fn print_threads(args: &BenchTrainArgs) {
    println!(
        "threads: rollout {}, update {}, candle intra-op {} (RAYON_NUM_THREADS={})",
        args.rollout_threads,
        args.update_threads,
        crate::threads::candle_threads(),
        std::env::var(crate::threads::CANDLE_THREADS_VAR).unwrap_or_else(|_| "unset".into())
    );
}

/// The ego loop as `bench-train` runs it: its trainer, collector, last
/// rollout and sampler, and the time of its timed updates.
struct Loop {
    tr: EgoTrainer,
    rollout: Rollout,
    rng: Rng,
    ppo_cfg: PpoConfig,
    t_rollout: f64,
    t_update: f64,
    /// The collector's simulation and inference time over the timed updates.
    sim: f64,
    inf: f64,
}

/// Runs `--updates` timed iterations of the ego loop after two untimed ones.
fn run_loop(args: &BenchTrainArgs) -> Result<Loop> {
    // The VAE's cost does not depend on its weights, so random ones do.
    let vae = (!args.no_vae).then(random_vae).transpose()?;
    let mut tr = EgoTrainer::new(args.hidden, vae, 3e-4)?;
    let ppo_cfg = PpoConfig {
        epochs: args.epochs,
        minibatches: args.minibatches,
        update_threads: args.update_threads,
        ..PpoConfig::default()
    };
    let mut col = EgoCollector::sharded(
        ScenarioConfig::default(),
        args.envs,
        args.hidden,
        1,
        args.rollout_shards,
        args.rollout_threads,
        args.steps,
    )?;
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
    Ok(Loop {
        sim: col.sim_s - sim0,
        inf: col.infer_s - inf0,
        tr,
        rollout,
        rng,
        ppo_cfg,
        t_rollout,
        t_update,
    })
}

/// Runs the benchmark and prints its figures; the last line is
/// `train_samples_per_s: N` (with `--social`: `train_agent_samples_per_s: N`).
pub fn bench_train(args: &BenchTrainArgs) -> Result<()> {
    anyhow::ensure!(
        args.update_threads > 0 && args.rollout_threads > 0,
        "--update-threads and --rollout-threads must be at least 1"
    );
    if args.social {
        return bench_social(args);
    }
    let mut l = run_loop(args)?;
    let (t_rollout, t_update) = (l.t_rollout, l.t_update);
    let samples = (args.updates * args.envs * args.steps) as f64;
    let total = t_rollout + t_update;
    let sps = samples / total;
    // The fused node path skips absent neighbour slots, so the work done
    // counts the present ones (their mean over the last rollout); the
    // dense count of all 12 slots is printed beside it.
    let present = {
        let rows = l.rollout.obs.len() / EGO_OBS_DIM;
        let dev = candle_core::Device::Cpu;
        let inp = ego_inputs(
            &candle_core::Tensor::from_slice(&l.rollout.obs, (rows, EGO_OBS_DIM), &dev)?,
            &candle_core::Tensor::from_slice(&l.rollout.extra, (rows, l.rollout.extra_dim), &dev)?,
        )?;
        inp.mask.sum_all()?.to_scalar::<f32>()? as f64 / rows as f64
    };
    let f_dense = l.tr.model.policy.flops_per_row();
    let f = l.tr.model.policy.flops_per_row_with_nodes(present);
    let passes = samples * (1.0 + 3.0 * args.epochs as f64);
    let gflops = passes * f / total / 1e9;
    let gflops_dense = passes * f_dense / total / 1e9;
    let (sim, inf) = (l.sim, l.inf);
    println!(
        "network: ego graph encoder + GRU-{} + heads, {:.0} kFLOP per forward row with the {present:.1} \
         present neighbours of the last rollout ({:.0} kFLOP dense, all {MAX_SOCIAL} slots)",
        args.hidden,
        f / 1e3,
        f_dense / 1e3
    );
    println!(
        "batch: {} envs x {} steps, {} epochs x {} minibatches",
        args.envs, args.steps, args.epochs, args.minibatches
    );
    println!(
        "rollout: {:.3} s on {} thread(s), {} shard(s) ({:.3} s simulation + observations + traits, \
         {:.3} s policy inference, summed over the threads)",
        t_rollout,
        args.rollout_threads.min(args.rollout_shards),
        args.rollout_shards,
        sim,
        inf
    );
    println!("update: {t_update:.3} s");
    if args.gru_reps > 0 {
        let (step_s, fused_s) = time_gru(args)?;
        let per_update = (args.epochs * args.minibatches) as f64;
        println!(
            "gru unroll fwd+bwd per minibatch: stepwise {:.2} ms, fused {:.2} ms, speedup {:.2}x \
             (stepwise would be {:.3} s of an update, fused {:.3} s)",
            1e3 * step_s,
            1e3 * fused_s,
            step_s / fused_s,
            step_s * per_update,
            fused_s * per_update
        );
    }
    if args.thread_reps > 0 {
        compare_update_threads(args, &mut l)?;
    }
    println!("rollout_samples_per_s: {:.0}", samples / t_rollout);
    println!("update_samples_per_s: {:.0}", samples / t_update);
    println!(
        "achieved: {gflops:.2} GFLOP/s = {:.1}% of one core's {ROOFLINE_GFLOPS_PER_CORE} GFLOP/s roofline ({:.1}% of two cores); \
         counting absent slots as if computed: {gflops_dense:.2} GFLOP/s",
        100.0 * gflops / ROOFLINE_GFLOPS_PER_CORE,
        50.0 * gflops / ROOFLINE_GFLOPS_PER_CORE
    );
    if args.sgemm_reps > 0 {
        roofline(args, &l, gflops, present, total)?;
    }
    print_threads(args);
    println!("train_samples_per_s: {sps:.0}");
    Ok(())
}

/// Alternating updates on the last rollout on one thread and on
/// `--update-threads` (at least 2), so load from other jobs hits both thread
/// counts alike (the weights move, the cost does not).
fn compare_update_threads(args: &BenchTrainArgs, l: &mut Loop) -> Result<()> {
    let many = args.update_threads.max(2);
    let mut secs = [0.0; 2];
    let mut ticks = [Some(0u64); 2];
    for _ in 0..args.thread_reps {
        for (k, threads) in [1, many].into_iter().enumerate() {
            let cfg = PpoConfig {
                update_threads: threads,
                ..l.ppo_cfg.clone()
            };
            let (t0, c0) = (Instant::now(), cpu_ticks());
            ppo::update(
                &l.tr.model.policy,
                &l.tr.vars,
                &mut l.tr.opt,
                &l.rollout,
                &cfg,
                &|o, e| ego_inputs(o, e),
                None,
                &mut l.rng,
            )?;
            secs[k] += t0.elapsed().as_secs_f64();
            ticks[k] = match (ticks[k], c0, cpu_ticks()) {
                (Some(acc), Some(a), Some(b)) => Some(acc + b.saturating_sub(a)),
                _ => None,
            };
        }
    }
    let per = (args.thread_reps * args.envs * args.steps) as f64;
    println!(
        "update on 1 thread: {:.0} samples/s, on {} threads: {:.0} samples/s, speedup {:.2}x ({} alternating updates each)",
        per / secs[0],
        many,
        per / secs[1],
        secs[0] / secs[1],
        args.thread_reps
    );
    if let [Some(c1), Some(cn)] = ticks
        && c1 > 0
    {
        println!(
            "update CPU time (all threads) on {} threads / on 1 thread: {:.2} (the threading's extra work)",
            many,
            cn as f64 / c1 as f64
        );
    }
    Ok(())
}

/// The measured sgemm roofline, the loop's share of it, and how much of the
/// gap its matrix products at their own shapes set.
fn roofline(args: &BenchTrainArgs, l: &Loop, gflops: f64, present: f64, total: f64) -> Result<()> {
    let t_rollout = l.t_rollout;
    let sgemm = measure_sgemm(args.sgemm_reps)?;
    println!(
        "measured roofline: sgemm {SGEMM_N}³ {sgemm:.1} GFLOP/s on {} thread(s) (best of {}; reference {ROOFLINE_GFLOPS_PER_CORE} per core); \
         the loop's {gflops:.2} GFLOP/s are {:.1}% of it",
        candle_core::utils::get_num_threads(),
        args.sgemm_reps,
        100.0 * gflops / sgemm
    );
    // The loop runs on both cores: its share of what two cores' sgemm
    // would do (the one-thread figure twice; candle's threads are off).
    let cores = crate::threads::default_threads() as f64;
    let per_core = sgemm / candle_core::utils::get_num_threads() as f64;
    println!(
        "two-core roofline: {:.1} GFLOP/s ({cores} × the measured sgemm per thread); the loop reaches {:.1}% of it",
        cores * per_core,
        100.0 * gflops / (cores * per_core)
    );
    // How much of that gap the matrix kernel itself sets, at the loop's
    // own (small) shapes.
    let cfg = l.tr.model.policy.config();
    let shape = LoopShape {
        envs: args.envs,
        steps: args.steps,
        epochs: args.epochs,
        minibatches: args.minibatches,
        update_threads: args.update_threads,
        rollout_shards: args.rollout_shards,
        hidden: cfg.hidden,
        node_hidden: cfg.node_hidden,
        self_dim: cfg.graph.self_dim,
        node_dim: cfg.graph.node_dim,
        present,
        actions: cfg.actions,
    };
    let update = gemm_ceiling::measure(&gemm_ceiling::update_products(&shape), args.sgemm_reps)?;
    let rollout = gemm_ceiling::measure(&gemm_ceiling::rollout_products(&shape), args.sgemm_reps)?;
    let ceiling = rollout.plus(update);
    let per_iteration = total / args.updates as f64;
    println!(
        "the loop's matrix products alone, at its shapes: {:.1} GFLOP/s on one thread = {:.1}% of the sgemm \
         (the most a loop of nothing but them would reach); {:.1} ms of them per iteration on {cores} cores against \
         the loop's {:.1} ms: {:.0}% of its time",
        ceiling.gflops(),
        100.0 * ceiling.gflops() / per_core,
        1e3 * ceiling.seconds / cores,
        1e3 * per_iteration,
        100.0 * ceiling.seconds / cores / per_iteration
    );
    // The bound on what rewriting the update can give: this rollout, and
    // an update that is nothing but its products (no element-wise work,
    // loss, optimizer or autograd bookkeeping), split over the cores.
    let ideal = t_rollout / args.updates as f64 + update.seconds / cores;
    println!(
        "with an update that were its products alone ({:.1} ms) and this rollout ({:.1} ms), the loop would reach \
         {:.1}% of the two-core roofline",
        1e3 * update.seconds / cores,
        1e3 * t_rollout / args.updates as f64,
        100.0 * gflops * per_iteration / ideal / (cores * per_core)
    );
    Ok(())
}
