//! How well the VAE's latent mean μ separates the two traits, measured on
//! held-out episodes: a logistic regression of the trait on μ is fitted on
//! one half of the held-out episodes and scored on the other half (so
//! neither the VAE nor the classifier has seen the scored cars). For
//! context the same classifier is scored on hand-made features of the raw
//! window (its speed and front gap), which says how much of the trait the
//! 20-step windows reveal at all.
//!
//! Writes `{name}_separation.csv` (one row per classifier and subset) and
//! `{name}_latent.png` (μ coloured by trait, with the fitted boundary) for
//! checkpoint `name` (`vae_separation.csv` for `vae`), after training or
//! (`vae-report`) for a saved checkpoint. Only IDM cars have a trait, so a
//! mixed window set is scored on its IDM windows.

use crate::checkpoint;
use crate::train::vae::{DEFAULT_DATA, WindowSet, valid_steps};
use anyhow::{Context, Result, ensure};
use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use plotters::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use tjunction_core::nets::vae::{Vae, VaeConfig};
use tjunction_core::obs::{HIST_FEAT_DIM, HIST_MASK_OFFSET, HIST_OBS_DIM, HIST_STEPS, NO_FRONT_DISTANCE, POS_SCALE};

/// Arguments of `vae-report`.
#[derive(clap::Args, Clone, Debug)]
pub struct VaeReportArgs {
    /// Window set written by `collect` (its held-out windows are scored).
    #[arg(long, default_value = DEFAULT_DATA)]
    pub data: PathBuf,
    /// Checkpoint directory.
    #[arg(long, default_value = checkpoint::DEFAULT_DIR)]
    pub checkpoints: PathBuf,
    /// Checkpoint name.
    #[arg(long, default_value = "vae")]
    pub name: String,
    /// Where to write `{name}_separation.csv` and `{name}_latent.png`.
    #[arg(long, default_value = crate::checkpoint::DEFAULT_REPORTS)]
    pub reports: PathBuf,
}

/// Loads VAE checkpoint `name` from `dir`, rebuilt from its manifest.
pub fn load_vae(dir: &Path, name: &str) -> Result<Vae> {
    let (m, bytes) = checkpoint::read(dir, name)?;
    ensure!(m.kind == "vae", "checkpoint {name} is a `{}`, not a vae", m.kind);
    let cfg: VaeConfig = serde_json::from_value(m.model.clone())
        .with_context(|| format!("parsing the VAE config in the manifest of {name}"))?;
    let varmap = VarMap::new();
    let vae = Vae::new(cfg, VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu))
        .with_context(|| format!("building the VAE of {name}"))?;
    tjunction_core::nets::checkpoint::load_into(&varmap, &bytes).with_context(|| format!("loading {name}"))?;
    Ok(vae)
}

/// Windows per encoder call in the reports (fixed, so a report does not
/// depend on the trainer's batch size).
pub const REPORT_BATCH: usize = 1024;

/// Scores `vae` on the IDM windows of `heldout` (the ones with a trait)
/// and writes `{name}_separation.csv` and `{name}_latent.png` into `dir`.
pub fn write_reports(vae: &Vae, heldout: &WindowSet, dir: &Path, name: &str) -> Result<Separation> {
    let idm = heldout.idm_only();
    let mu = latent_means(vae, &idm, REPORT_BATCH)?;
    let sep = separation(&idm, &mu)?;
    write_separation_csv(&dir.join(format!("{name}_separation.csv")), &sep)?;
    plot_latent(&dir.join(format!("{name}_latent.png")), &idm, &mu, &sep, 6000)?;
    Ok(sep)
}

/// `vae-report`: the separation report of a saved checkpoint.
pub fn vae_report(args: &VaeReportArgs) -> Result<()> {
    let vae = load_vae(&args.checkpoints, &args.name)?;
    let heldout = WindowSet::load(&args.data)?.split(1);
    ensure!(
        heldout.len() >= 40,
        "{} has too few held-out windows ({})",
        args.data.display(),
        heldout.len()
    );
    let sep = write_reports(&vae, &heldout, &args.reports, &args.name)?;
    println!(
        "{}: held-out trait accuracy {:.4} (k-NN {:.4}, majority {:.4}) on {} windows; reports in {}",
        args.name,
        sep.accuracy,
        sep.knn_accuracy,
        sep.majority,
        heldout.len(),
        args.reports.display()
    );
    Ok(())
}

/// μ of every window of `set`, encoded `batch` windows at a time.
pub fn latent_means(vae: &Vae, set: &WindowSet, batch: usize) -> Result<Vec<[f64; 2]>> {
    ensure!(batch > 0, "batch must be at least 1");
    ensure!(vae.config().latent_dim == 2, "the separation report needs a 2-D latent");
    let mut out = Vec::with_capacity(set.len());
    for chunk in set.rows.chunks(batch * HIST_OBS_DIM) {
        let mu = vae.encode_rows(chunk, &Device::Cpu).context("encoding windows")?;
        for r in mu.to_vec2::<f32>()? {
            out.push([r[0] as f64, r[1] as f64]);
        }
    }
    Ok(out)
}

/// A fitted logistic regression on standardised features.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Logistic {
    /// Feature means used for standardising.
    pub mean: Vec<f64>,
    /// Feature standard deviations used for standardising.
    pub std: Vec<f64>,
    /// Weights on the standardised features; the last entry is the bias.
    pub w: Vec<f64>,
}

impl Logistic {
    /// Fits P(y = 1 | x) by Newton's method with a small L2 penalty.
    pub fn fit(x: &[Vec<f64>], y: &[u8]) -> Result<Self> {
        ensure!(
            !x.is_empty() && x.len() == y.len(),
            "logistic fit needs matching, non-empty x and y"
        );
        let d = x[0].len();
        ensure!(x.iter().all(|r| r.len() == d), "logistic fit: rows of different widths");
        let n = x.len() as f64;
        let mean: Vec<f64> = (0..d).map(|j| x.iter().map(|r| r[j]).sum::<f64>() / n).collect();
        let std: Vec<f64> = (0..d)
            .map(|j| {
                (x.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n)
                    .sqrt()
                    .max(1e-9)
            })
            .collect();
        let mut model = Logistic {
            mean,
            std,
            w: vec![0.0; d + 1],
        };
        let xs: Vec<Vec<f64>> = x.iter().map(|r| model.features(r)).collect();
        let l2 = 1e-4 * n;
        for _ in 0..50 {
            let mut g = vec![0.0; d + 1];
            let mut h = vec![vec![0.0; d + 1]; d + 1];
            for (xi, &yi) in xs.iter().zip(y) {
                let p = sigmoid(dot(&model.w, xi));
                let s = (p * (1.0 - p)).max(1e-12);
                for a in 0..=d {
                    g[a] += (p - yi as f64) * xi[a];
                    for b in 0..=d {
                        h[a][b] += s * xi[a] * xi[b];
                    }
                }
            }
            for a in 0..d {
                g[a] += l2 * model.w[a];
                h[a][a] += l2;
            }
            h[d][d] += 1e-9;
            let step = solve(h, g).context("logistic fit: singular Hessian")?;
            let mut change: f64 = 0.0;
            for a in 0..=d {
                model.w[a] -= step[a];
                change = change.max(step[a].abs());
            }
            if change < 1e-8 {
                break;
            }
        }
        Ok(model)
    }

    /// Standardised features plus the constant 1.
    fn features(&self, x: &[f64]) -> Vec<f64> {
        let mut f: Vec<f64> = x
            .iter()
            .zip(&self.mean)
            .zip(&self.std)
            .map(|((v, m), s)| (v - m) / s)
            .collect();
        f.push(1.0);
        f
    }

    /// P(y = 1 | x).
    pub fn prob(&self, x: &[f64]) -> f64 {
        sigmoid(dot(&self.w, &self.features(x)))
    }

    /// Fraction of (x, y) classified correctly at threshold 1/2.
    pub fn accuracy(&self, x: &[Vec<f64>], y: &[u8]) -> f64 {
        if x.is_empty() {
            return f64::NAN;
        }
        let right = x
            .iter()
            .zip(y)
            .filter(|(xi, yi)| (self.prob(xi) >= 0.5) == (**yi == 1))
            .count();
        right as f64 / x.len() as f64
    }
}

fn sigmoid(v: f64) -> f64 {
    1.0 / (1.0 + (-v).exp())
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves `a · x = b` by Gaussian elimination with partial pivoting.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-300 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            for k in c..n {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

/// Hand-made features of a raw window: mean speed, last speed, mean front
/// distance and the fraction of valid steps with a front vehicle.
pub fn raw_features(row: &[f32]) -> Vec<f64> {
    let mut n = 0.0;
    let (mut speed, mut last_speed, mut gap, mut has_front) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..HIST_STEPS {
        if row[HIST_MASK_OFFSET + k] < 0.5 {
            continue;
        }
        let f = &row[k * HIST_FEAT_DIM..(k + 1) * HIST_FEAT_DIM];
        n += 1.0;
        speed += f[3] as f64;
        last_speed = f[3] as f64;
        gap += f[1] as f64;
        if (f[1] - NO_FRONT_DISTANCE / POS_SCALE).abs() > 1e-6 {
            has_front += 1.0;
        }
    }
    let n: f64 = if n > 0.0 { n } else { 1.0 };
    vec![speed / n, last_speed, gap / n, has_front / n]
}

/// Whether the newest step of a window has a vehicle in front.
pub fn has_front_now(row: &[f32]) -> bool {
    let f = row[(HIST_STEPS - 1) * HIST_FEAT_DIM + 1];
    (f - NO_FRONT_DISTANCE / POS_SCALE).abs() > 1e-6
}

/// One line of the separation table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeparationRow {
    /// What the classifier sees: `mu` (logistic regression on the VAE latent
    /// mean), `mu_quadratic` (the same on μ, its squares and product),
    /// `raw_window` (the same on hand-made features) or `mu_knn25` (a
    /// 25-nearest-neighbour vote on μ).
    pub features: String,
    /// Which scored windows: `all`, `with_front_car`, `no_front_car`,
    /// `upper_lane`, `lower_lane`, `full_window`.
    pub subset: String,
    /// Windows the classifier was fitted on.
    pub fit_n: usize,
    /// Windows it was scored on.
    pub test_n: usize,
    /// Accuracy on the scored windows.
    pub accuracy: f64,
    /// Accuracy of always answering the majority trait of the scored windows.
    pub majority: f64,
}

/// The separation evaluation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Separation {
    /// Held-out accuracy of the logistic regression on μ (the headline).
    pub accuracy: f64,
    /// Held-out accuracy of a k-nearest-neighbour vote on μ (a non-linear
    /// reader; at most 10k reference and 10k scored windows).
    pub knn_accuracy: f64,
    /// Accuracy of always answering the majority trait.
    pub majority: f64,
    /// The classifier on μ.
    pub classifier: Logistic,
    /// Every classifier and subset.
    pub rows: Vec<SeparationRow>,
}

fn majority(y: &[u8]) -> f64 {
    if y.is_empty() {
        return f64::NAN;
    }
    let c = y.iter().filter(|&&l| l == 1).count() as f64 / y.len() as f64;
    c.max(1.0 - c)
}

/// Features of window `i` for a classifier.
type FeatureFn<'a> = Box<dyn Fn(usize) -> Vec<f64> + 'a>;
/// Whether window `i` belongs to a subset.
type SubsetFn<'a> = Box<dyn Fn(usize) -> bool + 'a>;

/// Fits on the held-out windows of even episodes and scores on odd ones.
/// `mu` holds the latent means of `set`'s windows.
pub fn separation(set: &WindowSet, mu: &[[f64; 2]]) -> Result<Separation> {
    ensure!(mu.len() == set.len(), "{} latents for {} windows", mu.len(), set.len());
    let (fit, test): (Vec<usize>, Vec<usize>) = (0..set.len()).partition(|&i| set.episode[i].is_multiple_of(2));
    ensure!(
        fit.len() >= 10 && test.len() >= 10,
        "too few held-out windows to evaluate ({} and {} in the two halves)",
        fit.len(),
        test.len()
    );
    let y = |idx: &[usize]| idx.iter().map(|&i| set.label[i]).collect::<Vec<u8>>();
    let quad = |m: &[f64; 2]| vec![m[0], m[1], m[0] * m[0], m[1] * m[1], m[0] * m[1]];
    let kinds: [(&str, FeatureFn); 3] = [
        ("mu", Box::new(|i: usize| mu[i].to_vec())),
        ("mu_quadratic", Box::new(|i: usize| quad(&mu[i]))),
        ("raw_window", Box::new(|i: usize| raw_features(set.row(i)))),
    ];
    let subsets: [(&str, SubsetFn); 6] = [
        ("all", Box::new(|_| true)),
        ("with_front_car", Box::new(|i| has_front_now(set.row(i)))),
        ("no_front_car", Box::new(|i| !has_front_now(set.row(i)))),
        ("upper_lane", Box::new(|i| set.upper_lane[i] == 1)),
        ("lower_lane", Box::new(|i| set.upper_lane[i] == 0)),
        ("full_window", Box::new(|i| valid_steps(set.row(i)) == HIST_STEPS)),
    ];
    let mut rows = Vec::new();
    let mut headline = None;
    for (name, feat) in &kinds {
        let xf: Vec<Vec<f64>> = fit.iter().map(|&i| feat(i)).collect();
        let model = Logistic::fit(&xf, &y(&fit)).with_context(|| format!("fitting the {name} classifier"))?;
        for (sub, keep) in &subsets {
            let idx: Vec<usize> = test.iter().copied().filter(|&i| keep(i)).collect();
            let xt: Vec<Vec<f64>> = idx.iter().map(|&i| feat(i)).collect();
            let yt = y(&idx);
            rows.push(SeparationRow {
                features: name.to_string(),
                subset: sub.to_string(),
                fit_n: fit.len(),
                test_n: idx.len(),
                accuracy: model.accuracy(&xt, &yt),
                majority: majority(&yt),
            });
        }
        if *name == "mu" {
            headline = Some(model);
        }
    }
    // k nearest neighbours on standardised μ: how much of the trait μ holds
    // for a non-linear reader (the ego's network), beyond a straight boundary.
    let fit_k = evenly(&fit, KNN_FIT);
    let test_k = evenly(&test, KNN_TEST);
    let knn = Knn::new(fit_k.iter().map(|&i| mu[i]).collect(), y(&fit_k));
    let pred: Vec<(usize, bool)> = test_k.iter().map(|&i| (i, knn.predict(mu[i]))).collect();
    for (sub, keep) in &subsets {
        let scored: Vec<&(usize, bool)> = pred.iter().filter(|(i, _)| keep(*i)).collect();
        let yt: Vec<u8> = scored.iter().map(|(i, _)| set.label[*i]).collect();
        let right = scored.iter().filter(|(i, p)| *p == (set.label[*i] == 1)).count();
        rows.push(SeparationRow {
            features: format!("mu_knn{KNN_K}"),
            subset: sub.to_string(),
            fit_n: fit_k.len(),
            test_n: scored.len(),
            accuracy: if scored.is_empty() {
                f64::NAN
            } else {
                right as f64 / scored.len() as f64
            },
            majority: majority(&yt),
        });
    }
    let knn_right = pred.iter().filter(|(i, p)| *p == (set.label[*i] == 1)).count();
    let knn_accuracy = knn_right as f64 / pred.len().max(1) as f64;
    let classifier = headline.context("no classifier on mu")?;
    let all = &rows[0];
    Ok(Separation {
        accuracy: all.accuracy,
        knn_accuracy,
        majority: all.majority,
        classifier,
        rows,
    })
}

/// Neighbours of the k-NN classifier.
const KNN_K: usize = 25;
/// At most this many reference windows for k-NN.
const KNN_FIT: usize = 10_000;
/// At most this many scored windows for k-NN.
const KNN_TEST: usize = 10_000;

fn evenly(idx: &[usize], max: usize) -> Vec<usize> {
    let stride = idx.len().div_ceil(max.max(1)).max(1);
    idx.iter().copied().step_by(stride).collect()
}

/// Majority vote of the k nearest reference points (standardised 2-D).
struct Knn {
    points: Vec<[f64; 2]>,
    labels: Vec<u8>,
    mean: [f64; 2],
    std: [f64; 2],
}

impl Knn {
    fn new(points: Vec<[f64; 2]>, labels: Vec<u8>) -> Self {
        let n = points.len().max(1) as f64;
        let mut mean = [0.0; 2];
        let mut std = [0.0; 2];
        for d in 0..2 {
            mean[d] = points.iter().map(|p| p[d]).sum::<f64>() / n;
            std[d] = (points.iter().map(|p| (p[d] - mean[d]).powi(2)).sum::<f64>() / n)
                .sqrt()
                .max(1e-12);
        }
        let points = points
            .iter()
            .map(|p| [(p[0] - mean[0]) / std[0], (p[1] - mean[1]) / std[1]])
            .collect();
        Knn {
            points,
            labels,
            mean,
            std,
        }
    }

    fn predict(&self, q: [f64; 2]) -> bool {
        let q = [(q[0] - self.mean[0]) / self.std[0], (q[1] - self.mean[1]) / self.std[1]];
        // The k smallest distances, kept sorted.
        let mut best: Vec<(f64, u8)> = Vec::with_capacity(KNN_K + 1);
        for (p, &l) in self.points.iter().zip(&self.labels) {
            let d = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
            if best.len() < KNN_K || d < best[best.len() - 1].0 {
                let at = best.partition_point(|b| b.0 <= d);
                best.insert(at, (d, l));
                best.truncate(KNN_K);
            }
        }
        let con = best.iter().filter(|b| b.1 == 1).count();
        2 * con > best.len()
    }
}

/// Writes the separation table as CSV.
pub fn write_separation_csv(path: &Path, sep: &Separation) -> Result<()> {
    let mut text = String::from("features,subset,fit_n,test_n,accuracy,majority\n");
    for r in &sep.rows {
        text.push_str(&format!(
            "{},{},{},{},{:.4},{:.4}\n",
            r.features, r.subset, r.fit_n, r.test_n, r.accuracy, r.majority
        ));
    }
    crate::checkpoint::write_atomic(path, text.as_bytes())
}

fn register_font() -> Result<()> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
        .map_err(|_| anyhow::anyhow!("the bundled font could not be registered"))
}

/// Scatter plot of μ coloured by trait (at most `max_points` windows,
/// evenly spaced), with the classifier's boundary.
pub fn plot_latent(path: &Path, set: &WindowSet, mu: &[[f64; 2]], sep: &Separation, max_points: usize) -> Result<()> {
    ensure!(!mu.is_empty() && mu.len() == set.len(), "nothing to plot");
    register_font()?;
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    let stride = mu.len().div_ceil(max_points.max(1)).max(1);
    let idx: Vec<usize> = (0..mu.len()).step_by(stride).collect();
    let range = |d: usize| {
        let mut v: Vec<f64> = idx.iter().map(|&i| mu[i][d]).collect();
        v.sort_by(f64::total_cmp);
        let lo = v[(v.len() as f64 * 0.005) as usize];
        let hi = v[((v.len() as f64 * 0.995) as usize).min(v.len() - 1)];
        let pad = ((hi - lo) * 0.08).max(1e-3);
        (lo - pad, hi + pad)
    };
    let (x0, x1) = range(0);
    let (y0, y1) = range(1);
    let tmp = crate::plot::partial_png(path);
    let draw = || -> Result<(), Box<dyn std::error::Error + 'static>> {
        let root = BitMapBackend::new(&tmp, (900, 760)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "VAE latent mean, held-out: trait accuracy {:.3} linear, {:.3} k-NN (majority {:.3})",
                    sep.accuracy, sep.knn_accuracy, sep.majority
                ),
                ("sans-serif", 22),
            )
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("latent mean mu[0]")
            .y_desc("latent mean mu[1]")
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()?;
        let con = RGBColor(31, 119, 180);
        let agg = RGBColor(214, 39, 40);
        for (label, color, name) in [(1u8, con, "conservative"), (0u8, agg, "aggressive")] {
            let pts: Vec<(f64, f64)> = idx
                .iter()
                .filter(|&&i| set.label[i] == label)
                .map(|&i| (mu[i][0], mu[i][1]))
                .filter(|(x, y)| (x0..x1).contains(x) && (y0..y1).contains(y))
                .collect();
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 2, color.mix(0.45).filled())))?
                .label(format!("{name} ({})", pts.len()))
                .legend(move |(x, y)| Circle::new((x + 8, y), 5, color.filled()));
        }
        // Boundary: w0·(x−m0)/s0 + w1·(y−m1)/s1 + b = 0.
        let c = &sep.classifier;
        if c.w.len() == 3 && c.w[1].abs() > 1e-12 {
            let line = (0..=200).map(|k| {
                let x = x0 + (x1 - x0) * k as f64 / 200.0;
                let y = c.mean[1] - c.std[1] * (c.w[0] * (x - c.mean[0]) / c.std[0] + c.w[2]) / c.w[1];
                (x, y)
            });
            let inside: Vec<(f64, f64)> = line.filter(|(_, y)| (y0..y1).contains(y)).collect();
            chart
                .draw_series(LineSeries::new(inside, BLACK.stroke_width(2)))?
                .label("logistic-regression boundary")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))?;
    crate::plot::commit_png(&tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logistic_separates_separable_data() {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..400 {
            let t = i as f64 / 400.0;
            let label = (i % 2) as u8;
            let off = if label == 1 { 1.5 } else { -1.5 };
            x.push(vec![off + (t * 37.0).sin(), 10.0 + (t * 91.0).cos()]);
            y.push(label);
        }
        let m = Logistic::fit(&x, &y).unwrap();
        assert!(m.accuracy(&x, &y) > 0.9);
        assert!(m.prob(&[3.0, 10.0]) > 0.9);
        assert!(m.prob(&[-3.0, 10.0]) < 0.1);
    }

    #[test]
    fn solve_matches_a_known_system() {
        let x = solve(vec![vec![2.0, 1.0], vec![1.0, 3.0]], vec![3.0, 5.0]).unwrap();
        assert!((x[0] - 0.8).abs() < 1e-12 && (x[1] - 1.4).abs() < 1e-12);
        assert!(solve(vec![vec![0.0, 0.0], vec![0.0, 0.0]], vec![1.0, 1.0]).is_none());
    }

    #[test]
    fn separation_and_plot_on_synthetic_latents() {
        let mut set = WindowSet::default();
        let mut mu = Vec::new();
        let mut row = vec![0.0f32; HIST_OBS_DIM];
        row[HIST_MASK_OFFSET..].fill(1.0);
        for i in 0..200u32 {
            let label = (i % 3 == 0) as u8;
            set.push(&row, label, 1, (i % 2) as u8, i / 4);
            let s = (i as f64 * 0.7).sin();
            mu.push([if label == 1 { 1.0 } else { -1.0 } + 0.3 * s, s]);
        }
        let sep = separation(&set, &mu).unwrap();
        assert!(sep.accuracy > 0.95, "{sep:?}");
        assert!(sep.knn_accuracy > 0.9, "{sep:?}");
        assert!(sep.majority > 0.6);
        let dir = tempfile::tempdir().unwrap();
        write_separation_csv(&dir.path().join("s.csv"), &sep).unwrap();
        let png = dir.path().join("l.png");
        plot_latent(&png, &set, &mu, &sep, 1000).unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    }
}
