//! `train-ego`: PPO for the ego driver (`method.md` §6 step 1 and, with a
//! social mix, steps 6–7), with the frozen trait VAE feeding latent traits
//! per social car, or (`--traits labels`, step 7, the Ma et al. 2020
//! baseline) binary trait labels with a supervised classifier trained
//! beside it (see [`crate::train::ego::ma2020`]). Checkpoints are written atomically every few updates
//! with the optimiser state, so a killed run resumes where it stopped.

pub mod ma2020;

use crate::checkpoint;
use crate::eval::episodes::{self as eval, EVAL_SEED_BASE};
use crate::plot::{self, CsvLog, Series};
use crate::progress;
use crate::train::adam::Adam;
use crate::train::ppo::{self, UpdateStats};
use crate::train::ppo_args::PpoArgs;
use crate::train::rollout::Rollout;
use crate::train::selection::{self, Candidate, SelectArgs, Selection, VALIDATION_SEED_BASE};
use anyhow::{Context, Result, bail};
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use indicatif::ProgressStyle;
use ma2020::{LabelLearner, LabelRecorder, TraitSource};
use plotters::style::full_palette::{BLUE, GREEN_700, RED};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tjunction_core::agents::{EgoModel, EgoModelConfig, LearnedEgo, Policy, Sampling, TraitTracker};
use tjunction_core::env::BatchEnv;
use tjunction_core::nets::checkpoint as ckpt;
use tjunction_core::nets::inputs::{LATENT_DIM, ego_config, ego_inputs};
use tjunction_core::nets::manifest::Manifest;
use tjunction_core::nets::policy_net::PolicyNet;
use tjunction_core::nets::stg_infer::StgConfig;
use tjunction_core::nets::vae::VaeConfig;
use tjunction_core::obs::EGO_OBS_DIM;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{MAX_SOCIAL, N_SLOTS, Outcome, RewardConfig, ScenarioConfig};

/// The ego's training reward (`train-ego --reward`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EgoReward {
    /// `method.md` §2 (the values of `[K]`).
    Paper,
    /// Liu et al. 2022 (`scenario.md` §7.1), with its time cost.
    Liu2022,
}

/// Options of `train-ego`.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainEgoArgs {
    /// Checkpoint name to write.
    #[arg(long, default_value = "ego_liu2022")]
    pub name: String,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory (training curves).
    #[arg(long, default_value = "policies/reports")]
    pub reports: PathBuf,
    /// Trait VAE checkpoint to use, frozen; `none` trains an ego without trait inference.
    /// Ignored with `--traits labels`.
    #[arg(long, default_value = "vae")]
    pub vae: String,
    /// Where the per-car trait features come from: `vae` (Liu et al. 2022:
    /// latents of the frozen `--vae`) or `labels` (Ma et al. 2020: true
    /// labels in training, a supervised classifier's argmax at evaluation).
    #[arg(long, value_enum, default_value_t = TraitSource::Vae)]
    pub traits: TraitSource,
    /// With `--traits labels`: supervised classifier steps per PPO update.
    #[arg(long, default_value_t = 2)]
    pub sup_steps: usize,
    /// With `--traits labels`: the classifier's Adam learning rate (`[M]`: 1e-3).
    #[arg(long, default_value_t = 1e-3)]
    pub sup_lr: f64,
    /// With `--traits labels`: the classifier's hidden units (`[M]`: 18).
    #[arg(long, default_value_t = 18)]
    pub stg_hidden: usize,
    /// With `--traits labels`: the classifier's graph layers (`[M]`: 3).
    #[arg(long, default_value_t = 3)]
    pub stg_layers: usize,
    /// Environment samples (ego steps) to train for.
    #[arg(long, default_value_t = 4_000_000)]
    pub samples: u64,
    /// Parallel environments.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Rollout length (steps per environment per update).
    #[arg(long, default_value_t = 32)]
    pub steps: usize,
    /// Hidden units.
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// Learning rate and PPO update options.
    #[command(flatten)]
    pub ppo: PpoArgs,
    /// P(conservative) of spawned IDM cars.
    #[arg(long, default_value_t = 0.75)]
    pub con_prob: f64,
    /// End a training episode as an ego failure once the ego has been held
    /// at rest by its emergency brake beside a car at rest for this many
    /// steps (a trap that never resolves; `[K]` counts it as a collision).
    /// 0 keeps `[L]`'s rule: such episodes run to the time limit. Evaluations
    /// never use it.
    #[arg(long, default_value_t = 0)]
    pub deadlock_steps: u32,
    /// The ego's training reward: `paper` (`method.md` §2: goal +3, failure
    /// −3, 0.05·|v|/3 per step) or `liu2022` (`[L]`: goal +2.5, failure −2,
    /// 0.05·|v|/3 − 0.013 per step, a time cost). Evaluations only count
    /// outcomes, so they do not depend on it.
    #[arg(long, value_enum, default_value_t = EgoReward::Paper)]
    pub reward: EgoReward,
    /// Social cars of the training episodes: `idm`, or a learned set
    /// (`meta`, `meta_wo_guides`, ...; see `social::social_set`) used in a
    /// share `--social-episode-prob` of the episodes, the rest IDM
    /// (`method.md` §6 step 6).
    #[arg(long, default_value = "idm")]
    pub social: String,
    /// With a learned `--social` set: the probability that an episode's cars
    /// are learned (otherwise all IDM).
    #[arg(long, default_value_t = 0.5)]
    pub social_episode_prob: f64,
    /// Training seed.
    #[arg(long, default_value_t = 50)]
    pub seed: u64,
    /// Where the `--vae` and the `--social` set's checkpoints are read
    /// (default: `--checkpoints`). Lets the runs of several seeds keep their
    /// egos in directories of their own beside one set of shared inputs.
    #[arg(long)]
    pub inputs: Option<PathBuf>,
    /// Train on the empty road (a sanity check: the optimum is to drive at 3 m/s).
    #[arg(long)]
    pub clear_road: bool,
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
    /// seeds and action sampler (1: the single-shard collector of earlier
    /// revisions, reproduced exactly; at most one per world).
    #[arg(long, default_value_t = DEFAULT_ROLLOUT_SHARDS)]
    pub rollout_shards: usize,
    /// Updates between checkpoints.
    #[arg(long, default_value_t = 25)]
    pub checkpoint_every: usize,
    /// Episodes of the final evaluation (0: skip).
    #[arg(long, default_value_t = 500)]
    pub eval_episodes: usize,
    /// Checkpoint selection on validation episodes.
    #[command(flatten)]
    pub select: SelectArgs,
    /// Start from scratch even if a resume state exists.
    #[arg(long)]
    pub fresh: bool,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl TrainEgoArgs {
    /// Where the VAE and the social drivers are read: `--inputs`, else `--checkpoints`.
    pub fn inputs_dir(&self) -> &Path {
        self.inputs.as_deref().unwrap_or(&self.checkpoints)
    }
}

/// What the validation episodes of `args` are, for the manifest.
fn validation_note(args: &TrainEgoArgs) -> String {
    if args.social == "idm" {
        format!("IDM traffic (con_prob {}), the training distribution", args.con_prob)
    } else {
        format!(
            "the training distribution: learned `{}` cars in a share {} of the episodes, IDM cars (con_prob {}) in the rest",
            args.social, args.social_episode_prob, args.con_prob
        )
    }
}

/// State saved beside a checkpoint to resume training.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone)]
struct ResumeMeta {
    updates: u64,
    samples: u64,
    wall_time_s: f64,
    adam_t: u64,
    /// Steps of the trait classifier's Adam (`--traits labels`).
    #[serde(default)]
    label_adam_t: u64,
    /// Every invocation that trained this checkpoint: (update it started at, command line).
    #[serde(default)]
    history: Vec<(u64, String)>,
    /// Validation scores so far (`--select-from`).
    #[serde(default)]
    selection: Selection,
    /// The budget (`--samples`) of the run that wrote this state, and its
    /// seed: what tells a run cut off from a finished run of another budget
    /// ([`cut_off`]). States written before these were kept have neither.
    #[serde(default)]
    target_samples: Option<u64>,
    #[serde(default)]
    seed: Option<u64>,
}

/// Whether checkpoint `name` in `dir` has the resume state of a run of
/// `target` samples and this `seed` that was cut off before it finished.
/// The pipeline resumes such a run; any other state (a finished run, one of
/// another budget or seed, one that cannot be read) is no run of its recipe,
/// and the pipeline starts over with `--fresh` rather than continue it.
pub fn cut_off(dir: &Path, name: &str, target: u64, seed: u64) -> bool {
    crate::train::resume::read_meta::<ResumeMeta>(dir, name)
        .is_some_and(|r| r.target_samples == Some(target) && r.seed == Some(seed) && r.samples < target)
}

/// The ego trainer's model and optimiser.
pub struct EgoTrainer {
    /// Model description.
    pub cfg: EgoModelConfig,
    /// All variables (`policy.*` trained, `vae.*` frozen).
    pub varmap: VarMap,
    /// The model on `varmap`.
    pub model: EgoModel,
    /// Trained variables, sorted by name.
    pub vars: Vec<Var>,
    /// Optimiser.
    pub opt: Adam,
    /// The trait classifier's optimiser (`--traits labels`).
    pub labels: Option<LabelLearner>,
}

impl EgoTrainer {
    /// A fresh model; loads the VAE weights when `vae` is given.
    pub fn new(hidden: usize, vae: Option<(VaeConfig, Vec<u8>)>, lr: f64) -> Result<Self> {
        Self::new_seeded(hidden, vae, lr, 0)
    }

    /// A fresh model whose policy weights are drawn from `seed`.
    pub fn new_seeded(hidden: usize, vae: Option<(VaeConfig, Vec<u8>)>, lr: f64, seed: u64) -> Result<Self> {
        Self::with_traits(hidden, vae, None, lr, seed)
    }

    /// A fresh model whose trait features are VAE latents (`vae`), inferred
    /// labels (`labels`: the classifier's sizes, learning rate and steps per
    /// update) or neither.
    pub fn with_traits(
        hidden: usize,
        vae: Option<(VaeConfig, Vec<u8>)>,
        labels: Option<(StgConfig, f64, usize)>,
        lr: f64,
        seed: u64,
    ) -> Result<Self> {
        let cfg = EgoModelConfig {
            policy: ego_config(hidden),
            vae: vae.as_ref().map(|v| v.0.clone()),
            refresh_every: 20,
            labels: labels.as_ref().map(|l| l.0.clone()),
        };
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let mut model = EgoModel::new(&cfg, vb)?;
        tjunction_core::nets::init::seeded_init(&varmap, "policy.", seed)?;
        if let Some((_, bytes)) = &vae {
            ckpt::load_prefixed(&varmap, "vae.", bytes).context("loading the VAE weights")?;
            // The VAE is pretrained and never updated here: pack it once.
            if let Some(v) = &mut model.vae {
                v.freeze()?;
            }
        }
        let labels = match labels {
            Some((_, sup_lr, steps)) => {
                tjunction_core::nets::init::seeded_init(&varmap, "infer.", derive_seed(seed, 0x1ABE1))?;
                Some(LabelLearner::new(&varmap, sup_lr, steps)?)
            }
            None => None,
        };
        let vars = trainable(&varmap, "policy.")?;
        let opt = Adam::new(&vars, lr, 1e-5)?;
        Ok(Self {
            cfg,
            varmap,
            model,
            vars,
            opt,
            labels,
        })
    }

    /// A copy of the policy on detached tensors, for rollouts (no autograd graph).
    pub fn rollout_net(&self) -> Result<PolicyNet> {
        detached_net(&self.varmap, &self.cfg.policy, "policy")
    }
}

/// The variables under `prefix`, sorted by name.
pub fn trainable(varmap: &VarMap, prefix: &str) -> Result<Vec<Var>> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| anyhow::anyhow!("variable map lock poisoned"))?;
    let mut named: Vec<(&String, &Var)> = data.iter().filter(|(k, _)| k.starts_with(prefix)).collect();
    named.sort_by(|a, b| a.0.cmp(b.0));
    Ok(named.into_iter().map(|(_, v)| v.clone()).collect())
}

/// A network on detached copies of the variables under `prefix`, for one
/// rollout: its fused ops' weights are packed once, from the variables'
/// values now, so build a new one after every update.
pub fn detached_net(
    varmap: &VarMap,
    cfg: &tjunction_core::nets::policy_net::PolicyNetConfig,
    prefix: &str,
) -> Result<PolicyNet> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| anyhow::anyhow!("variable map lock poisoned"))?;
    let map: HashMap<String, Tensor> = data.iter().map(|(k, v)| (k.clone(), v.as_tensor().detach())).collect();
    drop(data);
    let vb = VarBuilder::from_tensors(map, DType::F32, &Device::Cpu);
    let mut net = PolicyNet::new(cfg, vb.pp(prefix))?;
    net.freeze()?;
    Ok(net)
}

/// Collects ego rollouts from a batch of worlds, split into shards that
/// are collected in parallel, one thread each (`threads` of them; fewer
/// threads take several shards in turn). A rollout depends on the number of
/// shards (each has its own worlds, seeds and action sampler), never on the
/// number of threads: one thread gives the same rollout bit for bit. One
/// shard reproduces the unsharded collector exactly.
pub struct EgoCollector {
    shards: Vec<EgoShard>,
    threads: usize,
    /// With `--traits labels`: what the classifier trains on, gathered from
    /// the shards (see [`EgoCollector::record_labels`]).
    pub labels: Option<LabelRecorder>,
    /// Episodes ended since the last drain: (outcome, steps, return), shard by shard.
    pub finished: Vec<(Outcome, u32, f64)>,
    /// Time spent stepping worlds, writing observations and inferring
    /// traits, summed over the shards' threads (s).
    pub sim_s: f64,
    /// Time spent in policy inference, summed over the shards' threads (s).
    pub infer_s: f64,
}

/// Default number of rollout shards: two, one per core of the 2-core machine.
pub const DEFAULT_ROLLOUT_SHARDS: usize = 2;

/// The shards a rollout of `envs` worlds really has when `shards` are asked
/// for: at most one per world (what the manifests record).
pub fn effective_shards(shards: usize, envs: usize) -> usize {
    shards.clamp(1, envs.max(1))
}

/// The worlds and the seed of each shard of a rollout of `envs` worlds
/// seeded `seed` in `shards` contiguous shards (sizes differing by at most
/// one, none empty), after checking the shard and thread counts.
pub(crate) fn shard_layout(envs: usize, seed: u64, shards: usize, threads: usize) -> Result<Vec<(usize, u64)>> {
    anyhow::ensure!(shards >= 1, "rollout shards must be at least 1");
    anyhow::ensure!(threads >= 1, "rollout threads must be at least 1");
    let shards = effective_shards(shards, envs);
    Ok((0..shards)
        .map(|s| ((s + 1) * envs / shards - s * envs / shards, shard_seed(seed, s, shards)))
        .collect())
}

/// The seed of shard `s` of `shards`: a single shard keeps the collector's
/// own seed, so it replays the unsharded collector.
fn shard_seed(seed: u64, s: usize, shards: usize) -> u64 {
    if shards == 1 {
        seed
    } else {
        derive_seed(seed, 0x5_4A2D_0000 + s as u64)
    }
}

impl EgoCollector {
    /// `envs` worlds of `cfg` seeded from `seed`, in one shard on one thread.
    pub fn new(cfg: ScenarioConfig, envs: usize, hidden: usize, seed: u64) -> Result<Self> {
        Self::sharded(cfg, envs, hidden, seed, 1, 1, 0)
    }

    /// `envs` worlds of `cfg` seeded from `seed`, split into `shards`
    /// contiguous shards (sizes differing by at most one) collected on
    /// `threads` threads; `t_len` is the rollout length (0: sized on the
    /// first collect).
    pub fn sharded(
        cfg: ScenarioConfig,
        envs: usize,
        hidden: usize,
        seed: u64,
        shards: usize,
        threads: usize,
        t_len: usize,
    ) -> Result<Self> {
        let shards = shard_layout(envs, seed, shards, threads)?
            .into_iter()
            .map(|(n, seed)| EgoShard::new(cfg.clone(), n, hidden, seed, t_len))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            shards,
            threads,
            labels: None,
            finished: Vec::new(),
            sim_s: 0.0,
            infer_s: 0.0,
        })
    }

    /// Number of shards.
    pub fn shards(&self) -> usize {
        self.shards.len()
    }

    /// Drives the worlds' externally driven social cars with a policy per
    /// shard, `make(s)` for shard `s` (the config's social mix decides which
    /// cars those are).
    pub fn with_social(mut self, mut make: impl FnMut(usize) -> Result<Box<dyn Policy>>) -> Result<Self> {
        for (s, shard) in self.shards.iter_mut().enumerate() {
            shard.social_policy = Some(make(s)?);
        }
        Ok(self)
    }

    /// Records what the label baseline's classifier trains on (true labels
    /// as the policy's trait features), for a classifier with `state_dim`
    /// state per world.
    pub fn record_labels(&mut self, t_len: usize, state_dim: usize) {
        let b = self.shards.iter().map(|s| s.env.len()).sum();
        for s in &mut self.shards {
            s.labels = Some(LabelRecorder::new(t_len, s.env.len(), state_dim));
        }
        self.labels = Some(LabelRecorder::new(t_len, b, state_dim));
    }

    /// Fills `r` with `r.t_len` steps of every world.
    pub fn collect(&mut self, net: &PolicyNet, model: &EgoModel, r: &mut Rollout) -> Result<()> {
        let b: usize = self.shards.iter().map(|s| s.env.len()).sum();
        anyhow::ensure!(r.b == b, "the rollout has {} columns for {b} worlds", r.b);
        for s in &mut self.shards {
            if (s.part.t_len, s.part.obs_dim, s.part.extra_dim) != (r.t_len, r.obs_dim, r.extra_dim) {
                s.part = Rollout::new(r.t_len, s.env.len(), r.obs_dim, r.extra_dim, net.hidden());
            }
        }
        if let Some(l) = self.labels.as_mut() {
            l.begin();
        }
        crate::threads::for_each_shard(&mut self.shards, self.threads, |s| s.collect(net, model))?;
        let mut col0 = 0;
        for s in &mut self.shards {
            r.scatter_shard(&s.part, col0);
            if let (Some(all), Some(part)) = (self.labels.as_mut(), s.labels.as_ref()) {
                all.scatter_shard(part, col0);
            }
            col0 += s.env.len();
            self.finished.append(&mut s.finished);
            self.sim_s += std::mem::take(&mut s.sim_s);
            self.infer_s += std::mem::take(&mut s.infer_s);
        }
        Ok(())
    }
}

/// One shard of the collector's worlds, collected on one thread.
struct EgoShard {
    env: BatchEnv,
    tracker: TraitTracker,
    hidden: Vec<f32>,
    rng: Rng,
    social: Vec<u8>,
    social_policy: Option<Box<dyn Policy>>,
    labels: Option<LabelRecorder>,
    /// This shard's part of the rollout.
    part: Rollout,
    finished: Vec<(Outcome, u32, f64)>,
    sim_s: f64,
    infer_s: f64,
}

impl EgoShard {
    /// `envs` worlds of `cfg` seeded from `seed`, rollouts of `t_len` steps.
    fn new(cfg: ScenarioConfig, envs: usize, hidden: usize, seed: u64, t_len: usize) -> Result<Self> {
        Ok(Self {
            env: BatchEnv::new(cfg, envs, seed)?,
            tracker: TraitTracker::new(envs, 20),
            hidden: vec![0.0; envs * hidden],
            rng: Rng::new(derive_seed(seed, 0xAC710)),
            social: vec![0; envs * MAX_SOCIAL],
            social_policy: None,
            labels: None,
            part: Rollout::new(t_len, envs, EGO_OBS_DIM, MAX_SOCIAL * LATENT_DIM, hidden),
            finished: Vec::new(),
            sim_s: 0.0,
            infer_s: 0.0,
        })
    }

    /// Fills its part of the rollout with `T` steps of every world.
    fn collect(&mut self, net: &PolicyNet, model: &EgoModel) -> Result<()> {
        let mut part = std::mem::take(&mut self.part);
        let res = self.collect_into(net, model, &mut part);
        self.part = part;
        res
    }

    fn collect_into(&mut self, net: &PolicyNet, model: &EgoModel, r: &mut Rollout) -> Result<()> {
        let dev = Device::Cpu;
        let b = self.env.len();
        let h = net.hidden();
        r.h0.copy_from_slice(&self.hidden);
        if let Some(l) = self.labels.as_mut() {
            l.begin();
        }
        let mut actions = vec![0u8; b];
        for t in 0..r.t_len {
            let t0 = Instant::now();
            self.env.write_ego_obs(r.obs_at(t))?;
            if let Some(l) = self.labels.as_mut() {
                l.record(t, self.env.worlds(), r.extra_at(t))?;
            } else {
                self.tracker.update(self.env.worlds(), model.vae.as_ref(), &dev)?;
                r.extra_at(t).copy_from_slice(self.tracker.latents());
            }
            for (e, w) in self.env.worlds().iter().enumerate() {
                let keep = if w.step_count() == 0 { 0.0 } else { 1.0 };
                r.keep[t * b + e] = keep;
                if keep == 0.0 {
                    self.hidden[e * h..(e + 1) * h].fill(0.0);
                }
            }
            let t1 = Instant::now();
            let (probs, values) = self.forward(net, r, t)?;
            let t2 = Instant::now();
            for e in 0..b {
                let p = &probs[e * 3..e * 3 + 3];
                let u = self.rng.uniform() as f32;
                let a = if u < p[0] {
                    0
                } else if u < p[0] + p[1] {
                    1
                } else {
                    2
                };
                actions[e] = a as u8;
                let i = t * b + e;
                r.actions[i] = a;
                r.logp[i] = p[a as usize].max(1e-12).ln();
                r.values[i] = values[e];
            }
            if let Some(p) = self.social_policy.as_mut() {
                p.act(self.env.worlds(), &mut self.social)?;
            }
            self.env.step(&actions, &self.social)?;
            if let Some(l) = self.labels.as_mut() {
                l.record_actions(&actions);
            }
            for e in 0..b {
                let i = t * b + e;
                r.rewards[i] = self.env.reward[e * N_SLOTS];
                r.dones[i] = self.env.done[e * N_SLOTS];
                if let Some(end) = self.env.ended[e] {
                    self.finished.push((end.outcome, end.steps, end.ego_return));
                }
            }
            self.sim_s += (t1 - t0).as_secs_f64() + t2.elapsed().as_secs_f64();
            self.infer_s += (t2 - t1).as_secs_f64();
        }
        // Bootstrap values of the states after the rollout.
        let t0 = Instant::now();
        let mut obs = vec![0f32; b * EGO_OBS_DIM];
        self.env.write_ego_obs(&mut obs)?;
        let mut extra = vec![0f32; b * MAX_SOCIAL * LATENT_DIM];
        if let Some(l) = self.labels.as_mut() {
            l.true_labels(self.env.worlds(), &mut extra);
        } else {
            self.tracker.update(self.env.worlds(), model.vae.as_ref(), &dev)?;
            extra.copy_from_slice(self.tracker.latents());
        }
        let mut hid = self.hidden.clone();
        for (e, w) in self.env.worlds().iter().enumerate() {
            if w.step_count() == 0 {
                hid[e * h..(e + 1) * h].fill(0.0);
            }
        }
        let inp = ego_inputs(
            &Tensor::from_slice(&obs, (b, EGO_OBS_DIM), &dev)?,
            &Tensor::from_slice(&extra, (b, MAX_SOCIAL * LATENT_DIM), &dev)?,
        )?;
        let out = net.step(&inp, &Tensor::from_slice(&hid, (b, h), &dev)?)?;
        r.last_values.copy_from_slice(&out.values.to_vec1::<f32>()?);
        self.infer_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    fn forward(&mut self, net: &PolicyNet, r: &Rollout, t: usize) -> Result<(Vec<f32>, Vec<f32>)> {
        let dev = Device::Cpu;
        let b = self.env.len();
        let h = net.hidden();
        let w = b * EGO_OBS_DIM;
        let xw = b * MAX_SOCIAL * LATENT_DIM;
        let inp = ego_inputs(
            &Tensor::from_slice(&r.obs[t * w..(t + 1) * w], (b, EGO_OBS_DIM), &dev)?,
            &Tensor::from_slice(&r.extra[t * xw..(t + 1) * xw], (b, MAX_SOCIAL * LATENT_DIM), &dev)?,
        )?;
        let out = net.step(&inp, &Tensor::from_slice(&self.hidden, (b, h), &dev)?)?;
        let probs = candle_nn::ops::softmax_last_dim(&out.logits)?
            .flatten_all()?
            .to_vec1::<f32>()?;
        self.hidden = out.hidden.flatten_all()?.to_vec1::<f32>()?;
        Ok((probs, out.values.to_vec1::<f32>()?))
    }
}

/// Reads the VAE checkpoint `name` (or none).
pub fn load_vae(dir: &Path, name: &str) -> Result<Option<(VaeConfig, Vec<u8>)>> {
    if name == "none" {
        return Ok(None);
    }
    let (manifest, bytes) = checkpoint::read(dir, name).with_context(|| {
        format!("the trait VAE `{name}` is needed: run `tjunction-policies pretrain-vae` first, or pass --vae none")
    })?;
    anyhow::ensure!(
        manifest.kind == "vae",
        "checkpoint `{name}` is a `{}`, not a VAE",
        manifest.kind
    );
    let cfg: VaeConfig = serde_json::from_value(manifest.model.clone()).context("VAE config in its manifest")?;
    Ok(Some((cfg, bytes)))
}

fn save_resume(dir: &Path, name: &str, tr: &EgoTrainer, meta: &ResumeMeta) -> Result<()> {
    let mut tensors = tr.opt.state();
    if let Some(l) = &tr.labels {
        l.save_state(&mut tensors);
    }
    crate::train::resume::save(dir, name, &tr.vars, tensors, meta)
}

fn load_resume(dir: &Path, name: &str, tr: &mut EgoTrainer) -> Result<Option<ResumeMeta>> {
    let Some((tensors, meta)) = crate::train::resume::load::<ResumeMeta>(dir, name)? else {
        return Ok(None);
    };
    selection::set_vars(&tensors, &tr.vars, "resume state")?;
    tr.opt.restore(&tensors, meta.adam_t)?;
    if let Some(l) = tr.labels.as_mut() {
        l.restore_state(&tensors, meta.label_adam_t)?;
    }
    Ok(Some(meta))
}

/// Runs `train-ego`.
pub fn train_ego(args: &TrainEgoArgs) -> Result<()> {
    anyhow::ensure!(
        args.envs >= 2 && args.steps >= 2,
        "--envs and --steps must be at least 2"
    );
    anyhow::ensure!(args.samples > 0, "--samples must be positive");
    anyhow::ensure!(args.checkpoint_every > 0, "--checkpoint-every must be at least 1");
    anyhow::ensure!(args.update_threads > 0, "--update-threads must be at least 1");
    args.select.validate()?;
    let mut cfg = ScenarioConfig {
        con_prob: args.con_prob,
        traffic: !args.clear_road,
        deadlock_steps: args.deadlock_steps,
        reward: match args.reward {
            EgoReward::Paper => RewardConfig::default(),
            EgoReward::Liu2022 => RewardConfig::liu2022(),
        },
        ..ScenarioConfig::default()
    };
    let social_policy = crate::drivers::use_social_set(
        &mut cfg,
        &args.social,
        args.inputs_dir(),
        args.seed,
        args.social_episode_prob,
        "the training episodes",
    )?;
    cfg.validate().context("scenario")?;
    let labels = (args.traits == TraitSource::Labels).then(|| {
        let stg = StgConfig {
            hidden: args.stg_hidden,
            graph_layers: args.stg_layers,
        };
        (stg, args.sup_lr, args.sup_steps)
    });
    // The label baseline infers traits with its own classifier, never a VAE.
    let vae = match labels {
        Some(_) => None,
        None => load_vae(args.inputs_dir(), &args.vae)?,
    };
    let mut tr = EgoTrainer::with_traits(args.hidden, vae, labels, args.ppo.lr, derive_seed(args.seed, 0x1417))?;
    // The classifier's supervised steps use the update's threads (they were
    // three quarters of `ego_ma2020`'s time on one core).
    if let Some(l) = tr.labels.as_mut() {
        l.threads = args.update_threads;
    }
    let ppo_cfg = args
        .ppo
        .config(args.update_threads, crate::train::ppo_args::DEFAULT_VALUE_CLIP);
    let per_update = (args.envs * args.steps) as u64;
    let total_updates = args.samples.div_ceil(per_update);

    let mut meta = ResumeMeta {
        updates: 0,
        samples: 0,
        wall_time_s: 0.0,
        adam_t: 0,
        label_adam_t: 0,
        history: Vec::new(),
        selection: Selection::default(),
        target_samples: None,
        seed: None,
    };
    if !args.fresh
        && let Some(m) = load_resume(&args.checkpoints, &args.name, &mut tr)?
    {
        eprintln!(
            "resuming `{}` from update {} ({} samples)",
            args.name, m.updates, m.samples
        );
        meta = m;
    }
    if meta.updates > 0
        && meta.history.is_empty()
        && let Ok((m, _)) = checkpoint::read(&args.checkpoints, &args.name)
    {
        // A resume state from before the history was kept: its first run's
        // command is the one in the checkpoint's manifest.
        meta.history.push((0, m.command));
    }
    meta.history.push((meta.updates, checkpoint::command_line()));
    meta.target_samples = Some(args.samples);
    meta.seed = Some(args.seed);
    let csv_path = args.reports.join(format!("{}_train.csv", args.name));
    let mut header = vec![
        "update",
        "samples",
        "wall_s",
        "samples_per_s",
        "episodes",
        "success",
        "collision",
        "timeout",
        "ep_return",
        "policy_loss",
        "value_loss",
        "entropy",
        "approx_kl",
        "clip_frac",
        "grad_norm",
        "lr",
    ];
    if tr.labels.is_some() {
        header.extend(ma2020::CSV_COLUMNS);
    }
    if meta.updates > 0 {
        plot::truncate_csv(&csv_path, meta.updates as f64)?;
    }
    let mut log = CsvLog::open(&csv_path, &header, meta.updates > 0)?;
    let mut col = EgoCollector::sharded(
        cfg.clone(),
        args.envs,
        args.hidden,
        derive_seed(args.seed, meta.updates),
        args.rollout_shards,
        args.rollout_threads,
        args.steps,
    )?;
    if let Some(first) = social_policy {
        let mut first = Some(first);
        col = col.with_social(|s| match first.take() {
            Some(p) => Ok(p),
            None => crate::drivers::shard_social_policy(&args.social, args.inputs_dir(), args.seed, s),
        })?;
    }
    if let Some(infer) = &tr.model.infer {
        col.record_labels(args.steps, infer.state_dim());
    }
    let mut rollout = Rollout::new(args.steps, args.envs, EGO_OBS_DIM, MAX_SOCIAL * LATENT_DIM, args.hidden);
    let mut rng = Rng::new(derive_seed(args.seed ^ 0x9090, meta.updates));
    let bar = progress::bar_from(args.quiet, args.samples, meta.samples);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} samples  {per_sec}  eta {eta}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    let wall0 = meta.wall_time_s;
    let mut recent: Vec<(Outcome, u32, f64)> = Vec::new();
    let (mut ppo_s, mut sup_s) = (0.0, 0.0);
    while meta.updates < total_updates {
        let net = tr.rollout_net()?;
        col.collect(&net, &tr.model, &mut rollout)?;
        rollout.compute_gae(ppo_cfg.gamma, ppo_cfg.lambda);
        let frac = meta.updates as f64 / total_updates as f64;
        tr.opt.lr = args.ppo.lr * (1.0 - frac);
        let policy = &tr.model.policy;
        let t_ppo = Instant::now();
        let stats: UpdateStats = ppo::update(
            policy,
            &tr.vars,
            &mut tr.opt,
            &rollout,
            &ppo_cfg,
            &|obs, extra| ego_inputs(obs, extra),
            None,
            &mut rng,
        )?;
        let t_sup = Instant::now();
        ppo_s += (t_sup - t_ppo).as_secs_f64();
        let sup = match (tr.labels.as_mut(), tr.model.infer.as_ref(), col.labels.as_mut()) {
            (Some(learner), Some(infer), Some(rec)) => Some(learner.update(infer, &rollout, rec)?),
            _ => None,
        };
        sup_s += t_sup.elapsed().as_secs_f64();
        meta.updates += 1;
        meta.samples += per_update;
        meta.adam_t = tr.opt.t;
        meta.label_adam_t = tr.labels.as_ref().map_or(0, |l| l.opt.t);
        meta.wall_time_s = wall0 + start.elapsed().as_secs_f64();
        recent.append(&mut col.finished);
        let window = 200;
        if recent.len() > window {
            recent.drain(..recent.len() - window);
        }
        let n = recent.len().max(1) as f64;
        let rate = |f: fn(&Outcome) -> bool| recent.iter().filter(|e| f(&e.0)).count() as f64 / n;
        let (succ, coll, tout) = (
            rate(|o| *o == Outcome::Success),
            rate(|o| o.is_failure()),
            rate(|o| *o == Outcome::Timeout),
        );
        let ret = recent.iter().map(|e| e.2).sum::<f64>() / n;
        let sps = (meta.samples as f64) / meta.wall_time_s.max(1e-9);
        let mut row = vec![
            meta.updates as f64,
            meta.samples as f64,
            meta.wall_time_s,
            sps,
            recent.len() as f64,
            succ,
            coll,
            tout,
            ret,
            stats.policy_loss as f64,
            stats.value_loss as f64,
            stats.entropy as f64,
            stats.approx_kl as f64,
            stats.clip_frac as f64,
            stats.grad_norm as f64,
            tr.opt.lr,
        ];
        if let Some(s) = sup {
            row.extend([s.loss as f64, s.accuracy as f64]);
        }
        log.row(&row)?;
        bar.set_position(meta.samples.min(args.samples));
        bar.set_message(format!(
            "success {succ:.2} collision {coll:.2} timeout {tout:.2} H {:.2}",
            stats.entropy
        ));
        if meta.updates.is_multiple_of(args.checkpoint_every as u64) || meta.updates == total_updates {
            // With selection, the last weights are not what the run ships:
            // a checkpoint of them at the full budget would pass for finished.
            if !(args.select.active() && meta.updates == total_updates) {
                write_checkpoint(args, &tr, &meta, serde_json::Value::Null)?;
            }
            save_resume(&args.checkpoints, &args.name, &tr, &meta)?;
        }
        if args.select.due(meta.updates, total_updates) {
            let (vcfg, mut vsocial) = validation_set(args, &cfg)?;
            let (r, _) = greedy_eval_with(
                args,
                &tr,
                &vcfg,
                match vsocial.as_mut() {
                    Some(p) => Some(p.as_mut()),
                    None => None,
                },
                args.select.select_episodes,
                VALIDATION_SEED_BASE,
            )?;
            let c = Candidate::from_result(meta.updates, meta.samples, &r);
            let previous = meta.selection.best().map(|b| b.updates);
            let best = meta.selection.record(c.clone());
            // The new weights first, then the state that names them, then
            // the old weights: a kill at any point leaves a state whose best
            // candidate's file exists.
            if best {
                let file = selection::weights_path(&args.checkpoints, &args.name, c.updates);
                selection::save_weights(&file, &tr.vars)?;
            }
            save_resume(&args.checkpoints, &args.name, &tr, &meta)?;
            if best {
                selection::remove_others(&args.checkpoints, &args.name, Some(c.updates))?;
            }
            progress::println(
                &bar,
                format!(
                    "validation after update {} ({} samples, {} episodes): success {:.3} collision {:.3} timeout {:.3}{}",
                    c.updates,
                    c.samples,
                    args.select.select_episodes,
                    c.success,
                    c.collision,
                    c.timeout,
                    if best {
                        " (best so far)".to_string()
                    } else {
                        format!(" (best: update {})", previous.unwrap_or(0))
                    }
                ),
            );
        }
    }
    bar.finish();
    eprintln!(
        "trained {} samples in {:.0} s ({:.0} samples/s; sim {:.0} s, inference {:.0} s, PPO {:.0} s, classifier {:.0} s this run)",
        meta.samples,
        meta.wall_time_s,
        meta.samples as f64 / meta.wall_time_s.max(1e-9),
        col.sim_s,
        col.infer_s,
        ppo_s,
        sup_s
    );
    plot_curves(
        &csv_path,
        &args.reports.join(format!("{}_train.png", args.name)),
        &args.name,
    )?;
    if args.select.active() {
        let best = meta
            .selection
            .best()
            .ok_or_else(|| anyhow::anyhow!("checkpoint selection scored no candidate (is --samples too small?)"))?;
        selection::load_weights(
            &selection::weights_path(&args.checkpoints, &args.name, best.updates),
            &tr.vars,
        )
        .context("restoring the selected weights")?;
        eprintln!(
            "shipping the weights after update {} of {} (validation success {:.3} collision {:.3} over {} episodes)",
            best.updates, meta.updates, best.success, best.collision, args.select.select_episodes
        );
    }
    let evaluation = if args.eval_episodes > 0 {
        let (r, accuracy) = greedy_eval(args, &tr, &idm_eval_config(&cfg), args.eval_episodes, EVAL_SEED_BASE)?;
        if let Some(a) = accuracy {
            eprintln!("held-out trait inference accuracy: {a:.4}");
        }
        println!("{}", r.table(&args.name, "idm"));
        let mut ev = serde_json::json!({ "social": "idm", "con_prob": args.con_prob, "result": r });
        if let Some(a) = accuracy {
            ev["trait_labels"] = serde_json::json!("inferred (argmax of the classifier)");
            ev["heldout_infer_accuracy"] = serde_json::json!(a);
        }
        ev
    } else {
        serde_json::Value::Null
    };
    write_checkpoint(args, &tr, &meta, evaluation)?;
    Ok(())
}

/// The scenario of evaluations: IDM traffic, as [L] reports (`cross-eval`
/// covers the learned sets), with a deadlock counted as the timeout it
/// would become.
fn idm_eval_config(cfg: &ScenarioConfig) -> ScenarioConfig {
    ScenarioConfig {
        social: Default::default(),
        social_episode_prob: 1.0,
        deadlock_steps: 0,
        ..cfg.clone()
    }
}

/// The greedy policy of `tr` over `episodes` episodes of `cfg` from seed
/// base `seed`. A label-inferring ego runs on its inferred labels, and the
/// classifier's accuracy on these episodes comes back beside the result.
fn greedy_eval(
    args: &TrainEgoArgs,
    tr: &EgoTrainer,
    cfg: &ScenarioConfig,
    episodes: usize,
    seed: u64,
) -> Result<(eval::EvalResult, Option<f64>)> {
    greedy_eval_with(args, tr, cfg, None, episodes, seed)
}

/// [`greedy_eval`] with learned social cars driven by `social` where `cfg`
/// makes them.
fn greedy_eval_with(
    args: &TrainEgoArgs,
    tr: &EgoTrainer,
    cfg: &ScenarioConfig,
    social: Option<&mut dyn Policy>,
    episodes: usize,
    seed: u64,
) -> Result<(eval::EvalResult, Option<f64>)> {
    let mut ego = LearnedEgo::from_model(&args.name, tr.cfg.clone(), tr.model.clone(), Sampling::Greedy);
    if tr.labels.is_some() {
        anyhow::ensure!(
            social.is_none(),
            "the label baseline trains and validates on IDM traffic only"
        );
        let (r, a) = ma2020::evaluate_with_accuracy(cfg, &mut ego, episodes, seed)?;
        Ok((r, Some(a)))
    } else {
        Ok((eval::evaluate(cfg, &mut ego, social, episodes, seed, 50, |_| {})?, None))
    }
}

/// The validation episodes of checkpoint selection: drawn from the ego's own
/// training distribution (`cfg`: IDM traffic for the baselines, the IDM /
/// learned mix of `--social` for the robust egos), ended by the evaluation's
/// rules (no deadlock cut), with the learned cars' actions sampled from a
/// generator of the validation's own, fresh for every candidate so that all
/// candidates meet the same cars. An IDM-trained ego gets exactly the
/// episodes of the IDM evaluation scenario.
pub fn validation_set(args: &TrainEgoArgs, cfg: &ScenarioConfig) -> Result<(ScenarioConfig, Option<Box<dyn Policy>>)> {
    if args.social == "idm" {
        return Ok((idm_eval_config(cfg), None));
    }
    let mut vcfg = ScenarioConfig {
        deadlock_steps: 0,
        ..cfg.clone()
    };
    let policy = crate::drivers::use_social_set(
        &mut vcfg,
        &args.social,
        args.inputs_dir(),
        VALIDATION_SEED_BASE,
        args.social_episode_prob,
        "the validation episodes",
    )?;
    Ok((vcfg, policy))
}

fn write_checkpoint(
    args: &TrainEgoArgs,
    tr: &EgoTrainer,
    meta: &ResumeMeta,
    evaluation: serde_json::Value,
) -> Result<()> {
    // The label baseline never uses a VAE, whatever `--vae` says.
    let vae_note = if tr.labels.is_some() { "none" } else { args.vae.as_str() };
    let heldout_accuracy = evaluation["heldout_infer_accuracy"].as_f64();
    let manifest = Manifest {
        name: args.name.clone(),
        kind: "ego".into(),
        model: serde_json::to_value(&tr.cfg)?,
        command: checkpoint::command_line(),
        git_rev: checkpoint::git_rev(),
        seed: args.seed,
        samples: meta.samples,
        wall_time_s: meta.wall_time_s,
        evaluation,
        notes: serde_json::json!({
            "social": args.social,
            "social_episode_prob": if args.social == "idm" { serde_json::Value::Null } else { args.social_episode_prob.into() },
            "con_prob": args.con_prob,
            "deadlock_steps": args.deadlock_steps,
            "reward": format!("{:?}", args.reward).to_lowercase(),
            "vae": vae_note,
            "inputs": args.inputs_dir().display().to_string(),
            "traits": ma2020::notes(args, tr, heldout_accuracy),
            "updates": meta.updates,
            "envs": args.envs,
            "rollout_steps": args.steps,
            "lr": args.ppo.lr,
            "update_threads": args.update_threads,
            "rollout_threads": args.rollout_threads,
            "rollout_shards": effective_shards(args.rollout_shards, args.envs),
            "history": meta.history,
            "selection": if args.select.active() {
                serde_json::json!({
                    "what": "the shipped weights are the candidate with the highest validation success (then fewest collisions), scored on seeded episodes of the ego's own training distribution from a base that training and the held-out evaluation never use; `evaluation` is of these weights",
                    "distribution": validation_note(args),
                    "from_fraction": args.select.select_from,
                    "every_updates": args.select.select_every,
                    "episodes": args.select.select_episodes,
                    "seed_base": VALIDATION_SEED_BASE,
                    "chosen": meta.selection.best(),
                    "candidates": meta.selection.candidates,
                })
            } else {
                serde_json::Value::Null
            },
            "history_note": "each entry: the update a run started at, and its command; a resumed run restarts the linear learning-rate schedule at its own position",
        }),
    };
    checkpoint::save(&args.checkpoints, &tr.varmap, &manifest)
}

/// Plots success/collision/timeout and return from a training CSV.
pub fn plot_curves(csv: &Path, png: &Path, title: &str) -> Result<()> {
    let (header, rows) = plot::read_csv(csv)?;
    let col = |name: &str| -> Result<usize> {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| anyhow::anyhow!("{} lacks column {name}", csv.display()))
    };
    let (s, c, t, x) = (col("success")?, col("collision")?, col("timeout")?, col("samples")?);
    let pts = |k: usize| rows.iter().map(|r| (r[x] / 1e6, r[k])).collect::<Vec<_>>();
    if rows.is_empty() {
        bail!("no training rows in {}", csv.display());
    }
    plot::line_plot(
        png,
        &format!("{title}: outcomes of the last 200 training episodes"),
        "samples (millions)",
        "rate",
        &[
            Series {
                label: "success",
                points: pts(s),
                color: GREEN_700,
            },
            Series {
                label: "collision",
                points: pts(c),
                color: RED,
            },
            Series {
                label: "timeout",
                points: pts(t),
                color: BLUE,
            },
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(clap::Parser)]
    struct Wrap {
        #[command(flatten)]
        args: TrainEgoArgs,
    }

    #[test]
    fn only_a_run_of_the_same_budget_and_seed_cut_off_is_resumable() {
        let dir = tempfile::tempdir().unwrap();
        let write = |samples: u64, target: Option<u64>, seed: Option<u64>| {
            let meta = ResumeMeta {
                updates: samples / 64,
                samples,
                wall_time_s: 1.0,
                adam_t: 0,
                label_adam_t: 0,
                history: Vec::new(),
                selection: Selection::default(),
                target_samples: target,
                seed,
            };
            let (_, m) = crate::train::resume::paths(dir.path(), "e");
            std::fs::write(m, serde_json::to_string(&meta).unwrap()).unwrap();
        };
        assert!(!cut_off(dir.path(), "e", 1000, 51), "no state");
        write(640, Some(1000), Some(51));
        assert!(cut_off(dir.path(), "e", 1000, 51));
        assert!(!cut_off(dir.path(), "e", 2000, 51), "another budget");
        assert!(!cut_off(dir.path(), "e", 1000, 151), "another seed");
        write(1024, Some(1000), Some(51));
        assert!(!cut_off(dir.path(), "e", 1000, 51), "finished");
        write(640, None, None);
        assert!(
            !cut_off(dir.path(), "e", 1000, 51),
            "a state that does not say its recipe"
        );
        let (_, m) = crate::train::resume::paths(dir.path(), "e");
        std::fs::write(m, "{").unwrap();
        assert!(!cut_off(dir.path(), "e", 1000, 51), "unreadable");
    }

    fn parse(extra: &[&str]) -> TrainEgoArgs {
        use clap::Parser;
        let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/checkpoints");
        let argv = ["train-ego", "--deadlock-steps", "40", "--inputs", shipped];
        Wrap::try_parse_from(argv.iter().chain(extra)).unwrap().args
    }

    /// The training scenario of `args`, as `train_ego` builds it.
    fn training_config(args: &TrainEgoArgs) -> ScenarioConfig {
        let mut cfg = ScenarioConfig {
            deadlock_steps: args.deadlock_steps,
            ..ScenarioConfig::default()
        };
        crate::drivers::use_social_set(
            &mut cfg,
            &args.social,
            args.inputs_dir(),
            args.seed,
            args.social_episode_prob,
            "test",
        )
        .unwrap();
        cfg
    }

    #[test]
    fn validation_episodes_come_from_the_egos_own_training_distribution() {
        // A robust ego: the IDM / learned mix it trained on, learned cars
        // driven by a policy of the validation's own, no deadlock cut.
        let robust = parse(&["--social", "meta", "--social-episode-prob", "0.5"]);
        let train = training_config(&robust);
        assert!(train.social.learned_prob > 0.0 && train.deadlock_steps == 40);
        let (v, policy) = validation_set(&robust, &train).unwrap();
        assert!(policy.is_some(), "learned cars need their driver");
        assert_eq!(v.social, train.social);
        assert_eq!(v.social_episode_prob, 0.5);
        assert_eq!(v.deadlock_steps, 0);
        assert_eq!(
            ScenarioConfig {
                deadlock_steps: 40,
                ..v
            },
            train,
            "nothing else differs"
        );
        assert!(validation_note(&robust).contains("`meta` cars in a share 0.5"));
        // A baseline: IDM traffic, exactly the IDM evaluation scenario.
        let baseline = parse(&[]);
        let train = training_config(&baseline);
        let (v, policy) = validation_set(&baseline, &train).unwrap();
        assert!(policy.is_none());
        assert_eq!(v, idm_eval_config(&train));
        assert_eq!(v.social, ScenarioConfig::default().social);
        assert!(validation_note(&baseline).starts_with("IDM traffic"));
    }

    fn rollout_of(shards: usize, threads: usize) -> (Rollout, Vec<(Outcome, u32, f64)>) {
        let tr = EgoTrainer::new_seeded(16, None, 1e-3, 3).unwrap();
        let mut col = EgoCollector::sharded(ScenarioConfig::default(), 5, 16, 9, shards, threads, 40).unwrap();
        let mut r = Rollout::new(40, 5, EGO_OBS_DIM, MAX_SOCIAL * LATENT_DIM, 16);
        let net = tr.rollout_net().unwrap();
        // Two rollouts, so the second starts from carried-over states.
        col.collect(&net, &tr.model, &mut r).unwrap();
        col.collect(&net, &tr.model, &mut r).unwrap();
        (r, std::mem::take(&mut col.finished))
    }

    fn same(a: &Rollout, b: &Rollout) -> bool {
        a.obs == b.obs
            && a.extra == b.extra
            && a.actions == b.actions
            && a.logp == b.logp
            && a.values == b.values
            && a.rewards == b.rewards
            && a.dones == b.dones
            && a.keep == b.keep
            && a.h0 == b.h0
            && a.last_values == b.last_values
    }

    #[test]
    fn a_sharded_rollout_is_the_same_on_one_thread_and_on_two() {
        let (one, f1) = rollout_of(2, 1);
        let (two, f2) = rollout_of(2, 2);
        assert!(same(&one, &two), "two threads changed the rollout");
        assert_eq!(f1.len(), f2.len());
        // Shards are collected as separate batches of worlds: the shard
        // layout, unlike the thread count, is part of the result.
        let (single, _) = rollout_of(1, 2);
        assert!(!same(&single, &one));
        // Uneven shards (5 worlds in 3) and more threads than shards work too.
        let (three, _) = rollout_of(3, 4);
        assert!(three.rewards.iter().all(|r| r.is_finite()));
        // More shards than worlds: one world each.
        let col = EgoCollector::sharded(ScenarioConfig::default(), 2, 16, 9, 3, 1, 4).unwrap();
        assert_eq!(col.shards(), 2);
        assert!(EgoCollector::sharded(ScenarioConfig::default(), 2, 16, 9, 0, 1, 4).is_err());
    }
}
