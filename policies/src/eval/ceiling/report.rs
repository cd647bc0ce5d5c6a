//! `oracle.csv`, the ceilings' table: one row per planner kind
//! (`clairvoyant`, `causal`) and set ([`Ceiling`]), written so that each
//! kind's run keeps the other's rows, and read by the cross-evaluation's
//! figures ([`read_ceilings_of`]).

use crate::eval::episodes::EvalResult;
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;

/// The columns of `oracle.csv`: `kind` is `clairvoyant` (the oracle) or
/// `causal` (the causal planner).
pub const CSV_HEADER: &str = "kind,social,episodes,success,collision,timeout,plans_tried_mean";

/// The header of `oracle.csv` before it had a `kind` column (all rows clairvoyant).
const OLD_CSV_HEADER: &str = "social,episodes,success,collision,timeout,plans_tried_mean";

/// One set's ceiling.
#[derive(Clone, Debug, Serialize)]
pub struct Ceiling {
    /// `clairvoyant` or `causal`.
    pub kind: String,
    /// Social set.
    pub social: String,
    /// The oracle's result.
    pub result: EvalResult,
    /// Plans simulated per episode, on average.
    pub plans_tried_mean: f64,
    /// Copy-steps simulated per episode, on average (causal planner; 0 for the oracle).
    pub copy_steps_mean: f64,
    /// Episodes whose drive did not end as predicted.
    pub mismatches: usize,
    /// How many episodes committed to each family's kind of plan.
    pub committed: Vec<(String, usize)>,
    /// Wall time (s).
    pub wall_s: f64,
}

/// One row of `oracle.csv`.
fn csv_row(c: &Ceiling) -> String {
    let r = &c.result;
    format!(
        "{},{},{},{:.3},{:.3},{:.3},{:.1}",
        c.kind, c.social, r.episodes, r.success.p, r.collision.p, r.timeout.p, c.plans_tried_mean
    )
}

/// The text of `oracle.csv` with the rows of `rows`, after the rows of
/// `kept` (earlier lines of other kinds, already in the new layout).
pub fn csv(kept: &[String], rows: &[Ceiling]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for l in kept {
        s += l;
        s.push('\n');
    }
    for c in rows {
        s += &csv_row(c);
        s.push('\n');
    }
    s
}

/// The data lines of `oracle.csv` in `reports`, in the layout with a
/// `kind` column (an old file's lines are its clairvoyant rows); none
/// without the file, an error on an unknown header.
pub(super) fn read_lines(reports: &Path) -> Result<Vec<String>> {
    let path = reports.join("oracle.csv");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(Vec::new());
    };
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let old = header == OLD_CSV_HEADER;
    anyhow::ensure!(
        old || header == CSV_HEADER,
        "{}: expected the header `{CSV_HEADER}`, found `{header}`",
        path.display()
    );
    Ok(lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| if old { format!("clairvoyant,{l}") } else { l.to_string() })
        .collect())
}

/// Reads the success per set of planner `kind` (`clairvoyant` or `causal`)
/// from `oracle.csv` in `reports`, if it is there (`None` without the file
/// or without rows of that kind; an error on a malformed one).
pub fn read_ceilings_of(reports: &Path, kind: &str) -> Result<Option<Vec<(String, f64)>>> {
    let path = reports.join("oracle.csv");
    let mut v = Vec::new();
    for (i, l) in read_lines(reports)?.iter().enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        if f.first() != Some(&kind) {
            continue;
        }
        let success = f
            .get(3)
            .and_then(|s| s.parse::<f64>().ok())
            .with_context(|| format!("{}, line {}: no success rate", path.display(), i + 2))?;
        v.push((f[1].to_string(), success));
    }
    Ok((!v.is_empty()).then_some(v))
}

/// Reads the clairvoyant ceiling per set (see [`read_ceilings_of`]).
pub fn read_ceilings(reports: &Path) -> Result<Option<Vec<(String, f64)>>> {
    read_ceilings_of(reports, "clairvoyant")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn each_kind_keeps_its_rows_and_an_old_file_reads_as_clairvoyant() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(read_ceilings(dir.path()).unwrap(), None);
        std::fs::write(
            dir.path().join("oracle.csv"),
            format!("{OLD_CSV_HEADER}\nidm,100,0.930,0.000,0.070,76.6\nmeta,100,1.000,0.000,0.000,8.9\n"),
        )
        .unwrap();
        let idm = ("idm".to_string(), 0.93);
        assert_eq!(read_ceilings(dir.path()).unwrap().unwrap()[0], idm);
        assert_eq!(read_ceilings_of(dir.path(), "causal").unwrap(), None);
        let lines = read_lines(dir.path()).unwrap();
        let text = csv(&lines, &[]);
        assert!(
            text.starts_with(CSV_HEADER) && text.contains("\nclairvoyant,meta,100,1.000"),
            "{text}"
        );
        std::fs::write(
            dir.path().join("oracle.csv"),
            text + "causal,meta,100,0.900,0.020,0.080,900.0\n",
        )
        .unwrap();
        assert_eq!(
            read_ceilings_of(dir.path(), "causal").unwrap().unwrap(),
            vec![("meta".to_string(), 0.9)]
        );
        assert_eq!(read_ceilings(dir.path()).unwrap().unwrap().len(), 2);
        std::fs::write(dir.path().join("oracle.csv"), "set,what\n").unwrap();
        assert!(
            read_ceilings(dir.path())
                .unwrap_err()
                .to_string()
                .contains("expected the header")
        );
    }
}
