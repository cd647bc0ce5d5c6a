//! `cross-eval-seeds`: the cross-evaluation over training seeds. Merges one
//! `cross_eval.csv` per seed (each from `cross-eval` on that seed's
//! checkpoints) into `cross_eval_seeds.csv`
//! (`ego,social,seed,success,collision,timeout,ood`), a summary per cell
//! with the mean and spread over seeds (`cross_eval_seeds_summary.csv`),
//! and the Fig. 7 plot with error bars (`cross_eval_seeds.png`).

use crate::checkpoint::write_atomic;
use crate::eval::cross_eval::{self, Bar, plot_bars};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The columns of `cross_eval_seeds.csv`.
pub const CSV_HEADER: &str = "ego,social,seed,success,collision,timeout,ood";

/// The columns of `cross_eval_seeds_summary.csv`.
pub const SUMMARY_HEADER: &str = "ego,social,seeds,success_mean,success_sd,success_min,success_max,collision_mean,collision_sd,timeout_mean,timeout_sd,ood";

/// Options of `cross-eval-seeds`.
#[derive(clap::Args, Debug, Clone)]
pub struct CrossEvalSeedsArgs {
    /// A seed's cross-evaluation table, as SEED=PATH (a `cross_eval.csv`
    /// written by `cross-eval` on that seed's checkpoints); repeat per seed.
    #[arg(long = "table", required = true)]
    pub tables: Vec<String>,
    /// Directory of the merged table, the summary and the plot.
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
}

/// One cell of one seed.
#[derive(Clone, Debug, PartialEq)]
pub struct SeedCell {
    /// Ego method (short name).
    pub ego: String,
    /// Social set.
    pub social: String,
    /// Training seed of the ego.
    pub seed: u64,
    /// Success, collision and timeout rates.
    pub rates: [f64; 3],
    /// Whether the set is outside the ego's training distribution.
    pub ood: bool,
}

/// The mean and spread of one cell over seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Ego method.
    pub ego: String,
    /// Social set.
    pub social: String,
    /// Seeds merged.
    pub seeds: usize,
    /// Mean of success, collision, timeout.
    pub mean: [f64; 3],
    /// Sample standard deviation (n − 1; 0 for one seed) of each.
    pub sd: [f64; 3],
    /// Smallest and largest success over seeds.
    pub success_range: (f64, f64),
    /// Out of distribution.
    pub ood: bool,
}

/// Parses one `cross_eval.csv` of seed `seed` ([`cross_eval::parse_csv`]).
pub fn parse_table(text: &str, seed: u64, what: &str) -> Result<Vec<SeedCell>> {
    Ok(cross_eval::parse_csv(text, what)?
        .into_iter()
        .map(|r| SeedCell {
            ego: r.ego,
            social: r.social,
            seed,
            rates: r.rates,
            ood: r.ood,
        })
        .collect())
}

/// The mean and spread per (ego, social), in the order cells first appear.
pub fn summarise(cells: &[SeedCell]) -> Vec<Summary> {
    let mut keys: Vec<(&str, &str)> = Vec::new();
    for c in cells {
        if !keys.contains(&(c.ego.as_str(), c.social.as_str())) {
            keys.push((&c.ego, &c.social));
        }
    }
    keys.into_iter()
        .map(|(ego, social)| {
            let group: Vec<&SeedCell> = cells.iter().filter(|c| c.ego == ego && c.social == social).collect();
            let n = group.len() as f64;
            let mut mean = [0.0; 3];
            let mut sd = [0.0; 3];
            for k in 0..3 {
                mean[k] = group.iter().map(|c| c.rates[k]).sum::<f64>() / n;
                if group.len() > 1 {
                    let ss: f64 = group.iter().map(|c| (c.rates[k] - mean[k]).powi(2)).sum();
                    sd[k] = (ss / (n - 1.0)).sqrt();
                }
            }
            let s = group.iter().map(|c| c.rates[0]);
            Summary {
                ego: ego.into(),
                social: social.into(),
                seeds: group.len(),
                mean,
                sd,
                success_range: (
                    s.clone().fold(f64::INFINITY, f64::min),
                    s.fold(f64::NEG_INFINITY, f64::max),
                ),
                ood: group.iter().any(|c| c.ood),
            }
        })
        .collect()
}

/// The text of `cross_eval_seeds.csv`.
pub fn csv(cells: &[SeedCell]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for c in cells {
        s += &format!(
            "{},{},{},{:.3},{:.3},{:.3},{}\n",
            c.ego,
            c.social,
            c.seed,
            c.rates[0],
            c.rates[1],
            c.rates[2],
            u8::from(c.ood)
        );
    }
    s
}

/// The text of `cross_eval_seeds_summary.csv`.
pub fn summary_csv(rows: &[Summary]) -> String {
    let mut s = format!("{SUMMARY_HEADER}\n");
    for r in rows {
        s += &format!(
            "{},{},{},{:.4},{:.4},{:.3},{:.3},{:.4},{:.4},{:.4},{:.4},{}\n",
            r.ego,
            r.social,
            r.seeds,
            r.mean[0],
            r.sd[0],
            r.success_range.0,
            r.success_range.1,
            r.mean[1],
            r.sd[1],
            r.mean[2],
            r.sd[2],
            u8::from(r.ood)
        );
    }
    s
}

/// Stacked mean outcome bars per cell, grouped by ego (Fig. 7), with ±1 sd
/// error bars on the success and collision tops.
pub fn plot(rows: &[Summary], ceilings: &[(String, f64)], causal: &[(String, f64)], path: &Path) -> Result<()> {
    let seeds = rows.iter().map(|r| r.seeds).max().unwrap_or(0);
    let bars: Vec<Bar> = rows
        .iter()
        .map(|r| Bar {
            ego: &r.ego,
            social: &r.social,
            ood: r.ood,
            rates: r.mean,
            sd: Some(r.sd),
        })
        .collect();
    plot_bars(
        &bars,
        ceilings,
        causal,
        &format!(
            "cross-evaluation over {seeds} seeds: mean success / collision / timeout, bars ±1 sd (red labels: out of distribution)"
        ),
        path,
    )
}

/// Runs `cross-eval-seeds`.
pub fn run(args: &CrossEvalSeedsArgs) -> Result<()> {
    let mut cells = Vec::new();
    let mut seen = Vec::new();
    for t in &args.tables {
        let (seed, path) = t
            .split_once('=')
            .with_context(|| format!("--table `{t}`: expected SEED=PATH"))?;
        let seed: u64 = seed
            .parse()
            .with_context(|| format!("--table `{t}`: the seed `{seed}` is not a number"))?;
        anyhow::ensure!(!seen.contains(&seed), "--table: seed {seed} is given twice");
        seen.push(seed);
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {path}"))?;
        cells.extend(parse_table(&text, seed, path)?);
    }
    let summary = summarise(&cells);
    std::fs::create_dir_all(&args.reports).with_context(|| format!("creating {}", args.reports.display()))?;
    let out = |f: &str| args.reports.join(f);
    write_atomic(&out("cross_eval_seeds.csv"), csv(&cells).as_bytes())?;
    write_atomic(&out("cross_eval_seeds_summary.csv"), summary_csv(&summary).as_bytes())?;
    let ceilings = crate::eval::ceiling::report::read_ceilings(&args.reports)?.unwrap_or_default();
    let causal = crate::eval::ceiling::report::read_ceilings_of(&args.reports, "causal")?.unwrap_or_default();
    plot(&summary, &ceilings, &causal, &out("cross_eval_seeds.png"))?;
    println!(
        "{} cells over {} seeds -> {}",
        summary.len(),
        seen.len(),
        out("cross_eval_seeds.csv").display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const A: &str =
        "ego,social,success,collision,timeout,ood\nours,idm,0.900,0.050,0.050,0\nours,meta,0.800,0.200,0.000,0\n";
    const B: &str =
        "ego,social,success,collision,timeout,ood\nours,idm,0.700,0.250,0.050,0\nours,meta,0.800,0.200,0.000,0\n";

    #[test]
    fn merges_seeds_with_mean_and_sample_spread() {
        let mut cells = parse_table(A, 0, "a").unwrap();
        cells.extend(parse_table(B, 1, "b").unwrap());
        let s = summarise(&cells);
        assert_eq!(s.len(), 2);
        assert_eq!(
            (s[0].ego.as_str(), s[0].social.as_str(), s[0].seeds),
            ("ours", "idm", 2)
        );
        assert!((s[0].mean[0] - 0.8).abs() < 1e-12);
        // Sample sd of {0.9, 0.7}: 0.1·√2.
        assert!((s[0].sd[0] - 0.1 * 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(s[0].success_range, (0.7, 0.9));
        assert_eq!(s[1].sd, [0.0; 3]);
        let text = csv(&cells);
        assert!(text.starts_with(&format!("{CSV_HEADER}\nours,idm,0,0.900,")));
        assert_eq!(text.lines().count(), 5);
        assert!(
            summary_csv(&s)
                .lines()
                .nth(1)
                .unwrap()
                .starts_with("ours,idm,2,0.8000,0.1414,0.700,0.900,")
        );
    }

    #[test]
    fn rejects_a_table_of_another_schema() {
        assert!(parse_table("ego,success\nours,0.5\n", 0, "x").is_err());
        let e = parse_table("ego,social,success,collision,timeout,ood\nours,idm,2.0,0,0,0\n", 0, "x").unwrap_err();
        assert!(format!("{e:#}").contains("not a rate"));
    }

    #[test]
    fn writes_the_three_files() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
        std::fs::write(&a, A).unwrap();
        std::fs::write(&b, B).unwrap();
        let args = CrossEvalSeedsArgs {
            tables: vec![format!("0={}", a.display()), format!("1={}", b.display())],
            reports: dir.path().join("out"),
        };
        run(&args).unwrap();
        for f in [
            "cross_eval_seeds.csv",
            "cross_eval_seeds_summary.csv",
            "cross_eval_seeds.png",
        ] {
            assert!(dir.path().join("out").join(f).is_file(), "{f}");
        }
        let dup = CrossEvalSeedsArgs {
            tables: vec![format!("0={}", a.display()), format!("0={}", b.display())],
            ..args
        };
        assert!(run(&dup).is_err());
    }
}
