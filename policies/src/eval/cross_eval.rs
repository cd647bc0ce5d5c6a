//! `cross-eval`: the paper's main result (§V-C, Fig. 7): every ego method
//! against every social set over the same seeded episodes, which no
//! training used, with out-of-distribution cells marked.
//!
//! Writes `cross_eval.csv` (`ego,social,success,collision,timeout,ood`),
//! `cross_eval.json` (the same with 95% intervals and mean time to goal) and
//! `cross_eval.png` (stacked outcome bars per cell, out-of-distribution
//! labels in red) into the report directory.

use crate::checkpoint;
use crate::drivers::{SOCIAL_SETS, social_set};
use crate::eval::ego::ego_policy;
use crate::eval::episodes::{EpisodeSet, EvalResult};
use crate::plot::register_font;
use anyhow::{Context, Result};
use plotters::prelude::*;
use plotters::style::full_palette::{BLUE_300, GREEN_600, GREY_700, RED_400};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tjunction_core::agents::Policy;

/// The ego methods of the cross-evaluation, as (short name, checkpoint).
pub const EGOS: &[(&str, &str)] = &[
    ("ma2020", "ego_ma2020"),
    ("liu2022", "ego_liu2022"),
    ("ours_wo_guides", "ego_ours_wo_guides"),
    ("ours", "ego_ours"),
    // Beyond the paper: `ours` trained over the whole dial (β ~ U(−3, 3)).
    ("ours_u-3_3", "ego_ours_u-3_3"),
];

/// The columns of `cross_eval.csv`.
pub const CSV_HEADER: &str = "ego,social,success,collision,timeout,ood";

/// Options of `cross-eval`.
#[derive(clap::Args, Debug, Clone)]
pub struct CrossEvalArgs {
    /// Ego methods (short names: ma2020, liu2022, ours_wo_guides, ours, and
    /// ours_u-3_3, the robust ego trained over the whole dial). Default:
    /// every one of them whose checkpoint exists (a missing one is named).
    #[arg(long, value_delimiter = ',')]
    pub egos: Vec<String>,
    /// Social sets (idm and the learned sets).
    #[arg(long, value_delimiter = ',', default_value = crate::drivers::ALL_SETS_ARG)]
    pub socials: Vec<String>,
    /// The episodes of every cell.
    #[command(flatten)]
    pub set: EpisodeSet,
    /// Cells evaluated at once (threads).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Where the ego checkpoints are read (default: `--checkpoints`, which
    /// keeps the social drivers): one training seed's directory, for
    /// example `policies/checkpoints/seeds/s1` of `pipeline --seeds`.
    #[arg(long)]
    pub egos_from: Option<PathBuf>,
    /// Report directory.
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
    /// Evaluate each ego wearing the safety layer (`eval --shield`), as rows
    /// `EGO+shield` beyond the paper (the ego's own out-of-distribution
    /// marks), written to `cross_eval_shield.{csv,json,png}` so the paper's
    /// table is never replaced.
    #[arg(long)]
    pub shield: bool,
    /// Evaluate nothing: redraw the plot from the CSV already in
    /// `--reports` (`cross_eval.csv`, or `cross_eval_shield.csv` with
    /// `--shield`), with the ceilings of the `oracle.csv` there now (after
    /// an `oracle` run, say).
    #[arg(long)]
    pub replot: bool,
}

impl CrossEvalArgs {
    /// The directory of the ego checkpoints.
    pub fn ego_dir(&self) -> &Path {
        self.egos_from.as_deref().unwrap_or(&self.checkpoints)
    }
}

/// One cell of the table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Cell {
    /// Ego method (short name).
    pub ego: String,
    /// Social set.
    pub social: String,
    /// Whether the ego never trained against this set.
    pub ood: bool,
    /// The evaluation.
    pub result: EvalResult,
    /// Its collisions by the car the ego hit (`idm`, `learned β=B`).
    pub collisions_by_car: Vec<(String, usize)>,
}

/// The checkpoint of an ego method given by its short name.
pub fn ego_checkpoint(short: &str) -> Result<&'static str> {
    EGOS.iter().find(|(s, _)| *s == short).map(|(_, c)| *c).ok_or_else(|| {
        let names: Vec<&str> = EGOS.iter().map(|(s, _)| *s).collect();
        anyhow::anyhow!("unknown ego method `{short}` (available: {})", names.join(", "))
    })
}

/// The egos of [`EGOS`] whose checkpoint (manifest and weights) is in
/// `dir`, in table order; each missing one is named on stderr.
pub fn trained_egos(dir: &std::path::Path) -> Vec<String> {
    EGOS.iter()
        .filter(|(short, ckpt)| {
            let there = dir.join(format!("{ckpt}.json")).is_file() && dir.join(format!("{ckpt}.safetensors")).is_file();
            if !there {
                eprintln!(
                    "cross-eval: no checkpoint `{ckpt}` in {}, so no `{short}` row (train it, or name the egos with --egos)",
                    dir.display()
                );
            }
            there
        })
        .map(|(short, _)| short.to_string())
        .collect()
}

/// The social sets an ego checkpoint trained against, from its manifest:
/// IDM always, plus the learned set named in its notes (`train-ego
/// --social`) and the sets inside it ([`crate::drivers::sets_within`]).
pub fn trained_sets(manifest: &tjunction_core::nets::manifest::Manifest) -> Vec<String> {
    let mut sets = vec!["idm".to_string()];
    if let Some(s) = manifest.notes.get("social").and_then(|v| v.as_str())
        && s != "idm"
    {
        sets.extend(crate::drivers::sets_within(s).into_iter().map(String::from));
    }
    sets
}

fn check_social(name: &str) -> Result<()> {
    anyhow::ensure!(
        name == "idm" || SOCIAL_SETS.contains(&name),
        "unknown social set `{name}` (available: idm, {})",
        SOCIAL_SETS.join(", ")
    );
    Ok(())
}

/// Evaluates one cell: `ego`, the row `label`, over the episodes `set`
/// among the social set `social` (its drivers read from `checkpoints`).
pub fn run_cell(
    set: &EpisodeSet,
    checkpoints: &Path,
    ego: &mut dyn Policy,
    label: String,
    social: &str,
    ood: bool,
) -> Result<Cell> {
    let mut cfg = set.scenario();
    let mut social_policy: Option<Box<dyn Policy>> = None;
    if social != "idm" {
        let (mix, p) = social_set(social, checkpoints, set.seed)?;
        cfg.social = mix;
        social_policy = Some(p);
    }
    let r = set
        .evaluate(&cfg, ego, &mut social_policy, |_| {})
        .with_context(|| format!("evaluating {label} against {social}"))?;
    Ok(Cell {
        ego: label,
        social: social.into(),
        ood,
        collisions_by_car: crate::eval::episodes::collisions_by_car(&r.records),
        result: r,
    })
}

/// Evaluates one cell of the table.
fn eval_cell(args: &CrossEvalArgs, ego: &str, social: &str, ood: bool) -> Result<Cell> {
    let mut ego_p = ego_policy(ego_checkpoint(ego)?, args.ego_dir(), args.set.seed)?;
    let mut label = ego.to_string();
    if args.shield {
        ego_p = Box::new(tjunction_core::agents::Shielded::new(
            ego_p,
            tjunction_core::agents::Shield::default(),
        )?);
        label.push_str(tjunction_core::agents::shield::SUFFIX);
    }
    run_cell(&args.set, &args.checkpoints, ego_p.as_mut(), label, social, ood)
}

/// Runs every cell, `jobs` at a time, in table order.
pub fn run_cells(args: &CrossEvalArgs) -> Result<Vec<Cell>> {
    anyhow::ensure!(args.set.episodes > 0, "--episodes must be at least 1");
    anyhow::ensure!(args.jobs > 0, "--jobs must be at least 1");
    anyhow::ensure!(!args.socials.is_empty(), "nothing to evaluate");
    let egos = if args.egos.is_empty() {
        trained_egos(args.ego_dir())
    } else {
        args.egos.clone()
    };
    anyhow::ensure!(
        !egos.is_empty(),
        "no ego checkpoint in {}: train one first",
        args.ego_dir().display()
    );
    let mut todo = Vec::new();
    for ego in &egos {
        let ckpt = ego_checkpoint(ego)?;
        let (manifest, _) = checkpoint::read(args.ego_dir(), ckpt).with_context(|| {
            format!(
                "the ego `{ego}` (checkpoint `{ckpt}` in {}): train it first",
                args.ego_dir().display()
            )
        })?;
        let trained = trained_sets(&manifest);
        for social in &args.socials {
            check_social(social)?;
            todo.push((ego.clone(), social.clone(), !trained.contains(social)));
        }
    }
    let n = todo.len();
    let start = Instant::now();
    crate::threads::par_map(
        &todo,
        args.jobs,
        |(ego, social, ood)| eval_cell(args, ego, social, *ood),
        |_, cell, f| {
            let label = format!(
                "{:<15} vs {:<15}{}",
                cell.ego,
                cell.social,
                if cell.ood { " (ood)" } else { "      " }
            );
            eprintln!(
                "{}",
                cell.result.progress_line(f, n, &label, start.elapsed().as_secs_f64())
            );
        },
    )
}

/// The CSV text of the cells.
pub fn csv(cells: &[Cell]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for c in cells {
        s += &format!("{},{},{},{}\n", c.ego, c.social, c.result.rates_csv(), u8::from(c.ood));
    }
    s
}

/// A Markdown table (egos as rows, sets as columns; `s/c/t`, OOD marked *),
/// with a last row of each set's success ceiling where `ceilings` has one.
pub fn markdown(cells: &[Cell], ceilings: &[(String, f64)]) -> String {
    let mut socials: Vec<&str> = Vec::new();
    let mut egos: Vec<&str> = Vec::new();
    for c in cells {
        if !socials.contains(&c.social.as_str()) {
            socials.push(&c.social);
        }
        if !egos.contains(&c.ego.as_str()) {
            egos.push(&c.ego);
        }
    }
    let mut s = format!("| ego \\ social | {} |\n", socials.join(" | "));
    s += &format!("|---|{}\n", "---|".repeat(socials.len()));
    for e in &egos {
        s += &format!("| {e} |");
        for so in &socials {
            match cells.iter().find(|c| c.ego == *e && c.social == *so) {
                Some(c) => {
                    s += &format!(
                        " {:.3} / {:.3} / {:.3}{} |",
                        c.result.success.p,
                        c.result.collision.p,
                        c.result.timeout.p,
                        if c.ood { " *" } else { "" }
                    )
                }
                None => s += " |",
            }
        }
        s += "\n";
    }
    if !ceilings.is_empty() {
        s += "| ceiling (oracle success) |";
        for so in &socials {
            match ceilings.iter().find(|(set, _)| set == so) {
                Some((_, c)) => s += &format!(" {c:.3} |"),
                None => s += " |",
            }
        }
        s += "\n";
    }
    s
}

/// One bar of the Fig. 7 plot: a cell's rates (means, over seeds) and
/// their spread (±1 sd error bars on the success and collision tops).
pub struct Bar<'a> {
    /// Ego method.
    pub ego: &'a str,
    /// Social set.
    pub social: &'a str,
    /// Out of distribution (the set's label in red).
    pub ood: bool,
    /// Success, collision, timeout.
    pub rates: [f64; 3],
    /// Their standard deviations, where there are seeds.
    pub sd: Option<[f64; 3]>,
}

/// Stacked outcome bars per cell, grouped by ego, in the style of the
/// paper's Fig. 7; the social-set labels of out-of-distribution cells are
/// red; a black line across a bar marks its set's ceiling (`oracle`),
/// where `ceilings` has one. Below the chart, in separate rows: the rotated
/// set labels, the ego names, the legend.
/// Each bar gets a black line at its set's clairvoyant ceiling (`ceilings`)
/// and a dashed one at the causal planner's success (`causal`), where given.
pub fn plot_bars(
    bars: &[Bar],
    ceilings: &[(String, f64)],
    causal: &[(String, f64)],
    title: &str,
    path: &Path,
) -> Result<()> {
    register_font();
    let mut egos: Vec<&str> = Vec::new();
    for c in bars {
        if !egos.contains(&c.ego) {
            egos.push(c.ego);
        }
    }
    let per = bars.len().div_ceil(egos.len().max(1));
    let gap = 1.0;
    let width = egos.len() as f64 * (per as f64 + gap);
    let err = |e: String| anyhow::anyhow!("plotting {}: {e}", path.display());
    let tmp = crate::plot::partial_png(path);
    let root = BitMapBackend::new(&tmp, (1400, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (top, bottom) = root.split_vertically(520);
    let mut chart = ChartBuilder::on(&top)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .y_label_area_size(50)
        .x_label_area_size(10)
        .build_cartesian_2d(0.0..width, 0.0..1.0)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .y_desc("rate")
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    let mut idx = vec![0usize; egos.len()];
    let mut label_pos = Vec::new();
    for c in bars {
        let g = egos.iter().position(|e| *e == c.ego).unwrap_or(0);
        let x = g as f64 * (per as f64 + gap) + gap / 2.0 + idx[g] as f64;
        idx[g] += 1;
        draw_bar(&mut chart, c, x, ceilings, causal).map_err(err)?;
        label_pos.push((chart.backend_coord(&(x + 0.5, 0.0)).0, c.social, c.ood));
    }
    // Row 1 (y 4..~110): the set labels, rotated.
    for (px, name, ood) in &label_pos {
        let style = TextStyle::from(("sans-serif", 13).into_font())
            .color(if *ood { &RED } else { &BLACK })
            .transform(FontTransform::Rotate90);
        bottom
            .draw(&Text::new(name.to_string(), (*px - 6, 4), style))
            .map_err(|e| err(e.to_string()))?;
    }
    // Row 2 (y 122): the ego names under their groups.
    for (g, e) in egos.iter().enumerate() {
        let mid = g as f64 * (per as f64 + gap) + gap / 2.0 + per as f64 / 2.0;
        let px = chart.backend_coord(&(mid, 0.0)).0;
        let style = TextStyle::from(("sans-serif", 18).into_font()).color(&GREY_700);
        bottom
            .draw(&Text::new(e.to_string(), (px - 4 * e.len() as i32, 122), style))
            .map_err(|e| err(e.to_string()))?;
    }
    // Row 3 (y 165): the legend.
    draw_legend(&bottom, !ceilings.is_empty(), !causal.is_empty()).map_err(err)?;
    root.present().map_err(|e| err(e.to_string()))?;
    crate::plot::commit_png(&tmp, path)?;
    Ok(())
}

/// The chart of [`plot_bars`]: bars on `[0, groups) × [0, 1]`.
type BarChart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// One bar at `x`: its stacked rates, its spread over seeds, and the lines of
/// its set's ceilings.
fn draw_bar(
    chart: &mut BarChart,
    c: &Bar,
    x: f64,
    ceilings: &[(String, f64)],
    causal: &[(String, f64)],
) -> std::result::Result<(), String> {
    let [s, co, _] = c.rates;
    for (lo, hi, col) in [(0.0, s, GREEN_600), (s, s + co, RED_400), (s + co, 1.0, BLUE_300)] {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x + 0.08, lo), (x + 0.92, hi.min(1.0))],
                col.filled(),
            )))
            .map_err(|e| e.to_string())?;
    }
    if let Some(sd) = c.sd {
        for (at, d, dx) in [(s, sd[0], 0.4), (s + co, sd[1], 0.6)] {
            let (lo, hi) = ((at - d).max(0.0), (at + d).min(1.0));
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x + dx, lo), (x + dx, hi)],
                    BLACK.stroke_width(2),
                )))
                .map_err(|e| e.to_string())?;
            for y in [lo, hi] {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x + dx - 0.1, y), (x + dx + 0.1, y)],
                        BLACK,
                    )))
                    .map_err(|e| e.to_string())?;
            }
        }
    }
    if let Some((_, top)) = ceilings.iter().find(|(set, _)| set == c.social) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x + 0.02, *top), (x + 0.98, *top)],
                BLACK.stroke_width(3),
            )))
            .map_err(|e| e.to_string())?;
    }
    if let Some((_, at)) = causal.iter().find(|(set, _)| set == c.social) {
        for k in 0..4 {
            let x0 = x + 0.02 + k as f64 * 0.25;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x0, *at), (x0 + 0.15, *at)],
                    GREY_700.stroke_width(3),
                )))
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// The legend row: the three outcomes, then the ceiling's and the causal
/// planner's lines where the figure has them.
fn draw_legend(
    bottom: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    ceiling: bool,
    causal: bool,
) -> std::result::Result<(), String> {
    let legend = [("success", GREEN_600), ("collision", RED_400), ("timeout", BLUE_300)];
    for (i, (name, col)) in legend.iter().enumerate() {
        let x0 = 560 + i as i32 * 120;
        bottom
            .draw(&Rectangle::new([(x0, 166), (x0 + 16, 180)], col.filled()))
            .map_err(|e| e.to_string())?;
        bottom
            .draw(&Text::new(*name, (x0 + 22, 165), ("sans-serif", 15)))
            .map_err(|e| e.to_string())?;
    }
    if ceiling {
        let x0 = 560 + legend.len() as i32 * 120;
        bottom
            .draw(&PathElement::new(
                vec![(x0, 173), (x0 + 16, 173)],
                BLACK.stroke_width(3),
            ))
            .map_err(|e| e.to_string())?;
        bottom
            .draw(&Text::new("ceiling (oracle)", (x0 + 22, 165), ("sans-serif", 15)))
            .map_err(|e| e.to_string())?;
    }
    if causal {
        let x0 = 560 + legend.len() as i32 * 120 + 170;
        for k in 0..2 {
            bottom
                .draw(&PathElement::new(
                    vec![(x0 + k * 10, 173), (x0 + k * 10 + 6, 173)],
                    GREY_700.stroke_width(3),
                ))
                .map_err(|e| e.to_string())?;
        }
        bottom
            .draw(&Text::new("causal planner", (x0 + 22, 165), ("sans-serif", 15)))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// [`plot_bars`] of the cells of one run.
pub fn plot(cells: &[Cell], ceilings: &[(String, f64)], causal: &[(String, f64)], path: &Path) -> Result<()> {
    let bars: Vec<Bar> = cells
        .iter()
        .map(|c| Bar {
            ego: &c.ego,
            social: &c.social,
            ood: c.ood,
            rates: [c.result.success.p, c.result.collision.p, c.result.timeout.p],
            sd: None,
        })
        .collect();
    plot_bars(&bars, ceilings, causal, PLOT_TITLE, path)
}

/// The title of the cross-evaluation's plot.
const PLOT_TITLE: &str = "cross-evaluation: success / collision / timeout (labels in red: out of distribution)";

/// One row of `cross_eval.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvRow {
    /// Ego method (short name).
    pub ego: String,
    /// Social set.
    pub social: String,
    /// Success, collision and timeout rates.
    pub rates: [f64; 3],
    /// Whether the set is outside the ego's training distribution.
    pub ood: bool,
}

/// The rows of a `cross_eval.csv` (`what` names it in errors): what
/// `cross-eval --replot` draws and `cross-eval-seeds` merges.
pub fn parse_csv(text: &str, what: &str) -> Result<Vec<CsvRow>> {
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().trim();
    anyhow::ensure!(
        header == CSV_HEADER,
        "{what}: expected the header `{}`, found `{header}`",
        CSV_HEADER
    );
    let mut cells = Vec::new();
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        anyhow::ensure!(
            f.len() == 6,
            "{what}, line {}: expected 6 fields, found {}",
            i + 2,
            f.len()
        );
        let num = |k: usize| -> Result<f64> {
            f[k].parse::<f64>()
                .ok()
                .filter(|v| (0.0..=1.0).contains(v))
                .with_context(|| format!("{what}, line {}: `{}` is not a rate", i + 2, f[k]))
        };
        let ood = match f[5] {
            "0" => false,
            "1" => true,
            other => anyhow::bail!("{what}, line {}: the ood field `{other}` is neither 0 nor 1", i + 2),
        };
        cells.push(CsvRow {
            ego: f[0].to_string(),
            social: f[1].to_string(),
            rates: [num(2)?, num(3)?, num(4)?],
            ood,
        });
    }
    Ok(cells)
}

/// `cross-eval --replot`: the plot drawn again from the CSV in `reports`.
fn replot(reports: &Path, stem: &str) -> Result<()> {
    let csv_path = reports.join(format!("{stem}.csv"));
    let text = std::fs::read_to_string(&csv_path).with_context(|| {
        format!(
            "reading {} (--replot draws what a cross-eval wrote)",
            csv_path.display()
        )
    })?;
    let rows = parse_csv(&text, &csv_path.display().to_string())?;
    anyhow::ensure!(!rows.is_empty(), "{}: no rows", csv_path.display());
    let bars: Vec<Bar> = rows
        .iter()
        .map(|c| Bar {
            ego: &c.ego,
            social: &c.social,
            ood: c.ood,
            rates: c.rates,
            sd: None,
        })
        .collect();
    let ceilings = crate::eval::ceiling::report::read_ceilings(reports)?.unwrap_or_default();
    let causal = crate::eval::ceiling::report::read_ceilings_of(reports, "causal")?.unwrap_or_default();
    let png = reports.join(format!("{stem}.png"));
    plot_bars(&bars, &ceilings, &causal, PLOT_TITLE, &png)?;
    println!("redrew {} from {}", png.display(), csv_path.display());
    Ok(())
}

/// Runs `cross-eval`.
pub fn run(args: &CrossEvalArgs) -> Result<()> {
    let stem = if args.shield { "cross_eval_shield" } else { "cross_eval" };
    if args.replot {
        return replot(&args.reports, stem);
    }
    let cells = run_cells(args)?;
    std::fs::create_dir_all(&args.reports).with_context(|| format!("creating {}", args.reports.display()))?;
    let csv_path = args.reports.join(format!("{stem}.csv"));
    checkpoint::write_atomic(&csv_path, csv(&cells).as_bytes())?;
    let json = serde_json::json!({
        "episodes": args.set.episodes,
        "seed": args.set.seed,
        "con_prob": args.set.con_prob,
        "command": checkpoint::command_line(),
        "git_rev": checkpoint::git_rev(),
        "cells": cells,
    });
    checkpoint::write_atomic(
        &args.reports.join(format!("{stem}.json")),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    let ceilings = crate::eval::ceiling::report::read_ceilings(&args.reports)?.unwrap_or_default();
    let causal = crate::eval::ceiling::report::read_ceilings_of(&args.reports, "causal")?.unwrap_or_default();
    plot(&cells, &ceilings, &causal, &args.reports.join(format!("{stem}.png")))?;
    println!("{}", markdown(&cells, &ceilings));
    println!("wrote {} and {stem}.json/png", csv_path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::episodes::Rate;

    #[test]
    fn replot_redraws_from_the_csv_and_names_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        let missing = replot(dir.path(), "cross_eval").unwrap_err().to_string();
        assert!(
            missing.contains("cross_eval.csv") && missing.contains("--replot"),
            "{missing}"
        );
        let csv_path = dir.path().join("cross_eval.csv");
        let good = format!("{CSV_HEADER}\nours,idm,0.918,0.006,0.076,0\nours,a2c_u-1_3,0.188,0.800,0.012,1\n");
        let rows = parse_csv(&good, "cross_eval.csv").unwrap();
        let r = &rows[1];
        assert_eq!(
            (r.ego.as_str(), r.social.as_str(), r.rates, r.ood),
            ("ours", "a2c_u-1_3", [0.188, 0.8, 0.012], true)
        );
        std::fs::write(&csv_path, &good).unwrap();
        std::fs::write(
            dir.path().join("oracle.csv"),
            "kind,social,episodes,success,collision,timeout,plans_tried_mean\ncausal,idm,500,0.890,0.004,0.106,704.4\n",
        )
        .unwrap();
        replot(dir.path(), "cross_eval").unwrap();
        let png = std::fs::read(dir.path().join("cross_eval.png")).unwrap();
        assert!(png.starts_with(b"\x89PNG"));
        for (bad, says) in [
            ("ego,social\nours,idm\n", "expected the header"),
            (&format!("{CSV_HEADER}\nours,idm,0.9,0.1\n"), "line 2"),
            (&format!("{CSV_HEADER}\nours,idm,1.5,0.1,0.0,0\n"), "line 2"),
            (&format!("{CSV_HEADER}\nours,idm,0.9,0.1,0.0,yes\n"), "line 2"),
            (CSV_HEADER, "no rows"),
        ] {
            std::fs::write(&csv_path, bad).unwrap();
            let err = format!("{:#}", replot(dir.path(), "cross_eval").unwrap_err());
            assert!(err.contains(says) && err.contains("cross_eval.csv"), "{bad:?}: {err}");
        }
    }

    #[test]
    fn an_ego_trained_over_a_wider_dial_has_met_the_narrower_set_of_its_drivers() {
        let manifest = |social: Option<&str>| {
            let notes = social.map_or(serde_json::json!({}), |s| serde_json::json!({ "social": s }));
            serde_json::from_value::<tjunction_core::nets::manifest::Manifest>(serde_json::json!({
                "name": "ego_x", "kind": "ego", "command": "", "seed": 0, "samples": 1,
                "wall_time_s": 1.0, "notes": notes,
            }))
            .unwrap()
        };
        assert_eq!(trained_sets(&manifest(None)), ["idm"]);
        assert_eq!(trained_sets(&manifest(Some("meta"))), ["idm", "meta"]);
        assert_eq!(
            trained_sets(&manifest(Some("meta_u-3_3"))),
            ["idm", "meta_u-3_3", "meta"]
        );
        assert_eq!(
            trained_sets(&manifest(Some("a2c_u-3_3"))),
            ["idm", "a2c_u-3_3", "a2c_u-1_3"]
        );
        // Other drivers are never covered, whatever their β range.
        assert!(!trained_sets(&manifest(Some("meta_u-3_3"))).contains(&"meta_wo_guides".to_string()));
    }

    #[test]
    fn the_default_egos_are_those_with_a_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        assert!(trained_egos(dir.path()).is_empty());
        for f in ["ego_ours.json", "ego_ours.safetensors", "ego_liu2022.json"] {
            std::fs::write(dir.path().join(f), b"{}").unwrap();
        }
        // liu2022 lacks its weights: not listed.
        assert_eq!(trained_egos(dir.path()), ["ours"]);
    }

    fn cell(ego: &str, social: &str, ood: bool, s: f64) -> Cell {
        let r = |p| Rate { p, lo: p, hi: p };
        Cell {
            ego: ego.into(),
            social: social.into(),
            ood,
            collisions_by_car: Vec::new(),
            result: EvalResult {
                episodes: 10,
                seed: 1,
                success: r(s),
                collision: r((0.9 - s).max(0.0)),
                timeout: r(0.1),
                mean_time_to_goal_s: 20.0,
                records: Vec::new(),
            },
        }
    }

    #[test]
    fn the_csv_has_the_issue_columns_and_one_row_per_cell() {
        let cells = [
            cell("liu2022", "idm", false, 0.9),
            cell("ours", "meta_u-3_3", true, 0.5),
        ];
        let text = csv(&cells);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "ego,social,success,collision,timeout,ood");
        assert_eq!(lines[1], "liu2022,idm,0.900,0.000,0.100,0");
        assert_eq!(lines[2], "ours,meta_u-3_3,0.500,0.400,0.100,1");
        assert_eq!(lines.len(), 3);
        let with = markdown(&cells, &[("idm".to_string(), 0.95)]);
        assert!(with.ends_with("| ceiling (oracle success) | 0.950 | |\n"), "{with}");
        let md = markdown(&cells, &[]);
        assert!(
            md.contains("| ours |") && md.contains("0.500 / 0.400 / 0.100 *"),
            "{md}"
        );
    }

    #[test]
    fn unknown_names_are_refused_clearly() {
        assert!(ego_checkpoint("ours").is_ok());
        let e = ego_checkpoint("theirs").unwrap_err().to_string();
        assert!(e.contains("unknown ego method `theirs`"), "{e}");
        assert!(check_social("meta").is_ok() && check_social("idm").is_ok());
        assert!(
            check_social("a2c")
                .unwrap_err()
                .to_string()
                .contains("unknown social set")
        );
    }

    #[test]
    fn the_plot_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.png");
        let cells = [cell("liu2022", "idm", false, 0.9), cell("liu2022", "meta", true, 0.3)];
        plot(&cells, &[], &[], &p).unwrap();
        let plain = std::fs::read(&p).unwrap();
        assert!(plain.len() > 1000);
        // The ceiling adds its line and its legend entry, and so does the causal planner.
        let ceiling = [("idm".to_string(), 0.95)];
        plot(&cells, &ceiling, &[], &p).unwrap();
        let with_ceiling = std::fs::read(&p).unwrap();
        assert_ne!(with_ceiling, plain);
        plot(&cells, &ceiling, &[("idm".to_string(), 0.8)], &p).unwrap();
        assert_ne!(std::fs::read(&p).unwrap(), with_ceiling);
    }
}
