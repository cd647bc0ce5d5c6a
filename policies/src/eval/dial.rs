//! `dial`: does β dial a learned social driver from adversarial to
//! cooperative? Every social car of an episode is driven by one learned
//! driver at one fixed β (the meta-policy and its ablation at that β; the
//! A2C set by the driver trained for that β; the guides by the head of that
//! β̄), and an ego drives among them over seeded episodes that no training
//! used. The ego's success, collision and timeout rates per β, beside its
//! rates among IDM cars, show whether the dial works.
//!
//! Writes `dial.csv` (`policy,ego,beta,success,collision,timeout`),
//! `dial.json` (the same with 95% intervals, the IDM reference per ego and
//! the three properties of a working dial, see [`Properties`]) and
//! `dial.png` (the ego's success against β, one line per driver, one panel
//! per ego) into the report directory.

use crate::checkpoint;
use crate::drivers::{GUIDE_BETAS, ReadCheckpoint, a2c_name, social_net_from};
use crate::eval::cross_eval::ego_checkpoint;
use crate::eval::ego::ego_policy;
use crate::eval::episodes::{EpisodeSet, EvalResult, Rate};
use crate::plot::register_font;
use anyhow::{Context, Result};
use plotters::prelude::*;
use plotters::style::full_palette::{GREY_600, ORANGE_700, PURPLE_500};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tjunction_core::agents::learned_social::LearnedSocial;
use tjunction_core::agents::{Policy, Sampling};
use tjunction_core::rng::{Rng, derive_seed};
use tjunction_core::sim::config::validate_beta;
use tjunction_core::sim::{BetaDist, Outcome, SocialMix};

/// The columns of `dial.csv`.
pub const CSV_HEADER: &str = "policy,ego,beta,success,collision,timeout";

/// The learned drivers the dial can turn, as (name, what drives a car at β).
pub const POLICIES: &[(&str, &str)] = &[
    ("meta", "the meta-policy `social_meta` at β"),
    ("meta_wo_guides", "the ablation `social_meta_wo_guides` at β"),
    ("a2c", "the A2C driver `social_a2c_b{β}` (integer β only)"),
    (
        "guides",
        "the head β̄ = β of `social_guides` (β in {-1, 0, 1, 2, 3} only)",
    ),
];

/// The β of a working dial's cooperative end: at these β and above the ego
/// should do about as well as among IDM cars.
pub const COOPERATIVE_BETA: f64 = 2.0;
/// The least success the ego should keep among cooperative cars.
pub const COOPERATIVE_SUCCESS: f64 = 0.80;
/// The β of a working dial's adversarial end: at these β and below the cars
/// should make the ego fail more often than IDM cars do.
pub const ADVERSARIAL_BETA: f64 = -1.0;

/// Options of `dial`.
#[derive(clap::Args, Debug, Clone)]
pub struct DialArgs {
    /// Learned drivers to turn: meta, meta_wo_guides, a2c, guides.
    #[arg(long, value_delimiter = ',', default_value = "meta,meta_wo_guides,a2c")]
    pub policies: Vec<String>,
    /// Ego methods (short names, as `cross-eval`: ma2020, liu2022,
    /// ours_wo_guides, ours), `ego_plan` (the ego that reads each car's β
    /// and plans on it: slow, about 5 s an episode among learned cars), or
    /// `causal` (the reference planner of `oracle --causal`, which knows
    /// every car's β and its driver's network; `meta`, `meta_wo_guides`
    /// and `a2c` drivers).
    #[arg(long, value_delimiter = ',', default_value = "liu2022")]
    pub egos: Vec<String>,
    /// The fixed preferences (a driver that cannot take a β is skipped there).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "-3,-2,-1,0,1,2,3"
    )]
    pub betas: Vec<f64>,
    /// The episodes of every (driver, ego, β) and of each ego's IDM
    /// reference (`--con-prob`: of the reference's IDM cars).
    #[command(flatten)]
    pub set: EpisodeSet,
    /// The social cars take their most likely action instead of sampling
    /// one (the cross-evaluation and training sample).
    #[arg(long)]
    pub greedy: bool,
    /// The `causal` ego: among learned cars, enter the lanes only on a plan
    /// that crosses them within the horizon (its default, as `oracle
    /// --causal`'s); `--causal-hold-short false` to enter on any plan.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub causal_hold_short: Option<bool>,
    /// Cells evaluated at once (threads).
    #[arg(long, default_value_t = crate::threads::default_threads())]
    pub jobs: usize,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Report directory.
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
}

/// One (driver, ego, β) cell, or an ego's IDM reference (`policy` `idm`,
/// no β).
#[derive(Clone, Debug, serde::Serialize)]
pub struct DialCell {
    /// The learned driver (or `idm`).
    pub policy: String,
    /// Ego method (short name).
    pub ego: String,
    /// The fixed β of every social car (`None`: the IDM reference).
    pub beta: Option<f64>,
    /// The evaluation.
    pub result: EvalResult,
    /// How the failures ended: collision, off-road, deadlock (a brake-locked
    /// ego beside a stopped car), episode counts.
    pub failures: Failures,
}

/// Failure counts by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Failures {
    /// The ego hit a car.
    pub collision: usize,
    /// The ego left the road.
    pub off_road: usize,
    /// The ego stood brake-locked beside a stopped car.
    pub deadlock: usize,
}

impl Failures {
    /// Counts the failures among an evaluation's episodes.
    pub fn of(r: &EvalResult) -> Self {
        let mut f = Self::default();
        for rec in &r.records {
            match rec.outcome {
                Outcome::Collision => f.collision += 1,
                Outcome::OffRoad => f.off_road += 1,
                Outcome::Deadlock => f.deadlock += 1,
                Outcome::Success | Outcome::Timeout => {}
            }
        }
        f
    }
}

/// Whether a driver's dial works for one ego, property by property
/// (`method` of issue 15): the ego's success rises with β; at β ≥
/// [`COOPERATIVE_BETA`] it keeps at least [`COOPERATIVE_SUCCESS`]; at β ≤
/// [`ADVERSARIAL_BETA`] it fails more often than among IDM cars.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Properties {
    /// The learned driver.
    pub policy: String,
    /// Ego method.
    pub ego: String,
    /// Success at the highest β is above success at the lowest (their 95%
    /// intervals disjoint), and no step up in β lowers it by more than the
    /// two intervals allow (they overlap).
    pub rises_with_beta: bool,
    /// Every β ≥ [`COOPERATIVE_BETA`] gives success ≥ [`COOPERATIVE_SUCCESS`].
    pub cooperative_close_to_idm: bool,
    /// Every β ≤ [`ADVERSARIAL_BETA`] gives a success whose 95% interval
    /// lies below the ego's success among IDM cars.
    pub adversarial_beats_idm: bool,
}

/// The dial's properties for every (driver, ego) among `cells` that has
/// both an IDM reference and at least two β.
pub fn properties(cells: &[DialCell]) -> Vec<Properties> {
    let mut out = Vec::new();
    let mut pairs: Vec<(&str, &str)> = Vec::new();
    for c in cells.iter().filter(|c| c.beta.is_some()) {
        if !pairs.contains(&(c.policy.as_str(), c.ego.as_str())) {
            pairs.push((&c.policy, &c.ego));
        }
    }
    for (policy, ego) in pairs {
        let Some(idm) = cells
            .iter()
            .find(|c| c.beta.is_none() && c.ego == ego)
            .map(|c| c.result.success)
        else {
            continue;
        };
        let mut row: Vec<(f64, Rate)> = cells
            .iter()
            .filter(|c| c.policy == policy && c.ego == ego)
            .filter_map(|c| c.beta.map(|b| (b, c.result.success)))
            .collect();
        row.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (Some(first), Some(last)) = (row.first(), row.last()) else {
            continue;
        };
        if row.len() < 2 {
            continue;
        }
        let rises = last.1.lo > first.1.hi && row.windows(2).all(|w| w[1].1.hi >= w[0].1.lo);
        let coop: Vec<&(f64, Rate)> = row.iter().filter(|(b, _)| *b >= COOPERATIVE_BETA).collect();
        let adv: Vec<&(f64, Rate)> = row.iter().filter(|(b, _)| *b <= ADVERSARIAL_BETA).collect();
        out.push(Properties {
            policy: policy.into(),
            ego: ego.into(),
            rises_with_beta: rises,
            cooperative_close_to_idm: !coop.is_empty() && coop.iter().all(|(_, r)| r.p >= COOPERATIVE_SUCCESS),
            adversarial_beats_idm: !adv.is_empty() && adv.iter().all(|(_, r)| r.hi < idm.p),
        });
    }
    out
}

/// The social mix and the driver of every car for `policy` at `beta`, or
/// `None` when that driver has no β there (A2C at a non-integer β, the
/// guides off B̄); the driver samples its actions from a generator seeded
/// with `seed`.
pub fn fixed_beta_driver(
    policy: &str,
    beta: f64,
    dir: &Path,
    seed: u64,
) -> Result<Option<(SocialMix, Box<dyn Policy>)>> {
    fixed_beta_driver_with(policy, beta, dir, Sampling::Sample(Rng::new(seed ^ 0xD1A1_5EED)))
}

/// [`fixed_beta_driver`] with the given action selection.
pub fn fixed_beta_driver_with(
    policy: &str,
    beta: f64,
    dir: &Path,
    sampling: Sampling,
) -> Result<Option<(SocialMix, Box<dyn Policy>)>> {
    fixed_beta_driver_from(policy, beta, &|n| checkpoint::read(dir, n), sampling)
}

/// How the dial's cars pick their actions for the episodes of base `seed`:
/// their most likely action (`greedy`), or a draw from a generator of that
/// base (what `dial` and the benchmark's dial use).
pub fn dial_sampling(seed: u64, greedy: bool) -> Sampling {
    if greedy {
        Sampling::Greedy
    } else {
        Sampling::Sample(Rng::new(derive_seed(seed, 0xD1A1) ^ 0xD1A1_5EED))
    }
}

/// [`fixed_beta_driver_with`] with its checkpoints from any source (the
/// Python package's are held in memory).
pub fn fixed_beta_driver_from(
    policy: &str,
    beta: f64,
    read: &ReadCheckpoint,
    sampling: Sampling,
) -> Result<Option<(SocialMix, Box<dyn Policy>)>> {
    validate_beta(beta).with_context(|| format!("β {beta} of the dial"))?;
    let net = match policy {
        "meta" => social_net_from(read, "social_meta", "social_meta")?,
        "meta_wo_guides" => social_net_from(read, "social_meta_wo_guides", "social_meta")?,
        "a2c" => {
            if beta.fract() != 0.0 {
                return Ok(None);
            }
            social_net_from(read, &a2c_name(beta as i32), "social_a2c")?
        }
        "guides" => {
            if !GUIDE_BETAS.contains(&beta) {
                return Ok(None);
            }
            social_net_from(read, "social_guides", "social_guides")?
        }
        _ => anyhow::bail!(
            "unknown dial driver `{policy}` (available: {})",
            POLICIES.iter().map(|p| p.0).collect::<Vec<_>>().join(", ")
        ),
    };
    let mix = SocialMix {
        learned_prob: 1.0,
        beta: BetaDist::Fixed(beta),
    };
    Ok(Some((mix, Box::new(LearnedSocial::new(policy, net, sampling)))))
}

/// The dial's name for the causal planner (a reference ego: it reads the
/// cars' β and knows their drivers' networks).
const CAUSAL: &str = "causal";

/// What `ego_policy` loads for the dial's ego `short`: an ego method's
/// checkpoint (as `cross-eval` names them), or the `ego_plan` or the causal
/// planner, which have none (the `ego_plan` reads every car's β with
/// `social_meta` and plans on it).
fn dial_ego(short: &str) -> Result<&'static str> {
    if short == tjunction_core::agents::ego_plan::NAME {
        return Ok(tjunction_core::agents::ego_plan::NAME);
    }
    if short == CAUSAL {
        return Ok(CAUSAL);
    }
    ego_checkpoint(short)
        .map_err(|e| anyhow::anyhow!("{e}, or `{}`, or `{CAUSAL}`", tjunction_core::agents::ego_plan::NAME))
}

/// The causal planner among the dial's `policy` drivers (`None`: the IDM
/// reference), with its model of them: the networks of the set that holds
/// every β of that driver.
fn causal_ego(policy: &str, beta: Option<f64>, dir: &Path, hold_short: Option<bool>) -> Result<Box<dyn Policy>> {
    let set = match (beta, policy) {
        (None, _) => "idm",
        (Some(_), "meta" | "meta_wo_guides") => policy,
        (Some(_), "a2c") => "a2c_u-3_3",
        (Some(_), other) => {
            anyhow::bail!("the causal planner knows the drivers of `meta`, `meta_wo_guides` and `a2c`, not `{other}`")
        }
    };
    // Its own scenario: the dial's cars stay at the cell's β.
    let mut scratch = tjunction_core::sim::ScenarioConfig::default();
    let base = tjunction_core::agents::PlannerConfig::default();
    let cfg = tjunction_core::agents::PlannerConfig {
        hold_short: hold_short.unwrap_or(base.hold_short),
        ..base
    };
    Ok(Box::new(crate::eval::ceiling::causal::planner_for(
        set,
        dir,
        cfg,
        &mut scratch,
    )?))
}

/// One cell to evaluate.
#[derive(Clone, Debug)]
struct Todo {
    policy: String,
    ego: String,
    beta: Option<f64>,
}

fn eval_cell(args: &DialArgs, t: &Todo) -> Result<DialCell> {
    let mut cfg = args.set.scenario();
    let mut social: Option<Box<dyn Policy>> = None;
    if let Some(b) = t.beta {
        let sampling = dial_sampling(args.set.seed, args.greedy);
        let (mix, p) = fixed_beta_driver_with(&t.policy, b, &args.checkpoints, sampling)?
            .ok_or_else(|| anyhow::anyhow!("`{}` has no driver at β = {b}", t.policy))?;
        cfg.social = mix;
        social = Some(p);
    }
    cfg.validate().context("scenario")?;
    let mut ego = match dial_ego(&t.ego)? {
        CAUSAL => causal_ego(&t.policy, t.beta, &args.checkpoints, args.causal_hold_short)?,
        name => ego_policy(name, &args.checkpoints, args.set.seed)?,
    };
    let r = args
        .set
        .evaluate(&cfg, ego.as_mut(), &mut social, |_| {})
        .with_context(|| match t.beta {
            Some(b) => format!("evaluating {} among `{}` cars at β = {b}", t.ego, t.policy),
            None => format!("evaluating {} among IDM cars", t.ego),
        })?;
    Ok(DialCell {
        policy: t.policy.clone(),
        ego: t.ego.clone(),
        beta: t.beta,
        failures: Failures::of(&r),
        result: r,
    })
}

/// Runs every cell, `jobs` at a time: each ego's IDM reference, then every
/// (driver, ego, β) that has a driver.
pub fn run_cells(args: &DialArgs) -> Result<Vec<DialCell>> {
    anyhow::ensure!(args.set.episodes > 0, "--episodes must be at least 1");
    anyhow::ensure!(
        !args.egos.is_empty() && !args.policies.is_empty() && !args.betas.is_empty(),
        "nothing to evaluate"
    );
    for b in &args.betas {
        validate_beta(*b).with_context(|| format!("--betas {b}"))?;
    }
    let mut todo = Vec::new();
    for ego in &args.egos {
        dial_ego(ego)?;
        todo.push(Todo {
            policy: "idm".into(),
            ego: ego.clone(),
            beta: None,
        });
    }
    for policy in &args.policies {
        // Loading each driver once here reports a missing checkpoint before
        // any episode runs, and which β it has.
        let mut betas = Vec::new();
        for &b in &args.betas {
            if fixed_beta_driver(policy, b, &args.checkpoints, 0)?.is_some() {
                betas.push(b);
            }
        }
        for ego in &args.egos {
            for &b in &betas {
                todo.push(Todo {
                    policy: policy.clone(),
                    ego: ego.clone(),
                    beta: Some(b),
                });
            }
        }
    }
    let n = todo.len();
    let start = Instant::now();
    crate::threads::par_map(
        &todo,
        args.jobs,
        |t| eval_cell(args, t),
        |_, c, f| {
            let at = c.beta.map_or("      ".to_string(), |b| format!("β {b:+.1}"));
            let label = format!(
                "{:<15} {:<10} {at} (deadlocks {})",
                c.policy, c.ego, c.failures.deadlock
            );
            eprintln!(
                "{}",
                c.result.progress_line(f, n, &label, start.elapsed().as_secs_f64())
            );
        },
    )
}

/// The CSV text of the cells with a β (the IDM references are in the JSON).
pub fn csv(cells: &[DialCell]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for c in cells {
        if let Some(b) = c.beta {
            s += &format!("{},{},{b},{}\n", c.policy, c.ego, c.result.rates_csv());
        }
    }
    s
}

/// The egos and the drivers (IDM references left out) among `cells`, in order of appearance.
fn egos_and_policies(cells: &[DialCell]) -> (Vec<&str>, Vec<&str>) {
    let mut egos: Vec<&str> = Vec::new();
    let mut policies: Vec<&str> = Vec::new();
    for c in cells {
        if !egos.contains(&c.ego.as_str()) {
            egos.push(&c.ego);
        }
        if c.beta.is_some() && !policies.contains(&c.policy.as_str()) {
            policies.push(&c.policy);
        }
    }
    (egos, policies)
}

/// A markdown table per ego: one row per driver, one column per β, each
/// cell `success / collision / timeout`; the IDM reference under it; then
/// the properties.
pub fn markdown(cells: &[DialCell], props: &[Properties]) -> String {
    let mut betas: Vec<f64> = cells.iter().filter_map(|c| c.beta).collect();
    betas.sort_by(f64::total_cmp);
    betas.dedup();
    let (egos, policies) = egos_and_policies(cells);
    let mut s = String::new();
    for ego in egos {
        s += &format!("ego `{ego}`: success / collision / timeout with every social car at one β\n\n| driver |");
        for b in &betas {
            s += &format!(" β = {b} |");
        }
        s += "\n|---|";
        s += &"---|".repeat(betas.len());
        s.push('\n');
        for p in &policies {
            s += &format!("| {p} |");
            for b in &betas {
                match cells
                    .iter()
                    .find(|c| c.ego == ego && c.policy == *p && c.beta == Some(*b))
                {
                    Some(c) => {
                        let r = &c.result;
                        s += &format!(" {:.3} / {:.3} / {:.3} |", r.success.p, r.collision.p, r.timeout.p);
                    }
                    None => s += " |",
                }
            }
            s.push('\n');
        }
        if let Some(c) = cells.iter().find(|c| c.ego == ego && c.beta.is_none()) {
            let r = &c.result;
            s += &format!(
                "\namong IDM cars: {:.3} / {:.3} / {:.3}\n",
                r.success.p, r.collision.p, r.timeout.p
            );
        }
        let yes = |b: bool| if b { "yes" } else { "no" };
        for p in props.iter().filter(|p| p.ego == ego) {
            s += &format!(
                "- {}: success rises with β: {}; at β ≥ {COOPERATIVE_BETA} success ≥ {COOPERATIVE_SUCCESS}: {}; \
                 at β ≤ {ADVERSARIAL_BETA} below IDM's: {}\n",
                p.policy,
                yes(p.rises_with_beta),
                yes(p.cooperative_close_to_idm),
                yes(p.adversarial_beats_idm)
            );
        }
        s.push('\n');
    }
    s
}

/// The ego's success against β with 95% intervals, one line per driver and
/// one panel per ego, the IDM reference dashed.
pub fn plot(cells: &[DialCell], path: &Path) -> Result<()> {
    register_font();
    let (egos, policies) = egos_and_policies(cells);
    let (b0, b1) = cells
        .iter()
        .filter_map(|c| c.beta)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), b| (lo.min(b), hi.max(b)));
    let (b0, b1) = if b0.is_finite() && b1 > b0 {
        (b0 - 0.3, b1 + 0.3)
    } else {
        (-3.5, 3.5)
    };
    let err = |e: String| anyhow::anyhow!("plotting {}: {e}", path.display());
    let panel_w = 560u32;
    let tmp = crate::plot::partial_png(path);
    let root = BitMapBackend::new(&tmp, (panel_w * egos.len().max(1) as u32, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let colors = [BLUE, ORANGE_700, PURPLE_500, GREEN, RED, GREY_600];
    for (area, ego) in root.split_evenly((1, egos.len().max(1))).iter().zip(&egos) {
        let mut chart = ChartBuilder::on(area)
            .caption(format!("the dial: ego `{ego}` among cars at one β"), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(b0..b1, 0.0..1.0)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("β of every social car")
            .y_desc("ego success")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        if let Some(c) = cells.iter().find(|c| c.ego == *ego && c.beta.is_none()) {
            let p = c.result.success.p;
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(b0, p), (b1, p)],
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| err(e.to_string()))?
                .label(format!("among IDM cars ({p:.2})"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        }
        for (k, policy) in policies.iter().enumerate() {
            let color = colors[k % colors.len()];
            let mut pts: Vec<(f64, Rate)> = cells
                .iter()
                .filter(|c| c.ego == *ego && c.policy == *policy)
                .filter_map(|c| c.beta.map(|b| (b, c.result.success)))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|(b, r)| (*b, r.p)),
                    color.stroke_width(2),
                ))
                .map_err(|e| err(e.to_string()))?
                .label(*policy)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            chart
                .draw_series(
                    pts.iter()
                        .map(|(b, r)| PathElement::new(vec![(*b, r.lo), (*b, r.hi)], color.stroke_width(1))),
                )
                .map_err(|e| err(e.to_string()))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    crate::plot::commit_png(&tmp, path)?;
    Ok(())
}

/// Runs `dial`.
pub fn run(args: &DialArgs) -> Result<()> {
    let cells = run_cells(args)?;
    let props = properties(&cells);
    std::fs::create_dir_all(&args.reports).with_context(|| format!("creating {}", args.reports.display()))?;
    let csv_path = args.reports.join("dial.csv");
    checkpoint::write_atomic(&csv_path, csv(&cells).as_bytes())?;
    let json = serde_json::json!({
        "what": "every social car driven by one learned driver at one fixed β; the ego's outcome rates (95% Wilson intervals)",
        "episodes": args.set.episodes,
        "seed": args.set.seed,
        "con_prob_of_the_idm_reference": args.set.con_prob,
        "social_actions": if args.greedy { "greedy" } else { "sampled" },
        "command": checkpoint::command_line(),
        "git_rev": checkpoint::git_rev(),
        "properties": props,
        "cells": cells,
    });
    checkpoint::write_atomic(
        &args.reports.join("dial.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    plot(&cells, &args.reports.join("dial.png"))?;
    println!("{}", markdown(&cells, &props));
    println!("wrote {} and dial.json/png", csv_path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_causal_ego_holds_short_unless_told() {
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            dial: DialArgs,
        }
        use clap::Parser;
        for (args, want) in [
            (&["x"][..], None),
            (&["x", "--causal-hold-short"], Some(true)),
            (&["x", "--causal-hold-short", "false"], Some(false)),
        ] {
            assert_eq!(
                Cli::try_parse_from(args).unwrap().dial.causal_hold_short,
                want,
                "{args:?}"
            );
        }
    }

    fn cell(policy: &str, beta: Option<f64>, k: usize) -> DialCell {
        let n = 200;
        DialCell {
            policy: policy.into(),
            ego: "liu2022".into(),
            beta,
            failures: Failures::default(),
            result: EvalResult {
                episodes: n,
                seed: 1,
                success: Rate::wilson(k, n),
                collision: Rate::wilson(n - k, n),
                timeout: Rate::wilson(0, n),
                mean_time_to_goal_s: 20.0,
                records: Vec::new(),
            },
        }
    }

    #[test]
    fn the_csv_has_the_issue_columns_and_no_idm_row() {
        let cells = [
            cell("idm", None, 184),
            cell("meta", Some(-3.0), 10),
            cell("a2c", Some(2.0), 170),
        ];
        let text = csv(&cells);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "policy,ego,beta,success,collision,timeout");
        assert_eq!(lines[1], "meta,liu2022,-3,0.050,0.950,0.000");
        assert_eq!(lines[2], "a2c,liu2022,2,0.850,0.150,0.000");
        assert_eq!(lines.len(), 3);
    }

    #[test]
    fn a_working_dial_has_all_three_properties_and_todays_has_one() {
        let idm = cell("idm", None, 184);
        // Rises, cooperative end near IDM's 0.92, adversarial end below it.
        let good = [(-3.0, 0), (-1.0, 40), (1.0, 120), (2.0, 170), (3.0, 180)];
        // A measured dial of an earlier shipped meta-policy (×200 episodes).
        let flat = [(-3.0, 37), (-1.0, 29), (0.0, 27), (1.0, 38), (2.0, 56), (3.0, 53)];
        let mut cells = vec![idm];
        cells.extend(good.iter().map(|&(b, k)| cell("good", Some(b), k)));
        cells.extend(flat.iter().map(|&(b, k)| cell("flat", Some(b), k)));
        let p = properties(&cells);
        assert_eq!(p.len(), 2);
        assert_eq!(
            (
                p[0].policy.as_str(),
                p[0].rises_with_beta,
                p[0].cooperative_close_to_idm,
                p[0].adversarial_beats_idm
            ),
            ("good", true, true, true)
        );
        assert_eq!(
            (
                p[1].policy.as_str(),
                p[1].cooperative_close_to_idm,
                p[1].adversarial_beats_idm
            ),
            ("flat", false, true)
        );
        // A significant drop between neighbours breaks "rises".
        let dip = [(-3.0, 0), (0.0, 150), (1.0, 60), (3.0, 180)];
        let mut cells = vec![cell("idm", None, 184)];
        cells.extend(dip.iter().map(|&(b, k)| cell("dip", Some(b), k)));
        assert!(!properties(&cells)[0].rises_with_beta);
        let md = markdown(&cells, &properties(&cells));
        assert!(md.contains("| dip |") && md.contains("among IDM cars: 0.920"), "{md}");
    }

    #[test]
    fn drivers_without_that_beta_are_skipped_and_bad_names_fail() {
        let dir = Path::new("/nonexistent");
        assert!(fixed_beta_driver("a2c", 0.5, dir, 1).unwrap().is_none());
        assert!(fixed_beta_driver("guides", -3.0, dir, 1).unwrap().is_none());
        let e = fixed_beta_driver("nope", 1.0, dir, 1).err().unwrap().to_string();
        assert!(e.contains("unknown dial driver `nope`"), "{e}");
        let e = fixed_beta_driver("meta", f64::NAN, dir, 1).err().unwrap();
        assert!(format!("{e:#}").contains("β NaN"), "{e:#}");
        // A driver that exists for β but has no checkpoint says which.
        let e = fixed_beta_driver("meta", 1.0, dir, 1).err().unwrap();
        assert!(format!("{e:#}").contains("social_meta"), "{e:#}");
    }

    #[test]
    fn the_dial_takes_the_ego_methods_and_the_ego_plan() {
        assert_eq!(dial_ego("ours").unwrap(), "ego_ours");
        assert_eq!(dial_ego("ego_plan").unwrap(), tjunction_core::agents::ego_plan::NAME);
        let e = dial_ego("nope").err().unwrap().to_string();
        assert!(
            e.contains("unknown ego method `nope`") && e.contains("or `ego_plan`") && e.contains("`causal`"),
            "{e}"
        );
        assert_eq!(dial_ego("causal").unwrap(), CAUSAL);
        let dir = Path::new(crate::checkpoint::DEFAULT_DIR);
        let e = causal_ego("guides", Some(1.0), dir, None).err().unwrap().to_string();
        assert!(e.contains("not `guides`"), "{e}");
    }
}
