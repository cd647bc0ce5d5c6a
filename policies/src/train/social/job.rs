//! One social training stage (`run_job`): its model and optimiser,
//! resumed where a killed run stopped, the loop of collecting finished
//! episodes and updating, the training log, and the checkpoint with its
//! manifest and training-window evaluation.

use super::args::SocialCommon;
use super::collect::{GuideMatch, SocialCollector, SocialCollectorState, Teacher, cond_width};
use super::meta;
use super::resume::SocialResume;
use crate::checkpoint;
use crate::drivers::load_ego;
use crate::plot::{self, CsvLog, Series};
use crate::progress;
use crate::train::adam::Adam;
use crate::train::ppo::PpoConfig;
use crate::train::ppo::{self, UpdateStats};
use crate::train::rollout::Rollout;
use crate::train::vars::{detached_net, trainable};
use anyhow::{Context, Result};
use candle_core::{D, DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use indicatif::{ProgressBar, ProgressStyle};
use plotters::style::full_palette::{BLUE, RED};
use std::time::Instant;
use tjunction_core::agents::learned_social::SocialModelConfig;
use tjunction_core::nets::inputs::{social_config, social_inputs};
use tjunction_core::nets::manifest::Manifest;
use tjunction_core::nets::policy_net::{HeadKind, PolicyNet};
use tjunction_core::obs::SOCIAL_OBS_DIM;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::BetaDist;
use tjunction_core::sim::{Outcome, RewardConfig, ScenarioConfig, SocialMix};

/// Car lives kept for the final training-window evaluation.
const KEEP_LIVES: usize = 4000;
/// Car lives the logged mean return is taken over.
const LOG_LIVES: usize = 500;
/// Ego episodes the logged outcome rates are taken over.
const KEEP_OUTCOMES: usize = 200;

/// Columns of a social stage's training CSV.
const CSV_HEADER: [&str; 15] = [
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

/// One training stage.
pub(crate) struct Job {
    pub(crate) name: String,
    pub(crate) kind: &'static str,
    pub(crate) heads: HeadKind,
    pub(crate) beta: BetaDist,
    pub(crate) a2c_beta: Option<f64>,
    pub(crate) samples: u64,
    /// Rollout length.
    pub(crate) steps: usize,
    pub(crate) lr: f64,
    pub(crate) ppo: PpoConfig,
    /// The entropy bonus at the end of the run (the bonus moves linearly
    /// from `ppo.entropy_coef` to it).
    pub(crate) entropy_final: f32,
    pub(crate) teacher: Option<(PolicyNet, f64, f64)>,
    pub(crate) seed: u64,
    pub(crate) notes: serde_json::Value,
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

/// A stage's network, its variables and their optimiser.
struct Model {
    config: SocialModelConfig,
    varmap: VarMap,
    net: PolicyNet,
    vars: Vec<Var>,
    opt: Adam,
}

/// Trains one stage to its budget (resuming a cut-off run unless `--fresh`).
pub(crate) fn run_job(c: &SocialCommon, job: Job) -> Result<StageSummary> {
    check(c, &job)?;
    let cfg = scenario(c, &job)?;
    let mut m = new_model(c, &job)?;
    let (mut state, saved_run) = resume_or_start(c, &job, &mut m)?;
    // A resumed run without a saved run state draws new episodes and
    // minibatches: the same seeds would replay the first run's.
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
    match saved_run {
        Some(bytes) => {
            let run: RunState = crate::train::resume::decode(&bytes, &job.name)?;
            col.set_state(run.collector)
                .with_context(|| format!("resuming `{}`", job.name))?;
            rng = run.ppo_rng;
        }
        None if state.updates > 0 => eprintln!(
            "warning: the resume state of `{}` holds no run state (it predates them, or a driver could not save its state): its worlds and samplers start afresh, \
             so this run will not end with the weights of one never stopped",
            job.name
        ),
        None => {}
    }
    let csv_path = c.reports.join(format!("{}_train.csv", job.name));
    if state.updates > 0 {
        // Rows a killed run wrote after its last resume state go.
        plot::truncate_csv(&csv_path, state.updates as f64)?;
    }
    let mut log = CsvLog::open(&csv_path, &CSV_HEADER, state.updates > 0)?;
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
    let mut warned = false;
    let start = Instant::now();
    let wall_before = state.wall_time_s;
    while state.samples < job.samples {
        let t0 = Instant::now();
        let rnet = detached_net(&m.varmap, &m.config.policy, "policy")?;
        state.samples += col.collect_episodes(&rnet, &mut rollout, job.ppo.gamma, job.ppo.lambda, c.ego_reward)?;
        let t1 = Instant::now();
        state.rollout_s += (t1 - t0).as_secs_f64();
        let progress = (state.samples as f64 / job.samples as f64).min(1.0);
        m.opt.lr = job.lr * (1.0 - progress).max(0.02);
        ppo_cfg.entropy_coef = job.ppo.entropy_coef + (job.entropy_final - job.ppo.entropy_coef) * progress as f32;
        let stats = ppo::update(
            &m.net,
            &m.vars,
            &mut m.opt,
            &rollout,
            &ppo_cfg,
            &inputs,
            job.teacher.is_some().then_some(&reg as &ppo::ExtraLossFn),
            &mut rng,
        )?;
        state.update_s += t1.elapsed().as_secs_f64();
        state.updates += 1;
        state.lives.append(&mut col.lives);
        state.outcomes.append(&mut col.ego_outcomes);
        state.wall_time_s = wall_before + start.elapsed().as_secs_f64();
        log_update(
            &mut state,
            &stats,
            m.opt.lr,
            std::mem::take(&mut col.shared_credit),
            &mut log,
            &bar,
            job.samples,
        )?;
        if state.updates.is_multiple_of(c.checkpoint_every as u64) {
            let run = run_state(&col, &rng, &job.name, &mut warned)?;
            save(c, &job, &m, &mut state, serde_json::Value::Null, run.as_deref())?;
        }
    }
    bar.finish_and_clear();
    state.wall_time_s = wall_before + start.elapsed().as_secs_f64();
    let run = run_state(&col, &rng, &job.name, &mut warned)?;
    finish(c, &job, &m, &mut state, &csv_path, run.as_deref())
}

/// What decides a stage from an update boundary on besides the weights and
/// Adam's moments: the collector's state and the minibatch sampler.
#[derive(serde::Serialize, serde::Deserialize)]
struct RunState {
    collector: SocialCollectorState,
    ppo_rng: Rng,
}

/// The run's state now, encoded for the resume state (`None` if the ego
/// cannot save its state).
fn run_state(col: &SocialCollector, rng: &Rng, name: &str, warned: &mut bool) -> Result<Option<Vec<u8>>> {
    let state = col.state().map(|collector| RunState {
        collector,
        ppo_rng: rng.clone(),
    });
    crate::train::resume::encode_or_warn(state, name, warned)
}

/// Refuses options no stage can train with.
fn check(c: &SocialCommon, job: &Job) -> Result<()> {
    anyhow::ensure!(c.envs >= 1, "--envs must be at least 1");
    anyhow::ensure!(
        job.steps >= 2,
        "the rollout needs at least 2 steps (--steps, --n-steps)"
    );
    anyhow::ensure!(job.samples > 0, "--samples must be positive");
    anyhow::ensure!(c.checkpoint_every > 0, "--checkpoint-every must be at least 1");
    anyhow::ensure!(c.update_threads > 0, "--update-threads must be at least 1");
    Ok(())
}

/// The stage's scenario: every social car learned, with the stage's β.
fn scenario(c: &SocialCommon, job: &Job) -> Result<ScenarioConfig> {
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
    Ok(cfg)
}

/// A fresh network seeded from the job, and its optimiser.
fn new_model(c: &SocialCommon, job: &Job) -> Result<Model> {
    let config = SocialModelConfig {
        policy: social_config(c.hidden, job.heads.clone()),
        beta: job.a2c_beta,
    };
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    let net = PolicyNet::new(&config.policy, vb.pp("policy"))?;
    tjunction_core::nets::init::seeded_init(&varmap, "policy.", derive_seed(job.seed, 0x1417))?;
    let vars = trainable(&varmap, "policy.")?;
    let opt = Adam::new(&vars, job.lr, 1e-5)?;
    Ok(Model {
        config,
        varmap,
        net,
        vars,
        opt,
    })
}

/// The stage's progress: restored with the weights and Adam's moments from
/// its resume state (unless `--fresh`), else new; with this invocation added
/// to its history and its budget recorded.
fn resume_or_start(c: &SocialCommon, job: &Job, m: &mut Model) -> Result<(SocialResume, Option<Vec<u8>>)> {
    let mut state = SocialResume::default();
    let mut run = None;
    if !c.fresh
        && let Some(loaded) = crate::train::resume::load::<SocialResume>(&c.checkpoints, &job.name)?
    {
        let (tensors, st) = (loaded.tensors, loaded.meta);
        run = loaded.run;
        crate::train::selection::set_vars(&tensors, &m.vars, "resume state")
            .with_context(|| format!("`{}`: a resume state of another model (pass --fresh)", job.name))?;
        m.opt.restore(&tensors, st.adam_t)?;
        eprintln!(
            "resuming `{}` from update {} ({} agent-samples)",
            job.name, st.updates, st.samples
        );
        state = st;
    }
    state.history.push((state.updates, checkpoint::command_line()));
    state.target_samples = Some(job.samples);
    Ok((state, run))
}

/// Trims the training window, then writes one row of the training CSV and
/// the progress bar's message.
fn log_update(
    state: &mut SocialResume,
    stats: &UpdateStats,
    lr: f64,
    shared_credit: u64,
    log: &mut CsvLog,
    bar: &ProgressBar,
    target: u64,
) -> Result<()> {
    let (lives, outcomes) = (&mut state.lives, &mut state.outcomes);
    if lives.len() > KEEP_LIVES {
        lives.drain(..lives.len() - KEEP_LIVES);
    }
    if outcomes.len() > KEEP_OUTCOMES {
        outcomes.drain(..outcomes.len() - KEEP_OUTCOMES);
    }
    let recent = &lives[lives.len().saturating_sub(LOG_LIVES)..];
    let ret = recent.iter().map(|l| l.1).sum::<f64>() / recent.len().max(1) as f64;
    let on = outcomes.len().max(1) as f64;
    let succ = outcomes.iter().filter(|o| **o == Outcome::Success).count() as f64 / on;
    let coll = outcomes.iter().filter(|o| o.is_failure()).count() as f64 / on;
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
        lr,
        shared_credit as f64,
    ])?;
    bar.set_position(state.samples.min(target));
    bar.set_message(format!(
        "car return {ret:.3} ego success {succ:.2} H {:.2}",
        stats.entropy
    ));
    Ok(())
}

/// Writes the checkpoint, its manifest and the resume state, all from `state`.
fn save(
    c: &SocialCommon,
    job: &Job,
    m: &Model,
    state: &mut SocialResume,
    evaluation: serde_json::Value,
    run: Option<&[u8]>,
) -> Result<()> {
    state.adam_t = m.opt.t;
    let manifest = manifest(job, &m.config, state, evaluation, c)?;
    checkpoint::save(&c.checkpoints, &m.varmap, &manifest)?;
    crate::train::resume::save(&c.checkpoints, &job.name, &m.vars, m.opt.state(), &*state, run)
}

/// The last checkpoint, with the training window's evaluation, its curve and
/// the stage's summary.
fn finish(
    c: &SocialCommon,
    job: &Job,
    m: &Model,
    state: &mut SocialResume,
    csv_path: &std::path::Path,
    run: Option<&[u8]>,
) -> Result<StageSummary> {
    let evaluation = window_evaluation(job, &state.lives, &state.outcomes);
    save(c, job, m, state, evaluation.clone(), run)?;
    let (samples, wall) = (state.samples, state.wall_time_s);
    eprintln!(
        "{}: {samples} agent-samples in {wall:.0} s ({:.0}/s; rollout {:.1} s, update {:.1} s); {}",
        job.name,
        samples as f64 / wall.max(1e-9),
        state.rollout_s,
        state.update_s,
        evaluation
    );
    plot_curve(csv_path, &c.reports.join(format!("{}_train.png", job.name)), &job.name)?;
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
            "rollout_shards": crate::train::shards::effective_shards(c.rollout_shards, c.envs),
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
            "history_note": "each entry: the update a run started at, and its command; a resumed run restores its worlds, recurrent states and samplers from its resume state and goes on as the run never stopped would",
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
