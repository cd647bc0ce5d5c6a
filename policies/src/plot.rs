//! CSV logs and PNG line plots of training curves (plotters, with egui's
//! bundled font so no system fonts are needed).

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use plotters::style::full_palette::{BLUE, GREEN_700, RED};
use std::io::Write;
use std::path::Path;

/// Registers the bundled font as plotters' "sans-serif" (idempotent).
pub fn register_font() {
    // Registering again only replaces the same bytes; errors mean the font
    // is unusable, and the plot code then fails with its own message.
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
}

/// An append-only CSV log with a header.
pub struct CsvLog {
    file: std::fs::File,
}

impl CsvLog {
    /// Creates (or, when `append`, continues) the CSV at `path`.
    pub fn open(path: &Path, header: &[&str], append: bool) -> Result<Self> {
        if let Some(p) = path.parent() {
            std::fs::create_dir_all(p)?;
        }
        let exists = path.is_file();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(append)
            .write(true)
            .truncate(!append)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        let mut log = Self { file };
        if !(append && exists) {
            log.file.write_all(format!("{}\n", header.join(",")).as_bytes())?;
        }
        Ok(log)
    }

    /// Appends one row, in one write: a kill leaves it whole or cut short,
    /// never run into the next ([`truncate_csv`] drops a row cut short).
    pub fn row(&mut self, values: &[f64]) -> Result<()> {
        let s: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
        self.file.write_all(format!("{}\n", s.join(",")).as_bytes())?;
        Ok(())
    }
}

/// Drops the rows of a numeric CSV whose first column exceeds `max` (the
/// rows a killed run wrote after its last checkpoint) and a last row a kill
/// cut short, keeping the header.
pub fn truncate_csv(path: &Path, max: f64) -> Result<()> {
    if !path.is_file() {
        return Ok(());
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let columns = text.lines().next().map_or(0, |h| h.split(',').count());
    let mut out = String::new();
    for (i, piece) in text.split_inclusive('\n').enumerate() {
        let line = piece.trim_end_matches('\n');
        let first = line.split(',').next().and_then(|v| v.trim().parse::<f64>().ok());
        let whole = piece.ends_with('\n') && line.split(',').count() == columns;
        if i == 0 || (whole && first.is_some_and(|v| v <= max)) {
            out.push_str(line);
            out.push('\n');
        }
    }
    crate::checkpoint::write_atomic(path, out.as_bytes())
}

/// Reads a numeric CSV: header and rows.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    Ok((header, rows))
}

/// One line of a plot.
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
}

/// Draws line series into a PNG with a title and axis labels.
pub fn line_plot(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<()> {
    register_font();
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in pts {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-3);
    let tmp = partial_png(path);
    let root = BitMapBackend::new(&tmp, (900, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    for s in series {
        let color = s.color;
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied().filter(|p| p.1.is_finite()),
                color.stroke_width(2),
            ))
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .label(s.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    root.present()
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    commit_png(&tmp, path)
}

/// Where a PNG for `path` is drawn before [`commit_png`] puts it in place
/// (`NAME.partial.png` beside it: the extension tells the encoder the
/// format), so a kill while drawing never leaves a torn `path`.
pub fn partial_png(path: &Path) -> std::path::PathBuf {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("plot");
    path.with_file_name(format!("{stem}.partial.png"))
}

/// Renames the PNG drawn at `tmp` ([`partial_png`]) over `path`.
pub fn commit_png(tmp: &Path, path: &Path) -> Result<()> {
    std::fs::rename(tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

/// Plots success/collision/timeout and return from a training CSV.
pub fn plot_curves(csv: &Path, png: &Path, title: &str) -> Result<()> {
    let (header, rows) = read_csv(csv)?;
    let col = |name: &str| -> Result<usize> {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| anyhow::anyhow!("{} lacks column {name}", csv.display()))
    };
    let (s, c, t, x) = (col("success")?, col("collision")?, col("timeout")?, col("samples")?);
    let pts = |k: usize| rows.iter().map(|r| (r[x] / 1e6, r[k])).collect::<Vec<_>>();
    if rows.is_empty() {
        bail!("no training rows in {}", csv.display());
    }
    line_plot(
        png,
        &format!("{title}: outcomes of the last 200 training episodes"),
        "samples (millions)",
        "rate",
        &[
            Series {
                label: "success",
                points: pts(s),
                color: GREEN_700,
            },
            Series {
                label: "collision",
                points: pts(c),
                color: RED,
            },
            Series {
                label: "timeout",
                points: pts(t),
                color: BLUE,
            },
        ],
    )
}
