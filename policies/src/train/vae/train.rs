//! `pretrain-vae`: trains the trait-inference VAE on the training windows
//! of a `collect` file (loss 10·MSE + 5e−7·KL and AdamW with weight decay
//! 1e−6 and a linear learning-rate decay to 0, as \[L\] §9.3), logs the loss per
//! epoch to CSV, saves the `vae` checkpoint after every epoch (atomically,
//! with its manifest) and finally evaluates the trait separation of μ on
//! the held-out windows (see [`crate::eval::vae_report`]).
//!
//! The default learning rate and batch differ from \[L\]'s 5e−4 and 1024
//! because \[L\] trains for 1000 epochs (~450k updates) and we have minutes:
//! on 102k windows with GRU 64, 1 epoch at lr 2e−3 and batch 256 (400
//! updates) reached a held-out MSE of 0.0013 and trait accuracy 0.85,
//! while 3 epochs at 5e−4 and 1024 (300 updates, GRU 32) stalled at MSE
//! 0.0036 and accuracy 0.65.

use super::{DEFAULT_DATA, WindowSet};
use crate::checkpoint;
use crate::eval::vae_report::{self as report, Separation};
use crate::progress;
use crate::train::adamw::{AdamW, AdamWConfig};
use anyhow::{Context, Result, bail, ensure};
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use indicatif::ProgressStyle;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tjunction_core::nets::manifest::Manifest;
use tjunction_core::nets::vae::{Vae, VaeConfig, split_rows};
use tjunction_core::obs::{HIST_FEAT_DIM, HIST_MASK_OFFSET, HIST_OBS_DIM, HIST_STEPS};
use tjunction_core::rng::Rng;

/// Arguments of `pretrain-vae`.
#[derive(clap::Args, Clone, Debug)]
pub struct PretrainVaeArgs {
    /// Window set written by `collect`.
    #[arg(long, default_value = DEFAULT_DATA)]
    pub data: PathBuf,
    /// Number of passes over the training windows.
    #[arg(long, default_value_t = 3)]
    pub epochs: usize,
    /// Minibatch size (`[L]`: 1024).
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    /// Initial learning rate, decaying linearly to 0 over all epochs (`[L]`: 5e−4).
    #[arg(long, default_value_t = 2e-3)]
    pub lr: f64,
    /// AdamW weight decay.
    #[arg(long, default_value_t = 1e-6)]
    pub weight_decay: f64,
    /// Seed of the initial weights, the shuffling and the latent samples.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Use at most this many training windows (default: all).
    #[arg(long)]
    pub max_train: Option<usize>,
    /// GRU hidden size of encoder and decoder.
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// Held-out windows used for the per-epoch evaluation (the final one uses all).
    #[arg(long, default_value_t = 20_000)]
    pub eval_windows: usize,
    /// Stop after the epoch during which this many minutes have passed.
    #[arg(long)]
    pub max_minutes: Option<f64>,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub out_dir: PathBuf,
    /// Checkpoint name.
    #[arg(long, default_value = "vae")]
    pub name: String,
    /// Directory of the CSV log and the reports.
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
    /// Continue after the last saved epoch, from its resume state (the
    /// weights, AdamW's moments and the shuffles: the run ends as one never
    /// stopped would), or from the checkpoint alone if it has none.
    #[arg(long)]
    pub resume: bool,
}

impl PretrainVaeArgs {
    fn validate(&self) -> Result<()> {
        ensure!(self.epochs > 0, "--epochs must be at least 1");
        ensure!(self.batch > 0, "--batch must be at least 1");
        ensure!(
            self.lr.is_finite() && self.lr > 0.0,
            "--lr must be positive, got {}",
            self.lr
        );
        ensure!(
            self.weight_decay.is_finite() && self.weight_decay >= 0.0,
            "--weight-decay must be >= 0, got {}",
            self.weight_decay
        );
        ensure!(self.hidden > 0, "--hidden must be at least 1");
        ensure!(self.eval_windows >= 20, "--eval-windows must be at least 20");
        ensure!(!self.name.is_empty(), "--name must not be empty");
        Ok(())
    }
}

/// Mean loss terms over one pass.
#[derive(Clone, Copy, Debug, Default)]
struct Terms {
    total: f64,
    recon: f64,
    kl: f64,
}

fn batch_tensors(set: &WindowSet, idx: &[usize], buf: &mut Vec<f32>) -> Result<(Tensor, Tensor)> {
    buf.clear();
    for &i in idx {
        buf.extend_from_slice(set.row(i));
    }
    Ok(split_rows(buf, &Device::Cpu)?)
}

/// Deterministic loss terms (z = μ) over `set`.
fn evaluate_loss(vae: &Vae, set: &WindowSet, batch: usize) -> Result<Terms> {
    let mut sum = Terms::default();
    let mut buf = Vec::with_capacity(batch * HIST_OBS_DIM);
    let idx: Vec<usize> = (0..set.len()).collect();
    for chunk in idx.chunks(batch) {
        let (h, m) = batch_tensors(set, chunk, &mut buf)?;
        let eps = Tensor::zeros((chunk.len(), vae.config().latent_dim), DType::F32, &Device::Cpu)?;
        let l = vae.loss(&h, &m, &eps)?;
        let w = chunk.len() as f64;
        sum.total += l.total.to_scalar::<f32>()? as f64 * w;
        sum.recon += l.recon.to_scalar::<f32>()? as f64 * w;
        sum.kl += l.kl.to_scalar::<f32>()? as f64 * w;
    }
    let n = set.len().max(1) as f64;
    Ok(Terms {
        total: sum.total / n,
        recon: sum.recon / n,
        kl: sum.kl / n,
    })
}

/// Evenly spaced subset of at most `max` windows.
fn subsample(set: &WindowSet, max: usize) -> WindowSet {
    let stride = set.len().div_ceil(max.max(1)).max(1);
    let idx: Vec<usize> = (0..set.len()).step_by(stride).collect();
    set.select(&idx)
}

fn evaluation_json(sep: &Separation, heldout: &Terms, windows: usize) -> serde_json::Value {
    serde_json::json!({
        "trait_accuracy": sep.accuracy,
        "trait_accuracy_meaning": "held-out: logistic regression of the trait on mu, fitted on the held-out \
            windows of even episodes, scored on those of odd episodes (no episode seen in VAE training)",
        "trait_accuracy_knn": sep.knn_accuracy,
        "trait_accuracy_knn_meaning": "the same split, 25-nearest-neighbour vote on standardised mu (at most \
            10k reference and 10k scored windows): how much of the trait a non-linear reader finds in mu",
        "majority_rate": sep.majority,
        "heldout_windows": windows,
        "heldout_recon_mse": heldout.recon,
        "heldout_kl": heldout.kl,
        "separation": sep.rows,
    })
}

/// `pretrain-vae`: trains, saves the checkpoint each epoch, writes reports.
pub fn pretrain_vae(args: &PretrainVaeArgs) -> Result<()> {
    args.validate()?;
    let start = Instant::now();
    let (train, heldout) = load_windows(args)?;
    let eval_set = subsample(&heldout, args.eval_windows);
    // The trait accuracy is measured on IDM cars, the ones with a trait.
    let eval_idm = eval_set.idm_only();
    println!(
        "{} training windows ({:.3} from learned cars; IDM cars {:.3} conservative), {} held-out ({} in the \
         per-epoch evaluation)",
        train.len(),
        train.learned_fraction(),
        train.idm_only().conservative_fraction(),
        heldout.len(),
        eval_set.len()
    );

    let (feat_mean, feat_std) = feature_stats(&train);
    let cfg = VaeConfig {
        hidden: args.hidden,
        feat_mean,
        feat_std,
        ..VaeConfig::default()
    };
    let device = Device::Cpu;
    let varmap = VarMap::new();
    let vae = Vae::new(cfg.clone(), VarBuilder::from_varmap(&varmap, DType::F32, &device))?;
    seeded_init(&varmap, args.seed)?;
    let mut rng = Rng::new(args.seed ^ 0x7ae1);
    let mut order: Vec<usize> = (0..train.len()).collect();
    let (mut opt, first_epoch, prior_wall) = start_or_resume(args, &cfg, &varmap, &mut rng, &mut order)?;
    let csv_path = args.reports.join(format!("{}_train.csv", args.name));
    let mut csv = open_log(args, &csv_path, first_epoch)?;

    let batches_per_epoch = train.len().div_ceil(args.batch);
    let bar = progress::bar(((args.epochs.saturating_sub(first_epoch)) * batches_per_epoch) as u64);
    bar.set_style(
        ProgressStyle::with_template("pretrain-vae {bar:40} {pos}/{len} batches [{elapsed_precise}, eta {eta}] {msg}")
            .context("progress bar template")?,
    );
    let mut epochs_done = first_epoch;
    let mut last_sep: Option<(Separation, Terms)> = None;
    for epoch in first_epoch..args.epochs {
        let mut step = Epoch {
            args,
            cfg: &cfg,
            vae: &vae,
            train: &train,
            opt: &mut opt,
            rng: &mut rng,
            bar: &bar,
        };
        let (tr, lr) = step.run(epoch, &mut order)?;
        let ho = evaluate_loss(&vae, &eval_set, args.batch)?;
        let mu = report::latent_means(&vae, &eval_idm, args.batch)?;
        let sep = report::separation(&eval_idm, &mu)?;
        epochs_done = epoch + 1;
        let wall = prior_wall + start.elapsed().as_secs_f64();
        csv.push_str(&format!(
            "{},{:.3e},{:.6},{:.6},{:.4},{:.6},{:.4},{:.4},{:.4},{:.1}\n",
            epochs_done, lr, tr.total, tr.recon, tr.kl, ho.recon, ho.kl, sep.accuracy, sep.knn_accuracy, wall
        ));
        checkpoint::write_atomic(&csv_path, csv.as_bytes())?;
        let evaluation = evaluation_json(&sep, &ho, eval_set.len());
        super::resume::save(&args.out_dir, &args.name, &cfg, &opt, (epochs_done, wall), &rng, &order)?;
        save(args, &cfg, &train, &varmap, epochs_done, wall, evaluation)?;
        progress::println(
            &bar,
            format!(
                "epoch {epochs_done}: train loss {:.5} (mse {:.5}, kl {:.2}), held-out mse {:.5}, \
             trait accuracy {:.3} (k-NN {:.3})",
                tr.total, tr.recon, tr.kl, ho.recon, sep.accuracy, sep.knn_accuracy
            ),
        );
        last_sep = Some((sep, ho));
        if let Some(max) = args.max_minutes
            && start.elapsed().as_secs_f64() > max * 60.0
        {
            progress::println(
                &bar,
                format!("stopping after epoch {epochs_done}: the {max}-minute budget is spent"),
            );
            break;
        }
    }
    bar.finish();
    if last_sep.is_none() && epochs_done == 0 {
        bail!("no epoch was trained");
    }
    finish(
        args,
        &cfg,
        &vae,
        &varmap,
        &train,
        &heldout,
        epochs_done,
        (prior_wall, start),
    )
}

/// The training and held-out windows of `--data` (the training ones cut to
/// `--max-train`).
fn load_windows(args: &PretrainVaeArgs) -> Result<(WindowSet, WindowSet)> {
    let data = WindowSet::load(&args.data)?;
    let mut train = data.split(0);
    let heldout = data.split(1);
    drop(data);
    if let Some(max) = args.max_train
        && train.len() > max
    {
        train = train.select(&(0..max).collect::<Vec<_>>());
    }
    ensure!(!train.is_empty(), "{} has no training windows", args.data.display());
    ensure!(
        heldout.len() >= 40,
        "{} has too few held-out windows ({})",
        args.data.display(),
        heldout.len()
    );
    Ok((train, heldout))
}

/// The optimiser, and the epochs done and the wall time so far: with
/// `--resume`, from the resume state (the weights, the moments, `rng` and
/// `order` too), else from the checkpoint alone ([`resume`]); fresh otherwise.
fn start_or_resume(
    args: &PretrainVaeArgs,
    cfg: &VaeConfig,
    varmap: &VarMap,
    rng: &mut Rng,
    order: &mut Vec<usize>,
) -> Result<(AdamW, usize, f64)> {
    let named: Vec<(String, candle_core::Var)> = match varmap.data().lock() {
        Ok(d) => d.iter().map(|(n, v)| (n.clone(), v.clone())).collect(),
        Err(_) => bail!("the VAE's variables are poisoned"),
    };
    let mut opt = AdamW::new(
        named,
        AdamWConfig {
            lr: args.lr,
            weight_decay: args.weight_decay,
            ..AdamWConfig::default()
        },
    )?;
    if !args.resume {
        return Ok((opt, 0, 0.0));
    }
    let (done, wall) = match super::resume::restore(&args.out_dir, &args.name, cfg, &mut opt, rng, order)? {
        Some((done, wall)) => {
            println!("resuming {} after epoch {done}", args.name);
            (done, wall)
        }
        None => resume(args, cfg, varmap)?,
    };
    Ok((opt, done, wall))
}

/// With `--resume` and a checkpoint of the same config but no resume state
/// (one written before they were kept): its weights loaded into `varmap`,
/// and the epochs done and wall time spent so far. Its optimiser and
/// shuffles start afresh, so the run differs from one never stopped.
fn resume(args: &PretrainVaeArgs, cfg: &VaeConfig, varmap: &VarMap) -> Result<(usize, f64)> {
    if !(args.resume && checkpoint::exists(&args.out_dir, &args.name)) {
        return Ok((0, 0.0));
    }
    let (m, bytes) = checkpoint::read(&args.out_dir, &args.name)?;
    ensure!(m.kind == "vae", "checkpoint {} is a `{}`, not a vae", args.name, m.kind);
    let saved: VaeConfig = serde_json::from_value(m.model.clone()).context("parsing the saved VAE config")?;
    if &saved != cfg {
        bail!(
            "checkpoint {} was built with another VAE config ({saved:?}); cannot resume",
            args.name
        );
    }
    tjunction_core::nets::checkpoint::load_into(varmap, &bytes)
        .with_context(|| format!("loading checkpoint {}", args.name))?;
    let first_epoch = m.notes.get("epochs_done").and_then(|v| v.as_u64()).unwrap_or(0) as usize;
    println!(
        "resuming {} after epoch {first_epoch} from its checkpoint alone (no resume state): \
         the optimiser and the shuffles start afresh",
        args.name
    );
    if first_epoch >= args.epochs {
        println!("nothing to do: {first_epoch} of {} epochs already done", args.epochs);
    }
    Ok((first_epoch, m.wall_time_s))
}

/// The training CSV's text so far: the resumed run's rows, or the header.
fn open_log(args: &PretrainVaeArgs, csv_path: &Path, first_epoch: usize) -> Result<String> {
    std::fs::create_dir_all(&args.reports).with_context(|| format!("creating {}", args.reports.display()))?;
    if first_epoch > 0 {
        // Rows a killed run wrote after its last resume state go.
        crate::plot::truncate_csv(csv_path, first_epoch as f64)?;
    }
    Ok(if first_epoch > 0 && csv_path.is_file() {
        std::fs::read_to_string(csv_path).with_context(|| format!("reading {}", csv_path.display()))?
    } else {
        String::from(
            "epoch,lr_end,train_loss,train_recon_mse,train_kl,heldout_recon_mse,heldout_kl,\
             heldout_trait_accuracy,heldout_trait_accuracy_knn,wall_s\n",
        )
    })
}

/// One epoch's training: what it needs.
struct Epoch<'a> {
    args: &'a PretrainVaeArgs,
    cfg: &'a VaeConfig,
    vae: &'a Vae,
    train: &'a WindowSet,
    opt: &'a mut AdamW,
    rng: &'a mut Rng,
    bar: &'a indicatif::ProgressBar,
}

impl Epoch<'_> {
    /// Trains epoch `epoch` over a fresh shuffle of `order`; its mean loss
    /// terms and the learning rate it ended at.
    fn run(&mut self, epoch: usize, order: &mut [usize]) -> Result<(Terms, f64)> {
        let args = self.args;
        let device = Device::Cpu;
        let batches_per_epoch = self.train.len().div_ceil(args.batch);
        let total_steps = (args.epochs * batches_per_epoch) as f64;
        let mut buf = Vec::with_capacity(args.batch * HIST_OBS_DIM);
        // Fisher–Yates with the seeded generator (reproducible shuffles).
        for i in (1..order.len()).rev() {
            let j = self.rng.below(i as u64 + 1) as usize;
            order.swap(i, j);
        }
        let mut sum = Terms::default();
        let mut lr = args.lr;
        for (b, chunk) in order.chunks(args.batch).enumerate() {
            let step = (epoch * batches_per_epoch + b) as f64;
            lr = args.lr * (1.0 - step / total_steps);
            self.opt.cfg.lr = lr;
            let (h, m) = batch_tensors(self.train, chunk, &mut buf)?;
            let eps: Vec<f32> = (0..chunk.len() * self.cfg.latent_dim)
                .map(|_| self.rng.normal() as f32)
                .collect();
            let eps = Tensor::from_vec(eps, (chunk.len(), self.cfg.latent_dim), &device)?;
            let l = self.vae.loss(&h, &m, &eps)?;
            self.opt.backward_step(&l.total)?;
            let total = l.total.to_scalar::<f32>()? as f64;
            ensure!(
                total.is_finite(),
                "the loss became non-finite in epoch {} batch {b}",
                epoch + 1
            );
            let w = chunk.len() as f64;
            sum.total += total * w;
            sum.recon += l.recon.to_scalar::<f32>()? as f64 * w;
            sum.kl += l.kl.to_scalar::<f32>()? as f64 * w;
            self.bar.inc(1);
            if b % 20 == 0 {
                self.bar.set_message(format!("epoch {} loss {:.4}", epoch + 1, total));
            }
        }
        let n = self.train.len() as f64;
        let terms = Terms {
            total: sum.total / n,
            recon: sum.recon / n,
            kl: sum.kl / n,
        };
        Ok((terms, lr))
    }
}

/// Saves the checkpoint with its manifest.
fn save(
    args: &PretrainVaeArgs,
    cfg: &VaeConfig,
    train: &WindowSet,
    varmap: &VarMap,
    epochs_done: usize,
    wall: f64,
    evaluation: serde_json::Value,
) -> Result<()> {
    let manifest = make_manifest(args, cfg, train, epochs_done, wall, evaluation);
    checkpoint::save(&args.out_dir, varmap, &manifest)
        .with_context(|| format!("saving checkpoint {} in {}", args.name, args.out_dir.display()))
}

/// The final evaluation on every held-out window, its reports and the last
/// checkpoint.
#[allow(clippy::too_many_arguments)]
fn finish(
    args: &PretrainVaeArgs,
    cfg: &VaeConfig,
    vae: &Vae,
    varmap: &VarMap,
    train: &WindowSet,
    heldout: &WindowSet,
    epochs_done: usize,
    (prior_wall, start): (f64, Instant),
) -> Result<()> {
    let ho = evaluate_loss(vae, heldout, args.batch)?;
    let sep = report::write_reports(vae, heldout, &args.reports, &args.name)?;
    let wall = prior_wall + start.elapsed().as_secs_f64();
    save(
        args,
        cfg,
        train,
        varmap,
        epochs_done,
        wall,
        evaluation_json(&sep, &ho, heldout.len()),
    )?;
    println!(
        "saved {} after {epochs_done} epochs in {wall:.0} s: held-out trait accuracy {:.3} (k-NN {:.3}, \
         majority {:.3}), held-out mse {:.5}; reports in {}",
        checkpoint::paths(&args.out_dir, &args.name).0.display(),
        sep.accuracy,
        sep.knn_accuracy,
        sep.majority,
        ho.recon,
        args.reports.display()
    );
    if sep.accuracy < 0.85 {
        println!(
            "note: the held-out trait accuracy is below the 0.85 target; see {}_separation.csv",
            args.name
        );
    }
    Ok(())
}

fn make_manifest(
    args: &PretrainVaeArgs,
    cfg: &VaeConfig,
    train: &WindowSet,
    epochs_done: usize,
    wall: f64,
    evaluation: serde_json::Value,
) -> Manifest {
    Manifest {
        name: args.name.clone(),
        kind: "vae".into(),
        model: serde_json::to_value(cfg).unwrap_or_default(),
        command: checkpoint::command_line(),
        git_rev: checkpoint::git_rev(),
        seed: args.seed,
        samples: (train.len() * epochs_done) as u64,
        wall_time_s: wall,
        evaluation,
        notes: serde_json::json!({
            "samples_meaning": "training windows × epochs (window presentations); each window is one \
                social car's 20-step history",
            "train_windows": train.len(),
            "epochs_done": epochs_done,
            "data": path_str(&args.data),
            "data_source": data_source(train),
            "optimizer": format!(
                "AdamW lr {} linear decay to 0 over {} epochs, weight decay {}, batch {}",
                args.lr, args.epochs, args.weight_decay, args.batch
            ),
            "use": "the ego uses mu (encode_rows), never a sample",
        }),
    }
}

/// What the training windows came from, in words, read from the set itself
/// (`collect --social` mixes learned cars in; the ego waits at action 0 either way).
fn data_source(train: &WindowSet) -> String {
    let learned = train.learned_fraction();
    if learned > 0.0 {
        format!(
            "IDM and learned social cars: {learned:.3} of the training windows from learned cars \
             (default scenario, ego waiting at action 0)"
        )
    } else {
        "IDM social cars only (default scenario, ego waiting at action 0)".into()
    }
}

/// Per-feature mean and standard deviation over the valid steps of `set`
/// (rounded to 4 digits so they read well in the manifest).
pub fn feature_stats(set: &WindowSet) -> (Vec<f64>, Vec<f64>) {
    let mut sum = [0.0f64; HIST_FEAT_DIM];
    let mut sq = [0.0f64; HIST_FEAT_DIM];
    let mut n = 0.0f64;
    for i in 0..set.len() {
        let row = set.row(i);
        for k in 0..HIST_STEPS {
            if row[HIST_MASK_OFFSET + k] < 0.5 {
                continue;
            }
            n += 1.0;
            for f in 0..HIST_FEAT_DIM {
                let v = row[k * HIST_FEAT_DIM + f] as f64;
                sum[f] += v;
                sq[f] += v * v;
            }
        }
    }
    let round = |v: f64| (v * 1e4).round() / 1e4;
    let n = n.max(1.0);
    let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
    let std = sq
        .iter()
        .zip(&mean)
        .map(|(q, m)| round((q / n - m * m).max(0.0).sqrt().max(1e-3)))
        .collect();
    (mean.into_iter().map(round).collect(), std)
}

/// Re-initialises every variable from the seeded generator, PyTorch-style:
/// U(−1/√fan_in, 1/√fan_in) for weights and for the biases beside them
/// (candle's CPU generator cannot be seeded, so its own initialisation
/// would make every run different).
pub fn seeded_init(varmap: &VarMap, seed: u64) -> Result<()> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| anyhow::anyhow!("variable map lock poisoned"))?;
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    let mut rng = Rng::new(seed ^ 0x1417);
    for name in names {
        let var = &data[name];
        let fan_in = match var.dims() {
            [_, fan_in] => *fan_in,
            [_] => {
                let weight = name.replacen("bias", "weight", 1);
                match data.get(&weight).map(|w| w.dims().to_vec()).as_deref() {
                    Some([_, fan_in]) => *fan_in,
                    _ => bail!("cannot find the weight beside bias `{name}`"),
                }
            }
            other => bail!("variable `{name}` has unexpected shape {other:?}"),
        };
        let bound = 1.0 / (fan_in.max(1) as f64).sqrt();
        let n = var.elem_count();
        let values: Vec<f32> = (0..n).map(|_| rng.uniform_range(-bound, bound) as f32).collect();
        var.set(&Tensor::from_vec(values, var.dims(), var.device())?.to_dtype(var.dtype())?)?;
    }
    Ok(())
}

fn path_str(p: &Path) -> String {
    p.display().to_string()
}

#[cfg(test)]
mod tests {
    use super::super::collect::{CollectArgs, collect};
    use super::*;

    #[test]
    fn tiny_pipeline_runs_and_resumes() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("w.safetensors");
        collect(&CollectArgs {
            out: data.clone(),
            windows: 600,
            seed: 5,
            envs: 4,
            con_prob: 0.75,
            held_out: 0.4,
            min_steps: 5,
            every: 20,
            social: "idm".into(),
            social_episode_prob: 0.5,
            checkpoints: PathBuf::from("unused"),
        })
        .unwrap();
        let args = PretrainVaeArgs {
            data,
            epochs: 1,
            batch: 128,
            lr: 5e-4,
            weight_decay: 1e-6,
            seed: 1,
            max_train: None,
            hidden: 8,
            eval_windows: 200,
            max_minutes: None,
            out_dir: dir.path().join("ck"),
            name: "vae_test".into(),
            reports: dir.path().join("rep"),
            resume: false,
        };
        pretrain_vae(&args).unwrap();
        let (m, bytes) = checkpoint::read(&args.out_dir, "vae_test").unwrap();
        assert_eq!(m.kind, "vae");
        assert_eq!(m.notes["epochs_done"], 1);
        assert!(m.evaluation["trait_accuracy"].as_f64().unwrap().is_finite());
        // The checkpoint rebuilds from its manifest.
        let cfg: VaeConfig = serde_json::from_value(m.model.clone()).unwrap();
        let vm = VarMap::new();
        let _ = Vae::new(cfg, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu)).unwrap();
        tjunction_core::nets::checkpoint::load_into(&vm, &bytes).unwrap();
        assert!(args.reports.join("vae_test_latent.png").is_file());
        assert!(args.reports.join("vae_test_separation.csv").is_file());
        let before = std::fs::read_to_string(args.reports.join("vae_test_separation.csv")).unwrap();
        let rep = report::VaeReportArgs {
            data: args.data.clone(),
            checkpoints: args.out_dir.clone(),
            name: "vae_test".into(),
            reports: dir.path().join("rep2"),
        };
        report::vae_report(&rep).unwrap();
        let again = std::fs::read_to_string(rep.reports.join("vae_test_separation.csv")).unwrap();
        assert_eq!(
            before, again,
            "the report of the saved checkpoint reproduces the training-time report"
        );
        // Resume for a second epoch: the CSV gets a second row.
        pretrain_vae(&PretrainVaeArgs {
            epochs: 2,
            resume: true,
            ..args.clone()
        })
        .unwrap();
        let csv = std::fs::read_to_string(args.reports.join("vae_test_train.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3, "{csv}");
        let fields: Vec<usize> = csv.lines().map(|l| l.split(',').count()).collect();
        assert!(fields.iter().all(|&f| f == fields[0]), "header and rows differ: {csv}");
        // A different config cannot resume.
        let err = pretrain_vae(&PretrainVaeArgs {
            epochs: 3,
            resume: true,
            hidden: 9,
            ..args
        })
        .unwrap_err();
        assert!(err.to_string().contains("another VAE config"), "{err}");
    }

    #[test]
    fn the_data_source_says_where_the_windows_came_from() {
        let row = vec![0.0f32; tjunction_core::obs::HIST_OBS_DIM];
        let mut set = WindowSet::default();
        for _ in 0..3 {
            set.push(&row, 1, 0, 0, 0);
        }
        assert_eq!(
            data_source(&set),
            "IDM social cars only (default scenario, ego waiting at action 0)"
        );
        set.push_learned(&row, 0, 0, 1);
        let mixed = data_source(&set);
        assert!(mixed.starts_with("IDM and learned social cars: 0.250 of"), "{mixed}");
    }
}
