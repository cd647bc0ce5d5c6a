//! `social-report`: the validation of the social meta-policy (paper §V-B),
//! each as a CSV and a PNG in the report directory:
//!
//! - `kl_vs_beta.csv` (`beta,kl_meta,kl_meta_wo_guides`): KL(π*_β̄(·|o) ‖
//!   π(·|o, β)) at β ∈ {−1, −0.5, …, 3}, estimated on the states the
//!   evaluated meta-policy visits (every social car learned, all with this
//!   β, the baseline ego driving). At a guide β the guide is β̄ = β; at a
//!   midpoint there is no guide of that β, so the value is the mean of the
//!   KL to the two nearest guides (β ± 0.5), each estimated on half the
//!   samples. The guide sees each car as one of its own preference (the
//!   car's own β feature replaced by β̄) and runs recurrently alongside.
//! - `reward_vs_beta.csv` (`beta,reward_meta,reward_meta_wo_guides,
//!   reward_meta_ci95,reward_meta_wo_guides_ci95`): the mean undiscounted
//!   return R^i = Σ (r^i + β·r⁰) per finished car life while the car is
//!   present, from the same runs, with the half-widths of their 95%
//!   intervals.
//! - `speed_vs_beta.csv` (`beta,speed_meta,speed_meta_wo_guides`): the
//!   expected desired speed Σ_a p(a)·v(a) of one car in the fixed merging
//!   situation of the paper's Fig. 1: the ego half-way through its turn,
//!   crossing the lower lane at 1 m/s and about to enter the upper lane,
//!   and one learned car in the upper lane 9 m before it at 3 m/s.
//!
//! Actions are sampled from each policy (as in training). Nothing here is
//! tuned: the claims of the paper are checked and reported as they come
//! out, in `social_report.json`.

use crate::drivers::{GUIDE_BETAS, load_ego, load_guides, load_social_net};
use crate::plot::{self, Series};
use crate::train::rollout::Rollout;
use crate::train::social::collect::{GuideMatch, SocialCollector, TEACHER_COLS, Teacher};
use anyhow::Result;
use plotters::style::full_palette::{BLUE, RED};
use std::path::{Path, PathBuf};
use tjunction_core::agents::learned_social::{LearnedSocial, SocialNet};
use tjunction_core::agents::{Policy, Sampling};
use tjunction_core::nets::policy_net::PolicyNet;
use tjunction_core::obs::SOCIAL_OBS_DIM;
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::{
    ACTION_SPEEDS, BetaDist, Driver, Lane, MAX_SOCIAL, N_ACTIONS, ScenarioConfig, SocialMix, Trait, World,
};

/// Options of `social-report`.
#[derive(clap::Args, Debug, Clone)]
pub struct SocialReportArgs {
    /// Checkpoint directory.
    #[arg(long, default_value = crate::checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory.
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
    /// The ego driving in the KL and reward runs.
    #[arg(long, default_value = "ego_liu2022")]
    pub ego: String,
    /// Parallel environments of the KL and reward runs.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Agent-samples per β and method for the KL and reward.
    #[arg(long, default_value_t = 100_000)]
    pub samples: u64,
    /// Seed of the runs.
    #[arg(long, default_value_t = 0x5EED_50C1)]
    pub seed: u64,
}

/// The β grid of the KL and reward evaluations: −1, −0.5, …, 3.
pub fn beta_grid() -> Vec<f64> {
    (0..9).map(|k| -1.0 + 0.5 * k as f64).collect()
}

/// The guide heads compared at `beta`: the guide of that β, or the two
/// nearest guides at a midpoint.
pub fn neighbour_heads(beta: f64) -> Vec<usize> {
    if let Some(k) = GUIDE_BETAS.iter().position(|g| (g - beta).abs() < 1e-9) {
        return vec![k];
    }
    let mut idx: Vec<usize> = (0..GUIDE_BETAS.len()).collect();
    idx.sort_by(|a, b| {
        (GUIDE_BETAS[*a] - beta)
            .abs()
            .total_cmp(&(GUIDE_BETAS[*b] - beta).abs())
    });
    idx.truncate(2);
    idx.sort_unstable();
    idx
}

/// KL and reward of one method at one β.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct BetaPoint {
    /// The preference.
    pub beta: f64,
    /// KL(guide ‖ meta) (mean over the nearest guides at midpoints).
    pub kl: f64,
    /// Mean return per finished car life.
    pub reward: f64,
    /// Half-width of the reward's 95% interval (1.96 standard errors over lives).
    pub reward_ci95: f64,
    /// Valid agent-samples used.
    pub samples: u64,
    /// Finished car lives.
    pub lives: usize,
}

/// Estimates KL(guide ‖ `net`) and the reward of `net` at `beta` on
/// `samples` agent-samples (split between the nearest guides).
#[allow(clippy::too_many_arguments)]
pub fn kl_and_reward(
    net: &PolicyNet,
    guides: &PolicyNet,
    ego_dir: &Path,
    ego: &str,
    beta: f64,
    envs: usize,
    samples: u64,
    seed: u64,
) -> Result<BetaPoint> {
    let heads = neighbour_heads(beta);
    let per = samples.div_ceil(heads.len() as u64);
    let (mut kl_sum, mut total, mut lives) = (0f64, 0u64, Vec::new());
    for (n, &head) in heads.iter().enumerate() {
        let cfg = ScenarioConfig {
            social: SocialMix {
                learned_prob: 1.0,
                beta: BetaDist::Fixed(beta),
            },
            ..ScenarioConfig::default()
        };
        let teacher = Teacher::new(guides.clone(), GuideMatch::Head(head))?;
        let mut col = SocialCollector::new(
            cfg,
            envs,
            net.hidden(),
            derive_seed(seed, n as u64),
            load_ego(ego_dir, ego)?,
            Some(teacher),
        )?;
        let xd = col.extra_dim(&net.config().heads);
        let cw = xd - TEACHER_COLS;
        let mut r = Rollout::new(50, col.columns(), SOCIAL_OBS_DIM, xd, net.hidden());
        let (mut kl, mut count) = (0f64, 0u64);
        while count < per {
            col.collect(net, &mut r)?;
            for s in 0..r.len() {
                if r.valid[s] == 0.0 || r.extra[s * xd + cw] == 0.0 {
                    continue;
                }
                let g = &r.extra[s * xd + cw + 1..s * xd + cw + TEACHER_COLS];
                let p = &col.probs[s * N_ACTIONS..(s + 1) * N_ACTIONS];
                kl += kl_discrete(g, p);
                count += 1;
            }
        }
        kl_sum += kl / count.max(1) as f64;
        total += count;
        lives.append(&mut col.lives);
    }
    let n = lives.len().max(1) as f64;
    let mean = lives.iter().map(|l| l.1).sum::<f64>() / n;
    let var = lives.iter().map(|l| (l.1 - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    Ok(BetaPoint {
        beta,
        kl: kl_sum / heads.len() as f64,
        reward: mean,
        reward_ci95: 1.96 * (var / n).sqrt(),
        samples: total,
        lives: lives.len(),
    })
}

/// KL(p ‖ q) of two discrete distributions.
pub fn kl_discrete(p: &[f32], q: &[f32]) -> f64 {
    p.iter()
        .zip(q)
        .filter(|(a, _)| **a > 0.0)
        .map(|(a, b)| *a as f64 * ((*a as f64).ln() - (b.max(1e-12) as f64).ln()))
        .sum()
}

/// The fixed merging situation of the paper's Fig. 1 with one learned car
/// of preference `beta`; returns the world and the car's slot.
pub fn merging_situation(beta: f64) -> Result<(World, usize)> {
    let mut w = World::new(ScenarioConfig::clear_road(), 0)?;
    w.clear_traffic();
    // s = 3.5 m into the turn: (1.0, 3.3), crossing the lower lane at 1 m/s.
    w.place_ego(3.5, 1.0)?;
    let slot = w.place_social(Lane::Upper, -8.0, 3.0, Trait::Conservative, Driver::External, beta)?;
    Ok((w, slot))
}

/// The expected desired speed Σ p(a)·v(a) of `policy`'s car in the merging
/// situation at `beta` (a fresh recurrent state, the first decision).
pub fn merging_speed(policy: &mut dyn Policy, beta: f64) -> Result<f64> {
    let (w, slot) = merging_situation(beta)?;
    let worlds = [w];
    let mut out = vec![0u8; MAX_SOCIAL];
    policy.act(&worlds, &mut out)?;
    let p = policy
        .probs(0, slot)
        .ok_or_else(|| anyhow::anyhow!("the policy gave no probabilities for the merging car"))?;
    Ok(p.iter().zip(ACTION_SPEEDS).map(|(p, v)| *p as f64 * v).sum())
}

fn write_csv(path: &Path, header: &str, rows: &[Vec<f64>]) -> Result<()> {
    let mut text = format!("{header}\n");
    for r in rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:.6}")).collect();
        text += &cells.join(",");
        text += "\n";
    }
    if let Some(p) = path.parent() {
        std::fs::create_dir_all(p)?;
    }
    crate::checkpoint::write_atomic(path, text.as_bytes())
}

fn plot2(path: &Path, title: &str, y: &str, rows: &[Vec<f64>]) -> Result<()> {
    plot::line_plot(
        path,
        title,
        "preference β",
        y,
        &[
            Series {
                label: "meta-policy (guided)",
                points: rows.iter().map(|r| (r[0], r[1])).collect(),
                color: BLUE,
            },
            Series {
                label: "meta-policy w/o guides",
                points: rows.iter().map(|r| (r[0], r[2])).collect(),
                color: RED,
            },
        ],
    )
}

/// Runs `social-report`.
pub fn social_report(args: &SocialReportArgs) -> Result<()> {
    anyhow::ensure!(args.envs >= 1 && args.samples >= 1, "--envs and --samples must be >= 1");
    let dir = &args.checkpoints;
    let guides = load_guides(dir, "social_guides")?;
    let meta = load_social_net(dir, "social_meta", "social_meta")?;
    let wo = load_social_net(dir, "social_meta_wo_guides", "social_meta")?;
    // The two methods run on two threads (same seeds, so the same episodes
    // start for both).
    let sweep = |net: &PolicyNet, label: &str| -> Result<Vec<BetaPoint>> {
        let mut out = Vec::new();
        for (k, beta) in beta_grid().into_iter().enumerate() {
            let seed = derive_seed(args.seed, k as u64);
            let p = kl_and_reward(net, &guides, dir, &args.ego, beta, args.envs, args.samples, seed)?;
            eprintln!(
                "{label} β {beta:+.1}: KL {:.4}, reward {:.3} ({} samples, {} lives)",
                p.kl, p.reward, p.samples, p.lives
            );
            out.push(p);
        }
        Ok(out)
    };
    let (pa, pb) = std::thread::scope(|s| {
        let ha = s.spawn(|| sweep(&meta.net, "meta"));
        let pb = sweep(&wo.net, "meta_wo_guides");
        let pa = ha
            .join()
            .map_err(|_| anyhow::anyhow!("the meta-policy sweep panicked"))
            .and_then(|r| r);
        (pa, pb)
    });
    let (pa, pb) = (pa?, pb?);
    let mut kl_rows = Vec::new();
    let mut rew_rows = Vec::new();
    let mut points = Vec::new();
    for (a, b) in pa.into_iter().zip(pb) {
        kl_rows.push(vec![a.beta, a.kl, b.kl]);
        rew_rows.push(vec![a.beta, a.reward, b.reward, a.reward_ci95, b.reward_ci95]);
        points.push((a, b));
    }
    let speed_rows = speed_table(&meta, &wo)?;
    let rep = &args.reports;
    write_csv(&rep.join("kl_vs_beta.csv"), "beta,kl_meta,kl_meta_wo_guides", &kl_rows)?;
    write_csv(
        &rep.join("reward_vs_beta.csv"),
        "beta,reward_meta,reward_meta_wo_guides,reward_meta_ci95,reward_meta_wo_guides_ci95",
        &rew_rows,
    )?;
    write_csv(
        &rep.join("speed_vs_beta.csv"),
        "beta,speed_meta,speed_meta_wo_guides",
        &speed_rows,
    )?;
    plot2(
        &rep.join("kl_vs_beta.png"),
        "KL(guide || meta-policy) vs β (midpoints: mean over the two nearest guides)",
        "KL divergence",
        &kl_rows,
    )?;
    plot2(
        &rep.join("reward_vs_beta.png"),
        "Mean return per social car life vs β",
        "return",
        &rew_rows,
    )?;
    plot2(
        &rep.join("speed_vs_beta.png"),
        "Expected desired speed in the merging situation vs β",
        "desired speed (m/s)",
        &speed_rows,
    )?;
    let checks = claim_checks(&kl_rows, &rew_rows, &speed_rows);
    let summary = serde_json::json!({
        "what": "social meta-policy validation (paper §V-B)",
        "samples_per_beta": args.samples,
        "ego": args.ego,
        "kl_midpoints": "mean of KL to the two nearest guides (β ± 0.5), each on half the samples",
        "points": points.iter().map(|(a, b)| serde_json::json!({ "meta": a, "meta_wo_guides": b })).collect::<Vec<_>>(),
        "checks": checks,
    });
    crate::checkpoint::write_atomic(
        &rep.join("social_report.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    println!("{}", serde_json::to_string_pretty(&checks)?);
    Ok(())
}

/// The expected desired speed of both meta-policies at β ∈ {−1, −0.75, …, 3}.
pub fn speed_table(meta: &SocialNet, wo: &SocialNet) -> Result<Vec<Vec<f64>>> {
    let mut rows = Vec::new();
    for k in 0..17 {
        let beta = -1.0 + 0.25 * k as f64;
        let mut a = LearnedSocial::new("meta", meta.clone(), Sampling::Sample(Rng::new(1)));
        let mut b = LearnedSocial::new("meta_wo_guides", wo.clone(), Sampling::Sample(Rng::new(1)));
        rows.push(vec![beta, merging_speed(&mut a, beta)?, merging_speed(&mut b, beta)?]);
    }
    Ok(rows)
}

/// Checks the paper's claims on the three tables (never tuned: reported).
pub fn claim_checks(kl: &[Vec<f64>], rew: &[Vec<f64>], speed: &[Vec<f64>]) -> serde_json::Value {
    let kl_fail: Vec<f64> = kl.iter().filter(|r| r[1] >= r[2]).map(|r| r[0]).collect();
    let rew_fail: Vec<f64> = rew.iter().filter(|r| r[1] < r[2]).map(|r| r[0]).collect();
    let aggressive: Vec<f64> = rew.iter().filter(|r| r[0] <= 0.0).map(|r| r[1] - r[2]).collect();
    // A gain counts when it exceeds the 95% interval of the difference
    // (rows without intervals count every positive gain).
    let significant: Vec<f64> = rew
        .iter()
        .filter(|r| r[0] <= 0.0)
        .filter(|r| {
            let ci = if r.len() >= 5 { r[3].hypot(r[4]) } else { 0.0 };
            r[1] - r[2] > ci
        })
        .map(|r| r[0])
        .collect();
    let non_mono = |c: usize| -> Vec<f64> {
        speed
            .windows(2)
            .filter(|w| w[1][c] > w[0][c] + 1e-9)
            .map(|w| w[1][0])
            .collect()
    };
    let meta_up = non_mono(1);
    serde_json::json!({
        "kl_meta_below_ablation_everywhere": kl_fail.is_empty(),
        "kl_betas_where_not": kl_fail,
        "reward_meta_at_least_ablation_everywhere": rew_fail.is_empty(),
        "reward_betas_where_not": rew_fail,
        "reward_gain_at_beta_le_0": aggressive,
        "reward_gain_beyond_its_95pct_interval_at": significant,
        "speed_meta_monotone_decreasing": meta_up.is_empty(),
        "speed_meta_rises_at": meta_up,
        "speed_ablation_monotone_decreasing": non_mono(2).is_empty(),
        "speed_meta_range": [speed.first().map(|r| r[1]), speed.last().map(|r| r[1])],
    })
}
