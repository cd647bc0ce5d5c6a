//! `pipeline`: reproduces every checkpoint and report of the project from
//! nothing, stage by stage in the order of `method.md` §6, skipping stages
//! whose outputs exist (unless `--force`), with the elapsed time and an
//! estimate of the time left before every stage.
//!
//! Stages: IDM trait windows → the VAE → the baseline ego `ego_liu2022` →
//! the social drivers and their reports (`train-social`) → mixed windows
//! (IDM and meta-policy cars) → `vae_mixed` → the robust egos `ego_ours`
//! and `ego_ours_wo_guides` → the Ma et al. 2020 baseline `ego_ma2020` →
//! the cross-evaluation → the qualitative figure; the dial check runs after
//! the social drivers (with the baseline ego) and again at the end (with
//! the robust egos too).

use crate::checkpoint;
use crate::cross_eval::{self, CrossEvalArgs};
use crate::dial::{self, DialArgs};
use crate::qualitative::{self, QualitativeArgs};
use crate::social::train::{self as social_train, TrainSocialArgs};
use crate::social::{A2C_BETAS, a2c_name};
use crate::train_ego::{self, TrainEgoArgs};
use crate::vae::{self, CollectArgs, PretrainVaeArgs};
use anyhow::{Context, Result};
use clap::Parser;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of `pipeline`.
#[derive(clap::Args, Debug, Clone)]
pub struct PipelineArgs {
    /// Redo stages whose outputs already exist.
    #[arg(long)]
    pub force: bool,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory.
    #[arg(long, default_value = "policies/reports")]
    pub reports: PathBuf,
    /// Where collected training data goes (ignored by git).
    #[arg(long, default_value = "data")]
    pub data: PathBuf,
    /// Scale every stage's amount of data and training by this factor
    /// (1 = the shipped checkpoints; CI uses a tiny value).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
}

#[derive(Parser)]
struct Wrap<T: clap::Args> {
    #[command(flatten)]
    inner: T,
}

/// The defaults of an argument struct, with extra flags.
fn defaults<T: clap::Args>(extra: &[String]) -> Result<T> {
    let argv = std::iter::once("pipeline".to_string()).chain(extra.iter().cloned());
    Ok(Wrap::<T>::try_parse_from(argv)
        .context("building stage arguments")?
        .inner)
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// What marks a stage as done.
enum Output {
    /// Checkpoints in the checkpoint directory.
    Checkpoints(Vec<String>),
    /// Checkpoints of finished training runs of at least so many samples
    /// each (a killed run leaves an earlier checkpoint to resume from).
    Trained(Vec<(String, u64)>),
    /// A file, or a checkpoint made from it (collected data is not kept
    /// once the VAE trained on it exists).
    FileOr(PathBuf, &'static str),
    /// A report file.
    Report(PathBuf),
    /// The dial report with rows for this ego.
    DialWith(PathBuf, &'static str),
}

/// Whether the dial report `csv` has rows for the ego `ego`.
fn dial_has(csv: &Path, ego: &str) -> bool {
    std::fs::read_to_string(csv).is_ok_and(|t| t.lines().skip(1).any(|l| l.split(',').nth(1) == Some(ego)))
}

/// One stage: its name, what marks it done, and its wall time at scale 1
/// on this machine (for the estimate), measured stage by stage on
/// 2026-12-16 at 7c46c60: the cheap stages whole, the ego stages on 1M
/// samples scaled to their budgets plus their validations and evaluation
/// (`vae_mixed`, `ego_ours_wo_guides` and the figure taken as their twins';
/// the estimate scales the rest by how the finished stages compared); the
/// social stage, the dial stages and the cross-evaluation from the
/// `pipeline` run of 2026-12-16 at 84da082.
struct Stage {
    title: &'static str,
    output: Output,
    expected_s: f64,
}

/// The shipped training budgets (samples), used at `--scale 1`.
mod budget {
    pub const VAE_WINDOWS: u64 = 500_000;
    pub const EGO_LIU: u64 = 10_000_000;
    /// The social budgets, from the curves of 2026-12-16: the meta-policy's
    /// training success stopped rising after about 2 M agent-samples of a
    /// 5 M run (the book, *Drivers → Learned social drivers*); at 2 M every A2C driver (learning
    /// rate 3e-3) is a trained policy (entropy 0.01–0.58 of ln 3 = 1.10).
    pub const GUIDES: u64 = 3_000_000;
    pub const META: u64 = 3_000_000;
    pub const A2C: u64 = 2_000_000;
    pub const SOCIAL_EVAL: u64 = 100_000;
    pub const EGO_OURS: u64 = 12_000_000;
    pub const EGO_MA: u64 = 10_000_000;
    pub const CROSS_EVAL_EPISODES: u64 = 500;
    pub const DIAL_EPISODES: u64 = 500;
}

/// Runs `pipeline`.
pub fn run(args: &PipelineArgs) -> Result<()> {
    anyhow::ensure!(args.scale > 0.0 && args.scale.is_finite(), "--scale must be positive");
    let start = Instant::now();
    let tiny = args.scale < 1.0;
    let scaled = |n: u64| ((n as f64 * args.scale).round() as u64).max(1);
    let ck = args.checkpoints.display().to_string();
    let rp = args.reports.display().to_string();
    let with_dirs = |mut a: Vec<String>, ckpt_flag: &str| {
        a.extend([ckpt_flag.to_string(), ck.clone(), "--reports".into(), rp.clone()]);
        a
    };
    // One `train-ego` stage: fresh, in the pipeline's directories, `samples` scaled.
    let train = |flags: &[&str], samples: u64| -> Result<()> {
        let mut a = strings(&["--fresh"]);
        a.extend(strings(flags));
        let mut ego: TrainEgoArgs = defaults(&with_dirs(a, "--checkpoints"))?;
        ego.samples = scaled(samples);
        shrink_ego(&mut ego, tiny);
        train_ego::train_ego(&ego)
    };
    let idm_data = args.data.join("vae_windows.safetensors");
    let mixed_data = args.data.join("vae_mixed_windows.safetensors");
    let mut social_outputs = vec![
        ("social_guides".to_string(), scaled(budget::GUIDES)),
        ("social_meta".to_string(), scaled(budget::META)),
        ("social_meta_wo_guides".to_string(), scaled(budget::META)),
    ];
    social_outputs.extend(A2C_BETAS.iter().map(|b| (a2c_name(*b), scaled(budget::A2C))));
    let trained = |name: &str, samples: u64| Output::Trained(vec![(name.to_string(), scaled(samples))]);
    let cks = |v: &[&str]| Output::Checkpoints(strings(v));
    let stages = [
        Stage {
            title: "collect IDM trait-inference windows",
            output: Output::FileOr(idm_data.clone(), "vae"),
            expected_s: 2.0,
        },
        Stage {
            title: "pretrain the trait VAE `vae`",
            output: cks(&["vae"]),
            expected_s: 162.0,
        },
        Stage {
            title: "train the baseline ego `ego_liu2022` against IDM traffic",
            output: trained("ego_liu2022", budget::EGO_LIU),
            expected_s: 545.0,
        },
        Stage {
            title: "train the social drivers (guides, meta-policy, ablation, A2C) and their reports",
            output: Output::Trained(social_outputs),
            expected_s: 825.0,
        },
        Stage {
            title: "the dial check of the social drivers with the baseline ego",
            output: Output::DialWith(args.reports.join("dial.csv"), "liu2022"),
            expected_s: 19.0,
        },
        Stage {
            title: "collect mixed windows (IDM and meta-policy cars)",
            output: Output::FileOr(mixed_data.clone(), "vae_mixed"),
            expected_s: 29.0,
        },
        Stage {
            title: "pretrain the mixed trait VAE `vae_mixed`",
            output: cks(&["vae_mixed"]),
            expected_s: 162.0,
        },
        Stage {
            title: "train the robust ego `ego_ours` (IDM or meta-policy episodes)",
            output: trained("ego_ours", budget::EGO_OURS),
            expected_s: 710.0,
        },
        Stage {
            title: "train `ego_ours_wo_guides` (IDM or ablation episodes)",
            output: trained("ego_ours_wo_guides", budget::EGO_OURS),
            expected_s: 710.0,
        },
        Stage {
            title: "train the Ma et al. 2020 baseline `ego_ma2020` (supervised trait labels, IDM traffic)",
            output: trained("ego_ma2020", budget::EGO_MA),
            expected_s: 1555.0,
        },
        Stage {
            title: "cross-evaluation (4 egos × 6 social sets)",
            output: Output::Report(args.reports.join("cross_eval.csv")),
            expected_s: 43.0,
        },
        Stage {
            title: "qualitative figure",
            output: Output::Report(args.reports.join("qualitative.png")),
            expected_s: 10.0,
        },
        Stage {
            title: "the dial check with the baseline and the robust egos",
            output: Output::DialWith(args.reports.join("dial.csv"), "ours"),
            expected_s: 110.0,
        },
    ];
    let n = stages.len();
    // The estimate: the remaining stages' scale-1 times, times the scale,
    // corrected by how the finished stages compared with theirs.
    let (mut spent_expected, mut spent_actual) = (0.0f64, 0.0f64);
    let done = |s: &Stage| -> bool {
        !args.force
            && match &s.output {
                Output::Checkpoints(v) => v.iter().all(|o| checkpoint::exists(&args.checkpoints, o)),
                Output::Trained(v) => v
                    .iter()
                    .all(|(name, target)| checkpoint::finished(&args.checkpoints, name, *target)),
                Output::FileOr(f, c) => f.is_file() || checkpoint::exists(&args.checkpoints, c),
                Output::Report(f) => f.is_file(),
                Output::DialWith(f, ego) => dial_has(f, ego),
            }
    };
    for (k, stage) in stages.iter().enumerate() {
        let left: f64 = stages[k..]
            .iter()
            .filter(|s| !done(s))
            .map(|s| s.expected_s)
            .sum::<f64>()
            * args.scale;
        let ratio = if spent_expected > 0.0 {
            spent_actual / spent_expected
        } else {
            1.0
        };
        eprintln!(
            "\n== stage {}/{n}: {}  (elapsed {:.0} s, about {:.0} min left)",
            k + 1,
            stage.title,
            start.elapsed().as_secs_f64(),
            left * ratio / 60.0
        );
        if done(stage) {
            let what = match &stage.output {
                Output::Checkpoints(v) => v.join(", "),
                Output::Trained(v) => v
                    .iter()
                    .map(|(name, target)| format!("{name} (trained on {target} samples or more)"))
                    .collect::<Vec<_>>()
                    .join(", "),
                Output::FileOr(f, c) => format!("{} or checkpoint `{c}`", f.display()),
                Output::Report(f) => f.display().to_string(),
                Output::DialWith(f, ego) => format!("{} with rows for `{ego}`", f.display()),
            };
            eprintln!("skipped: {what} exists");
            continue;
        }
        let t0 = Instant::now();
        match k {
            0 => {
                let mut c: CollectArgs = defaults(&strings(&["--seed", "1"]))?;
                c.out = idm_data.clone();
                c.windows = scaled(budget::VAE_WINDOWS) as usize;
                vae::collect(&c)?;
            }
            1 => pretrain(args, &idm_data, "vae", tiny, scaled)?,
            // [L] shipped a chosen checkpoint, not its last: so does this
            // stage, by validation over the second half of the run.
            2 => train(
                &["--lr", "1e-3", "--seed", "50", "--select-from", "0.5"],
                budget::EGO_LIU,
            )?,
            3 => {
                let mut s: TrainSocialArgs = defaults(&with_dirs(vec![], "--checkpoints"))?;
                s.guide_samples = scaled(budget::GUIDES);
                s.meta_samples = scaled(budget::META);
                s.a2c_samples = scaled(budget::A2C);
                s.eval_samples = scaled(budget::SOCIAL_EVAL);
                s.skip_existing = !args.force;
                if tiny {
                    s.common.envs = s.common.envs.min(4);
                    s.common.steps = s.common.steps.min(8);
                    s.common.hidden = s.common.hidden.min(16);
                    s.common.quiet = true;
                }
                social_train::train_social(&s)?;
            }
            5 => {
                let mut c: CollectArgs = defaults(&strings(&[
                    "--seed",
                    "2",
                    "--social",
                    "meta",
                    "--social-episode-prob",
                    "0.5",
                    "--checkpoints",
                    &ck,
                ]))?;
                c.out = mixed_data.clone();
                c.windows = scaled(budget::VAE_WINDOWS) as usize;
                vae::collect(&c)?;
            }
            6 => pretrain(args, &mixed_data, "vae_mixed", tiny, scaled)?,
            7 | 8 => {
                let (name, set) = if k == 7 {
                    ("ego_ours", "meta")
                } else {
                    ("ego_ours_wo_guides", "meta_wo_guides")
                };
                let flags = [
                    "--name",
                    name,
                    "--vae",
                    "vae_mixed",
                    "--social",
                    set,
                    "--social-episode-prob",
                    "0.5",
                    "--seed",
                    "51",
                ];
                train(&flags, budget::EGO_OURS)?;
            }
            9 => {
                let flags = [
                    "--name",
                    "ego_ma2020",
                    "--traits",
                    "labels",
                    "--vae",
                    "none",
                    "--seed",
                    "52",
                ];
                train(&flags, budget::EGO_MA)?;
            }
            10 => {
                let mut c: CrossEvalArgs = defaults(&with_dirs(vec![], "--checkpoints"))?;
                c.set.episodes = scaled(budget::CROSS_EVAL_EPISODES).max(2) as usize;
                cross_eval::run(&c)?;
            }
            4 | 12 => {
                let egos = if k == 4 {
                    "liu2022"
                } else {
                    "liu2022,ours_wo_guides,ours"
                };
                let mut d: DialArgs = defaults(&with_dirs(strings(&["--egos", egos]), "--checkpoints"))?;
                d.set.episodes = scaled(budget::DIAL_EPISODES).max(2) as usize;
                dial::run(&d)?;
            }
            _ => {
                let mut q: QualitativeArgs = defaults(&strings(&["--checkpoints", &ck]))?;
                q.out = args.reports.join("qualitative.png");
                qualitative::run(&q)?;
            }
        }
        spent_expected += stage.expected_s * args.scale;
        spent_actual += t0.elapsed().as_secs_f64();
    }
    eprintln!("\npipeline done in {:.0} s", start.elapsed().as_secs_f64());
    Ok(())
}

/// Small worlds and evaluations for a scaled-down (CI) run.
fn shrink_ego(ego: &mut TrainEgoArgs, tiny: bool) {
    if tiny {
        ego.eval_episodes = ego.eval_episodes.min(20);
        ego.envs = ego.envs.min(8);
        ego.steps = ego.steps.min(16);
        ego.checkpoint_every = 1;
        ego.select.select_every = ego.select.select_every.min(2);
        ego.select.select_episodes = ego.select.select_episodes.min(10);
        ego.quiet = true;
    }
}

/// Pretrains VAE `name` on `data` with the shipped settings.
fn pretrain(args: &PipelineArgs, data: &Path, name: &str, tiny: bool, scaled: impl Fn(u64) -> u64) -> Result<()> {
    let mut a = strings(&[
        "--epochs",
        "3",
        "--max-train",
        "128000",
        "--eval-windows",
        "5000",
        "--seed",
        "0",
        "--max-minutes",
        "6",
        "--name",
        name,
    ]);
    a.extend(["--data".into(), data.display().to_string()]);
    a.extend(["--out-dir".into(), args.checkpoints.display().to_string()]);
    a.extend(["--reports".into(), args.reports.display().to_string()]);
    let mut pre: PretrainVaeArgs = defaults(&a)?;
    if tiny {
        pre.epochs = 1;
        pre.max_train = pre.max_train.map(|m| scaled(m as u64) as usize);
        pre.eval_windows = pre.eval_windows.min(2_000);
        pre.hidden = pre.hidden.min(16);
    }
    vae::pretrain_vae(&pre)
}
