//! `pipeline`: reproduces every checkpoint and report of the project from
//! nothing, stage by stage in the order of `method.md` §6, skipping stages
//! whose outputs exist (unless `--force`), with the elapsed time and an
//! estimate of the time left before every stage. A report counts as
//! existing only while it is not older than the checkpoints it was made
//! from, so retraining an ego or shipping another seed redoes the
//! evaluations that describe it.
//!
//! Stages: IDM trait windows → the VAE → the baseline ego `ego_liu2022` →
//! the social drivers and their reports (`train-social`) → mixed windows
//! (IDM and meta-policy cars) → `vae_mixed` → the robust egos `ego_ours`
//! and `ego_ours_wo_guides` → the Ma et al. 2020 baseline `ego_ma2020` →
//! the ceiling of every social set (`oracle`) → the cross-evaluation → the
//! qualitative figure; the dial check runs after
//! the social drivers (with the baseline ego) and again at the end (with
//! the robust egos too); last, the causal planner on every set
//! (`oracle --causal`), the costliest evaluation, which nothing reads.
//!
//! With `--seeds N` above 1, `ego_liu2022`, `ego_ours_wo_guides` and
//! `ego_ours` train N seeds each, every seed in a directory of its own
//! ([`crate::train::seeds`]); each ships its best-validated seed, and the
//! cross-evaluation runs for every seed and is merged into
//! `cross_eval_seeds.csv` with the mean and spread over seeds. The social
//! drivers and `ego_ma2020` stay one seed.

use crate::checkpoint;
use crate::drivers::{A2C_BETAS, a2c_name};
use crate::eval::ceiling::{self as oracle, OracleArgs};
use crate::eval::cross_eval::{self, CrossEvalArgs};
use crate::eval::cross_eval_seeds::{self, CrossEvalSeedsArgs};
use crate::eval::dial::{self, DialArgs};
use crate::eval::qualitative::{self, QualitativeArgs};
use crate::train::ego::{self as train_ego, TrainEgoArgs};
use crate::train::seeds;
use crate::train::social::{self as social_train, TrainSocialArgs};
use crate::train::vae::{self, CollectArgs, PretrainVaeArgs};
use anyhow::{Context, Result};
use clap::Parser;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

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
    /// Training seeds of `ego_liu2022`, `ego_ours_wo_guides` and `ego_ours`
    /// (1: one seed each, trained straight into `--checkpoints`; the
    /// shipped results use 3).
    #[arg(long, default_value_t = 1)]
    pub seeds: usize,
    /// Print every stage and whether it would run or be skipped, and run
    /// nothing (a report after a stage that would run may be redone too,
    /// once that stage has written its checkpoints).
    #[arg(long)]
    pub dry_run: bool,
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
    /// Checkpoints in a directory of finished training runs of at least so
    /// many samples each (a killed run leaves an earlier checkpoint to
    /// resume from).
    Trained(PathBuf, Vec<(String, u64)>),
    /// The shipped checkpoint chosen among this many seeds.
    Shipped(String, usize),
    /// A file, or a checkpoint made from it (collected data is not kept
    /// once the VAE trained on it exists).
    FileOr(PathBuf, &'static str),
    /// A report file, made from these input files (it is redone when older
    /// than one of them: [`fresh`]).
    Report(PathBuf, Vec<PathBuf>),
    /// The dial report with rows for this ego, made from these input files.
    DialWith(PathBuf, &'static str, Vec<PathBuf>),
}

/// How much older than one of its inputs a report may be and still count as
/// made from it: a clean checkout writes every file within seconds, in no set
/// order, while a checkpoint newer than its report by more than this was
/// trained or shipped after the report was made.
const STALE_SLACK: Duration = Duration::from_secs(60);

/// When a file was last written, if it exists.
fn modified(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// The first of `inputs` written more than [`STALE_SLACK`] after `output`
/// (an input that does not exist does not count).
fn newer_input<'a>(output: &Path, inputs: &'a [PathBuf]) -> Option<&'a Path> {
    let made = modified(output)?;
    inputs
        .iter()
        .find(|i| modified(i).is_some_and(|t| t > made + STALE_SLACK))
        .map(PathBuf::as_path)
}

/// Whether the report `output` exists and is not older than its inputs: a
/// cross-evaluation made before an ego was retrained or a better seed
/// shipped is stale, and a run that skipped it would leave figures that no
/// longer describe the shipped checkpoints.
fn fresh(output: &Path, inputs: &[PathBuf]) -> bool {
    output.is_file() && newer_input(output, inputs).is_none()
}

/// The manifests of checkpoints `names` in `dir`: what a report made from
/// them depends on (each run and each shipped seed rewrites its manifest).
fn manifests<S: AsRef<str>>(dir: &Path, names: &[S]) -> Vec<PathBuf> {
    names.iter().map(|n| checkpoint::paths(dir, n.as_ref()).1).collect()
}

/// The social drivers that the social sets are made of.
fn social_checkpoints() -> Vec<String> {
    let mut v = strings(&["social_meta", "social_meta_wo_guides"]);
    v.extend(A2C_BETAS.iter().map(|b| a2c_name(*b)));
    v
}

/// The checkpoints of the egos `egos` (short names, as `--egos` takes them).
fn ego_checkpoints<S: AsRef<str>>(egos: &[S]) -> Vec<String> {
    egos.iter().map(|e| format!("ego_{}", e.as_ref())).collect()
}

/// The checkpoints an evaluation of the egos `egos` (short names) among the
/// social sets reads: the egos, the trait VAEs and the social drivers.
fn evaluation_checkpoints<S: AsRef<str>>(egos: &[S]) -> Vec<String> {
    let mut v = ego_checkpoints(egos);
    v.extend(strings(&["vae", "vae_mixed"]));
    v.extend(social_checkpoints());
    v
}

/// Whether the dial report `csv` has rows for the ego `ego`.
fn dial_has(csv: &Path, ego: &str) -> bool {
    std::fs::read_to_string(csv).is_ok_and(|t| t.lines().skip(1).any(|l| l.split(',').nth(1) == Some(ego)))
}

/// An ego the pipeline trains: its checkpoint, its `train-ego` flags (but
/// the seed and the directories), its shipped seed and its budget.
#[derive(Clone, Copy)]
struct Ego {
    name: &'static str,
    flags: &'static [&'static str],
    /// Its learned social set (`--social`), if not IDM only.
    social: Option<&'static str>,
    seed: u64,
    samples: u64,
    /// Whether it trains `--seeds` seeds (else one).
    seeded: bool,
}

/// Checkpoint selection of the baselines, trained on IDM traffic: [L]
/// shipped a chosen checkpoint, not its last, and so does every ego here,
/// by validation over the second half of its run on episodes of its own
/// training distribution ([`crate::train::ego::validation_set`]).
const SELECT_IDM: [&str; 2] = ["--select-from", "0.5"];
/// The flags of the robust egos but their social set: the mixed VAE,
/// learned cars in half the episodes, and selection as for the baselines
/// but, since validation among learned cars costs about 5× as much, on half
/// the episodes, 2.5× as far apart.
const ROBUST: &[&str] = &[
    "--vae",
    "vae_mixed",
    "--social-episode-prob",
    "0.5",
    "--select-from",
    "0.5",
    "--select-every",
    "250",
    "--select-episodes",
    "500",
];

const LIU: Ego = Ego {
    name: "ego_liu2022",
    flags: &["--lr", "1e-3", SELECT_IDM[0], SELECT_IDM[1]],
    social: None,
    seed: 50,
    samples: budget::EGO_LIU,
    seeded: true,
};
const OURS: Ego = Ego {
    name: "ego_ours",
    flags: ROBUST,
    social: Some("meta"),
    seed: 51,
    samples: budget::EGO_OURS,
    seeded: true,
};
const OURS_WO_GUIDES: Ego = Ego {
    name: "ego_ours_wo_guides",
    flags: ROBUST,
    social: Some("meta_wo_guides"),
    seed: 51,
    samples: budget::EGO_OURS,
    seeded: true,
};
/// Beyond the paper: the robust ego trained over the whole dial, its
/// learned episodes from `meta_u-3_3` (β ~ U(−3, 3), where `ours` meets
/// β ~ U[−1, 3]). Most of `ours`' collisions among `meta_u-3_3` cars are
/// with cars of β ≤ −1, outside its training range; this row says what
/// training on them buys, with `meta_u-3_3` (and `meta`) in distribution.
/// The same seed as `ours`, so the training set is the only difference.
const OURS_U33: Ego = Ego {
    name: "ego_ours_u-3_3",
    flags: ROBUST,
    social: Some("meta_u-3_3"),
    seed: 51,
    samples: budget::EGO_OURS,
    seeded: false,
};
const MA2020: Ego = Ego {
    name: "ego_ma2020",
    flags: &["--traits", "labels", "--vae", "none", SELECT_IDM[0], SELECT_IDM[1]],
    social: None,
    seed: 52,
    samples: budget::EGO_MA,
    seeded: false,
};

/// What a stage does.
enum Job {
    CollectIdm,
    PretrainVae,
    /// Train `Ego` with seed index `usize` into its seed directory, or
    /// straight into the checkpoint directory (`None`: one seed).
    TrainEgo(Ego, Option<usize>),
    /// Ship the best-validated seed of an ego.
    Ship(Ego),
    Social,
    /// The dial check with these egos (short names).
    Dial(&'static [&'static str]),
    CollectMixed,
    PretrainMixed,
    /// The cross-evaluation of the shipped egos (`None`) or of one seed's.
    CrossEval(Option<usize>),
    CrossEvalSeeds,
    Oracle,
    /// `oracle --causal`.
    OracleCausal,
    Qualitative,
}

/// One stage: its name, what marks it done, what it does and its wall time
/// at scale 1 on this machine (for the estimate), measured stage by stage
/// on 2026-12-16 at 7c46c60: the cheap stages whole, the ego stages on 1M
/// samples scaled to their budgets plus their validations and evaluation
/// (`vae_mixed`, `ego_ours_wo_guides` and the figure taken as their twins';
/// the estimate scales the rest by how the finished stages compared); the
/// social stage, the dial stages and the cross-evaluation from the
/// `pipeline` run of 2026-12-16 at 84da082.
struct Stage {
    title: String,
    output: Output,
    job: Job,
    expected_s: f64,
}

/// The shipped training budgets (samples), used at `--scale 1`.
mod budget {
    pub const VAE_WINDOWS: u64 = 500_000;
    pub const EGO_LIU: u64 = 10_000_000;
    /// The social budgets. The guides: 3 M agent-samples (the curves of
    /// 2026-12-16).
    pub const GUIDES: u64 = 3_000_000;
    /// The meta-policy and its ablation, each. Fresh runs with [K]'s
    /// anti-stall term lifted the baseline ego's success among β = 2 cars
    /// from 0.556 ± 0.169 (3 M) to 0.730 ± 0.070 (6 M) and 0.769 ± 0.055
    /// (12 M) over three seeds; seed 60, the weakest at 12 M (0.707), gave
    /// 0.833 at 24 M, with all three properties of a working dial
    /// (`docs/record/social-anti-stall-2026-12-21`).
    pub const META: u64 = 24_000_000;
    /// Seeds of each, the validated best shipping (`social::seeds`): at
    /// 3 M one seed in nine collapsed, and at 12 M three seeds spread over
    /// 0.71–0.81 at β = 2.
    pub const META_SEEDS: usize = 3;
    /// Validation episodes per β of that choice.
    pub const META_SELECT_EPISODES: u64 = 300;
    /// Each A2C driver: at 2 M every one (learning rate 3e-3) is a trained
    /// policy (entropy 0.01–0.58 of ln 3 = 1.10), but with the anti-stall
    /// term the driver of β = 3 still beat the baseline ego at 2 M (its
    /// success 0.060) and let it through 0.733 at 8 M (probe of
    /// 2026-12-21). At 8 M the returns of the drivers of β ≥ 1 still rose
    /// (β = 1: 3.3 → 4.9 over the last third); at 24 M those of β = 1 and
    /// 2 flatten after 16–20 M, and the baseline ego's success among the
    /// drivers of β = 1, 2, 3 is 0.794, 0.776, 0.778 (0.786, 0.620, 0.720
    /// at 8 M; `docs/record/social-a2c-24m-2026-12-21`). At 48 M the
    /// driver of β = 3 gains return but not cooperation (0.736;
    /// `docs/record/social-a2c-b3-48m-2026-12-21`). About 6 min a driver.
    pub const A2C: u64 = 24_000_000;
    pub const SOCIAL_EVAL: u64 = 100_000;
    /// The robust egos: at 12 M their training success still rose by
    /// about 0.04 per million samples (0.78 → 0.84 over the last 2 M).
    pub const EGO_OURS: u64 = 24_000_000;
    pub const EGO_MA: u64 = 10_000_000;
    pub const CROSS_EVAL_EPISODES: u64 = 500;
    /// The oracle's episodes: the first 100 of the cross-evaluation's (a
    /// plan search among learned cars costs about 4 s an episode).
    pub const ORACLE_EPISODES: u64 = 100;
    pub const DIAL_EPISODES: u64 = 500;
}

/// The egos of a seed's cross-evaluation (short names).
const SEEDED_EGOS: [&str; 3] = ["liu2022", "ours_wo_guides", "ours"];
/// Every ego the pipeline trains: the cross-evaluation of the shipped
/// checkpoints evaluates each one that has a checkpoint.
const EGOS: [Ego; 5] = [LIU, OURS, OURS_WO_GUIDES, OURS_U33, MA2020];
/// The egos of the first dial check, with the social drivers.
const FIRST_DIAL_EGOS: [&str; 1] = ["liu2022"];
/// The egos of the final dial check.
const DIAL_EGOS: [&str; 3] = ["liu2022", "ours_wo_guides", "ours"];

/// Where the IDM windows are collected.
fn idm_windows(args: &PipelineArgs) -> PathBuf {
    args.data.join("vae_windows.safetensors")
}

/// Where the mixed windows are collected.
fn mixed_windows(args: &PipelineArgs) -> PathBuf {
    args.data.join("vae_mixed_windows.safetensors")
}

/// The social stage's runs and their budgets (agent-samples), scaled.
fn social_outputs(scaled: &dyn Fn(u64) -> u64) -> Vec<(String, u64)> {
    let mut v = vec![
        ("social_guides".to_string(), scaled(budget::GUIDES)),
        ("social_meta".to_string(), scaled(budget::META)),
        ("social_meta_wo_guides".to_string(), scaled(budget::META)),
    ];
    v.extend(A2C_BETAS.iter().map(|b| (a2c_name(*b), scaled(budget::A2C))));
    v
}

/// Every stage of a run with `seeds` seeds, in order.
fn stages(args: &PipelineArgs, scaled: &dyn Fn(u64) -> u64) -> Result<Vec<Stage>> {
    let ck = &args.checkpoints;
    let seeds = args.seeds;
    let multi = seeds > 1;
    let idm_data = idm_windows(args);
    let mixed_data = mixed_windows(args);
    let dial_csv = args.reports.join("dial.csv");
    let mut v = Vec::new();
    let mut push = |title: String, output: Output, job: Job, expected_s: f64| {
        v.push(Stage {
            title,
            output,
            job,
            expected_s,
        })
    };
    // The training stages of an ego: one per seed, then the choice among them.
    let ego = |push: &mut dyn FnMut(String, Output, Job, f64), e: Ego, what: &str, expected_s: f64| {
        let target = vec![(e.name.to_string(), scaled(e.samples))];
        if !(multi && e.seeded) {
            let title = format!("train {what} `{}`", e.name);
            push(
                title,
                Output::Trained(ck.clone(), target),
                Job::TrainEgo(e, None),
                expected_s,
            );
            return;
        }
        for i in 0..seeds {
            let title = format!(
                "train {what} `{}`, seed {} of {seeds} (--seed {})",
                e.name,
                i + 1,
                seeds::seed_of(e.seed, i)
            );
            let out = Output::Trained(seeds::seed_dir(ck, i), target.clone());
            push(title, out, Job::TrainEgo(e, Some(i)), expected_s);
        }
        let title = format!("ship the best-validated seed of `{}`", e.name);
        push(title, Output::Shipped(e.name.into(), seeds), Job::Ship(e), 1.0);
    };
    push(
        "collect IDM trait-inference windows".into(),
        Output::FileOr(idm_data.clone(), "vae"),
        Job::CollectIdm,
        2.0,
    );
    push(
        "pretrain the trait VAE `vae`".into(),
        Output::Checkpoints(strings(&["vae"])),
        Job::PretrainVae,
        162.0,
    );
    ego(&mut push, LIU, "the baseline ego against IDM traffic:", 545.0);
    push(
        "train the social drivers (guides, meta-policy, ablation, A2C) and their reports".into(),
        Output::Trained(ck.clone(), social_outputs(scaled)),
        // Guides 3 M, six meta-policy runs of 24 M and the A2C set at 8 M
        // took 7930 s (2026-12-21); the A2C set at 24 M adds about 7 × 300 s.
        Job::Social,
        10000.0,
    );
    push(
        "the dial check of the social drivers with the baseline ego".into(),
        Output::DialWith(
            dial_csv.clone(),
            "liu2022",
            manifests(ck, &evaluation_checkpoints(&FIRST_DIAL_EGOS)),
        ),
        Job::Dial(&FIRST_DIAL_EGOS),
        19.0,
    );
    push(
        "collect mixed windows (IDM and meta-policy cars)".into(),
        Output::FileOr(mixed_data.clone(), "vae_mixed"),
        Job::CollectMixed,
        29.0,
    );
    push(
        "pretrain the mixed trait VAE `vae_mixed`".into(),
        Output::Checkpoints(strings(&["vae_mixed"])),
        Job::PretrainMixed,
        162.0,
    );
    // 24 M samples with 24 validations: the seven runs of the staged chain
    // of 2026-12-21 took 1398–1788 s (median 1472 s).
    ego(&mut push, OURS, "the robust ego (IDM or meta-policy episodes):", 1470.0);
    ego(
        &mut push,
        OURS_WO_GUIDES,
        "the ablation (IDM or ablation episodes):",
        1470.0,
    );
    ego(
        &mut push,
        OURS_U33,
        "beyond the paper, the robust ego over the whole dial (IDM or meta-policy episodes, β ~ U(−3, 3)):",
        1470.0,
    );
    ego(
        &mut push,
        MA2020,
        "the Ma et al. 2020 baseline (supervised trait labels, IDM traffic):",
        // The staged chain of 2026-12-21, its classifier on both cores.
        1110.0,
    );
    push(
        "the ceiling of every social set (a clairvoyant planning ego)".into(),
        Output::Report(args.reports.join("oracle.csv"), manifests(ck, &social_checkpoints())),
        Job::Oracle,
        // 77 s in the staged chain of 2026-12-21 (919 s on 2026-12-17).
        80.0,
    );
    push(
        "cross-evaluation (5 egos × 6 social sets)".into(),
        Output::Report(args.reports.join("cross_eval.csv"), {
            let mut inputs = manifests(ck, &EGOS.map(|e| e.name));
            inputs.extend(manifests(ck, &evaluation_checkpoints::<&str>(&[])));
            inputs
        }),
        Job::CrossEval(None),
        43.0,
    );
    if multi {
        for i in 0..seeds {
            push(
                format!(
                    "cross-evaluation of seed {} of {seeds} ({})",
                    i + 1,
                    SEEDED_EGOS.join(",")
                ),
                Output::Report(seeds::seed_dir(&args.reports, i).join("cross_eval.csv"), {
                    // The seed's egos from its directory, the rest shipped.
                    let mut inputs = manifests(&seeds::seed_dir(ck, i), &ego_checkpoints(&SEEDED_EGOS));
                    inputs.extend(manifests(ck, &evaluation_checkpoints::<&str>(&[])));
                    inputs
                }),
                Job::CrossEval(Some(i)),
                33.0,
            );
        }
        push(
            format!("the cross-evaluation over {seeds} seeds (mean and spread)"),
            Output::Report(
                args.reports.join("cross_eval_seeds.csv"),
                (0..seeds)
                    .map(|i| seeds::seed_dir(&args.reports, i).join("cross_eval.csv"))
                    .collect(),
            ),
            Job::CrossEvalSeeds,
            2.0,
        );
    }
    push(
        "qualitative figure".into(),
        Output::Report(
            args.reports.join("qualitative.png"),
            // The egos `qualitative` draws by default, as its stage runs it.
            manifests(ck, &evaluation_checkpoints(&defaults::<QualitativeArgs>(&[])?.egos)),
        ),
        Job::Qualitative,
        10.0,
    );
    push(
        "the dial check with the baseline and the robust egos".into(),
        Output::DialWith(dial_csv, "ours", manifests(ck, &evaluation_checkpoints(&DIAL_EGOS))),
        Job::Dial(&DIAL_EGOS),
        110.0,
    );
    push(
        "the causal planner on every social set (knows the drivers, not their draws)".into(),
        Output::Report(
            args.reports.join("oracle_causal.json"),
            manifests(ck, &social_checkpoints()),
        ),
        Job::OracleCausal,
        CAUSAL_ESTIMATE_S,
    );
    Ok(v)
}

/// The causal planner's stage at scale 1 (s): its three pairs of sets on
/// the two cores, 100 episodes each (the A2C sets 1832 s, the two sets of
/// the meta-policy 835 s, the ablation and IDM 546 s), measured on
/// 2026-12-23 at 9171b25 while builds and tests shared the machine.
const CAUSAL_ESTIMATE_S: f64 = 1832.0 + 835.0 + 546.0;

/// Runs `pipeline`.
pub fn run(args: &PipelineArgs) -> Result<()> {
    anyhow::ensure!(args.scale > 0.0 && args.scale.is_finite(), "--scale must be positive");
    anyhow::ensure!(args.seeds >= 1, "--seeds must be at least 1");
    let start = Instant::now();
    let tiny = args.scale < 1.0;
    let scaled = |n: u64| ((n as f64 * args.scale).round() as u64).max(1);
    let ck = args.checkpoints.display().to_string();
    let rp = args.reports.display().to_string();
    let with_dirs = |mut a: Vec<String>, ckpt_flag: &str| {
        a.extend([ckpt_flag.to_string(), ck.clone(), "--reports".into(), rp.clone()]);
        a
    };
    // One `train-ego` run, `samples` scaled, into the pipeline's directories
    // or into those of seed index `i`: fresh, unless it resumes a run of
    // this stage that was cut off (a finished run of another budget is
    // retrained from the start, not continued).
    let train = |e: &Ego, i: Option<usize>| -> Result<()> {
        let seed = seeds::seed_of(e.seed, i.unwrap_or(0));
        let dir = match i {
            None => args.checkpoints.clone(),
            Some(i) => seeds::seed_dir(&args.checkpoints, i),
        };
        let resume = !args.force && train_ego::cut_off(&dir, e.name, scaled(e.samples), seed);
        let mut a = strings(&["--name", e.name]);
        if !resume {
            a.push("--fresh".into());
        }
        a.extend(strings(e.flags));
        if let Some(set) = e.social {
            a.extend(["--social".to_string(), set.to_string()]);
        }
        a.extend(["--seed".to_string(), seed.to_string()]);
        match i {
            None => a = with_dirs(a, "--checkpoints"),
            Some(i) => {
                let dir = |base: &Path| seeds::seed_dir(base, i).display().to_string();
                a.extend(["--checkpoints".into(), dir(&args.checkpoints)]);
                a.extend(["--reports".into(), dir(&args.reports)]);
                a.extend(["--inputs".into(), ck.clone()]);
            }
        }
        let mut ego: TrainEgoArgs = defaults(&a)?;
        ego.samples = scaled(e.samples);
        shrink_ego(&mut ego, tiny);
        train_ego::train_ego(&ego)
    };
    let stages = stages(args, &scaled)?;
    let n = stages.len();
    // The estimate: the remaining stages' scale-1 times, times the scale,
    // corrected by how the finished stages compared with theirs.
    let (mut spent_expected, mut spent_actual) = (0.0f64, 0.0f64);
    let done = |s: &Stage| -> bool {
        !args.force
            && match &s.output {
                Output::Checkpoints(v) => v.iter().all(|o| checkpoint::exists(&args.checkpoints, o)),
                Output::Trained(dir, v) => v.iter().all(|(name, target)| checkpoint::finished(dir, name, *target)),
                Output::Shipped(name, n) => seeds::shipped(&args.checkpoints, name, *n),
                Output::FileOr(f, c) => f.is_file() || checkpoint::exists(&args.checkpoints, c),
                Output::Report(f, inputs) => fresh(f, inputs),
                Output::DialWith(f, ego, inputs) => dial_has(f, ego) && fresh(f, inputs),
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
                Output::Trained(dir, v) => v
                    .iter()
                    .map(|(name, target)| format!("{name} in {} (trained on {target} samples or more)", dir.display()))
                    .collect::<Vec<_>>()
                    .join(", "),
                Output::Shipped(name, n) => format!("{name}, chosen among {n} seeds,"),
                Output::FileOr(f, c) => format!("{} or checkpoint `{c}`", f.display()),
                Output::Report(f, _) => f.display().to_string(),
                Output::DialWith(f, ego, _) => format!("{} with rows for `{ego}`", f.display()),
            };
            eprintln!("skipped: {what} exists");
            continue;
        }
        if let Output::Report(f, inputs) | Output::DialWith(f, _, inputs) = &stage.output
            && let Some(newer) = newer_input(f, inputs)
        {
            eprintln!(
                "redoing: {} is older than {}, which it was made from",
                f.display(),
                newer.display()
            );
        }
        if args.dry_run {
            eprintln!("would run");
            continue;
        }
        // A training stage that starts with checkpoints in place (a run cut
        // off, or finished parts that it skips) takes less than a whole
        // stage: it says nothing about how fast this machine runs stages.
        let partial = match &stage.output {
            Output::Trained(dir, v) => v.iter().any(|(name, _)| checkpoint::exists(dir, name)),
            _ => false,
        };
        let t0 = Instant::now();
        match &stage.job {
            Job::CollectIdm => {
                let mut c: CollectArgs = defaults(&strings(&["--seed", "1"]))?;
                c.out = idm_windows(args);
                c.windows = scaled(budget::VAE_WINDOWS) as usize;
                vae::collect(&c)?;
            }
            Job::PretrainVae => pretrain(args, &idm_windows(args), "vae", tiny, scaled)?,
            Job::TrainEgo(e, i) => train(e, *i)?,
            Job::Ship(e) => {
                let c = seeds::ship_best(&args.checkpoints, &args.reports, e.name, args.seeds)?;
                eprintln!(
                    "shipping seed {} of `{}` (--seed {}: validation success {:.3}, collision {:.3})",
                    c.index + 1,
                    e.name,
                    c.seed,
                    c.success,
                    c.collision
                );
            }
            Job::Social => {
                let mut s: TrainSocialArgs = defaults(&with_dirs(vec![], "--checkpoints"))?;
                s.guide_samples = scaled(budget::GUIDES);
                s.meta_samples = scaled(budget::META);
                s.a2c_samples = scaled(budget::A2C);
                s.eval_samples = scaled(budget::SOCIAL_EVAL);
                s.meta_seeds = budget::META_SEEDS;
                s.select_episodes = scaled(budget::META_SELECT_EPISODES) as usize;
                // [K]'s anti-stall term in every social car's reward: see `budget::META`.
                s.common.anti_stall = true;
                s.skip_existing = !args.force;
                if tiny {
                    s.common.envs = s.common.envs.min(4);
                    s.common.steps = s.common.steps.min(8);
                    s.common.hidden = s.common.hidden.min(16);
                    s.common.quiet = true;
                }
                // A run of the social stage killed midway resumes; any other
                // resume state (a finished run of another budget) is dropped
                // so that its run starts over instead of continuing it.
                let mut stages = Vec::new();
                for (name, target) in social_outputs(&scaled) {
                    // The meta-policies train each seed in a directory of its own.
                    if name.starts_with("social_meta") && s.meta_seeds > 1 {
                        for i in 0..s.meta_seeds {
                            let dir = crate::train::social::seeds::seed_dir(&s.common.checkpoints, i);
                            stages.push((dir, name.clone(), target));
                        }
                    }
                    stages.push((s.common.checkpoints.clone(), name, target));
                }
                for (dir, name, target) in &stages {
                    if !checkpoint::finished(dir, name, *target)
                        && social_train::discard_unless_cut_off(dir, name, *target)?
                    {
                        eprintln!(
                            "`{name}` in {} starts over: its resume state is not of a run of {target} agent-samples cut off",
                            dir.display()
                        );
                    }
                }
                social_train::train_social(&s)?;
            }
            Job::CollectMixed => {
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
                c.out = mixed_windows(args);
                c.windows = scaled(budget::VAE_WINDOWS) as usize;
                vae::collect(&c)?;
            }
            Job::PretrainMixed => pretrain(args, &mixed_windows(args), "vae_mixed", tiny, scaled)?,
            Job::CrossEval(seed) => {
                let mut c: CrossEvalArgs = defaults(&with_dirs(vec![], "--checkpoints"))?;
                c.set.episodes = scaled(budget::CROSS_EVAL_EPISODES).max(2) as usize;
                if let Some(i) = seed {
                    c.egos = SEEDED_EGOS.map(String::from).to_vec();
                    c.egos_from = Some(seeds::seed_dir(&args.checkpoints, *i));
                    c.reports = seeds::seed_dir(&args.reports, *i);
                }
                cross_eval::run(&c)?;
            }
            Job::CrossEvalSeeds => {
                let tables = (0..args.seeds)
                    .map(|i| {
                        let t = seeds::seed_dir(&args.reports, i).join("cross_eval.csv");
                        format!("{i}={}", t.display())
                    })
                    .collect();
                cross_eval_seeds::run(&CrossEvalSeedsArgs {
                    tables,
                    reports: args.reports.clone(),
                })?;
            }
            Job::Oracle => {
                let mut o: OracleArgs = defaults(&with_dirs(vec![], "--checkpoints"))?;
                o.set.episodes = scaled(budget::ORACLE_EPISODES).max(2) as usize;
                if tiny {
                    // A few plans: the episodes of untrained drivers are long.
                    o.library.branch_every = 100;
                    o.library.go_first = vec![10];
                    o.library.creep_first = vec![];
                }
                oracle::run(&o)?;
            }
            Job::OracleCausal => {
                let mut o: OracleArgs = defaults(&with_dirs(strings(&["--causal"]), "--checkpoints"))?;
                o.set.episodes = scaled(budget::ORACLE_EPISODES).max(2) as usize;
                if tiny {
                    // Untrained drivers' episodes run to the time limit: a few short plans.
                    o.planner.futures = 1;
                    o.planner.horizon = 10;
                    o.planner.replan_every = 25;
                    o.planner.wait_then_go = vec![10];
                    o.planner.creep_then_go = vec![];
                    o.planner.go_then_wait = vec![];
                    o.planner.creep_then_wait = vec![];
                }
                oracle::run(&o)?;
            }
            Job::Dial(egos) => {
                let mut d: DialArgs = defaults(&with_dirs(strings(&["--egos", &egos.join(",")]), "--checkpoints"))?;
                d.set.episodes = scaled(budget::DIAL_EPISODES).max(2) as usize;
                dial::run(&d)?;
            }
            Job::Qualitative => {
                let mut q: QualitativeArgs = defaults(&strings(&["--checkpoints", &ck]))?;
                q.out = args.reports.join("qualitative.png");
                qualitative::run(&q)?;
            }
        }
        if !partial {
            spent_expected += stage.expected_s * args.scale;
            spent_actual += t0.elapsed().as_secs_f64();
        }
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
        // A few validations over the second half (about 4).
        let updates = ego.samples / (ego.envs * ego.steps) as u64;
        ego.select.select_every = (updates / 8).max(1);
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Writes `path` and sets its time of last writing `secs` after `base`.
    fn touch(path: &Path, base: SystemTime, secs: u64) {
        std::fs::write(path, b"x").unwrap();
        let f = std::fs::File::options().write(true).open(path).unwrap();
        f.set_modified(base + Duration::from_secs(secs)).unwrap();
    }

    #[test]
    fn a_report_older_than_an_input_is_stale_and_checkout_order_is_not() {
        let dir = tempfile::tempdir().unwrap();
        let base = SystemTime::UNIX_EPOCH + Duration::from_secs(1_800_000_000);
        let (report, ego, social) = (
            dir.path().join("r.csv"),
            dir.path().join("e.json"),
            dir.path().join("s.json"),
        );
        let inputs = vec![ego.clone(), social.clone(), dir.path().join("missing.json")];
        assert!(!fresh(&report, &inputs), "a missing report is not fresh");
        touch(&report, base, 100);
        touch(&social, base, 0);
        // Written a few seconds after the report, as a clean checkout may.
        touch(&ego, base, 130);
        assert!(fresh(&report, &inputs));
        // Retrained or shipped after the report was made.
        touch(&ego, base, 100 + 3600);
        assert!(!fresh(&report, &inputs));
        assert_eq!(newer_input(&report, &inputs), Some(ego.as_path()));
        touch(&report, base, 100 + 3600 + 5);
        assert!(fresh(&report, &inputs));
    }

    #[test]
    fn every_report_stage_names_inputs_and_the_final_cross_evaluation_reads_the_shipped_egos() {
        let args = PipelineArgs {
            force: false,
            checkpoints: "ck".into(),
            reports: "rp".into(),
            data: "data".into(),
            scale: 1.0,
            seeds: 3,
            dry_run: true,
        };
        let stages = stages(&args, &|n| n).unwrap();
        let inputs_of = |file: &str| -> Vec<PathBuf> {
            stages
                .iter()
                .find_map(|s| match &s.output {
                    Output::Report(f, i) if f == &Path::new("rp").join(file) => Some(i.clone()),
                    _ => None,
                })
                .unwrap()
        };
        for s in &stages {
            if let Output::Report(_, i) | Output::DialWith(_, _, i) = &s.output {
                assert!(!i.is_empty(), "{} has no inputs", s.title);
            }
        }
        let shipped = inputs_of("cross_eval.csv");
        assert!(shipped.contains(&PathBuf::from("ck/ego_ours.json")));
        assert!(shipped.contains(&PathBuf::from("ck/social_a2c_b-3.json")));
        let seed1 = inputs_of("seeds/s1/cross_eval.csv");
        assert!(seed1.contains(&PathBuf::from("ck/seeds/s1/ego_ours.json")));
        assert!(!seed1.contains(&PathBuf::from("ck/ego_ours.json")));
        // The ceiling depends on the social drivers only: a retrained ego
        // does not redo its ten minutes.
        let oracle = inputs_of("oracle.csv");
        assert!(
            oracle.iter().all(|p| p.to_string_lossy().starts_with("ck/social_")),
            "{oracle:?}"
        );
    }
}
