//! Training of the learned social drivers: `train-social-guides` (PPO, one
//! head per β̄ ∈ B̄ on a shared GNN+GRU trunk), `train-social-meta` (PPO for
//! π(a | o, β), β ~ U[−1, 3], with the KL regulariser towards the frozen
//! guides; `--w-reg 0` is the ablation), `train-social-a2c` (synchronous
//! advantage actor-critic, one network per integer β) and `train-social`,
//! which runs every stage and the reports end to end.
//!
//! Samples are counted in agent-samples: one valid (car, step) pair. Each
//! stage writes its checkpoint atomically every few updates and at the end,
//! with a manifest recording the command, seed, samples, wall time and an
//! evaluation over the last training window, a CSV log and a PNG curve.
//!
//! Every stage trains on finished episodes ([`super::episodes`]): returns
//! and GAE run over the whole episode (no bootstrap where a rollout cuts
//! it), and with `--ego-reward shared` the ego's reward reaches every car
//! that shared it.
//!
//! A2C here is the one-update-per-batch special case of the PPO code: one
//! epoch over one minibatch makes the probability ratio exactly 1 for
//! samples of the current policy, so the clipped surrogate is the plain
//! policy gradient −A·∇log π and the clipped value loss the plain squared
//! error; its batches are `--n-steps`-step pieces of finished episodes, and
//! its advantages GAE(`--lambda`) over the whole episode, normalised per
//! batch.

pub mod collect;
pub mod episodes;
pub mod meta;
pub mod seeds;

use crate::checkpoint;
use crate::drivers::{A2C_BETAS, GUIDE_BETAS, a2c_name, load_ego, load_guides};
use crate::plot::{self, CsvLog, Series};
use crate::progress;
use crate::train::adam::Adam;
use crate::train::ego::{detached_net, trainable};
use crate::train::ppo::{self, PpoConfig};
use crate::train::ppo_args::SocialPpoArgs;
use crate::train::rollout::Rollout;
use anyhow::{Context, Result};
use candle_core::{D, DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use collect::{GuideMatch, SocialCollector, Teacher, cond_width};
use episodes::Credit;
use indicatif::ProgressStyle;
use meta::{GUIDE_DISTANCE, W_REG};
use plotters::style::full_palette::{BLUE, RED};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tjunction_core::agents::learned_social::SocialModelConfig;
use tjunction_core::nets::inputs::{social_config, social_inputs};
use tjunction_core::nets::manifest::Manifest;
use tjunction_core::nets::policy_net::{HeadKind, PolicyNet};
use tjunction_core::obs::SOCIAL_OBS_DIM;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{BetaDist, Outcome, RewardConfig, ScenarioConfig, SocialMix};

/// Options shared by every social training stage.
#[derive(clap::Args, Debug, Clone)]
pub struct SocialCommon {
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory (training curves and evaluations).
    #[arg(long, default_value = "policies/reports")]
    pub reports: PathBuf,
    /// The ego checkpoint driving during training (greedy).
    #[arg(long, default_value = "ego_liu2022")]
    pub ego: String,
    /// Parallel environments (each gives up to 12 agent-samples per step).
    #[arg(long, default_value_t = 16)]
    pub envs: usize,
    /// Rollout length of the PPO stages (steps per environment per update;
    /// the A2C drivers take `--n-steps`).
    #[arg(long, default_value_t = 32)]
    pub steps: usize,
    /// Hidden units.
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// Training seed.
    #[arg(long, default_value_t = 60)]
    pub seed: u64,
    /// Updates between checkpoints.
    #[arg(long, default_value_t = 25)]
    pub checkpoint_every: usize,
    /// Threads of the PPO update (each minibatch's sequences are split
    /// between them and their gradients summed; 1: single-threaded).
    /// candle's own intra-op threads are off (the binary sets
    /// `RAYON_NUM_THREADS=1` unless it is set).
    #[arg(long, default_value_t = crate::threads::default_threads())]
    pub update_threads: usize,
    /// Threads of the rollout (each collects its shards of the worlds).
    /// Results do not depend on it, only on `--rollout-shards`.
    #[arg(long, default_value_t = crate::threads::default_threads())]
    pub rollout_threads: usize,
    /// Shards the worlds are split into for the rollout, each with its own
    /// seeds, samplers and ego (1: the single-shard collector of earlier
    /// revisions; at most one per world).
    #[arg(long, default_value_t = crate::train::ego::DEFAULT_ROLLOUT_SHARDS)]
    pub rollout_shards: usize,
    /// Which cars the ego's reward reaches: `present`, the cars present at
    /// each step (`method.md` §2 read per step); `shared`, every car that
    /// shared the episode, until its end (a car that left first gets the
    /// rest of the episode's β·r⁰, discounted, on its last step). `shared`
    /// removes a cooperative car's reason to drive away from an ego about
    /// to fail, but every car then carries the noise of an outcome it
    /// rarely decides: guides trained with it for 5 M agent-samples let
    /// the baseline ego succeed at most 0.19 at any β, against 0.67 with
    /// `present` (the book, *Drivers → Learned social drivers*).
    /// `expected`: present, and a car that left first gets β·γ times the
    /// driving ego's own value of the next step (its critic's estimate of
    /// the rest), sharing's incentive without the noise of the outcome.
    #[arg(long, value_enum, default_value_t = Credit::Present)]
    pub ego_reward: Credit,
    /// Share of training episodes whose learned cars all get one β (drawn
    /// from the stage's β distribution, so each car's β keeps that
    /// distribution); in the others every car draws its own. The dial check
    /// drives every car at one β; among cars of mixed β an aggressive one
    /// usually decides the ego's outcome, whatever a cooperative one does.
    #[arg(long, default_value_t = 0.0)]
    pub shared_beta_prob: f64,
    /// `[K]`'s anti-stall term in the cars' own reward: −0.1 on every step a
    /// car is slower than 1 m/s with a gap of at least 18 m ahead (also
    /// when it waits for the ego, which is not its front car). `[K]`'s code
    /// has it; `method.md` keeps it off by default.
    #[arg(long)]
    pub anti_stall: bool,
    /// Start every stage from scratch even if a resume state exists (by
    /// default a stage goes on from its last checkpoint: a killed one where
    /// it stopped, a finished one to a larger `--samples`).
    #[arg(long)]
    pub fresh: bool,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// How far a stage has come: the run's counters and training window, kept
/// as they go and written as its resume state (`NAME.resume.json`, beside
/// the variables and Adam's moments in `NAME.resume.safetensors`).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Default)]
struct SocialResume {
    updates: u64,
    samples: u64,
    wall_time_s: f64,
    rollout_s: f64,
    update_s: f64,
    adam_t: u64,
    /// Every invocation that trained this stage: (update it started at, command line).
    history: Vec<(u64, String)>,
    /// The training window so far (β, return) per car life, for the final evaluation.
    lives: Vec<(f64, f64)>,
    /// The ego's outcomes in the window (as [`outcome_code`]s).
    #[serde(with = "outcome_codes")]
    outcomes: Vec<Outcome>,
    /// The budget (`--samples`) of the run that wrote this state: what tells
    /// a run cut off from a finished run of another budget
    /// ([`discard_unless_cut_off`]). States written before it was kept lack it.
    #[serde(default)]
    target_samples: Option<u64>,
}

/// Removes the resume state of stage `name` in `dir` unless it is that of a
/// run of `target` agent-samples cut off before it finished; returns whether
/// it removed one. `pipeline` calls it before a stage it trains, so that a
/// killed run resumes but a finished run of another budget is retrained from
/// the start rather than continued (its checkpoint stays until the new run
/// writes its first).
pub fn discard_unless_cut_off(dir: &Path, name: &str, target: u64) -> Result<bool> {
    let (w, m) = crate::train::resume::paths(dir, name);
    if !m.is_file() {
        return Ok(false);
    }
    let cut_off = crate::train::resume::read_meta::<SocialResume>(dir, name)
        .is_some_and(|r| r.target_samples == Some(target) && r.samples < target);
    if cut_off {
        return Ok(false);
    }
    for f in [&m, &w] {
        if f.is_file() {
            std::fs::remove_file(f).with_context(|| format!("removing {}", f.display()))?;
        }
    }
    Ok(true)
}

/// An outcome as a small integer (resume state).
fn outcome_code(o: Outcome) -> u8 {
    match o {
        Outcome::Success => 0,
        Outcome::Collision => 1,
        Outcome::OffRoad => 2,
        Outcome::Timeout => 3,
        Outcome::Deadlock => 4,
    }
}

/// The outcomes of the resume state as their [`outcome_code`]s.
mod outcome_codes {
    use super::{Outcome, outcome_code};
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[Outcome], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|&o| outcome_code(o)))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Outcome>, D::Error> {
        const ALL: [Outcome; 5] = [
            Outcome::Success,
            Outcome::Collision,
            Outcome::OffRoad,
            Outcome::Timeout,
            Outcome::Deadlock,
        ];
        Vec::<u8>::deserialize(d)?
            .into_iter()
            .map(|code| {
                ALL.into_iter()
                    .find(|&o| outcome_code(o) == code)
                    .ok_or_else(|| serde::de::Error::custom(format!("unknown outcome code {code}")))
            })
            .collect()
    }
}

/// Options of `train-social-guides`.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainGuidesArgs {
    /// Shared options.
    #[command(flatten)]
    pub common: SocialCommon,
    /// Checkpoint name to write.
    #[arg(long, default_value = "social_guides")]
    pub name: String,
    /// Agent-samples to train for.
    #[arg(long, default_value_t = 3_000_000)]
    pub samples: u64,
    /// Learning rate and PPO update options.
    #[command(flatten)]
    pub ppo: SocialPpoArgs,
}

/// Options of `train-social-meta`.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainMetaArgs {
    /// Shared options.
    #[command(flatten)]
    pub common: SocialCommon,
    /// Checkpoint name to write (`social_meta`; the ablation: `social_meta_wo_guides`).
    #[arg(long, default_value = "social_meta")]
    pub name: String,
    /// Agent-samples to train for.
    #[arg(long, default_value_t = 3_000_000)]
    pub samples: u64,
    /// Learning rate and PPO update options.
    #[command(flatten)]
    pub ppo: SocialPpoArgs,
    /// The guide checkpoint (needed when --w-reg > 0).
    #[arg(long, default_value = "social_guides")]
    pub guides: String,
    /// Weight of the KL regulariser (0: the ablation without guides).
    #[arg(long, default_value_t = W_REG)]
    pub w_reg: f64,
    /// Guide distance d.
    #[arg(long, default_value_t = GUIDE_DISTANCE)]
    pub guide_distance: f64,
    /// Lower end of the training β range.
    #[arg(long, default_value_t = -1.0, allow_hyphen_values = true)]
    pub beta_lo: f64,
    /// Upper end of the training β range.
    #[arg(long, default_value_t = 3.0)]
    pub beta_hi: f64,
}

/// Options of `train-social-a2c`.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainA2cArgs {
    /// Shared options.
    #[command(flatten)]
    pub common: SocialCommon,
    /// The integer preferences to train (one checkpoint `social_a2c_b{β}` each).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_values_t = A2C_BETAS.to_vec())]
    pub betas: Vec<i32>,
    /// Agent-samples per driver.
    #[arg(long, default_value_t = 2_000_000)]
    pub samples: u64,
    /// Learning rate (decays linearly to 0).
    #[arg(long, default_value_t = A2C_LR)]
    pub lr: f64,
    /// Entropy bonus.
    #[arg(long, default_value_t = A2C_ENTROPY)]
    pub entropy: f32,
    /// Steps per piece of the A2C batches (A2C's n), one gradient step per
    /// batch of `--envs`·12 pieces. A2C's usual 5 gives the driver a
    /// gradient step per ~1000 agent-samples; at PPO's 32 steps A2C took
    /// one per ~3600 and its drivers of 300 k agent-samples stayed the
    /// uniform policy they started as (entropy 1.089 of ln 3 = 1.099).
    #[arg(long, default_value_t = A2C_N_STEPS)]
    pub n_steps: usize,
    /// GAE λ of the advantages (over whole episodes; 1: Monte-Carlo returns
    /// minus the value, whose variance kept a 2 M-sample driver uniform).
    #[arg(long, default_value_t = A2C_LAMBDA)]
    pub lambda: f32,
}

impl TrainA2cArgs {
    /// The drivers of `betas`, `samples` agent-samples each, with the
    /// command-line defaults for the rest.
    pub fn new(common: SocialCommon, betas: Vec<i32>, samples: u64) -> Self {
        Self {
            common,
            betas,
            samples,
            lr: A2C_LR,
            entropy: A2C_ENTROPY,
            n_steps: A2C_N_STEPS,
            lambda: A2C_LAMBDA,
        }
    }
}

/// Default learning rate of the A2C drivers. At 7e-4 the drivers of β = 2
/// and 3 stayed near the uniform policy after 2 M agent-samples (entropy
/// 0.92, 0.99); at 3e-3 they reached 0.33 and 0.58, with the ego's
/// training success 0.24 and 0.33 instead of 0.20 and 0.23.
pub const A2C_LR: f64 = 3e-3;

/// Default steps per piece of the A2C batches.
pub const A2C_N_STEPS: usize = 5;
/// Default entropy bonus of the A2C drivers.
pub const A2C_ENTROPY: f32 = 0.01;
/// Default GAE λ of the A2C drivers.
pub const A2C_LAMBDA: f32 = 0.95;

/// Options of `train-social`: every stage, then the reports.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainSocialArgs {
    /// Shared options.
    #[command(flatten)]
    pub common: SocialCommon,
    /// Agent-samples of the guides.
    #[arg(long, default_value_t = 3_000_000)]
    pub guide_samples: u64,
    /// Agent-samples of the meta-policy and of its ablation (each).
    #[arg(long, default_value_t = 3_000_000)]
    pub meta_samples: u64,
    /// Agent-samples of each A2C driver.
    #[arg(long, default_value_t = 2_000_000)]
    pub a2c_samples: u64,
    /// Agent-samples per β of the KL and reward evaluations.
    #[arg(long, default_value_t = 100_000)]
    pub eval_samples: u64,
    /// Seeds of the meta-policy and of its ablation (each). With more than
    /// one, seed index i trains with `--seed` + 100·i into
    /// `CHECKPOINTS/social-seeds/s{i}` and the seed a validation dial
    /// prefers ships (see the `social::seeds` module).
    #[arg(long, default_value_t = 1)]
    pub meta_seeds: usize,
    /// Episodes per β of that validation dial.
    #[arg(long, default_value_t = 300)]
    pub select_episodes: usize,
    /// Skip stages whose checkpoint exists.
    #[arg(long)]
    pub skip_existing: bool,
}

/// One training stage.
struct Job {
    name: String,
    kind: &'static str,
    heads: HeadKind,
    beta: BetaDist,
    a2c_beta: Option<f64>,
    samples: u64,
    /// Rollout length.
    steps: usize,
    lr: f64,
    ppo: PpoConfig,
    /// The entropy bonus at the end of the run (the bonus moves linearly
    /// from `ppo.entropy_coef` to it).
    entropy_final: f32,
    teacher: Option<(PolicyNet, f64, f64)>,
    seed: u64,
    notes: serde_json::Value,
}

/// What a finished stage reports.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StageSummary {
    /// Checkpoint name.
    pub name: String,
    /// Agent-samples trained.
    pub samples: u64,
    /// Wall time (s).
    pub wall_time_s: f64,
    /// Evaluation over the last training window.
    pub evaluation: serde_json::Value,
    /// Wall time in the rollouts (s).
    pub rollout_s: f64,
    /// Wall time in the updates (s).
    pub update_s: f64,
}

/// Runs `train-social-guides`.
pub fn train_guides(args: &TrainGuidesArgs) -> Result<StageSummary> {
    let job = Job {
        name: args.name.clone(),
        kind: "social_guides",
        heads: HeadKind::PerBeta {
            betas: GUIDE_BETAS.to_vec(),
        },
        beta: BetaDist::guide_set(),
        a2c_beta: None,
        samples: args.samples,
        steps: args.common.steps,
        lr: args.ppo.base.lr,
        ppo: args.ppo.config(args.common.update_threads),
        entropy_final: args.ppo.entropy_final(),
        teacher: None,
        seed: args.common.seed,
        notes: serde_json::json!({ "algorithm": "ppo", "guides": GUIDE_BETAS }),
    };
    run_job(&args.common, job)
}

/// Runs `train-social-meta`.
pub fn train_meta(args: &TrainMetaArgs) -> Result<StageSummary> {
    anyhow::ensure!(
        args.w_reg.is_finite() && args.w_reg >= 0.0,
        "--w-reg must be finite and >= 0"
    );
    anyhow::ensure!(
        args.guide_distance.is_finite() && args.guide_distance >= 0.0,
        "--guide-distance must be finite and >= 0"
    );
    let teacher = if args.w_reg > 0.0 {
        let g = load_guides(&args.common.checkpoints, &args.guides)?;
        Some((g, args.w_reg, args.guide_distance))
    } else {
        None
    };
    let guides_note = if args.w_reg > 0.0 {
        serde_json::json!(args.guides)
    } else {
        serde_json::Value::Null
    };
    let job = Job {
        name: args.name.clone(),
        kind: "social_meta",
        heads: HeadKind::BetaConditioned,
        beta: BetaDist::Uniform {
            lo: args.beta_lo,
            hi: args.beta_hi,
        },
        a2c_beta: None,
        samples: args.samples,
        steps: args.common.steps,
        lr: args.ppo.base.lr,
        ppo: args.ppo.config(args.common.update_threads),
        entropy_final: args.ppo.entropy_final(),
        teacher,
        seed: derive_seed(args.common.seed, 1),
        notes: serde_json::json!({
            "algorithm": "ppo",
            "guides": guides_note,
            "w_reg": args.w_reg,
            "guide_distance": args.guide_distance,
            "beta": [args.beta_lo, args.beta_hi],
        }),
    };
    run_job(&args.common, job)
}

/// Runs `train-social-a2c`: one driver per β.
pub fn train_a2c(args: &TrainA2cArgs) -> Result<Vec<StageSummary>> {
    let mut out = Vec::new();
    for &b in &args.betas {
        anyhow::ensure!((-10..=10).contains(&b), "β {b} out of range");
        let job = Job {
            name: a2c_name(b),
            kind: "social_a2c",
            heads: HeadKind::Single,
            beta: BetaDist::Fixed(b as f64),
            a2c_beta: Some(b as f64),
            samples: args.samples,
            steps: args.n_steps,
            lr: args.lr,
            ppo: PpoConfig {
                epochs: 1,
                minibatches: 1,
                lambda: args.lambda,
                entropy_coef: args.entropy,
                update_threads: args.common.update_threads,
                ..PpoConfig::default()
            },
            entropy_final: args.entropy,
            teacher: None,
            seed: derive_seed(args.common.seed, 100 + (b + 10) as u64),
            notes: serde_json::json!({ "algorithm": "a2c", "beta": b }),
        };
        out.push(run_job(&args.common, job)?);
    }
    Ok(out)
}

/// Runs `train-social`: guides, meta-policy, ablation, A2C drivers, reports.
pub fn train_social(args: &TrainSocialArgs) -> Result<()> {
    let c = &args.common;
    anyhow::ensure!(args.meta_seeds >= 1, "--meta-seeds must be at least 1");
    anyhow::ensure!(
        args.meta_seeds == 1 || args.select_episodes >= 1,
        "--select-episodes must be at least 1"
    );
    // A checkpoint counts as done only when its run reached its budget
    // (trainers also checkpoint along the way).
    let skip = |name: &str, target: u64| args.skip_existing && checkpoint::finished(&c.checkpoints, name, target);
    if !skip("social_guides", args.guide_samples) {
        train_guides(&TrainGuidesArgs {
            common: c.clone(),
            name: "social_guides".into(),
            samples: args.guide_samples,
            ppo: SocialPpoArgs::default(),
        })?;
    }
    for (name, w_reg) in [("social_meta", W_REG), ("social_meta_wo_guides", 0.0)] {
        let meta = |common: SocialCommon| TrainMetaArgs {
            common,
            name: name.into(),
            samples: args.meta_samples,
            ppo: SocialPpoArgs::default(),
            guides: "social_guides".into(),
            w_reg,
            guide_distance: GUIDE_DISTANCE,
            beta_lo: -1.0,
            beta_hi: 3.0,
        };
        if args.meta_seeds == 1 {
            if !skip(name, args.meta_samples) {
                train_meta(&meta(c.clone()))?;
            }
            continue;
        }
        if skip(name, args.meta_samples) && crate::train::seeds::shipped(&c.checkpoints, name, args.meta_seeds) {
            continue;
        }
        // What every seed trains from, and the ego of its validation dial.
        let mut inputs = vec!["social_guides", c.ego.as_str()];
        let validation_ego = crate::eval::cross_eval::ego_checkpoint(seeds::VALIDATION_EGO)?;
        if !inputs.contains(&validation_ego) {
            inputs.push(validation_ego);
        }
        let mut scores = Vec::new();
        for i in 0..args.meta_seeds {
            let mut ci = c.clone();
            ci.checkpoints = seeds::seed_dir(&c.checkpoints, i);
            ci.reports = seeds::seed_dir(&c.reports, i);
            ci.seed = crate::train::seeds::seed_of(c.seed, i);
            if !(args.skip_existing && checkpoint::finished(&ci.checkpoints, name, args.meta_samples)) {
                seeds::copy_inputs(&c.checkpoints, &ci.checkpoints, &inputs)?;
                eprintln!(
                    "== `{name}`, seed {} of {} (--seed {})",
                    i + 1,
                    args.meta_seeds,
                    ci.seed
                );
                train_meta(&meta(ci.clone()))?;
            }
            let cells = seeds::validation_cells(&ci.checkpoints, name, args.select_episodes, c.update_threads)?;
            let s = seeds::SeedScore::from_cells(i, ci.seed, &cells)?;
            eprintln!(
                "   validation of `{name}` seed {}: success {:.3} at beta = 2 and 3 (mean), {:.3} at beta = -1",
                i + 1,
                s.cooperative,
                s.adversarial
            );
            scores.push(s);
        }
        let chosen = seeds::ship_best(&c.checkpoints, &c.reports, name, &scores, args.select_episodes)?;
        eprintln!(
            "   ships `{name}` seed {} of {} (--seed {})",
            chosen.index + 1,
            args.meta_seeds,
            chosen.seed
        );
    }
    let betas: Vec<i32> = A2C_BETAS
        .iter()
        .copied()
        .filter(|b| !skip(&a2c_name(*b), args.a2c_samples))
        .collect();
    if !betas.is_empty() {
        train_a2c(&TrainA2cArgs::new(c.clone(), betas, args.a2c_samples))?;
    }
    crate::eval::social_report::social_report(&crate::eval::social_report::SocialReportArgs {
        checkpoints: c.checkpoints.clone(),
        reports: c.reports.clone(),
        ego: c.ego.clone(),
        envs: c.envs,
        samples: args.eval_samples,
        seed: derive_seed(c.seed, 7),
    })
}

fn run_job(c: &SocialCommon, job: Job) -> Result<StageSummary> {
    anyhow::ensure!(c.envs >= 1, "--envs must be at least 1");
    anyhow::ensure!(
        job.steps >= 2,
        "the rollout needs at least 2 steps (--steps, --n-steps)"
    );
    anyhow::ensure!(job.samples > 0, "--samples must be positive");
    anyhow::ensure!(c.checkpoint_every > 0, "--checkpoint-every must be at least 1");
    anyhow::ensure!(c.update_threads > 0, "--update-threads must be at least 1");
    let cfg = ScenarioConfig {
        social: SocialMix {
            learned_prob: 1.0,
            beta: job.beta.clone(),
        },
        shared_beta_prob: c.shared_beta_prob,
        reward: RewardConfig {
            anti_stall: c.anti_stall,
            ..RewardConfig::default()
        },
        ..ScenarioConfig::default()
    };
    cfg.validate().context("scenario (--shared-beta-prob)")?;
    let model = SocialModelConfig {
        policy: social_config(c.hidden, job.heads.clone()),
        beta: job.a2c_beta,
    };
    let dev = Device::Cpu;
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
    let net = PolicyNet::new(&model.policy, vb.pp("policy"))?;
    tjunction_core::nets::init::seeded_init(&varmap, "policy.", derive_seed(job.seed, 0x1417))?;
    let vars = trainable(&varmap, "policy.")?;
    let mut opt = Adam::new(&vars, job.lr, 1e-5)?;
    let mut state = SocialResume::default();
    if !c.fresh
        && let Some((tensors, st)) = crate::train::resume::load::<SocialResume>(&c.checkpoints, &job.name)?
    {
        crate::train::selection::set_vars(&tensors, &vars, "resume state")
            .with_context(|| format!("`{}`: a resume state of another model (pass --fresh)", job.name))?;
        opt.restore(&tensors, st.adam_t)?;
        eprintln!(
            "resuming `{}` from update {} ({} agent-samples)",
            job.name, st.updates, st.samples
        );
        state = st;
    }
    state.history.push((state.updates, checkpoint::command_line()));
    state.target_samples = Some(job.samples);
    // A resumed run draws new episodes and minibatches: the same seeds would
    // replay the first run's.
    let stream = |salt: u64| match state.updates {
        0 => salt,
        u => derive_seed(salt, u),
    };
    let teacher = job
        .teacher
        .as_ref()
        .map(|(g, _, d)| Teacher::new(g.clone(), GuideMatch::Within(*d)))
        .transpose()?;
    let mut col = SocialCollector::sharded(
        cfg,
        c.envs,
        c.hidden,
        stream(derive_seed(job.seed, 0)),
        c.rollout_shards,
        c.rollout_threads,
        |_| load_ego(&c.checkpoints, &c.ego),
        teacher,
    )?;
    let cw = cond_width(&job.heads);
    let xd = col.extra_dim(&job.heads);
    let mut rollout = Rollout::new(job.steps, col.columns(), SOCIAL_OBS_DIM, xd, c.hidden);
    let mut rng = Rng::new(stream(derive_seed(job.seed ^ 0x9090, 0)));
    let csv_path = c.reports.join(format!("{}_train.csv", job.name));
    let header = [
        "update",
        "samples",
        "wall_s",
        "samples_per_s",
        "lives",
        "life_return",
        "ego_success",
        "ego_collision",
        "policy_loss",
        "value_loss",
        "entropy",
        "approx_kl",
        "reg_loss",
        "lr",
        "departed_credited",
    ];
    let mut log = CsvLog::open(&csv_path, &header, state.updates > 0)?;
    let bar = progress::bar_from(c.quiet, job.samples, state.samples);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} agent-samples  {per_sec}  eta {eta}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let inputs = |obs: &Tensor, extra: &Tensor| {
        let cond = (cw > 0).then(|| extra.narrow(D::Minus1, 0, cw)).transpose()?;
        social_inputs(obs, cond)
    };
    let w_reg = job.teacher.as_ref().map_or(0.0, |t| t.1);
    let reg = |_inp: &tjunction_core::nets::policy_net::NetInputs,
               extra: &Tensor,
               _gru: &Tensor,
               logits: &Tensor,
               valid: &Tensor,
               count: f64|
     -> candle_core::Result<Tensor> {
        let weight = extra.narrow(D::Minus1, cw, 1)?.squeeze(D::Minus1)?;
        let guide = extra.narrow(D::Minus1, cw + 1, 3)?;
        meta::regulariser(logits, &weight, &guide, valid, count, w_reg)
    };
    let mut ppo_cfg = job.ppo.clone();
    let start = Instant::now();
    let wall_before = state.wall_time_s;
    // Writes the checkpoint, its manifest and the resume state, all from `state`.
    let save = |state: &mut SocialResume, opt: &Adam, evaluation: serde_json::Value| -> Result<()> {
        state.adam_t = opt.t;
        let m = manifest(&job, &model, state, evaluation, c)?;
        checkpoint::save(&c.checkpoints, &varmap, &m)?;
        crate::train::resume::save(&c.checkpoints, &job.name, &vars, opt.state(), &*state)
    };
    while state.samples < job.samples {
        let t0 = Instant::now();
        let rnet = detached_net(&varmap, &model.policy, "policy")?;
        state.samples += col.collect_episodes(&rnet, &mut rollout, job.ppo.gamma, job.ppo.lambda, c.ego_reward)?;
        let t1 = Instant::now();
        state.rollout_s += (t1 - t0).as_secs_f64();
        let progress = (state.samples as f64 / job.samples as f64).min(1.0);
        opt.lr = job.lr * (1.0 - progress).max(0.02);
        ppo_cfg.entropy_coef = job.ppo.entropy_coef + (job.entropy_final - job.ppo.entropy_coef) * progress as f32;
        let stats = ppo::update(
            &net,
            &vars,
            &mut opt,
            &rollout,
            &ppo_cfg,
            &inputs,
            job.teacher.is_some().then_some(&reg as &ppo::ExtraLossFn),
            &mut rng,
        )?;
        state.update_s += t1.elapsed().as_secs_f64();
        state.updates += 1;
        let (lives, outcomes) = (&mut state.lives, &mut state.outcomes);
        lives.append(&mut col.lives);
        outcomes.append(&mut col.ego_outcomes);
        let keep_lives = 4000;
        if lives.len() > keep_lives {
            lives.drain(..lives.len() - keep_lives);
        }
        if outcomes.len() > 200 {
            outcomes.drain(..outcomes.len() - 200);
        }
        let recent = &lives[lives.len().saturating_sub(500)..];
        let ret = recent.iter().map(|l| l.1).sum::<f64>() / recent.len().max(1) as f64;
        let on = outcomes.len().max(1) as f64;
        let succ = outcomes.iter().filter(|o| **o == Outcome::Success).count() as f64 / on;
        let coll = outcomes.iter().filter(|o| o.is_failure()).count() as f64 / on;
        state.wall_time_s = wall_before + start.elapsed().as_secs_f64();
        log.row(&[
            state.updates as f64,
            state.samples as f64,
            state.wall_time_s,
            state.samples as f64 / state.wall_time_s.max(1e-9),
            recent.len() as f64,
            ret,
            succ,
            coll,
            stats.policy_loss as f64,
            stats.value_loss as f64,
            stats.entropy as f64,
            stats.approx_kl as f64,
            stats.extra_loss as f64,
            opt.lr,
            std::mem::take(&mut col.shared_credit) as f64,
        ])?;
        bar.set_position(state.samples.min(job.samples));
        bar.set_message(format!(
            "car return {ret:.3} ego success {succ:.2} H {:.2}",
            stats.entropy
        ));
        if state.updates.is_multiple_of(c.checkpoint_every as u64) {
            save(&mut state, &opt, serde_json::Value::Null)?;
        }
    }
    bar.finish_and_clear();
    state.wall_time_s = wall_before + start.elapsed().as_secs_f64();
    let evaluation = window_evaluation(&job, &state.lives, &state.outcomes);
    save(&mut state, &opt, evaluation.clone())?;
    let (samples, wall) = (state.samples, state.wall_time_s);
    eprintln!(
        "{}: {samples} agent-samples in {wall:.0} s ({:.0}/s; rollout {:.1} s, update {:.1} s); {}",
        job.name,
        samples as f64 / wall.max(1e-9),
        state.rollout_s,
        state.update_s,
        evaluation
    );
    plot_curve(&csv_path, &c.reports.join(format!("{}_train.png", job.name)), &job.name)?;
    Ok(StageSummary {
        name: job.name.clone(),
        samples,
        wall_time_s: wall,
        evaluation,
        rollout_s: state.rollout_s,
        update_s: state.update_s,
    })
}

/// Mean car return over the last training window, per β bucket (the
/// nearest integer), and the ego's outcome rates.
fn window_evaluation(job: &Job, lives: &[(f64, f64)], outcomes: &[Outcome]) -> serde_json::Value {
    let mut per: std::collections::BTreeMap<i64, (f64, usize)> = Default::default();
    for (b, r) in lives {
        let e = per.entry(b.round() as i64).or_insert((0.0, 0));
        e.0 += r;
        e.1 += 1;
    }
    let by_beta: serde_json::Map<String, serde_json::Value> = per
        .into_iter()
        .map(|(b, (s, n))| {
            (
                b.to_string(),
                serde_json::json!({ "mean_return": s / n as f64, "lives": n }),
            )
        })
        .collect();
    let on = outcomes.len().max(1) as f64;
    let rate = |f: fn(&Outcome) -> bool| outcomes.iter().filter(|o| f(o)).count() as f64 / on;
    serde_json::json!({
        "what": "training window: the last car lives and ego episodes of training (sampled actions)",
        "kind": job.kind,
        "lives": lives.len(),
        "mean_car_return": lives.iter().map(|l| l.1).sum::<f64>() / lives.len().max(1) as f64,
        "car_return_by_beta": by_beta,
        "ego_episodes": outcomes.len(),
        "ego_success": rate(|o| *o == Outcome::Success),
        "ego_collision": rate(|o| o.is_failure()),
        "ego_timeout": rate(|o| *o == Outcome::Timeout),
    })
}

fn manifest(
    job: &Job,
    model: &SocialModelConfig,
    p: &SocialResume,
    evaluation: serde_json::Value,
    c: &SocialCommon,
) -> Result<Manifest> {
    Ok(Manifest {
        name: job.name.clone(),
        kind: job.kind.into(),
        model: serde_json::to_value(model)?,
        command: p.history.first().map_or_else(checkpoint::command_line, |h| h.1.clone()),
        git_rev: checkpoint::git_rev(),
        seed: job.seed,
        samples: p.samples,
        wall_time_s: p.wall_time_s,
        evaluation,
        notes: serde_json::json!({
            "ego": c.ego,
            "updates": p.updates,
            "envs": c.envs,
            "rollout_steps": job.steps,
            "rollout_shards": crate::train::ego::effective_shards(c.rollout_shards, c.envs),
            "rollout_threads": c.rollout_threads,
            "ego_reward": c.ego_reward,
            "shared_beta_prob": c.shared_beta_prob,
            "anti_stall": c.anti_stall,
            "lr": job.lr,
            "ppo": job.ppo,
            "entropy_final": job.entropy_final,
            "stage": job.notes,
            "samples_are": "agent-samples (valid car steps)",
            "history": p.history,
            "history_note": "each entry: the update a run started at, and its command; a resumed run draws new episode and minibatch seeds from the update it starts at",
        }),
    })
}

fn plot_curve(csv: &std::path::Path, png: &std::path::Path, title: &str) -> Result<()> {
    let (header, rows) = plot::read_csv(csv)?;
    let col = |name: &str| -> Result<usize> {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| anyhow::anyhow!("{} lacks column {name}", csv.display()))
    };
    let (x, r, s) = (col("samples")?, col("life_return")?, col("ego_success")?);
    plot::line_plot(
        png,
        &format!("{title}: training"),
        "agent-samples (millions)",
        "value",
        &[
            Series {
                label: "mean car return (last 500 lives)",
                points: rows.iter().map(|row| (row[x] / 1e6, row[r])).collect(),
                color: BLUE,
            },
            Series {
                label: "ego success (last 200 episodes)",
                points: rows.iter().map(|row| (row[x] / 1e6, row[s])).collect(),
                color: RED,
            },
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_run_of_the_same_budget_cut_off_keeps_its_resume_state() {
        let dir = tempfile::tempdir().unwrap();
        let (w, m) = crate::train::resume::paths(dir.path(), "s");
        let write = |samples: u64, target: Option<u64>| {
            let st = SocialResume {
                samples,
                target_samples: target,
                ..SocialResume::default()
            };
            std::fs::write(&m, serde_json::to_string(&st).unwrap()).unwrap();
            std::fs::write(&w, b"tensors").unwrap();
        };
        assert!(!discard_unless_cut_off(dir.path(), "s", 1000).unwrap(), "no state");
        write(600, Some(1000));
        assert!(!discard_unless_cut_off(dir.path(), "s", 1000).unwrap());
        assert!(m.is_file() && w.is_file(), "a cut-off run keeps its state");
        for (samples, target, what) in [
            (600, Some(2000), "another budget"),
            (1000, Some(1000), "finished"),
            (600, None, "a state that does not say its budget"),
        ] {
            write(samples, target);
            assert!(discard_unless_cut_off(dir.path(), "s", 1000).unwrap(), "{what}");
            assert!(!m.exists() && !w.exists(), "{what}");
        }
        std::fs::write(&m, "{").unwrap();
        assert!(discard_unless_cut_off(dir.path(), "s", 1000).unwrap(), "unreadable");
    }
}
