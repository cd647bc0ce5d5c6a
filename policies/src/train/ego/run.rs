//! `train-ego` itself ([`train_ego`]): the loop of collecting a rollout,
//! updating, logging, checkpointing and validating, then shipping the
//! selected weights with their evaluation.

use super::args::{EgoReward, TrainEgoArgs, TraitSource, parse_beta_range};
use super::collect::{CollectorState, EgoCollector};
use super::curriculum::BetaCurriculum;
use super::ma2020;
use super::manifest::write_checkpoint;
use super::resume::{ResumeMeta, load_resume, save_resume};
use super::trainer::{EgoTrainer, load_vae};
use super::validation::{greedy_eval, greedy_eval_with, idm_eval_config, validation_set};
use crate::checkpoint;
use crate::eval::episodes::EVAL_SEED_BASE;
use crate::plot::{self, CsvLog};
use crate::progress;
use crate::train::ppo::{self, PpoConfig, UpdateStats};
use crate::train::resume;
use crate::train::rollout::Rollout;
use crate::train::selection::{self, Candidate, Selection, VALIDATION_SEED_BASE};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::time::Instant;
use tjunction_core::agents::Policy;
use tjunction_core::nets::inputs::{LATENT_DIM, ego_inputs};
use tjunction_core::nets::stg_infer::StgConfig;
use tjunction_core::obs::EGO_OBS_DIM;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{BetaDist, MAX_SOCIAL, Outcome, RewardConfig, ScenarioConfig};

/// Episodes the training log's outcome rates are taken over.
const RECENT_EPISODES: usize = 200;

/// Columns of the training CSV (the label baseline adds
/// [`ma2020::CSV_COLUMNS`]).
const CSV_HEADER: [&str; 16] = [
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

/// Runs `train-ego`.
pub fn train_ego(args: &TrainEgoArgs) -> Result<()> {
    check(args)?;
    let (cfg, social_policy) = training_scenario(args)?;
    let curriculum = BetaCurriculum::from_args(args, &cfg)?;
    let mut tr = new_trainer(args)?;
    let ppo_cfg = args
        .ppo
        .config(args.update_threads, crate::train::ppo_args::DEFAULT_VALUE_CLIP);
    let per_update = (args.envs * args.steps) as u64;
    let total_updates = args.samples.div_ceil(per_update);
    let (mut meta, saved_run) = resume_or_start(args, &mut tr)?;
    let csv_path = args.reports.join(format!("{}_train.csv", args.name));
    let mut log = open_log(&csv_path, &tr, &meta)?;
    let mut col = new_collector(args, &cfg, &tr, &meta, social_policy)?;
    let mut rollout = Rollout::new(args.steps, args.envs, EGO_OBS_DIM, MAX_SOCIAL * LATENT_DIM, args.hidden);
    let mut rng = Rng::new(derive_seed(args.seed ^ 0x9090, meta.updates));
    let mut recent = RecentEpisodes::default();
    match saved_run {
        Some(bytes) => {
            let run: RunState = resume::decode(&bytes, &args.name)?;
            col.set_state(run.collector)
                .with_context(|| format!("resuming `{}`", args.name))?;
            rng = run.ppo_rng;
            recent.0 = run.recent;
        }
        None if meta.updates > 0 => eprintln!(
            "warning: the resume state of `{}` holds no run state (it predates them, or a driver could not save its state): its worlds and samplers start afresh, \
             so this run will not end with the weights of one never stopped",
            args.name
        ),
        None => {}
    }
    let bar = progress::bar_from(args.quiet, args.samples, meta.samples);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} samples  {per_sec}  eta {eta}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    let wall0 = meta.wall_time_s;
    let mut times = UpdateTimes::default();
    let mut warned = false;
    while meta.updates < total_updates {
        let frac = meta.updates as f64 / total_updates as f64;
        if let Some(c) = &curriculum {
            // Set at every update from its number alone, so a resumed run
            // draws as one never stopped.
            col.set_beta_dist(&c.at(frac))?;
        }
        let (stats, sup) = update(
            args,
            &mut tr,
            &mut col,
            &mut rollout,
            &ppo_cfg,
            frac,
            &mut rng,
            &mut times,
        )?;
        meta.updates += 1;
        meta.samples += per_update;
        meta.adam_t = tr.opt.t;
        meta.label_adam_t = tr.labels.as_ref().map_or(0, |l| l.opt.t);
        meta.wall_time_s = wall0 + start.elapsed().as_secs_f64();
        recent.add(&mut col.finished);
        log_update(args, &tr, &meta, &stats, sup, &recent, &mut log, &bar)?;
        let checkpoint_due = meta.updates.is_multiple_of(args.checkpoint_every as u64) || meta.updates == total_updates;
        let validation_due = args.select.due(meta.updates, total_updates);
        if !(checkpoint_due || validation_due) {
            continue;
        }
        let state = col.state().map(|collector| RunState {
            collector,
            ppo_rng: rng.clone(),
            recent: recent.0.clone(),
        });
        let run = resume::encode_or_warn(state, &args.name, &mut warned)?;
        if checkpoint_due {
            // With selection, the last weights are not what the run ships:
            // a checkpoint of them at the full budget would pass for finished.
            if !(args.select.active() && meta.updates == total_updates) {
                write_checkpoint(args, &tr, &meta, serde_json::Value::Null)?;
            }
            save_resume(&args.checkpoints, &args.name, &tr, &meta, run.as_deref())?;
        }
        if validation_due {
            validate(args, &cfg, &tr, &mut meta, &bar, run.as_deref())?;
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
        times.ppo_s,
        times.sup_s
    );
    plot::plot_curves(
        &csv_path,
        &args.reports.join(format!("{}_train.png", args.name)),
        &args.name,
    )?;
    if args.select.active() {
        restore_selected(args, &tr, &meta)?;
    }
    let evaluation = final_evaluation(args, &cfg, &tr)?;
    write_checkpoint(args, &tr, &meta, evaluation)?;
    Ok(())
}

/// Refuses options no run can use.
fn check(args: &TrainEgoArgs) -> Result<()> {
    anyhow::ensure!(
        args.envs >= 2 && args.steps >= 2,
        "--envs and --steps must be at least 2"
    );
    anyhow::ensure!(args.samples > 0, "--samples must be positive");
    anyhow::ensure!(args.checkpoint_every > 0, "--checkpoint-every must be at least 1");
    anyhow::ensure!(args.update_threads > 0, "--update-threads must be at least 1");
    args.select.validate()
}

/// The training scenario of `args`, and the driver of its learned cars if
/// it has any.
pub(crate) fn training_scenario(args: &TrainEgoArgs) -> Result<(ScenarioConfig, Option<Box<dyn Policy>>)> {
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
    if let Some(fail) = args.fail_reward {
        anyhow::ensure!(
            fail.is_finite() && fail <= 0.0,
            "--fail-reward must be finite and at most 0, got {fail}"
        );
        cfg.reward.fail = fail;
    }
    let social_policy = crate::drivers::use_social_set(
        &mut cfg,
        &args.social,
        args.inputs_dir(),
        args.seed,
        args.social_episode_prob,
        "the training episodes",
    )?;
    apply_learned_car_prob(args, &mut cfg)?;
    apply_blind_car_prob(args, &mut cfg)?;
    apply_social_beta(args, &mut cfg)?;
    cfg.validate().context("scenario")?;
    Ok((cfg, social_policy))
}

/// Sets `--learned-car-prob` on `cfg`, whose learned set is already chosen.
fn apply_learned_car_prob(args: &TrainEgoArgs, cfg: &mut ScenarioConfig) -> Result<()> {
    if let Some(p) = learned_set_prob(args, "--learned-car-prob", args.learned_car_prob)? {
        cfg.social.learned_prob = p;
    }
    Ok(())
}

/// Sets `--blind-car-prob` on `cfg`, whose learned set is already chosen.
fn apply_blind_car_prob(args: &TrainEgoArgs, cfg: &mut ScenarioConfig) -> Result<()> {
    if let Some(p) = learned_set_prob(args, "--blind-car-prob", args.blind_car_prob)? {
        cfg.blind_prob = p;
    }
    Ok(())
}

/// The value of `flag`, a per-car probability of a learned `--social` set:
/// in [0, 1], and refused with IDM traffic, which has no learned car.
fn learned_set_prob(args: &TrainEgoArgs, flag: &str, p: Option<f64>) -> Result<Option<f64>> {
    let Some(p) = p else {
        return Ok(None);
    };
    anyhow::ensure!((0.0..=1.0).contains(&p), "{flag} must be in [0, 1], got {p}");
    anyhow::ensure!(args.social != "idm", "{flag} needs a learned --social set (got `idm`)");
    Ok(Some(p))
}

/// Sets `--social-beta` on `cfg`, whose learned set is already chosen.
fn apply_social_beta(args: &TrainEgoArgs, cfg: &mut ScenarioConfig) -> Result<()> {
    let Some(range) = args.social_beta.as_deref() else {
        return Ok(());
    };
    let (lo, hi) = parse_beta_range(range)?;
    // The meta-policy sets draw β from an interval; an A2C set's β is one of
    // its integers and picks the driver of each car.
    anyhow::ensure!(
        matches!(cfg.social.beta, BetaDist::Uniform { .. }),
        "--social-beta needs a meta-policy --social set (meta, meta_wo_guides, meta_u-3_3), got `{}`: \
         an A2C set's β picks the driver of each car",
        args.social
    );
    cfg.social.beta = BetaDist::Uniform { lo, hi };
    Ok(())
}

/// A fresh model and optimisers with the trait source of `args`.
fn new_trainer(args: &TrainEgoArgs) -> Result<EgoTrainer> {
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
    Ok(tr)
}

/// The run's bookkeeping: restored with the weights from a resume state
/// (unless `--fresh`), else new; either way with this invocation added to
/// its history and its recipe recorded.
fn resume_or_start(args: &TrainEgoArgs, tr: &mut EgoTrainer) -> Result<(ResumeMeta, Option<Vec<u8>>)> {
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
    let mut run = None;
    if !args.fresh
        && let Some((m, r)) = load_resume(&args.checkpoints, &args.name, tr)?
    {
        eprintln!(
            "resuming `{}` from update {} ({} samples)",
            args.name, m.updates, m.samples
        );
        meta = m;
        run = r;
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
    Ok((meta, run))
}

/// The training CSV, cut back to the resumed update.
fn open_log(csv_path: &Path, tr: &EgoTrainer, meta: &ResumeMeta) -> Result<CsvLog> {
    let mut header = CSV_HEADER.to_vec();
    if tr.labels.is_some() {
        header.extend(ma2020::CSV_COLUMNS);
    }
    if meta.updates > 0 {
        plot::truncate_csv(csv_path, meta.updates as f64)?;
    }
    CsvLog::open(csv_path, &header, meta.updates > 0)
}

/// The rollout collector, seeded for the update the run is at, with the
/// learned cars' drivers (the first shard gets `social_policy`).
fn new_collector(
    args: &TrainEgoArgs,
    cfg: &ScenarioConfig,
    tr: &EgoTrainer,
    meta: &ResumeMeta,
    social_policy: Option<Box<dyn Policy>>,
) -> Result<EgoCollector> {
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
    Ok(col)
}

/// Time spent in this invocation's updates (s).
#[derive(Default)]
struct UpdateTimes {
    ppo_s: f64,
    sup_s: f64,
}

/// One update: a rollout, its advantages, the PPO step at the learning rate
/// of fraction `frac` of the run, and the label baseline's classifier steps.
#[allow(clippy::too_many_arguments)]
fn update(
    args: &TrainEgoArgs,
    tr: &mut EgoTrainer,
    col: &mut EgoCollector,
    rollout: &mut Rollout,
    ppo_cfg: &PpoConfig,
    frac: f64,
    rng: &mut Rng,
    times: &mut UpdateTimes,
) -> Result<(UpdateStats, Option<ma2020::SupStats>)> {
    let net = tr.rollout_net()?;
    col.collect(&net, &tr.model, rollout)?;
    rollout.compute_gae(ppo_cfg.gamma, ppo_cfg.lambda);
    tr.opt.lr = args.ppo.lr * (1.0 - frac);
    let t_ppo = Instant::now();
    let stats = ppo::update(
        &tr.model.policy,
        &tr.vars,
        &mut tr.opt,
        rollout,
        ppo_cfg,
        &|obs, extra| ego_inputs(obs, extra),
        None,
        rng,
    )?;
    let t_sup = Instant::now();
    times.ppo_s += (t_sup - t_ppo).as_secs_f64();
    let sup = match (tr.labels.as_mut(), tr.model.infer.as_ref(), col.labels.as_mut()) {
        (Some(learner), Some(infer), Some(rec)) => Some(learner.update(infer, rollout, rec)?),
        _ => None,
    };
    times.sup_s += t_sup.elapsed().as_secs_f64();
    Ok((stats, sup))
}

/// What decides the run from an update boundary on besides the weights and
/// the optimisers: the collector's state, the minibatch sampler and the
/// log's window of recent episodes.
#[derive(serde::Serialize, serde::Deserialize)]
struct RunState {
    collector: CollectorState,
    ppo_rng: Rng,
    recent: Vec<(Outcome, u32, f64)>,
}

/// The last [`RECENT_EPISODES`] training episodes: (outcome, steps, return).
#[derive(Default)]
struct RecentEpisodes(Vec<(Outcome, u32, f64)>);

impl RecentEpisodes {
    /// Takes the episodes ended since the last update.
    fn add(&mut self, finished: &mut Vec<(Outcome, u32, f64)>) {
        self.0.append(finished);
        if self.0.len() > RECENT_EPISODES {
            self.0.drain(..self.0.len() - RECENT_EPISODES);
        }
    }

    /// Success, collision and timeout rates, and the mean return.
    fn rates(&self) -> (f64, f64, f64, f64) {
        let n = self.0.len().max(1) as f64;
        let rate = |f: fn(&Outcome) -> bool| self.0.iter().filter(|e| f(&e.0)).count() as f64 / n;
        (
            rate(|o| *o == Outcome::Success),
            rate(|o| o.is_failure()),
            rate(|o| *o == Outcome::Timeout),
            self.0.iter().map(|e| e.2).sum::<f64>() / n,
        )
    }
}

/// One row of the training CSV and the progress bar's message.
#[allow(clippy::too_many_arguments)]
fn log_update(
    args: &TrainEgoArgs,
    tr: &EgoTrainer,
    meta: &ResumeMeta,
    stats: &UpdateStats,
    sup: Option<ma2020::SupStats>,
    recent: &RecentEpisodes,
    log: &mut CsvLog,
    bar: &ProgressBar,
) -> Result<()> {
    let (succ, coll, tout, ret) = recent.rates();
    let sps = (meta.samples as f64) / meta.wall_time_s.max(1e-9);
    let mut row = vec![
        meta.updates as f64,
        meta.samples as f64,
        meta.wall_time_s,
        sps,
        recent.0.len() as f64,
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
    Ok(())
}

/// Scores the weights now on the validation episodes and keeps them if they
/// are the best so far.
fn validate(
    args: &TrainEgoArgs,
    cfg: &ScenarioConfig,
    tr: &EgoTrainer,
    meta: &mut ResumeMeta,
    bar: &ProgressBar,
    run: Option<&[u8]>,
) -> Result<()> {
    let (vcfg, mut vsocial) = validation_set(args, cfg)?;
    let (r, _) = greedy_eval_with(
        args,
        tr,
        &vcfg,
        match vsocial.as_mut() {
            Some(p) => Some(p.as_mut()),
            None => None,
        },
        args.select.select_episodes,
        VALIDATION_SEED_BASE,
    )?;
    let c = Candidate::from_result(meta.updates, meta.samples, &r);
    let previous = meta
        .selection
        .best(args.select.select_collision_weight)
        .map(|b| b.updates);
    let best = meta.selection.record(c.clone(), args.select.select_collision_weight);
    // The new weights first, then the state that names them, then the old
    // weights: a kill at any point leaves a state whose best candidate's
    // file exists.
    if best {
        let file = selection::weights_path(&args.checkpoints, &args.name, c.updates);
        selection::save_weights(&file, &tr.vars)?;
    }
    save_resume(&args.checkpoints, &args.name, tr, meta, run)?;
    if best {
        selection::remove_others(&args.checkpoints, &args.name, Some(c.updates))?;
    }
    progress::println(
        bar,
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
    Ok(())
}

/// Loads the weights that checkpoint selection chose.
fn restore_selected(args: &TrainEgoArgs, tr: &EgoTrainer, meta: &ResumeMeta) -> Result<()> {
    let best = meta
        .selection
        .best(args.select.select_collision_weight)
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
    Ok(())
}

/// The held-out IDM evaluation of the shipped weights, for the manifest
/// (null with `--eval-episodes 0`).
fn final_evaluation(args: &TrainEgoArgs, cfg: &ScenarioConfig, tr: &EgoTrainer) -> Result<serde_json::Value> {
    if args.eval_episodes == 0 {
        return Ok(serde_json::Value::Null);
    }
    let (r, accuracy) = greedy_eval(args, tr, &idm_eval_config(cfg), args.eval_episodes, EVAL_SEED_BASE)?;
    if let Some(a) = accuracy {
        eprintln!("held-out trait inference accuracy: {a:.4}");
    }
    println!("{}", r.table(&args.name, "idm"));
    let mut ev = serde_json::json!({ "social": "idm", "con_prob": args.con_prob, "result": r });
    if let Some(a) = accuracy {
        ev["trait_labels"] = serde_json::json!("inferred (argmax of the classifier)");
        ev["heldout_infer_accuracy"] = serde_json::json!(a);
    }
    Ok(ev)
}
